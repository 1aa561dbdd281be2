//! The command-line interface: one file per subcommand, each an `Args` (clap) and a `run`.
//! `main.rs` only parses and calls [`run`].
//!
//! Conventions shared by every subcommand: the particle file is positional and may be a LAMMPS
//! data file or dump (`--frame K`, default the last), `--dim 2|3` overrides detection, `-o`
//! names the output, `--json` prints a machine-readable summary on stdout, and errors go to
//! stderr with a non-zero exit status.

use clap::{Parser, Subcommand};

pub mod bench;
pub mod cages;
pub mod collapse;
pub mod convert;
pub mod deck;
pub mod demo;
pub mod fit;
pub mod generate;
pub mod info;
pub mod input;
pub mod jam;
pub mod plot;
pub mod rattlers;
pub mod reproduce;
pub mod sq;
pub mod validate;

/// powerjam: prepare, analyse and cross-validate LAMMPS jamming runs of power-law
/// polydisperse frictionless spheres and disks.
#[derive(Debug, Parser)]
#[command(name = "powerjam", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Sample power-law diameters with the paper's particle-count rule and place them dilute.
    Generate(generate::Args),
    /// Write a LAMMPS input deck for constant-pressure triclinic jamming.
    Deck(deck::Args),
    /// Describe a dump or data file: frames, N, box, columns, dimension.
    Info(info::Args),
    /// Convert between dump and data files.
    Convert(convert::Args),
    /// Jam a packing at constant pressure with the native engine or LAMMPS.
    Jam(jam::Args),
    /// Contacts, rattlers and packing statistics.
    Rattlers(rattlers::Args),
    /// Sample the rattlers uniformly over their cages, the backbone frozen (hard-sphere MC).
    Cages(cages::Args),
    /// Static structure factor S(q) on the triclinic cell.
    Sq(sq::Args),
    /// Fit the fractal dimension d_f from S(q) ~ q^-d_f.
    Fit(fit::Args),
    /// Collapse S(q) curves by q* = α q.
    Collapse(collapse::Args),
    /// Run both engines on the same data file and compare them.
    Validate(validate::Args),
    /// Plot tables written by the other subcommands.
    Plot(plot::Args),
    /// The whole pipeline on a built-in small scene (no LAMMPS needed).
    Demo(demo::Args),
    /// The paper's Table 1: every system generated, jammed, analysed and fitted (resumable).
    Reproduce(reproduce::Args),
    /// Benchmarks (speed and accuracy figures for docs/BENCHMARKS.md).
    Bench(bench::Args),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Generate(a) => generate::run(a),
        Command::Deck(a) => deck::run(a),
        Command::Info(a) => info::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Jam(a) => jam::run(a),
        Command::Rattlers(a) => rattlers::run(a),
        Command::Cages(a) => cages::run(a),
        Command::Sq(a) => sq::run(a),
        Command::Fit(a) => fit::run(a),
        Command::Collapse(a) => collapse::run(a),
        Command::Validate(a) => validate::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Reproduce(a) => reproduce::run(a),
        Command::Bench(a) => bench::run(a),
    }
}

/// Prints `value` as JSON on stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}
