//! The `mrualign` command: parses the arguments and hands them to the library.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = mrualign::cli::Cli::parse();
    match mrualign::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // A closed pipe (`mrualign … | head`) is not an error.
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return std::process::ExitCode::SUCCESS;
            }
            eprintln!("mrualign: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
