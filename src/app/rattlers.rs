//! `powerjam rattlers`: contacts, rattlers and packing statistics of one packing.
//!
//! Prints φ_R, ρ, ρ_NR, Z, Z_NR, the isostatic count, the rattler fraction by diameter and the
//! sensitivity of φ_R to the overlap tolerance; `-o` writes a dump with per-particle `rattler`
//! (1/0) and `contacts` columns (plus `one_sided` with `--hemisphere`) for OVITO to colour by.

use std::path::PathBuf;

use anyhow::Context;

use crate::app::input::InputArgs;
use crate::contacts::{Analysis, PackingStats};
use crate::packing::Packing;

/// Arguments of `powerjam rattlers`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Write a dump with `rattler` and `contacts` columns here.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print the statistics as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Rattler threshold: fewer than this many contacts with non-rattlers (default d + 1).
    #[arg(long)]
    pub zmin: Option<usize>,
    /// Overlap tolerance: contacts have δ = (Dᵢ+Dⱼ)/2 − |rᵢⱼ| > tol (σ units; 0 = strict, as
    /// LAMMPS; negative admits gaps up to |tol|).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub tol: f64,
    /// Also test whether each non-rattler's contacts lie in one closed hemisphere.
    #[arg(long)]
    pub hemisphere: bool,
    /// Number of logarithmic diameter bins for the rattler fraction by size.
    #[arg(long, default_value_t = 10)]
    pub size_bins: usize,
    /// Write the rattler fraction per diameter bin as CSV here.
    #[arg(long)]
    pub bins_csv: Option<PathBuf>,
    /// Write the statistics as JSON here.
    #[arg(long)]
    pub stats: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let loaded = args.input.load()?;
    let timestep = loaded.timestep.unwrap_or(0);
    let stats = crate::with_packing!(&loaded.packing, p => analyse(p, &args, timestep))
        .with_context(|| format!("{}", loaded.source.display()))?;
    if let Some(path) = &args.bins_csv {
        crate::output::write_csv(path, &stats.size_bins)?;
    }
    if let Some(path) = &args.stats {
        crate::output::write_json(path, &stats)?;
    }
    if args.json {
        crate::app::print_json(&stats)?;
    } else {
        print!("{}", stats.to_text());
        if let Some(o) = &args.output {
            println!("  wrote {}", o.display());
        }
    }
    Ok(())
}

fn analyse<const D: usize>(
    p: &Packing<D>,
    args: &Args,
    timestep: u64,
) -> anyhow::Result<PackingStats> {
    let a = Analysis::compute(p, args.tol, args.zmin, args.size_bins, args.hemisphere)?;
    if let Some(path) = &args.output {
        a.write_dump(path, p, timestep)?;
    }
    Ok(a.stats)
}
