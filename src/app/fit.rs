//! `powerjam fit`: the fractal dimension d_f from `S(q) ~ q^−d_f`.
//!
//! Least squares of ln S on ln q, every log-spaced bin weighing the same by default
//! (`--weighting`), over `--qmin … --qmax`; without them over `[1.5 · 2π/λ, 1]` when λ is known
//! (`--lambda`, or the diameters of the particle file named by `--packing`), else the paper's
//! 0.08–0.8; or over the window found by `--auto`, which refuses with "no fractal regime: …"
//! where there is none. Reports d_f with its uncertainty (the regression error and the window
//! variation in quadrature) and, as checks, the bootstraps over bins and over wave vectors, the
//! window and its width in decades.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::app::plot::WindowArgs;
use crate::fractal::{auto_fit, fit_power_law_with, Curve, LocalSlopes, PowerLawFit};
use crate::plot::tables::sq_chart;

/// Arguments of `powerjam fit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// S(q) table (CSV with columns q, S and optionally err/sem and count).
    pub file: PathBuf,
    #[command(flatten)]
    pub window: WindowArgs,
    /// Print the result as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write the result as JSON here.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Draw S(q) with the fit and its window (.png or .svg).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the local slopes d ln S / d ln q as CSV here (with --auto).
    #[arg(long, requires = "auto")]
    pub local_slopes: Option<PathBuf>,
    /// Particle file (data or dump) of the S(q): λ is the ratio of its largest to smallest
    /// diameter (instead of --lambda).
    #[arg(long, conflicts_with = "lambda")]
    pub packing: Option<PathBuf>,
}

/// λ of a particle file: its largest over its smallest diameter.
pub fn lambda_of_file(path: &std::path::Path) -> anyhow::Result<f64> {
    let loaded = crate::app::input::InputArgs {
        input: path.to_path_buf(),
        frame: None,
        dim: None,
    }
    .load()?;
    let d: &[f64] = crate::with_packing!(&loaded.packing, p => &p.diameters);
    let (lo, hi) = d
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    anyhow::ensure!(
        lo > 0.0 && hi.is_finite(),
        "{}: diameters must be positive to give λ",
        path.display()
    );
    Ok(hi / lo)
}

/// What `powerjam fit` reports (its `-o` JSON).
#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    pub file: String,
    #[serde(flatten)]
    pub fit: PowerLawFit,
    /// "explicit", "lambda-default", "paper-default" or "auto".
    pub window_source: &'static str,
    /// λ when known (from --lambda or --packing).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// With --auto: the range searched and the settings used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub search: Option<Search>,
}

/// The range and settings of an automatic window search.
#[derive(Clone, Debug, Serialize)]
pub struct Search {
    pub q_lo: f64,
    pub q_hi: f64,
    pub slope_tol: f64,
    pub min_decades: f64,
    pub local_decades: f64,
    /// Drift of the slope across the window found.
    pub slope_drift: f64,
}

#[derive(Serialize)]
struct SlopeRow {
    q: f64,
    local_slope: f64,
}

/// Fits `curve` (the S(q) of `file`) over the window `window` asks for — given, defaulted from
/// λ or the paper, or searched — as `powerjam fit` does after parsing; with `--auto`, also the
/// local slopes the search read. Errors name `file`.
pub fn fit_curve(
    curve: &Curve,
    file: &Path,
    window: &WindowArgs,
) -> anyhow::Result<(FitReport, Option<LocalSlopes>)> {
    let at = |e: crate::Error| anyhow::anyhow!("{}: {e}", file.display());
    let (fit, source, search, local) = if window.auto {
        let o = window.auto_window();
        let (f, w) = auto_fit(curve, &o).map_err(at)?;
        let search = Search {
            q_lo: w.search_lo,
            q_hi: w.search_hi,
            slope_tol: o.slope_tol,
            min_decades: o.min_decades,
            local_decades: o.local_decades,
            slope_drift: w.slope_drift,
        };
        (f, "auto", Some(search), Some(w.local))
    } else {
        let ((a, b), source) = window.explicit().map_err(at)?;
        let f = fit_power_law_with(curve, a, b, &window.fit_options()).map_err(at)?;
        (f, source, None, None)
    };
    let report = FitReport {
        file: file.display().to_string(),
        fit,
        window_source: source,
        lambda: window.lambda,
        search,
    };
    Ok((report, local))
}

pub fn run(mut args: Args) -> anyhow::Result<()> {
    let curve = Curve::read_csv(&args.file)?;
    if let Some(p) = &args.packing {
        args.window.lambda = Some(lambda_of_file(p)?);
    }
    let (report, local) = fit_curve(&curve, &args.file, &args.window).inspect_err(|_| {
        // a refused search still leaves its local slopes behind: they show why
        if let (true, Some(path)) = (args.window.auto, &args.local_slopes) {
            let l = crate::fractal::local_slopes(&curve, args.window.local_decades);
            let _ = write_slopes(path, &l);
        }
    })?;
    if let (Some(path), Some(l)) = (&args.local_slopes, &local) {
        write_slopes(path, l)?;
    }
    if let Some(path) = &args.output {
        crate::output::write_json(path, &report)?;
    }
    let (fit, source) = (&report.fit, report.window_source);
    if let Some(path) = &args.plot {
        sq_chart(
            &curve.label,
            std::slice::from_ref(&curve),
            &[Some(fit.clone())],
        )
        .save(path)?;
    }
    if args.json {
        crate::app::print_json(&report)?;
    } else {
        println!(
            "{}: d_f = {:.4} ± {:.4}   (regression {:.4} ⊕ window variation {:.4}; checks: \
             bootstrap over bins {:.4}, over wave vectors {:.4})",
            args.file.display(),
            fit.d_f,
            fit.uncertainty,
            fit.stderr,
            fit.window_err,
            fit.bootstrap_bins,
            fit.bootstrap_vectors
        );
        println!(
            "  window {:.5} ≤ q ≤ {:.5} ({:.2} decades, {} points in {} bins, {}, {}), S ≈ {:.4e} q^-d_f, χ²_red = {:.3}",
            fit.q_min,
            fit.q_max,
            fit.decades,
            fit.points,
            fit.bins,
            source,
            fit.weighting.describe(),
            fit.amplitude,
            fit.chi2_red
        );
        if let Some(p) = &args.plot {
            println!("  wrote {}", p.display());
        }
    }
    Ok(())
}

fn write_slopes(path: &std::path::Path, l: &LocalSlopes) -> crate::Result<()> {
    let rows: Vec<SlopeRow> =
        l.q.iter()
            .zip(&l.slope)
            .map(|(&q, &s)| SlopeRow { q, local_slope: s })
            .collect();
    crate::output::write_csv(path, &rows)
}
