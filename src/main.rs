//! `powerjam`: a thin command line over the library.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = powerjam::app::Cli::parse();
    match powerjam::app::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("powerjam: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
