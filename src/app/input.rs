//! The particle file every analysis subcommand takes: a LAMMPS data file or a dump frame,
//! read by [`crate::lammps::particles::read_particles`].

use std::path::PathBuf;

use crate::lammps::particles::{read_particles, ReadOptions};

pub use crate::lammps::particles::{is_dump, Particles as Loaded};

/// Positional particle file with `--frame` and `--dim`.
#[derive(Debug, Clone, clap::Args)]
pub struct InputArgs {
    /// LAMMPS data file or dump (text, .gz, `dump.*` series, `dump.*.%` per-processor set).
    pub input: PathBuf,
    /// Dump frame to use, 0-based; negative counts from the end (default: the last).
    #[arg(long, allow_hyphen_values = true)]
    pub frame: Option<i64>,
    /// Dimension, overriding detection (2 when every z = 0 and there are no z tilts, or the z
    /// extent is zero).
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: Option<u8>,
}

impl InputArgs {
    /// How the command line asks to read the file.
    pub fn options(&self) -> ReadOptions {
        ReadOptions {
            frame: self.frame,
            dim: self.dim.map(|d| d as usize),
        }
    }

    /// Loads the file named on the command line.
    pub fn load(&self) -> anyhow::Result<Loaded> {
        Ok(read_particles(&self.input, &self.options())?)
    }
}
