//! `powerjam collapse`: scale factors α that collapse S(q) curves onto a reference when plotted
//! against `q* = α q` (the paper's α(β) with α = 1 for β = 3.8), with uncertainties, and a chart
//! of the collapsed curves.

use std::path::PathBuf;

use serde::Serialize;

use crate::fractal::{collapse_alpha, CollapseFit, CollapseOptions, Curve};
use crate::plot::{Chart, Series, Style};

/// Arguments of `powerjam collapse`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// S(q) tables to collapse.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// The curve the others are put on (default: the first file); its α is 1.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Legend label of each file, in order (default: the file names).
    #[arg(long)]
    pub label: Vec<String>,
    /// Smallest α searched.
    #[arg(long, default_value_t = 0.1)]
    pub alpha_min: f64,
    /// Largest α searched.
    #[arg(long, default_value_t = 10.0)]
    pub alpha_max: f64,
    /// Compare only points with q* = α q above this (e.g. the fractal regime).
    #[arg(long)]
    pub qstar_min: Option<f64>,
    /// Compare only points with q* = α q below this.
    #[arg(long)]
    pub qstar_max: Option<f64>,
    /// Chart of the collapsed curves (.png or .svg).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Write the α table as CSV here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Print the α table as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Row {
    file: String,
    #[serde(flatten)]
    fit: CollapseFit,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let curves = crate::app::plot::read_curves(&args.files, &args.label)?;
    let reference_index = match &args.reference {
        Some(r) => args.files.iter().position(|f| f == r),
        None => Some(0),
    };
    let reference = match (reference_index, &args.reference) {
        (Some(k), _) => curves[k].clone(),
        (None, Some(r)) => Curve::read_csv(r)?,
        (None, None) => unreachable!("no --reference means the first file"),
    };
    let opts = CollapseOptions {
        alpha_min: args.alpha_min,
        alpha_max: args.alpha_max,
        q_star_min: args.qstar_min,
        q_star_max: args.qstar_max,
        ..Default::default()
    };
    let mut rows = Vec::new();
    for (k, c) in curves.iter().enumerate() {
        let fit = if Some(k) == reference_index {
            CollapseFit::identity(c)
        } else {
            collapse_alpha(&reference, c, &opts)
                .map_err(|e| anyhow::anyhow!("{}: {e}", args.files[k].display()))?
        };
        rows.push(Row {
            file: args.files[k].display().to_string(),
            fit,
        });
    }
    if let Some(path) = &args.csv {
        let flat: Vec<&CollapseFit> = rows.iter().map(|r| &r.fit).collect();
        crate::output::write_csv(path, &flat)?;
    }
    if let Some(path) = &args.output {
        let mut chart = Chart::new("collapse: S(q*) with q* = α q", "q* = α q", "S").log_log();
        for (k, (c, r)) in curves.iter().zip(&rows).enumerate() {
            let qs: Vec<f64> = c.q.iter().map(|q| q * r.fit.alpha).collect();
            let mut s = Series::new(
                format!(
                    "{} (α = {:.3} ± {:.3})",
                    c.label, r.fit.alpha, r.fit.alpha_err
                ),
                qs,
                c.s.clone(),
                Style::Points,
            )
            .with_color(k);
            if let Some(e) = &c.err {
                s = s.with_err(e.clone());
            }
            chart.push(s);
        }
        chart.save(path)?;
    }
    if args.json {
        crate::app::print_json(&rows)?;
    } else {
        println!(
            "reference: {}",
            args.reference.as_ref().unwrap_or(&args.files[0]).display()
        );
        println!(
            "{:<32} {:>9} {:>9} {:>8} {:>9}",
            "curve", "alpha", "± err", "points", "rms lnS"
        );
        for r in &rows {
            println!(
                "{:<32} {:>9.4} {:>9.4} {:>8} {:>9.4}",
                r.fit.label, r.fit.alpha, r.fit.alpha_err, r.fit.overlap, r.fit.rms_ln
            );
        }
        if let Some(p) = &args.output {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}
