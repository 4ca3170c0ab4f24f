//! The `kitchen-sim` command line: the main run (default), and the `bench` subcommands.
//! Library errors are typed; this binary adds context and turns them into messages and exit codes.

mod cli;

use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    let result = match cli::parse_planner() {
        Some((verbose, command)) => {
            cli::init_planner_tracing(verbose);
            cli::dispatch_command(command)
        }
        None => {
            let args = cli::Cli::parse_checked();
            cli::init_tracing(args.verbosity.verbose);
            cli::dispatch(args)
        }
    };
    let code = match result {
        Ok(code) => code,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            ExitCode::from(cli::EXIT_ERROR)
        }
    };
    match cli::console::error() {
        Some(e) => {
            let _ = writeln!(std::io::stderr(), "error: writing to standard output: {e}");
            ExitCode::from(cli::EXIT_ERROR)
        }
        None => code,
    }
}
