//! `powerjam bench ...`: the measurements behind docs/BENCHMARKS.md. Each prints its figures as
//! text (and JSON with `--json`); the scripts in `scripts/` run them beside their peers.

use clap::Subcommand;

pub mod contacts;
pub mod dem;
pub mod dump;
pub mod minimize;
pub mod place;
pub mod sq;

/// Arguments of `powerjam bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(Debug, Subcommand)]
pub enum What {
    /// Dilute placement of many particles (generate).
    Place(place::Args),
    /// Dump reading throughput.
    Dump(dump::Args),
    /// Structure-factor methods: speed and accuracy.
    Sq(sq::Args),
    /// Contacts and rattlers.
    Contacts(contacts::Args),
    /// Native DEM engine throughput.
    Dem(dem::Args),
    /// Cost of one evaluation of the minimiser, continued from a checkpoint.
    Minimize(minimize::Args),
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        What::Place(a) => place::run(a),
        What::Dump(a) => dump::run(a),
        What::Sq(a) => sq::run(a),
        What::Contacts(a) => contacts::run(a),
        What::Dem(a) => dem::run(a),
        What::Minimize(a) => minimize::run(a),
    }
}
