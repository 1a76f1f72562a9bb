//! `cursus`: the command-line entry point. Thin by design: parse flags, set up logging, call the
//! libraries (`cursus-coordinator`, `cursus-worker`, `cursus-lab`, `cursus-common`) and print what it returns.

// The binary is where results are printed (the workspace lints deny printing elsewhere).
#![allow(clippy::print_stdout, clippy::print_stderr)]
// Flag docs are clap's help text, where `<placeholder>` is the convention, not HTML.
#![allow(rustdoc::invalid_html_tags)]

mod bench_command;
mod completions_command;
mod coordinator_command;
mod experiment_command;
mod json_log;
#[cfg(test)]
mod log_capture;
mod logging;
mod man_command;
mod run_command;
mod runtime;
mod shutdown_signal;
mod task_args;
mod tasks_command;
mod text_log;
mod worker_command;

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};
use cursus_common::help_heading as heading;

/// Budgeted curriculum generation for reinforcement learning.
#[derive(Debug, Parser)]
#[command(name = "cursus", version, about)]
struct Cli {
    /// Log format: text (human) or json (one object per line; `run` and `coordinator` then print
    /// their summary on stdout as one JSON object too).
    #[arg(long, global = true, default_value = "text", value_parser = ["text", "json"], help_heading = heading::LOGGING)]
    log_format: String,
    /// Log DEBUG lines of cursus (per node, per batch); --log-filter (RUST_LOG), when given, wins.
    #[arg(long, short, global = true, conflicts_with = "quiet", help_heading = heading::LOGGING)]
    verbose: bool,
    /// Log warnings and errors only; --log-filter (RUST_LOG), when given, wins.
    #[arg(long, short, global = true, help_heading = heading::LOGGING)]
    quiet: bool,
    /// Which lines to log: comma-separated target=level directives and a default level, e.g.
    /// `info,cursus_coordinator::grpc::service=debug`; wins over --verbose and --quiet.
    #[arg(long, global = true, env = "RUST_LOG", value_name = "DIRECTIVES", help_heading = heading::LOGGING)]
    log_filter: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Search for the best curriculum under a budget (local workers, sled cache). With no options:
    /// Block Dude 9 sources / pit, SourceTaskUtilityLazyDFS, default budget, all cores.
    Run(Box<run_command::RunCommandArgs>),
    /// Measure the speed targets: learning steps/s, the Python MiniGrid peer, search overhead per
    /// node, the full Block Dude tree with 1 and 2 workers, cache size (docs/benchmarks.md).
    Bench(bench_command::BenchArgs),
    /// Run the same search as `run`, with the evaluations on `cursus worker` processes over gRPC.
    Coordinator(Box<coordinator_command::CoordinatorArgs>),
    /// Evaluate nodes for a coordinator (join by its address; leave at any time).
    Worker(Box<worker_command::WorkerArgs>),
    /// The dissertation's chapter-6 experiments: every seed's whole tree evaluated once (cached),
    /// every generator replayed against it, the test phase of every node; figures 6.3-6.8 and
    /// Table 6.1 as JSON + CSV (docs/experiments.md).
    Experiment(Box<experiment_command::ExperimentArgs>),
    /// Work with task files.
    Tasks {
        #[command(subcommand)]
        command: TasksCommand,
    },
    /// Print the completion script of a shell (bash, zsh, fish, elvish, powershell) on stdout.
    Completions(completions_command::CompletionsArgs),
    /// Print the man page (roff) of cursus, or of one of its commands, on stdout.
    Man(man_command::ManArgs),
}

#[derive(Debug, Subcommand)]
enum TasksCommand {
    /// Parse task files; report every error with file, line and column; print each valid task's
    /// name, size and minimum solution length.
    Check(tasks_command::CheckArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => return usage_error(error),
    };
    let verbosity = match (cli.verbose, cli.quiet) {
        (true, _) => logging::Verbosity::Verbose,
        (false, true) => logging::Verbosity::Quiet,
        (false, false) => logging::Verbosity::Normal,
    };
    logging::configure(&cli.log_format, verbosity, cli.log_filter.clone());
    match cli.command {
        Command::Run(args) => run_command::run(*args, &cli.log_format),
        Command::Experiment(args) => experiment_command::experiment(*args, &cli.log_format),
        Command::Bench(args) => bench_command::bench(args, &cli.log_format),
        Command::Coordinator(args) => coordinator_command::run(*args, &cli.log_format),
        Command::Worker(args) => worker_command::run(*args, &cli.log_format),
        Command::Tasks {
            command: TasksCommand::Check(args),
        } => tasks_command::check(&args),
        Command::Completions(args) => completions_command::completions(&args, Cli::command()),
        Command::Man(args) => man_command::man(&args, Cli::command()),
    }
}

/// Writes `bytes` (a whole script or page) on stdout. A reader that stops early (`| head`) is
/// not an error; any other write error is reported, exit code 1.
pub(crate) fn write_stdout(bytes: &[u8]) -> ExitCode {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match stdout.write_all(bytes).and_then(|()| stdout.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) if error.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(error) => {
            logging::print_error(&format!("cannot write to stdout: {error}"));
            ExitCode::FAILURE
        }
    }
}

/// A command line clap refused (or `--help`/`--version`). Help and version print as clap prints
/// them; a usage error is clap's text, or with `--log-format json` anywhere on the line one JSON
/// error object on stderr, so that every line of a JSON-mode process parses. Exit code 2.
fn usage_error(error: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    let informational = matches!(
        error.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    );
    if informational || !logging::json_requested(std::env::args()) {
        error.exit();
    }
    logging::configure("json", logging::Verbosity::Normal, None);
    logging::print_error(&error.render().to_string().trim_end());
    ExitCode::from(2)
}
