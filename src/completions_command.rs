//! `cursus completions SHELL`: the completion script of a shell for every command and flag of
//! `cursus`, on stdout, made by clap_complete from the same clap command that parses the flags (so
//! it cannot fall behind them).

use std::process::ExitCode;

use clap::{Args, Command};
use clap_complete::Shell;

use crate::write_stdout;

/// Options of `cursus completions`.
#[derive(Debug, Args)]
#[command(after_help = "\
Install, e.g.:
  cursus completions bash > ~/.local/share/bash-completion/completions/cursus
  cursus completions zsh > ~/.zfunc/_cursus      # with fpath+=~/.zfunc before compinit
  cursus completions fish > ~/.config/fish/completions/cursus.fish")]
pub struct CompletionsArgs {
    /// The shell to complete for.
    #[arg(value_enum)]
    shell: Shell,
}

/// Prints the completion script of `args.shell` for `command` (the whole `cursus` command).
pub fn completions(args: &CompletionsArgs, mut command: Command) -> ExitCode {
    let mut script = Vec::new();
    clap_complete::generate(args.shell, &mut command, "cursus", &mut script);
    write_stdout(&script)
}
