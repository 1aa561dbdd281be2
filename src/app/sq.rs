//! `powerjam sq FILE`: the static structure factor S(q) of a packing (data file or any dump
//! frame), radially averaged, as CSV (`-o`), JSON (`--json`) and a log–log plot (`--plot`).
//! With `--frames`, the average over frames of a multi-frame dump or a dump series
//! ([`crate::sq::frames`]), in the same table.

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use crate::app::input::{InputArgs, Loaded};
use crate::packing::Packing;
use crate::plot::{Chart, Series, Style};
use crate::sq::frames::{average_dump, FrameAverage, FrameSelection};
use crate::sq::{
    dims, human_bytes, parse_bytes, Binning, Method, Normalize, SqResult, StructureFactor, Weights,
};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WeightArg {
    /// b_j = 1 (the paper).
    Unit,
    /// b_j = D_j^d (volume-weighted scattering).
    Volume,
}

/// Arguments of `powerjam sq`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Output CSV: q_lo,q_hi,q,S,S_err,count,level,alias_bias (stdout when no output is named).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print a JSON summary (settings, levels, bins, warnings) on stdout.
    #[arg(long)]
    pub json: bool,
    /// Log–log plot of S(q) with standard errors (PNG or SVG by extension).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Also write every wave vector used (n, |q|, S, level) as CSV.
    #[arg(long)]
    pub vectors: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "nufft")]
    pub method: Method,
    /// NUFFT tolerance: per-vector error of S below tol·max(S, 1).
    #[arg(long, default_value_t = 1e-6)]
    pub tol: f64,
    /// Smallest |q| (default: the shortest wave vector of the cell).
    #[arg(long, default_value_t = 0.0)]
    pub qmin: f64,
    /// Largest |q| (length units of the file; σ = 1 in the paper).
    #[arg(long, default_value_t = 10.0)]
    pub qmax: f64,
    /// Log-spaced bins per decade of q.
    #[arg(long, default_value_t = 10.0)]
    pub bins_per_decade: f64,
    /// One bin per distinct |q| (shell) instead of log-spaced bins.
    #[arg(long, conflicts_with = "bin_width")]
    pub shells: bool,
    /// Linear bins of this width instead of log-spaced bins.
    #[arg(long)]
    pub bin_width: Option<f64>,
    /// Modes per folding level along the longest cell vector (default 63 in 3d, 1023 in 2d;
    /// lower it to save memory).
    #[arg(long)]
    pub modes: Option<usize>,
    /// Folding factor between levels (levels f = 1, K, K², …).
    #[arg(long, default_value_t = 4)]
    pub fold: u64,
    /// Grid upsampling σ (default: chosen for speed, 1.25–2; 1 for cic/tsc).
    #[arg(long)]
    pub sigma: Option<f64>,
    /// Direct method: at most this many vectors per bin, drawn at random with --seed.
    #[arg(long)]
    pub max_per_bin: Option<usize>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Scattering lengths b_j.
    #[arg(long, value_enum, default_value = "unit")]
    pub weights: WeightArg,
    /// Leave out rattlers, read from a per-atom flags column of the dump (rattler, c_ratt,
    /// c_rattlers, … — any column whose name contains "ratt"; non-zero = rattler; without such a
    /// column, the rattlers are computed from the contacts of the frame, as `powerjam rattlers` does).
    #[arg(long)]
    pub exclude_rattlers: bool,
    /// With --exclude-rattlers: divide |ρ_q|² by the particles used, N_NR (subset, the
    /// paper's choice: S → 1 at large q) or by all N of the packing (all: S scaled by N_NR/N).
    #[arg(long, value_enum, default_value = "subset")]
    pub normalize: Normalize,
    /// Refuse to start when the estimated peak memory exceeds this (e.g. 4GiB, 512MiB; K, M, G
    /// without `i` are decimal).
    #[arg(long, default_value = "4GiB", value_parser = parse_bytes)]
    pub max_memory: u64,
    /// Average over frames of a multi-frame dump or a `dump.*` series: all, A:B or A:B:S
    /// (0-based, B excluded, negative from the end). S_err is then the standard error over
    /// frames; a box that changes between frames gives each frame its own wave vectors, in
    /// the same |q| bins.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = FrameSelection::parse,
        conflicts_with_all = ["frame", "vectors"]
    )]
    pub frames: Option<FrameSelection>,
}

/// The per-atom rattler flags of a loaded frame ([`crate::contacts::rattler_column`]), with
/// the file named in an error.
pub fn rattler_flags(loaded: &Loaded) -> anyhow::Result<Option<(String, Vec<bool>)>> {
    crate::contacts::rattler_column(&loaded.extra)
        .map_err(|e| anyhow::anyhow!("{}: {e}", loaded.source.display()))
}

#[derive(Serialize)]
struct Summary<'a> {
    file: String,
    timestep: Option<u64>,
    dim: usize,
    particles: usize,
    used: usize,
    rattlers_excluded: Option<usize>,
    rattler_column: Option<String>,
    weights: &'static str,
    normalize: Normalize,
    result: &'a SqResult,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(sel) = &args.frames {
        return run_frames(&args, sel);
    }
    let loaded = args.input.load()?;
    run_loaded(&args, &loaded)
}

/// The settings the options ask for.
fn settings(args: &Args) -> StructureFactor {
    let binning = if args.shells {
        Binning::Shells
    } else if let Some(w) = args.bin_width {
        Binning::Linear { width: w }
    } else {
        Binning::Log {
            per_decade: args.bins_per_decade,
        }
    };
    StructureFactor {
        method: args.method,
        tol: args.tol,
        q_min: args.qmin,
        q_max: args.qmax,
        binning,
        modes: args.modes,
        fold: args.fold,
        sigma: args.sigma,
        max_per_bin: args.max_per_bin,
        seed: args.seed,
        max_memory: Some(args.max_memory),
        keep_vectors: args.vectors.is_some(),
        progress: true,
    }
}

fn weights(args: &Args) -> Weights {
    match args.weights {
        WeightArg::Unit => Weights::Unit,
        WeightArg::Volume => Weights::Volume,
    }
}

#[derive(Serialize)]
struct FramesSummary<'a> {
    file: String,
    frames_selected: String,
    dim: usize,
    rattlers_excluded: bool,
    weights: &'static str,
    average: &'a FrameAverage,
}

/// `sq --frames`: each selected frame as the one-frame command would compute it, then the
/// average (the library does the reading and the averaging).
fn run_frames(args: &Args, sel: &FrameSelection) -> anyhow::Result<()> {
    let path = &args.input.input;
    anyhow::ensure!(
        crate::app::input::is_dump(path)?,
        "--frames averages the frames of a dump; {} is a data file (one configuration)",
        path.display()
    );
    let sf = settings(args);
    let w = weights(args);
    let mut dim = 0;
    let avg = average_dump(
        path,
        sel,
        args.input.dim.map(|d| d as usize),
        |k, fp| -> anyhow::Result<(SqResult, usize)> {
            let loaded = Loaded {
                packing: fp.packing,
                extra: fp.extra,
                timestep: Some(fp.timestep),
                source: path.clone(),
            };
            dim = loaded.packing.dim();
            let flags = if args.exclude_rattlers {
                match rattler_flags(&loaded)? {
                    Some((_, f)) => Some(f),
                    None => Some(
                        crate::with_packing!(&loaded.packing, p => crate::contacts::rattler_flags(p, None))?,
                    ),
                }
            } else {
                None
            };
            crate::with_packing!(&loaded.packing, full => {
                let subset;
                let p = match &flags {
                    Some(f) => {
                        anyhow::ensure!(
                            f.len() == full.len(),
                            "{}: frame {k}: {} rattler flags for {} atoms",
                            path.display(),
                            f.len(),
                            full.len()
                        );
                        subset = full.subset(&f.iter().map(|r| !r).collect::<Vec<_>>());
                        anyhow::ensure!(
                            !subset.is_empty(),
                            "{}: frame {k}: every atom is a rattler; nothing is left for S(q)",
                            path.display()
                        );
                        &subset
                    }
                    None => full,
                };
                eprintln!(
                    "sq: frame {k} (step {}): {} of {} particles",
                    fp.timestep,
                    p.len(),
                    full.len()
                );
                let res = sf.compute(p, &w).with_context(|| format!("{}: frame {k}", path.display()))?;
                Ok((res, p.len()))
            })
        },
    )?;
    let res = &avg.result;
    for w in &res.warnings {
        eprintln!("sq: warning: {w}");
    }
    eprintln!(
        "sq: {} frames averaged{}; S_err: {}",
        avg.frames.len(),
        if avg.box_changes {
            " (the box changes between frames: wave vectors per frame)"
        } else {
            " (fixed box)"
        },
        avg.error_estimate
    );
    if let Some(out) = &args.output {
        res.write_csv(out)
            .with_context(|| format!("writing {}", out.display()))?;
    }
    if let Some(plot) = &args.plot {
        let title = format!(
            "S(q) of {}, {} frames ({})",
            path.file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            avg.frames.len(),
            args.method
        );
        sq_chart(res, &title).save(plot)?;
    }
    if args.json {
        crate::app::print_json(&FramesSummary {
            file: path.display().to_string(),
            frames_selected: sel.to_string(),
            dim,
            rattlers_excluded: args.exclude_rattlers,
            weights: match args.weights {
                WeightArg::Unit => "unit",
                WeightArg::Volume => "volume",
            },
            average: &avg,
        })?;
    } else if args.output.is_none() {
        print!("{}", res.to_csv());
    }
    Ok(())
}

/// [`run`] on a frame already loaded (the file named in `args.input` is not read again).
pub fn run_loaded(args: &Args, loaded: &Loaded) -> anyhow::Result<()> {
    let rattlers = if args.exclude_rattlers {
        match rattler_flags(loaded)? {
            Some(f) => Some(f),
            // no flags in the file: find the rattlers from the contacts of this very frame
            None => {
                let flags = crate::with_packing!(&loaded.packing, p => crate::contacts::rattler_flags(p, None))?;
                Some(("computed (d+1)-core".to_string(), flags))
            }
        }
    } else {
        None
    };
    crate::with_packing!(&loaded.packing, p => run_dim(args, loaded, p, rattlers.as_ref()))
}

fn run_dim<const D: usize>(
    args: &Args,
    loaded: &Loaded,
    full: &Packing<D>,
    rattlers: Option<&(String, Vec<bool>)>,
) -> anyhow::Result<()> {
    let subset;
    let p = match rattlers {
        Some((name, flags)) => {
            anyhow::ensure!(
                flags.len() == full.len(),
                "{}: column {name} has {} values for {} atoms",
                loaded.source.display(),
                flags.len(),
                full.len()
            );
            let keep: Vec<bool> = flags.iter().map(|r| !r).collect();
            subset = full.subset(&keep);
            anyhow::ensure!(
                !subset.is_empty(),
                "{}: every atom is flagged a rattler in column {name}; nothing is left for S(q)",
                loaded.source.display()
            );
            &subset
        }
        None => full,
    };
    let sf = settings(args);
    let plan = sf.plan(&p.cell, p.len())?;
    let l0 = &plan.levels[0];
    eprintln!(
        "sq: {} of {} particles, {}d, {}{}: estimated peak memory {}",
        p.len(),
        full.len(),
        D,
        args.method,
        if l0.grid.is_empty() {
            format!(", {} vectors", l0.vectors)
        } else {
            format!(
                ", {} level(s) f = {} on {} grids ({})",
                plan.levels.len(),
                plan.levels
                    .iter()
                    .map(|l| l.fold.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                dims(&l0.grid),
                l0.kernel
            )
        },
        human_bytes(plan.memory_bytes)
    );
    let weights = weights(args);
    let mut res = sf.compute(p, &weights)?;
    if args.normalize == Normalize::All && p.len() != full.len() {
        // Σ b² of the whole packing, not only of the particles used
        let all = match weights.values(full)? {
            None => full.len() as f64,
            Some(b) => b.iter().map(|v| v * v).sum(),
        };
        res = res.renormalized(all);
    }
    for w in &res.warnings {
        eprintln!("sq: warning: {w}");
    }
    if let Some(out) = &args.output {
        res.write_csv(out)
            .with_context(|| format!("writing {}", out.display()))?;
    }
    if let Some(path) = &args.vectors {
        let mut text = String::from("n0,n1,n2,q,S,level\n");
        for v in res.vectors.as_deref().unwrap_or(&[]) {
            text.push_str(&format!(
                "{},{},{},{},{},{}\n",
                v.n[0], v.n[1], v.n[2], v.q, v.s, v.level
            ));
        }
        crate::output::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    }
    if let Some(path) = &args.plot {
        let title = format!(
            "S(q) of {}{} ({} particles, {})",
            loaded
                .source
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            loaded
                .timestep
                .map(|t| format!(", step {t}"))
                .unwrap_or_default(),
            p.len(),
            args.method
        );
        sq_chart(&res, &title).save(path)?;
    }
    if args.json {
        crate::app::print_json(&Summary {
            file: loaded.source.display().to_string(),
            timestep: loaded.timestep,
            dim: D,
            particles: full.len(),
            used: p.len(),
            rattlers_excluded: rattlers.map(|(_, f)| f.iter().filter(|r| **r).count()),
            rattler_column: rattlers.map(|(n, _)| n.clone()),
            normalize: args.normalize,
            weights: match args.weights {
                WeightArg::Unit => "unit",
                WeightArg::Volume => "volume",
            },
            result: &res,
        })?;
    } else if args.output.is_none() {
        print!("{}", res.to_csv());
    } else {
        eprintln!(
            "sq: {} bins from {} vectors in {:.2} s",
            res.bins.len(),
            res.vectors_used,
            res.wall_seconds
        );
    }
    Ok(())
}

/// A log–log chart of S(q) with standard errors (bins with S > 0).
fn sq_chart(res: &SqResult, title: &str) -> Chart {
    let mut c = Chart::new(title, "q", "S(q)").log_log();
    let keep: Vec<_> = res.bins.iter().filter(|b| b.s > 0.0).collect();
    let x = keep.iter().map(|b| b.q).collect();
    let y = keep.iter().map(|b| b.s).collect();
    let e = keep.iter().map(|b| b.s_err.unwrap_or(0.0)).collect();
    c.push(Series::new(format!("S(q), {}", res.method), x, y, Style::Points).with_err(e));
    c
}
