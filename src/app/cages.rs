//! `powerjam cages FILE -o OUT.data`: the rattlers sampled uniformly over their cages, the
//! backbone frozen (hard-sphere Monte Carlo, [`crate::cages`]).
//!
//! The rattlers are found as `powerjam rattlers` finds them (strict contacts, fewer than
//! `--zmin` contacts with non-rattlers, default d + 1) unless the dump carries a rattler column.
//! The output is a data file with every non-rattler where it was.

use std::path::PathBuf;

use anyhow::Context;

use crate::app::input::InputArgs;
use crate::cages::{CageParams, CageReport, CageSampler};
use crate::contacts::{rattler_column, rattler_flags};
use crate::packing::Packing;

/// Arguments of `powerjam cages`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Output data file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Metropolis sweeps (each rattler tries one move per sweep).
    #[arg(long, default_value_t = 2000)]
    pub sweeps: usize,
    /// Sweeps during which the step widths adapt (default a tenth, at most 100).
    #[arg(long)]
    pub adapt_sweeps: Option<usize>,
    /// Verlet skin of the overlap list (σ units); each trial is at most a quarter of it
    /// (default 4, or half the widest the cell holds where that is less).
    #[arg(long)]
    pub skin: Option<f64>,
    /// Seed of the moves.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rattler threshold: fewer than this many contacts with non-rattlers (default d + 1).
    #[arg(long)]
    pub zmin: Option<usize>,
    /// Write the report as JSON here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let loaded = args.input.load()?;
    let mut params = CageParams::new(args.sweeps);
    if let Some(a) = args.adapt_sweeps {
        params.adapt_sweeps = a;
    }
    params.seed = args.seed;
    let from_column = rattler_column(&loaded.extra)?;
    let mut packing = loaded.packing;
    let column = from_column.as_ref().map(|c| &c.1);
    let report = crate::with_packing!(&mut packing, p => {
        params.skin = args.skin.unwrap_or_else(|| crate::cages::default_skin(p));
        sample(p, &CageSampler::new(params)?, &args, column)
    })
    .with_context(|| format!("{}", loaded.source.display()))?;
    if let Some(path) = &args.report {
        crate::output::write_json(path, &report)?;
    }
    if args.json {
        crate::app::print_json(&report)?;
    } else {
        println!(
            "{} rattlers, {} sweeps ({} adapting, skin {}): acceptance {:.3}, rms displacement {:.3}, {} list builds",
            report.rattlers,
            report.sweeps,
            report.adapt_sweeps,
            report.skin,
            report.accepted as f64 / (report.trials.max(1)) as f64,
            report.rms_displacement,
            report.list_builds
        );
        println!(
            "  overlapping rattlers: {} at the start, {} at the end",
            report.overlapping_at_start, report.overlapping_at_end
        );
        println!("  wrote {}", args.output.display());
    }
    Ok(())
}

fn sample<const D: usize>(
    p: &mut Packing<D>,
    sampler: &CageSampler,
    args: &Args,
    column: Option<&Vec<bool>>,
) -> anyhow::Result<CageReport> {
    let flags = match column {
        Some(c) => c.clone(),
        None => rattler_flags(p, args.zmin)?,
    };
    let bar = crate::progress::bar(args.sweeps as u64, "cage sweeps");
    let report = sampler.run(p, &flags, &bar)?;
    bar.finish_and_clear();
    crate::lammps::data::write_data(
        &args.output,
        p,
        "powerjam cages: rattlers sampled over their cages",
    )?;
    Ok(report)
}
