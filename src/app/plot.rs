//! `powerjam plot`: charts of the tables the other subcommands write.
//!
//! - `plot sq A.csv [B.csv …]`: S(q) on log–log axes with error bars, each curve's fitted power
//!   law (dashed) and the fit window shaded. Two curves of one packing, with and without rattlers
//!   (`powerjam sq --exclude-rattlers`), on one chart give the paper's last figure.
//! - `plot series thermo.csv`: any numeric columns against `step` (φ and P of a jamming run).
//! - `plot snapshot FILE`: the packing itself, disks to scale in the cell shaded by diameter,
//!   rattlers marked, optionally the contact network; a slab of a 3d packing
//!   (see [`crate::plot::snapshot`]).

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::fractal::{
    auto_fit, fit_power_law_with, lambda_window, AutoWindow, Curve, FitOptions, PowerLawFit,
    Weighting,
};
use crate::plot::snapshot::{RattlerSource, Slab, Snapshot, SnapshotOptions};
use crate::plot::tables::{series_chart, sq_chart};

/// Arguments of `powerjam plot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(Debug, clap::Subcommand)]
pub enum What {
    /// S(q) curves, log–log, with fitted power laws and their windows.
    Sq(SqArgs),
    /// Numeric columns of a CSV (e.g. the thermo table of `powerjam jam`) against a step column.
    Series(SeriesArgs),
    /// The packing: disks to scale in the cell, shaded by diameter (log scale), rattlers in red,
    /// optionally the contact network; a slab of a 3d packing.
    Snapshot(SnapshotArgs),
}

/// Fit window options shared by `fit` and `plot sq`.
#[derive(Debug, Clone, clap::Args)]
pub struct WindowArgs {
    /// Lower end of the fit window (default: 1.5 · 2π/λ when λ is known, else the paper's 0.08).
    #[arg(long)]
    pub qmin: Option<f64>,
    /// Upper end of the fit window (default: 1 when λ is known, else the paper's 0.8).
    #[arg(long)]
    pub qmax: Option<f64>,
    /// Find the window: the widest range between 2π/λ and --q-hi where ln S is straight in
    /// ln q (its slope drifts by at most ±--slope-tol).
    #[arg(long, conflicts_with_all = ["qmin", "qmax"])]
    pub auto: bool,
    /// Largest size ratio λ: the default window runs from 1.5 · 2π/λ to 1, the automatic search
    /// from 2π/λ (default search: from the smallest q of the data).
    #[arg(long)]
    pub lambda: Option<f64>,
    /// How the points are weighted: log-bins (equal weight per log-spaced bin, the calibrated
    /// default), points, stderr (1/σ² from the standard errors) or counts (1/σ² = vector count).
    #[arg(long, value_enum, default_value = "log-bins")]
    pub weighting: Weighting,
    /// Upper end of the automatic search.
    #[arg(long, default_value_t = 1.0, requires = "auto")]
    pub q_hi: f64,
    /// The slope may drift by at most ± this across the window.
    #[arg(long, default_value_t = 0.05, requires = "auto")]
    pub slope_tol: f64,
    /// Narrowest acceptable fractal regime, in decades.
    #[arg(long, default_value_t = 0.8, requires = "auto")]
    pub min_decades: f64,
    /// Width of the sliding window of the local slope, in decades.
    #[arg(long, default_value_t = 0.25, requires = "auto")]
    pub local_decades: f64,
}

impl Default for WindowArgs {
    /// The command line's defaults: the library's fit and search settings.
    fn default() -> Self {
        let auto = AutoWindow::default();
        WindowArgs {
            qmin: None,
            qmax: None,
            auto: false,
            lambda: None,
            weighting: auto.fit.weighting,
            q_hi: auto.q_hi,
            slope_tol: auto.slope_tol,
            min_decades: auto.min_decades,
            local_decades: auto.local_decades,
        }
    }
}

/// The paper's window for 3d packings with λ = 100, used when neither `--qmin/--qmax`,
/// `--auto` nor λ is given.
pub const PAPER_WINDOW: (f64, f64) = (0.08, 0.8);

impl WindowArgs {
    /// Settings of the fit.
    pub fn fit_options(&self) -> FitOptions {
        FitOptions {
            weighting: self.weighting,
            ..Default::default()
        }
    }

    /// Settings of the automatic search.
    pub fn auto_window(&self) -> AutoWindow {
        AutoWindow {
            q_lo: self.lambda.map(|l| std::f64::consts::TAU / l),
            q_hi: self.q_hi,
            slope_tol: self.slope_tol,
            min_decades: self.min_decades,
            local_decades: self.local_decades,
            fit: self.fit_options(),
            ..Default::default()
        }
    }

    /// The explicit window and where it came from ("explicit", "lambda-default" or
    /// "paper-default"): given ends, else `[1.5 · 2π/λ, 1]` when λ is known, else the paper's
    /// 0.08–0.8.
    pub fn explicit(&self) -> crate::Result<((f64, f64), &'static str)> {
        let (default, source) = match self.lambda {
            Some(l) => (lambda_window(l)?, "lambda-default"),
            None => (PAPER_WINDOW, "paper-default"),
        };
        let source = if self.qmin.is_some() || self.qmax.is_some() {
            "explicit"
        } else {
            source
        };
        Ok((
            (
                self.qmin.unwrap_or(default.0),
                self.qmax.unwrap_or(default.1),
            ),
            source,
        ))
    }

    /// Fits `curve` as the options ask.
    pub fn fit(&self, curve: &Curve) -> crate::Result<PowerLawFit> {
        if self.auto {
            auto_fit(curve, &self.auto_window()).map(|(f, _)| f)
        } else {
            let ((a, b), _) = self.explicit()?;
            fit_power_law_with(curve, a, b, &self.fit_options())
        }
    }
}

/// Arguments of `powerjam plot sq`.
#[derive(Debug, clap::Args)]
pub struct SqArgs {
    /// S(q) tables (CSV with q, S and optionally err and count columns).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Legend label of each file, in order (default: the file names).
    #[arg(long)]
    pub label: Vec<String>,
    #[command(flatten)]
    pub window: WindowArgs,
    /// Draw the data only, without fits.
    #[arg(long)]
    pub no_fit: bool,
    /// Chart title.
    #[arg(long, default_value = "static structure factor")]
    pub title: String,
    /// Output chart (.png or .svg).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Arguments of `powerjam plot series`.
#[derive(Debug, clap::Args)]
pub struct SeriesArgs {
    /// CSV table with a step column.
    pub file: PathBuf,
    /// Column on the x axis.
    #[arg(long, default_value = "step")]
    pub x: String,
    /// Columns to plot (default: every numeric column but x).
    #[arg(long)]
    pub y: Vec<String>,
    /// Logarithmic y axis.
    #[arg(long)]
    pub log_y: bool,
    /// Logarithmic x axis.
    #[arg(long)]
    pub log_x: bool,
    /// All columns on one chart (default: one chart per column, `NAME_<column>.png`, when
    /// there are several).
    #[arg(long)]
    pub together: bool,
    /// Chart title (default: the table's file name, or "COLUMN vs X" for one column).
    #[arg(long)]
    pub title: Option<String>,
    /// y-axis label (default: the column's name for one column, none for several).
    #[arg(long)]
    pub y_label: Option<String>,
    /// Output chart (.png or .svg).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Arguments of `powerjam plot snapshot`.
#[derive(Debug, clap::Args)]
pub struct SnapshotArgs {
    #[command(flatten)]
    pub input: crate::app::input::InputArgs,
    /// 3d: the slab z0:z1 to draw (Cartesian z; equal ends give a plane section). Each sphere
    /// that intersects it is drawn as its widest cross-section inside the slab. Default: the
    /// plane through the middle of the cell.
    #[arg(long, value_parser = Slab::parse)]
    pub slab: Option<Slab>,
    /// Draw the contact network, line width ∝ contact force k_n δ.
    #[arg(long)]
    pub contacts: bool,
    /// Contact stiffness k_n of the forces (LJ units: 1, as in the paper).
    #[arg(long, default_value_t = 1.0)]
    pub kn: f64,
    /// Do not mark rattlers (by default they come from the file's rattler column, any name
    /// containing "ratt", or are computed from the contacts).
    #[arg(long)]
    pub no_rattlers: bool,
    /// Width of the picture in pixels.
    #[arg(long, default_value_t = 1000)]
    pub width: u32,
    /// Title (default: the file, step and particle count).
    #[arg(long)]
    pub title: Option<String>,
    /// Output picture (.png or .svg).
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        What::Sq(a) => run_sq(a),
        What::Series(a) => run_series(a),
        What::Snapshot(a) => run_snapshot(a),
    }
}

fn run_snapshot(args: SnapshotArgs) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let loaded = args.input.load()?;
    let t_read = t0.elapsed().as_secs_f64();
    let (rattlers, source) = if args.no_rattlers {
        (RattlerSource::None, "not marked".to_string())
    } else {
        match crate::app::sq::rattler_flags(&loaded)? {
            Some((name, flags)) => (RattlerSource::Given(flags), format!("column {name}")),
            None => (RattlerSource::Compute, "computed (d+1)-core".to_string()),
        }
    };
    let name = loaded
        .source
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = crate::with_packing!(&loaded.packing, p => p.len());
    let title = args.title.clone().unwrap_or_else(|| {
        format!(
            "{name}{}: {n} {}",
            loaded
                .timestep
                .map(|t| format!(", step {t}"))
                .unwrap_or_default(),
            if loaded.packing.dim() == 2 {
                "disks"
            } else {
                "spheres"
            }
        )
    });
    let opts = SnapshotOptions {
        rattlers,
        contacts: args.contacts.then_some(args.kn),
        slab: args.slab,
        title,
        width: args.width,
    };
    let t1 = std::time::Instant::now();
    let snap = crate::with_packing!(&loaded.packing, p => Snapshot::new(p, &opts))
        .with_context(|| format!("drawing {}", loaded.source.display()))?;
    let t_prep = t1.elapsed().as_secs_f64();
    let t2 = std::time::Instant::now();
    let drawn = snap.save(&args.output)?;
    eprintln!(
        "snapshot: read {t_read:.2} s, select{} {t_prep:.2} s, draw and write {:.2} s",
        if matches!(opts.rattlers, RattlerSource::Compute) || args.contacts {
            " + contacts"
        } else {
            ""
        },
        t2.elapsed().as_secs_f64()
    );
    println!(
        "wrote {}: {} of {} particles drawn ({} copies with periodic images){}, rattlers {} ({} drawn){}",
        args.output.display(),
        drawn.disks,
        snap.particles,
        drawn.images,
        snap.slab
            .map(|s| format!(" in the slab z = {s}"))
            .unwrap_or_default(),
        source,
        snap.rattlers_drawn,
        if args.contacts {
            format!(", {} contacts", drawn.bonds)
        } else {
            String::new()
        }
    );
    Ok(())
}

/// Reads S(q) tables, naming each by its `--label` (in order) or its file name.
pub fn read_curves(files: &[PathBuf], labels: &[String]) -> anyhow::Result<Vec<Curve>> {
    anyhow::ensure!(
        labels.is_empty() || labels.len() == files.len(),
        "{} --label values for {} files; give one per file or none",
        labels.len(),
        files.len()
    );
    files
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let mut c = Curve::read_csv(f)?;
            if let Some(l) = labels.get(k) {
                c.label = l.clone();
            }
            Ok(c)
        })
        .collect()
}

fn run_sq(args: SqArgs) -> anyhow::Result<()> {
    let curves = read_curves(&args.files, &args.label)?;
    let mut fits = Vec::new();
    for c in &curves {
        if args.no_fit {
            fits.push(None);
        } else {
            let f = args
                .window
                .fit(c)
                .with_context(|| format!("fitting {}", c.label))?;
            println!(
                "{}: d_f = {:.4} ± {:.4} over {:.4} ≤ q ≤ {:.4} ({:.2} decades)",
                c.label, f.d_f, f.uncertainty, f.q_min, f.q_max, f.decades
            );
            fits.push(Some(f));
        }
    }
    sq_chart(&args.title, &curves, &fits).save(&args.output)?;
    println!("wrote {}", args.output.display());
    Ok(())
}

/// Column names and columns of a table; `None` for a column with a field that is not a number.
pub type NumericTable = (Vec<String>, Vec<Option<Vec<f64>>>);

/// Columns of a CSV table as numbers (see [`NumericTable`]).
pub fn read_numeric_csv(path: &Path) -> anyhow::Result<NumericTable> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let names: Vec<String> = rdr
        .headers()
        .with_context(|| format!("{}: cannot read the CSV header", path.display()))?
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut cols: Vec<Option<Vec<f64>>> = vec![Some(Vec::new()); names.len()];
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            anyhow::anyhow!("{}:{line}: malformed CSV row: {e}", path.display())
        })?;
        for (k, col) in cols.iter_mut().enumerate() {
            if let Some(v) = col {
                match rec.get(k).and_then(|f| f.parse::<f64>().ok()) {
                    Some(x) => v.push(x),
                    None => *col = None,
                }
            }
        }
    }
    Ok((names, cols))
}

/// `powerjam plot series` after parsing.
pub fn run_series(args: SeriesArgs) -> anyhow::Result<()> {
    let (names, cols) = read_numeric_csv(&args.file)?;
    let find = |name: &str| names.iter().position(|n| n.eq_ignore_ascii_case(name));
    let xi = find(&args.x).with_context(|| {
        format!(
            "{}: no column {:?} for the x axis (columns: {}); name one with --x",
            args.file.display(),
            args.x,
            names.join(", ")
        )
    })?;
    let x = cols[xi].clone().with_context(|| {
        format!(
            "{}: column {} is not numeric",
            args.file.display(),
            names[xi]
        )
    })?;
    anyhow::ensure!(
        !x.is_empty(),
        "{}: the table has no rows",
        args.file.display()
    );
    let ys: Vec<usize> = if args.y.is_empty() {
        (0..names.len())
            .filter(|&k| k != xi && cols[k].is_some())
            .collect()
    } else {
        args.y
            .iter()
            .map(|n| {
                let k = find(n).with_context(|| {
                    format!(
                        "{}: no column {n:?} (columns: {})",
                        args.file.display(),
                        names.join(", ")
                    )
                })?;
                anyhow::ensure!(
                    cols[k].is_some(),
                    "{}: column {n} is not numeric",
                    args.file.display()
                );
                Ok(k)
            })
            .collect::<anyhow::Result<_>>()?
    };
    anyhow::ensure!(
        !ys.is_empty(),
        "{}: no numeric column besides {}",
        args.file.display(),
        names[xi]
    );
    let col = |k: usize| (names[k].as_str(), cols[k].as_deref().unwrap_or_default());
    // --title and --y-label replace what the chart would say of itself, on every chart
    let named = |mut chart: crate::plot::Chart| {
        if let Some(t) = &args.title {
            chart.title = t.clone();
        }
        if let Some(l) = &args.y_label {
            chart.y_label = l.clone();
        }
        chart
    };
    if args.together || ys.len() == 1 {
        let columns: Vec<(&str, &[f64])> = ys.iter().map(|&k| col(k)).collect();
        named(series_chart(
            &args.file.display().to_string(),
            &names[xi],
            &x,
            &columns,
            (args.log_x, args.log_y),
            0,
        ))
        .save(&args.output)?;
        println!("wrote {}", args.output.display());
    } else {
        let stem = args
            .output
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "series".into());
        let ext = args
            .output
            .extension()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "png".into());
        for (c, &k) in ys.iter().enumerate() {
            let safe: String = names[k]
                .chars()
                .map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' })
                .collect();
            let path = args.output.with_file_name(format!("{stem}_{safe}.{ext}"));
            named(series_chart(
                "",
                &names[xi],
                &x,
                &[col(k)],
                (args.log_x, args.log_y),
                c,
            ))
            .save(&path)?;
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}
