//! `powerjam validate`: both engines on the same data file, and a report saying which quantity
//! disagrees, by how much and since when (text on stderr, `validate.json`, `validate.csv` and a
//! chart of the deviations against the step in the output folder).

use std::path::PathBuf;

use anyhow::Context;

use crate::app::deck::ProtocolArgs;
use crate::app::input::InputArgs;
use crate::dem::BarostatKind;
use crate::plot::{Chart, Series, Style};
use crate::validate::{validate, Validation};

/// Arguments of `powerjam validate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Box control of both engines (deform-variable: LAMMPS 29Sep2021; deform-pressure:
    /// LAMMPS ≥ 2024; none: a fixed box, LAMMPS 29Sep2021).
    #[arg(long, value_enum, default_value_t = BarostatKind::DeformVariable)]
    pub barostat: BarostatKind,
    /// Steps of the compared trajectory.
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    /// Compare every this many steps.
    #[arg(long, default_value_t = 50)]
    pub every: u64,
    /// Deviation above which a quantity is reported as differing.
    #[arg(long, default_value_t = 1e-8)]
    pub tolerance: f64,
    #[command(flatten)]
    pub protocol: ProtocolArgs,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print the comparison as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let loaded = args.input.load()?;
    let dim = loaded.packing.dim();
    let params = args.protocol.params(dim);
    let v = crate::with_packing!(&loaded.packing, p => validate(
        p,
        &params,
        args.barostat,
        args.steps,
        args.every,
        args.tolerance,
    )?);
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    write(&args.output, &v)?;
    eprint!("{}", v.table());
    if args.json {
        crate::app::print_json(&v)?;
    }
    Ok(())
}

fn write(dir: &std::path::Path, v: &Validation) -> anyhow::Result<()> {
    crate::output::write_json(&dir.join("validate.json"), v)?;
    crate::output::write_csv(&dir.join("validate.csv"), &v.series)?;
    let floor = |x: f64| x.max(1e-18);
    let mut c = Chart::new(
        format!(
            "rust vs LAMMPS {} ({}), N = {}",
            v.lammps, v.barostat, v.particles
        ),
        "step",
        "deviation",
    )
    .log_y(true);
    let steps: Vec<f64> = v.series.iter().map(|s| s.step as f64).collect();
    c.push(Series::new(
        "pressure (relative)",
        steps.clone(),
        v.series.iter().map(|s| floor(s.pressure)).collect(),
        Style::LinePoints,
    ));
    c.push(Series::new(
        "box (absolute)",
        steps,
        v.series.iter().map(|s| floor(s.box_)).collect(),
        Style::LinePoints,
    ));
    if let Some(t) = v.comparisons.first() {
        c.band(t.tolerance * 0.999, t.tolerance, "tolerance");
    }
    c.save(&dir.join("validate.png"))?;
    Ok(())
}
