//! `cursus man [COMMAND]...`: the man page (roff) of `cursus` or of one of its commands, on stdout,
//! made by clap_mangen from the same clap command that parses the flags. The page of `cursus`
//! lists the commands as `cursus-run(1)` and so on; `cursus man run` prints that one.

use std::process::ExitCode;

use clap::{Args, Command};

use crate::{logging, write_stdout};

/// Options of `cursus man`.
#[derive(Debug, Args)]
#[command(after_help = "\
Read, e.g.:
  cursus man | man -l -
  cursus man run > ~/.local/share/man/man1/cursus-run.1")]
pub struct ManArgs {
    /// The command whose page to print, e.g. `run` or `tasks check` [default: cursus itself].
    command: Vec<String>,
}

/// Prints the page of `args.command` within `command` (the whole `cursus` command); a command
/// that does not exist is an error naming it (exit 2).
pub fn man(args: &ManArgs, command: Command) -> ExitCode {
    let mut page = command.disable_help_subcommand(true);
    // Building names each subcommand as its page does (`cursus-run`) and gives it the global flags.
    page.build();
    for word in &args.command {
        let Some(sub) = page.find_subcommand(word).cloned() else {
            let known: Vec<&str> = page.get_subcommands().map(Command::get_name).collect();
            logging::print_error(&format!(
                "man: no command `{}` (expected one of {})",
                args.command.join(" "),
                known.join(", ")
            ));
            return ExitCode::from(2);
        };
        page = sub;
    }
    let mut roff = Vec::new();
    let page = clap_mangen::Man::new(page)
        .source(format!("cursus {}", env!("CARGO_PKG_VERSION")))
        .manual("Cursus");
    match page.render(&mut roff) {
        Ok(()) => write_stdout(&roff),
        Err(error) => {
            logging::print_error(&format!("man: cannot render the page: {error}"));
            ExitCode::FAILURE
        }
    }
}
