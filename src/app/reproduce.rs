//! `powerjam reproduce`: the paper's Table 1 from the toolkit alone.
//!
//! For each system — every (d, β, λ) row of Table 1 with `--full`, four reduced systems of both
//! dimensions with `--quick` — it generates the dilute packing with the paper's particle-count
//! rule (N = ⌈m·n_big/P_big⌉, [`crate::psd::PowerLaw::particle_count`]), jams it at p_a = 10⁻⁴
//! by enthalpy minimisation ([`crate::jam`], `--protocol minimize`: the fast route), finds the
//! contacts and rattlers, computes S(q) of all particles and of the non-rattlers, and fits d_f
//! over the paper's window (1.5·2π/λ ≤ q ≤ 1: the fractal regime spans 2π/λ ≲ q < 1) and with
//! the automatic window search. Then the S(q) sets of each dimension are drawn, the 3d curves
//! are collapsed by q* = α q onto the steepest β, d_f is drawn against β beside Table 1's
//! (`df_beta_{2,3}d.png`), and `table1.csv` is written.
//!
//! `table1.csv` has the paper's columns; `d_f` is the window fit of all particles where the
//! automatic search finds a fractal regime, and empty where it refuses (as the paper leaves
//! 3d β = 3.3, λ = 32 empty: "the fractal range is insufficient"). The other fits, the refusal's
//! reason and the paper's own values are in `systems.csv` and each system's `system.json`.
//!
//! Where the paper's N exceeds `--max-particles`, the system keeps its λ and gets fewer large
//! particles (m = 1, n_big below the paper's), which `systems.csv` states; the cost is a smaller
//! cell (L/λσ) and so a shorter homogeneous range below 2π/λ, not a narrower fractal window.
//! A row whose single large particle at the paper's λ already needs more than `--max-particles`
//! is not run: it keeps its line in `table1.csv` (protocol `not run`, N the count it needs,
//! measured columns empty) and `systems.csv` says why. Two rows reduced to the same system (the
//! two 3d β = 3.3, λ = 32 rows differ only in m) share one run.
//!
//! Resumable: a system whose `system.json` exists is done and skipped; a jam that was stopped
//! continues from its checkpoint. Each system's folder is complete the moment its
//! `system.json` appears, so the results can be committed system by system; a jam that takes
//! longer than a machine is held keeps `jam/checkpoint-lean.bin` (and `jam/thermo.csv`) with
//! the results, from which it continues on the next machine.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::app::fit::{fit_curve, FitReport};
use crate::app::plot::WindowArgs;
use crate::cages::{CageParams, CageReport, CageSampler};
use crate::contacts::Analysis;
use crate::fractal::Curve;
use crate::jam::{JamRun, Method};
use crate::lammps::particles::{read_particles, ReadOptions};
use crate::packing::AnyPacking;
use crate::psd::{default_n_big, PowerLaw};
use crate::sq::{Binning, StructureFactor, Weights};

/// Arguments of `powerjam reproduce`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Four reduced systems of both dimensions (minutes): checks the pipeline end to end.
    #[arg(long, conflicts_with = "full")]
    pub quick: bool,
    /// Every row of Table 1 (hours to days: see --max-particles).
    #[arg(long)]
    pub full: bool,
    /// Largest particle count of a system; larger Table 1 systems keep their λ with fewer
    /// large particles (the default runs the three smallest rows at the paper's N).
    #[arg(long, default_value_t = 660_000)]
    pub max_particles: usize,
    /// A row that needs more than --max-particles even with a single large particle runs with
    /// one when that takes at most this many (the smallest system that keeps its λ); the
    /// systems of the other rows are those of --max-particles alone.
    #[arg(long)]
    pub max_one_large: Option<usize>,
    /// A row whose paper N (the particle-count rule at the paper's multiplier) is at most this
    /// runs at that N even above --max-particles; every other row keeps the system of
    /// --max-particles and --max-one-large (so finished systems are reused when one row is
    /// raised to its full N). Default: --max-particles.
    #[arg(long)]
    pub max_full: Option<usize>,
    /// Threads of the minimiser (S(q) uses every core).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Metropolis sweeps of the cage stage: the jammed state's rattlers sampled uniformly over
    /// their cages, the backbone frozen (`powerjam cages`), before the S(q) that gives d_f. 0
    /// leaves the rattlers where the minimiser quenched them. A finished system without this
    /// stage, or with another sweep count, gets it on the next run (its jam is redone where
    /// `jam/final.data` is gone).
    #[arg(long, default_value_t = DEFAULT_CAGE_SWEEPS)]
    pub cage_sweeps: usize,
    /// Run only the systems of this dimension; the others' rows come from their finished
    /// systems, as with --tables-only.
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: Option<u8>,
    /// Run nothing: rewrite table1.csv, systems.csv and the figures from the systems that have
    /// finished, the others listed as pending (while a long jam runs elsewhere, or to see one
    /// finished system in the figures before the next one in the plan has run).
    #[arg(long)]
    pub tables_only: bool,
    /// Force-evaluation budget of each jam. A jam that reaches it without the halt is analysed
    /// as it stands, and its row says so (`minimize unhalted at E evaluations (residual R)`);
    /// its checkpoint stays, and a later run with a larger budget, or without one, continues
    /// that jam and analyses the system again. Without it a jam runs to the halt (or to the
    /// minimiser's own bound of 2,000,000), and one that stops short is an error.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_evaluations: Option<u64>,
    /// Output folder.
    #[arg(
        short,
        long,
        visible_alias = "out",
        default_value = "powerjam-reproduction"
    )]
    pub output: PathBuf,
}

/// One row of the paper's Table 1 and the representativity multiplier m that gives its N.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct PaperRow {
    pub d: usize,
    pub beta: f64,
    pub lambda: f64,
    pub multiplier: f64,
    pub l_over_lambda_sigma: f64,
    pub n: usize,
    pub rho: f64,
    pub rho_nr: f64,
    pub phi_r: f64,
    pub d_f: Option<f64>,
    pub d_f_err: Option<f64>,
}

#[allow(clippy::too_many_arguments)] // one argument per column of the table
const fn row(
    d: usize,
    beta: f64,
    lambda: f64,
    multiplier: f64,
    l: f64,
    n: usize,
    rho: f64,
    rho_nr: f64,
    phi_r: f64,
    d_f: Option<(f64, f64)>,
) -> PaperRow {
    let (d_f, d_f_err) = match d_f {
        Some((a, b)) => (Some(a), Some(b)),
        None => (None, None),
    };
    PaperRow {
        d,
        beta,
        lambda,
        multiplier,
        l_over_lambda_sigma: l,
        n,
        rho,
        rho_nr,
        phi_r,
        d_f,
        d_f_err,
    }
}

/// Table 1 of the paper, in its order; m as tests/table1.rs checks it against N and L/λσ.
pub const TABLE1: [PaperRow; 15] = [
    row(
        2,
        2.1,
        300.0,
        1.0,
        29.8,
        459_651,
        0.932,
        0.873,
        0.824,
        Some((0.97, 0.01)),
    ),
    row(
        2,
        2.3,
        200.0,
        2.0,
        46.9,
        1_430_164,
        0.943,
        0.896,
        0.620,
        Some((1.14, 0.01)),
    ),
    row(
        2,
        2.5,
        200.0,
        3.0,
        63.9,
        5_020_131,
        0.950,
        0.918,
        0.420,
        Some((1.28, 0.01)),
    ),
    row(
        2,
        2.7,
        100.0,
        2.0,
        62.7,
        2_762_800,
        0.934,
        0.907,
        0.239,
        Some((1.33, 0.01)),
    ),
    row(
        2,
        2.9,
        100.0,
        1.0,
        54.0,
        3_089_316,
        0.925,
        0.898,
        0.179,
        Some((1.34, 0.01)),
    ),
    row(
        3,
        2.5,
        200.0,
        8.0,
        8.8,
        2_848_307,
        0.763,
        0.699,
        0.995,
        Some((2.05, 0.05)),
    ),
    row(
        3,
        2.75,
        150.0,
        3.0,
        6.7,
        2_060_317,
        0.772,
        0.669,
        0.996,
        Some((2.0, 0.02)),
    ),
    row(
        3,
        3.0,
        150.0,
        1.0,
        4.9,
        2_089_645,
        0.812,
        0.691,
        0.997,
        Some((2.02, 0.01)),
    ),
    row(
        3,
        3.3,
        100.0,
        1.0,
        5.4,
        3_187_515,
        0.857,
        0.745,
        0.977,
        Some((1.97, 0.01)),
    ),
    row(
        3,
        3.3,
        50.0,
        5.0,
        9.2,
        3_260_524,
        0.832,
        0.744,
        0.862,
        Some((1.97, 0.01)),
    ),
    row(
        3,
        3.3,
        50.0,
        1.0,
        5.4,
        652_106,
        0.839,
        0.746,
        0.911,
        Some((1.97, 0.01)),
    ),
    row(
        3, 3.3, 32.0, 14.0, 12.9, 3_259_156, 0.814, 0.737, 0.772, None,
    ),
    row(3, 3.3, 32.0, 1.0, 5.4, 232_797, 0.818, 0.738, 0.810, None),
    row(
        3,
        3.6,
        50.0,
        1.0,
        6.1,
        1_851_063,
        0.839,
        0.797,
        0.527,
        Some((2.0, 0.01)),
    ),
    row(
        3,
        3.8,
        50.0,
        1.0,
        6.8,
        3_739_236,
        0.822,
        0.791,
        0.338,
        Some((2.0, 0.01)),
    ),
];

/// Table 1's systems under the size limits: each row's system (the paper's N where that is at
/// most `max_full` or `max_particles`, else fewer large particles), or, where even one large
/// particle needs more than `limit` (the larger of `--max-particles` and `--max-one-large`),
/// the row and the N it needs.
pub fn table1_plan(
    max_particles: usize,
    limit: usize,
    max_full: usize,
) -> anyhow::Result<Vec<Planned>> {
    TABLE1
        .iter()
        .map(|r| {
            let full = System::from_paper(r, usize::MAX)?;
            if full.n <= max_full {
                return Ok(Ok(full));
            }
            let s = System::from_paper(r, max_particles)?;
            Ok(if s.n > limit { Err((*r, s.n)) } else { Ok(s) })
        })
        .collect()
}

/// A system to run: the size distribution and the particle-count rule's inputs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct System {
    pub d: usize,
    pub beta: f64,
    pub lambda: f64,
    pub n_big: usize,
    pub multiplier: f64,
    pub n: usize,
    /// The paper's row this system reproduces (None for the quick systems).
    pub paper: Option<PaperRow>,
}

impl System {
    /// `paper` at the paper's N, or with fewer large particles when that exceeds `max_n`.
    fn from_paper(paper: &PaperRow, max_n: usize) -> anyhow::Result<System> {
        let law = PowerLaw::new(paper.beta, paper.lambda)?;
        let full = law.particle_count(default_n_big(paper.d), paper.multiplier)?;
        if full <= max_n {
            return Ok(System {
                d: paper.d,
                beta: paper.beta,
                lambda: paper.lambda,
                n_big: default_n_big(paper.d),
                multiplier: paper.multiplier,
                n: full,
                paper: Some(*paper),
            });
        }
        let mut s = System::reduced(paper.d, paper.beta, paper.lambda, max_n)?;
        s.paper = Some(*paper);
        Ok(s)
    }

    /// λ kept, m = 1 and as many large particles as `max_n` particles hold (at least one).
    fn reduced(d: usize, beta: f64, lambda: f64, max_n: usize) -> anyhow::Result<System> {
        let law = PowerLaw::new(beta, lambda)?;
        let n_big = ((max_n as f64 * law.p_big()).floor() as usize).max(1);
        Ok(System {
            d,
            beta,
            lambda,
            n_big,
            multiplier: 1.0,
            n: law.particle_count(n_big, 1.0)?,
            paper: None,
        })
    }

    fn name(&self) -> String {
        format!(
            "{}d-beta{}-lambda{}-n{}",
            self.d, self.beta, self.lambda, self.n
        )
    }
}

/// The systems of `--quick`: reduced systems of both dimensions, a few thousand particles
/// each, two exponents per dimension so that the collapse has a curve to move.
pub fn quick_systems() -> anyhow::Result<Vec<System>> {
    [
        (2, 2.5, 16.0, 2000),
        (2, 2.9, 16.0, 2000),
        (3, 3.3, 5.0, 1500),
        (3, 3.8, 5.0, 1500),
    ]
    .iter()
    .map(|&(d, beta, lambda, n)| System::reduced(d, beta, lambda, n))
    .collect()
}

/// One row of `table1.csv`, in the paper's columns.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct TableRow {
    pub d: usize,
    pub beta: f64,
    pub lambda: f64,
    pub N: usize,
    pub L_over_lambda_sigma: f64,
    pub rho: f64,
    pub rho_NR: f64,
    pub phi_R: f64,
    pub d_f: Option<f64>,
    pub d_f_err: Option<f64>,
    pub protocol: String,
    /// Wall time of the system: its jam across every process that resumed it, then the
    /// analysis (empty where a jam resumed from a checkpoint older than that count).
    pub wall_s: Option<f64>,
}

/// A fit's result or the reason there is none.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitOutcome {
    pub d_f: Option<f64>,
    pub d_f_err: Option<f64>,
    pub q_min: Option<f64>,
    pub q_max: Option<f64>,
    pub refusal: Option<String>,
}

impl FitOutcome {
    fn of(r: anyhow::Result<FitReport>) -> FitOutcome {
        match r {
            Ok(r) => FitOutcome {
                d_f: Some(r.fit.d_f),
                d_f_err: Some(r.fit.uncertainty),
                q_min: Some(r.fit.q_min),
                q_max: Some(r.fit.q_max),
                refusal: None,
            },
            Err(e) => FitOutcome {
                d_f: None,
                d_f_err: None,
                q_min: None,
                q_max: None,
                refusal: Some(format!("{e:#}")),
            },
        }
    }
}

/// Sweeps of the cage stage by default (docs/BENCHMARKS.md, "Cage sampling against its cost").
pub const DEFAULT_CAGE_SWEEPS: usize = 2000;

/// The cage stage of a system: its rattlers sampled over their cages, and the S(q) of all
/// particles of that state fitted as the jammed state's is.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CageOutcome {
    pub sweeps: usize,
    pub report: CageReport,
    /// The window fit (1.5·2π/λ ≤ q ≤ 1) and the automatic one, of `sq_cages.csv`.
    pub fit: FitOutcome,
    pub fit_auto: FitOutcome,
    pub wall_s: f64,
}

/// What a finished system leaves in `system.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SystemResult {
    pub system: System,
    pub row: TableRow,
    pub halted: bool,
    pub evaluations: u64,
    pub residual: f64,
    pub z_nr: f64,
    /// The fits of the jammed state as the minimiser left it (the rattlers where it quenched
    /// them); `row.d_f` is that of the cage stage where there is one.
    pub fit_all: FitOutcome,
    pub fit_nr: FitOutcome,
    pub fit_auto: FitOutcome,
    /// The cage stage; where there is one, its state stands for the row. The minimiser leaves
    /// the rattlers where the compression swept them, and the paper's dynamics spreads them
    /// over their pores; the stage gives them the arrangement the dynamics converges to. The
    /// route tests of docs/REPRODUCTION.md measured this in both dimensions: the dynamics, then
    /// the minimiser, moves d_f from the minimiser's value to the stage's (3d β = 2.75,
    /// λ = 100; 2d β = 2.1, λ = 300). Absent in systems finished before the stage existed, and
    /// with --cage-sweeps 0.
    #[serde(default)]
    pub cages: Option<CageOutcome>,
}

impl SystemResult {
    /// Sets the cage stage and, from the state that stands for the row, the row's d_f and
    /// protocol (d_f empty where the automatic search finds no fractal regime in that state).
    fn with_cages(mut self, c: Option<CageOutcome>, protocol: &str) -> Self {
        self.cages = c;
        let (fit, auto, protocol) = match &self.cages {
            Some(c) => (
                &c.fit,
                &c.fit_auto,
                format!("{protocol} + cages {}", c.sweeps),
            ),
            None => (&self.fit_all, &self.fit_auto, protocol.to_string()),
        };
        let d_f = auto.d_f.and(fit.d_f).zip(fit.d_f_err);
        (self.row.d_f, self.row.d_f_err) = d_f.unzip();
        self.row.protocol = protocol;
        self
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.quick || args.full,
        "say --quick (four reduced systems, minutes) or --full (Table 1, hours to days)"
    );
    anyhow::ensure!(args.threads >= 1, "--threads must be at least 1");
    anyhow::ensure!(
        args.max_particles >= 100,
        "--max-particles {}: a system needs at least 100 particles",
        args.max_particles
    );
    let limit = args.max_one_large.unwrap_or(0).max(args.max_particles);
    let plan = if args.quick {
        quick_systems()?.into_iter().map(Ok).collect()
    } else {
        table1_plan(
            args.max_particles,
            limit,
            args.max_full.unwrap_or(args.max_particles),
        )?
    };
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    let mut entries = Vec::new();
    // how many finished systems the figures on disk show (none drawn by this run yet)
    let mut drawn: Option<usize> = None;
    for (k, s) in plan.iter().enumerate() {
        let s = match s {
            Ok(s) => s,
            Err((paper, n_min)) => {
                eprintln!(
                    "[{}/{}] {}d β = {} λ = {}: not run (one large particle at λ needs N = \
                     {n_min} > {limit}, the limit of --max-particles and --max-one-large)",
                    k + 1,
                    plan.len(),
                    paper.d,
                    paper.beta,
                    paper.lambda,
                );
                entries.push(Entry::OutOfReach {
                    paper: *paper,
                    n_min: *n_min,
                });
                write_tables(&args.output, &entries, &plan[k + 1..], limit)?;
                continue;
            }
        };
        let dir = args.output.join(s.name());
        let tag = format!(
            "[{}/{}] {}d β = {} λ = {} N = {}",
            k + 1,
            plan.len(),
            s.d,
            s.beta,
            s.lambda,
            s.n
        );
        let done = dir.join("system.json");
        let idle = args.tables_only || args.dim.is_some_and(|d| d as usize != s.d);
        let earlier = finished(&args.output, s)?;
        let stale = |r: &SystemResult| r.cages.as_ref().map_or(0, |c| c.sweeps) != args.cage_sweeps;
        let resumes = earlier
            .as_ref()
            .is_some_and(|r| goes_on(r, args.max_evaluations));
        let (r, ran) = match earlier {
            Some(r) if idle || (!stale(&r) && !resumes) => {
                eprintln!("{tag}: done earlier ({})", done.display());
                (r, false)
            }
            Some(r) if !resumes && dir.join("jam/final.data").is_file() => {
                eprintln!(
                    "{tag}: done earlier; the cage stage ({} sweeps) is new",
                    args.cage_sweeps
                );
                let c = if args.cage_sweeps == 0 {
                    None
                } else {
                    let (packing, rattlers) = jammed_state(&dir)?;
                    cage_stage(s, &dir, args.cage_sweeps, &tag, packing, &rattlers)?
                };
                let protocol = jam_protocol(&dir);
                let replaced = r.cages.as_ref().map_or(0.0, |c| c.wall_s);
                let mut r = r.with_cages(c, &protocol);
                // the row's wall time is the jam's and the analysis': now this stage's, in
                // place of the one it replaces
                let stage = r.cages.as_ref().map_or(0.0, |c| c.wall_s);
                r.row.wall_s = r.row.wall_s.map(|w| w + stage - replaced);
                crate::output::write_json(&done, &r)?;
                (r, true)
            }
            None if idle => {
                if args.tables_only {
                    eprintln!("{tag}: not finished (--tables-only runs nothing)");
                } else {
                    eprintln!("{tag}: not finished (--dim runs the other dimension)");
                }
                entries.push(Entry::Pending(s.clone()));
                write_tables(&args.output, &entries, &plan[k + 1..], limit)?;
                continue;
            }
            earlier => {
                if let Some(r) = earlier.as_ref().filter(|_| resumes) {
                    eprintln!(
                        "{tag}: stopped earlier without the halt at {} evaluations (residual \
                         {:.3}); its jam goes on",
                        r.evaluations, r.residual
                    );
                } else if earlier.is_some() {
                    eprintln!(
                        "{tag}: done earlier without the cage stage of {} sweeps, and its \
                         jam/final.data is gone: jammed again",
                        args.cage_sweeps
                    );
                }
                let r = run_system(
                    s,
                    &dir,
                    args.threads,
                    args.cage_sweeps,
                    args.max_evaluations,
                    &tag,
                )
                .with_context(|| format!("system {}", s.name()))?;
                crate::output::write_json(&done, &r)?;
                (r, true)
            }
        };
        entries.push(Entry::Done(Box::new(r)));
        // the tables are rewritten after every system, so a stopped run leaves the rows it
        // finished and lists the others as pending; the figures after every system this run
        // computed, so that they show it while the next (hours, at the paper's N) is in flight
        write_tables(&args.output, &entries, &plan[k + 1..], limit)?;
        if ran {
            let done = done_results(&entries);
            figures(&args.output, &done)?;
            drawn = Some(done.len());
        }
    }
    let done = done_results(&entries);
    if drawn != Some(done.len()) {
        figures(&args.output, &done)?;
    }
    eprintln!("table in {}", args.output.join("table1.csv").display());
    print!(
        "{}",
        std::fs::read_to_string(args.output.join("table1.csv"))?
    );
    Ok(())
}

fn run_system(
    s: &System,
    dir: &Path,
    threads: usize,
    cage_sweeps: usize,
    budget: Option<u64>,
    tag: &str,
) -> anyhow::Result<SystemResult> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let initial = dir.join("initial.data");
    if !initial.is_file() {
        eprintln!("{tag}: generate");
        crate::app::generate::generate(&crate::app::generate::Args {
            dim: s.d as u8,
            beta: s.beta,
            lambda: s.lambda,
            n_big: Some(s.n_big),
            multiplier: s.multiplier,
            n: None,
            phi0: 0.3,
            seed: 1,
            rho: None,
            masses: crate::packing::Masses::Paper,
            output: initial.clone(),
            json: false,
        })?;
    }
    eprintln!("{tag}: jam (--protocol minimize)");
    let mut job = JamRun::new(&initial, dir.join("jam"), 1e-4);
    job.method = Method::Minimize;
    job.options.threads = threads;
    job.resume = true;
    job.checkpoint_every = 60.0;
    // a jam stopped at an earlier run's budget goes on to this one's (or to the default bound)
    let bound = budget.unwrap_or(job.minimize.max_evaluations);
    job.minimize.max_evaluations = bound;
    job.resume_max_evaluations = Some(bound);
    let jam = crate::jam::run(&job)?;
    anyhow::ensure!(
        jam.halted || budget.is_some_and(|b| jam.evaluations.unwrap_or(0) >= b),
        "the minimiser stopped at its evaluation budget without the halt (residual {:?}); \
         see {} (--max-evaluations analyses such a state as it stands)",
        jam.residual,
        dir.join("jam/thermo.csv").display()
    );
    if !jam.halted {
        eprintln!(
            "{tag}: not halted at the budget of {bound} evaluations (residual {:.3}): \
             analysed as it stands",
            jam.residual.unwrap_or(f64::NAN)
        );
    }
    let analysed = Instant::now();
    eprintln!("{tag}: rattlers, S(q), fits");
    let particles = read_particles(&dir.join("jam/final.data"), &ReadOptions::default())?;
    let analysis = crate::with_packing!(&particles.packing, p => {
        let a = Analysis::compute(p, 0.0, None, 10, false)?;
        a.write_dump(&dir.join("rattlers.dump"), p, 0)?;
        anyhow::Ok(a)
    })?;
    crate::output::write_json(&dir.join("rattlers.json"), &analysis.stats)?;
    let sf = StructureFactor {
        binning: Binning::Log { per_decade: 20.0 },
        max_memory: Some(4 << 30),
        ..StructureFactor::default()
    };
    let keep: Vec<bool> = analysis.rattlers.flags().iter().map(|&r| !r).collect();
    // a jam stopped early at its budget may not have formed a backbone yet
    anyhow::ensure!(
        keep.contains(&true),
        "every particle of {} is a rattler ({} evaluations, residual {:.3}): the state is not \
         jammed yet; raise --max-evaluations",
        dir.join("jam/final.data").display(),
        jam.evaluations.unwrap_or(0),
        jam.residual.unwrap_or(f64::NAN)
    );
    let mut curves = Vec::new();
    for which in ["all", "nr"] {
        let res = crate::with_packing!(&particles.packing, p => if which == "nr" {
            sf.compute(&p.subset(&keep), &Weights::Unit)
        } else {
            sf.compute(p, &Weights::Unit)
        })?;
        let path = dir.join(format!("sq_{which}.csv"));
        res.write_csv(&path)?;
        curves.push((path, Curve::from(&res)));
    }
    let window = WindowArgs {
        lambda: Some(s.lambda),
        ..WindowArgs::default()
    };
    let auto = WindowArgs {
        auto: true,
        lambda: Some(s.lambda),
        ..WindowArgs::default()
    };
    // a refused fit is a result (its reason goes to the table); a file that cannot be written
    // is an error
    let fit = |k: usize, w: &WindowArgs, name: &str| -> anyhow::Result<FitOutcome> {
        let (path, c) = &curves[k];
        let r = fit_curve(c, path, w).map(|(r, _)| r);
        if let Ok(r) = &r {
            crate::output::write_json(&dir.join(format!("fit_{name}.json")), r)?;
        }
        Ok(FitOutcome::of(r))
    };
    let fit_all = fit(0, &window, "all")?;
    let fit_nr = fit(1, &window, "nr")?;
    let fit_auto = fit(0, &auto, "auto")?;
    let stats = &analysis.stats;
    let volume = crate::with_packing!(&particles.packing, p => p.cell.volume());
    let cages = cage_stage(
        s,
        dir,
        cage_sweeps,
        tag,
        particles.packing,
        analysis.rattlers.flags(),
    )?;
    let row = TableRow {
        d: s.d,
        beta: s.beta,
        lambda: s.lambda,
        N: stats.n,
        L_over_lambda_sigma: volume.powf(1.0 / s.d as f64) / s.lambda,
        rho: stats.rho,
        rho_NR: stats.rho_nr,
        phi_R: stats.phi_r,
        d_f: None,
        d_f_err: None,
        protocol: String::new(),
        wall_s: jam
            .wall_seconds_total
            .map(|w| w + analysed.elapsed().as_secs_f64()),
    };
    let r = SystemResult {
        system: s.clone(),
        row,
        halted: jam.halted,
        evaluations: jam.evaluations.unwrap_or(0),
        residual: jam.residual.unwrap_or(f64::NAN),
        z_nr: stats.z_nr,
        fit_all,
        fit_nr,
        fit_auto,
        cages: None,
    }
    .with_cages(cages, &jam_protocol(dir));
    eprintln!(
        "{tag}: ρ = {:.4}, ρ_NR = {:.4}, φ_R = {:.3}, d_f = {}",
        r.row.rho,
        r.row.rho_NR,
        r.row.phi_R,
        match (r.row.d_f, r.row.d_f_err) {
            (Some(a), Some(b)) => format!("{a:.3} ± {b:.3}"),
            _ => "— (no fractal regime found)".into(),
        }
    );
    Ok(r)
}

/// The jam's protocol as the table names it: `minimize`, with the force tolerance where it is
/// not the default 10⁻³ (a jam halted at a looser one on resume), and the evaluations and
/// residual of a jam that stopped at its budget without the halt.
fn jam_protocol(dir: &Path) -> String {
    let summary = std::fs::read_to_string(dir.join("jam/summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .unwrap_or_default();
    let mut name = match summary["minimize"]["tol_f"].as_f64() {
        Some(t) if (t - 1e-3).abs() > 1e-15 => format!("minimize --tol-f {t}"),
        _ => "minimize".into(),
    };
    if summary["halted"].as_bool() == Some(false) {
        name += &format!(
            " unhalted at {} evaluations (residual {:.3})",
            summary["evaluations"].as_u64().unwrap_or(0),
            summary["residual"].as_f64().unwrap_or(f64::NAN)
        );
    }
    name
}

/// Whether a finished system's jam stopped at a budget without the halt and this run's budget
/// (`None`: the minimiser's own bound) lets it go on.
fn goes_on(r: &SystemResult, budget: Option<u64>) -> bool {
    !r.halted && budget.map_or(true, |b| b > r.evaluations)
}

/// The jammed state of a finished system, `dir/jam/final.data`, with its rattler flags (for a
/// cage stage added to a system an earlier run finished).
fn jammed_state(dir: &Path) -> anyhow::Result<(AnyPacking, Vec<bool>)> {
    let packing = read_particles(&dir.join("jam/final.data"), &ReadOptions::default())?.packing;
    let flags = crate::with_packing!(&packing, p => crate::contacts::rattler_flags(p, None))?;
    Ok((packing, flags))
}

/// The cage stage ([`CageOutcome`]) on the jammed state `packing` with its rattler flags:
/// writes `cages.json`, `sq_cages.csv`, `fit_cages.json` and `fit_cages_auto.json` in `dir`
/// (None for 0 sweeps).
fn cage_stage(
    s: &System,
    dir: &Path,
    sweeps: usize,
    tag: &str,
    mut packing: AnyPacking,
    rattlers: &[bool],
) -> anyhow::Result<Option<CageOutcome>> {
    if sweeps == 0 {
        return Ok(None);
    }
    let started = Instant::now();
    eprintln!("{tag}: cage stage ({sweeps} sweeps), S(q), fits");
    let bar = crate::progress::bar(sweeps as u64, "cage sweeps");
    let (report, res) = crate::with_packing!(&mut packing, p => {
        let mut params = CageParams::new(sweeps);
        params.skin = crate::cages::default_skin(p);
        let sampler = CageSampler::new(params)?;
        let report = sampler.run(p, rattlers, &bar)?;
        let res = StructureFactor {
            binning: Binning::Log { per_decade: 20.0 },
            max_memory: Some(4 << 30),
            ..StructureFactor::default()
        }
        .compute(p, &Weights::Unit)?;
        anyhow::Ok((report, res))
    })?;
    bar.finish_and_clear();
    crate::output::write_json(&dir.join("cages.json"), &report)?;
    let path = dir.join("sq_cages.csv");
    res.write_csv(&path)?;
    let curve = Curve::from(&res);
    let fit = |auto: bool, name: &str| -> anyhow::Result<FitOutcome> {
        let w = WindowArgs {
            auto,
            lambda: Some(s.lambda),
            ..WindowArgs::default()
        };
        let r = fit_curve(&curve, &path, &w).map(|(r, _)| r);
        if let Ok(r) = &r {
            crate::output::write_json(&dir.join(format!("fit_{name}.json")), r)?;
        }
        Ok(FitOutcome::of(r))
    };
    Ok(Some(CageOutcome {
        sweeps,
        report,
        fit: fit(false, "cages")?,
        fit_auto: fit(true, "cages_auto")?,
        wall_s: started.elapsed().as_secs_f64(),
    }))
}

/// The finished systems, each once (the same system in two reduced rows is one curve in the
/// figures).
fn done_results(entries: &[Entry]) -> Vec<SystemResult> {
    let mut seen = std::collections::HashSet::new();
    entries
        .iter()
        .filter_map(|e| match e {
            Entry::Done(r) => Some((**r).clone()),
            Entry::OutOfReach { .. } | Entry::Pending(_) => None,
        })
        .filter(|r| seen.insert(r.system.name()))
        .collect()
}

/// A row of Table 1 as this run leaves it.
enum Entry {
    Done(Box<SystemResult>),
    /// Planned and not finished: the run stopped before it, or it is in flight.
    Pending(System),
    /// One large particle at the paper's λ needs `n_min` particles, more than allowed.
    OutOfReach {
        paper: PaperRow,
        n_min: usize,
    },
}

/// A line of `table1.csv`: a system's row, or a row of Table 1 not run (measured columns empty,
/// N the smallest count that keeps the paper's λ).
#[derive(Serialize)]
#[allow(non_snake_case)]
struct TableLine {
    d: usize,
    beta: f64,
    lambda: f64,
    N: usize,
    L_over_lambda_sigma: Option<f64>,
    rho: Option<f64>,
    rho_NR: Option<f64>,
    phi_R: Option<f64>,
    d_f: Option<f64>,
    d_f_err: Option<f64>,
    protocol: String,
    wall_s: Option<f64>,
}

impl TableLine {
    /// A row with its measured columns empty (not run, or not finished).
    fn unmeasured(d: usize, beta: f64, lambda: f64, n: usize, protocol: &str) -> Self {
        TableLine {
            d,
            beta,
            lambda,
            N: n,
            L_over_lambda_sigma: None,
            rho: None,
            rho_NR: None,
            phi_R: None,
            d_f: None,
            d_f_err: None,
            protocol: protocol.into(),
            wall_s: None,
        }
    }
}

/// `systems.csv`: each system's size choice, fits and the paper's values beside ours.
#[derive(Serialize, Default)]
struct SystemLine {
    d: usize,
    beta: f64,
    lambda: f64,
    n: usize,
    n_big: Option<usize>,
    multiplier: Option<f64>,
    paper_n: Option<usize>,
    /// How this system relates to the paper's row (full N, fewer large particles, not run).
    size: String,
    halted: Option<bool>,
    evaluations: Option<u64>,
    residual: Option<f64>,
    z_nr: Option<f64>,
    d_f_all: Option<f64>,
    d_f_all_err: Option<f64>,
    d_f_nr: Option<f64>,
    d_f_nr_err: Option<f64>,
    d_f_auto: Option<f64>,
    d_f_auto_err: Option<f64>,
    auto_refusal: Option<String>,
    /// The cage stage: its sweeps, the rattlers' rms displacement, the window and automatic
    /// fits of the sampled state (the `d_f_all`/`d_f_auto` columns are the jammed state's).
    cage_sweeps: Option<usize>,
    cage_rms_displacement: Option<f64>,
    d_f_cages: Option<f64>,
    d_f_cages_err: Option<f64>,
    d_f_cages_auto: Option<f64>,
    d_f_cages_auto_err: Option<f64>,
    /// Geometric mean of S_NR/S_all over the bins of the paper's window (1.5·2π/λ ≤ q ≤ 1),
    /// each S normalised by its own particle count: the "downwards shift" of the rattler-free
    /// curve, beside `n_nr_over_n`.
    nr_shift: Option<f64>,
    /// N_NR/N = 1 − φ_R.
    n_nr_over_n: Option<f64>,
    paper_rho: Option<f64>,
    paper_rho_nr: Option<f64>,
    paper_phi_r: Option<f64>,
    paper_d_f: Option<f64>,
    paper_d_f_err: Option<f64>,
}

impl SystemLine {
    fn paper(mut self, p: Option<&PaperRow>) -> Self {
        self.paper_n = p.map(|p| p.n);
        self.paper_rho = p.map(|p| p.rho);
        self.paper_rho_nr = p.map(|p| p.rho_nr);
        self.paper_phi_r = p.map(|p| p.phi_r);
        self.paper_d_f = p.and_then(|p| p.d_f);
        self.paper_d_f_err = p.and_then(|p| p.d_f_err);
        self
    }
}

/// The result of `s` when its folder in `out` is complete (its `system.json` written).
fn finished(out: &Path, s: &System) -> anyhow::Result<Option<SystemResult>> {
    let done = out.join(s.name()).join("system.json");
    if !done.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&done)
        .with_context(|| format!("cannot read {}", done.display()))?;
    let mut r: SystemResult =
        serde_json::from_str(&text).with_context(|| format!("{}", done.display()))?;
    // two rows of Table 1 reduced to the same system share its folder, not their paper values
    r.system.paper = s.paper;
    // the row from the stored fits, so that it follows the rule of this binary
    let cages = r.cages.take();
    Ok(Some(
        r.with_cages(cages, &jam_protocol(&out.join(s.name()))),
    ))
}

/// A system of the plan or the row it could not hold.
type Planned = Result<System, (PaperRow, usize)>;

/// Writes `table1.csv` and `systems.csv`: the rows finished or refused so far, then those of
/// the plan still `ahead` (finished by an earlier run, pending, or out of reach), so that every
/// row of the plan has a line whenever the run stops.
fn write_tables(
    out: &Path,
    entries: &[Entry],
    ahead: &[Planned],
    limit: usize,
) -> anyhow::Result<()> {
    let later: Vec<Entry> = ahead
        .iter()
        .map(|p| {
            Ok(match p {
                Ok(s) => match finished(out, s)? {
                    Some(r) => Entry::Done(Box::new(r)),
                    None => Entry::Pending(s.clone()),
                },
                Err((paper, n_min)) => Entry::OutOfReach {
                    paper: *paper,
                    n_min: *n_min,
                },
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let entries: Vec<&Entry> = entries.iter().chain(&later).collect();
    let rows: Vec<TableLine> = entries
        .iter()
        .map(|e| match e {
            Entry::Done(r) => {
                let t = &r.row;
                TableLine {
                    d: t.d,
                    beta: t.beta,
                    lambda: t.lambda,
                    N: t.N,
                    L_over_lambda_sigma: Some(t.L_over_lambda_sigma),
                    rho: Some(t.rho),
                    rho_NR: Some(t.rho_NR),
                    phi_R: Some(t.phi_R),
                    d_f: t.d_f,
                    d_f_err: t.d_f_err,
                    protocol: t.protocol.clone(),
                    wall_s: t.wall_s,
                }
            }
            Entry::OutOfReach { paper, n_min, .. } => {
                TableLine::unmeasured(paper.d, paper.beta, paper.lambda, *n_min, "not run")
            }
            Entry::Pending(sys) => {
                TableLine::unmeasured(sys.d, sys.beta, sys.lambda, sys.n, "pending")
            }
        })
        .collect();
    crate::output::write_csv(&out.join("table1.csv"), &rows)?;
    let lines: Vec<SystemLine> = entries
        .iter()
        .map(|e| match e {
            Entry::Done(r) => {
                let p = r.system.paper.as_ref();
                let size = match p {
                    None => "reduced system".to_string(),
                    Some(p) if r.row.N == p.n => "the paper's N".to_string(),
                    Some(p) => format!(
                        "the paper's λ with n_big = {} (m = {}) against the paper's {} (m = {})",
                        r.system.n_big,
                        r.system.multiplier,
                        crate::psd::default_n_big(p.d),
                        p.multiplier
                    ),
                };
                SystemLine {
                    d: r.system.d,
                    beta: r.system.beta,
                    lambda: r.system.lambda,
                    n: r.row.N,
                    n_big: Some(r.system.n_big),
                    multiplier: Some(r.system.multiplier),
                    size,
                    halted: Some(r.halted),
                    evaluations: Some(r.evaluations),
                    residual: Some(r.residual),
                    z_nr: Some(r.z_nr),
                    d_f_all: r.fit_all.d_f,
                    d_f_all_err: r.fit_all.d_f_err,
                    d_f_nr: r.fit_nr.d_f,
                    d_f_nr_err: r.fit_nr.d_f_err,
                    d_f_auto: r.fit_auto.d_f,
                    d_f_auto_err: r.fit_auto.d_f_err,
                    auto_refusal: r.fit_auto.refusal.clone(),
                    cage_sweeps: r.cages.as_ref().map(|c| c.sweeps),
                    cage_rms_displacement: r.cages.as_ref().map(|c| c.report.rms_displacement),
                    d_f_cages: r.cages.as_ref().and_then(|c| c.fit.d_f),
                    d_f_cages_err: r.cages.as_ref().and_then(|c| c.fit.d_f_err),
                    d_f_cages_auto: r.cages.as_ref().and_then(|c| c.fit_auto.d_f),
                    d_f_cages_auto_err: r.cages.as_ref().and_then(|c| c.fit_auto.d_f_err),
                    nr_shift: nr_shift(&out.join(r.system.name()), all_curve(r), r.system.lambda),
                    n_nr_over_n: Some(1.0 - r.row.phi_R),
                    ..SystemLine::default()
                }
                .paper(p)
            }
            Entry::OutOfReach { paper, n_min } => SystemLine {
                d: paper.d,
                beta: paper.beta,
                lambda: paper.lambda,
                n: *n_min,
                size: format!(
                    "not run: one large particle at λ = {} needs N = {n_min} > {limit} \
                     (--max-particles, --max-one-large)",
                    paper.lambda
                ),
                ..SystemLine::default()
            }
            .paper(Some(paper)),
            Entry::Pending(sys) => SystemLine {
                d: sys.d,
                beta: sys.beta,
                lambda: sys.lambda,
                n: sys.n,
                n_big: Some(sys.n_big),
                multiplier: Some(sys.multiplier),
                size: "pending: not finished (in flight, or the run stopped before it; \
                       `reproduce` resumes it)"
                    .into(),
                ..SystemLine::default()
            }
            .paper(sys.paper.as_ref()),
        })
        .collect();
    crate::output::write_csv(&out.join("systems.csv"), &lines)?;
    Ok(())
}

/// The table of the S(q) of all particles that the row's d_f comes from: that of the cage stage
/// where there is one (the non-rattlers do not move in it, so `sq_nr.csv` serves both).
fn all_curve(r: &SystemResult) -> &'static str {
    if r.cages.is_some() {
        "sq_cages.csv"
    } else {
        "sq_all.csv"
    }
}

/// The geometric mean of `S_NR/S_all` over the bins both tables of `dir` share inside the
/// paper's window 1.5·2π/λ ≤ q ≤ 1 (None when a table is missing or no bin is shared).
fn nr_shift(dir: &Path, all: &str, lambda: f64) -> Option<f64> {
    let all = Curve::read_csv(&dir.join(all)).ok()?;
    let nr = Curve::read_csv(&dir.join("sq_nr.csv")).ok()?;
    let (lo, hi) = (1.5 * std::f64::consts::TAU / lambda, 1.0);
    let logs: Vec<f64> = all
        .q
        .iter()
        .zip(&all.s)
        .filter(|(&q, &s)| (lo..=hi).contains(&q) && s > 0.0)
        .filter_map(|(&q, &s)| {
            let j = nr.q.iter().position(|&x| (x / q - 1.0).abs() < 1e-9)?;
            (nr.s[j] > 0.0).then(|| (nr.s[j] / s).ln())
        })
        .collect();
    (!logs.is_empty()).then(|| (logs.iter().sum::<f64>() / logs.len() as f64).exp())
}

/// The S(q) set of each dimension (with and without rattlers) and the collapse of the 3d
/// curves of all particles onto the steepest β (the paper's reference, α = 1 for β = 3.8).
fn figures(out: &Path, results: &[SystemResult]) -> anyhow::Result<()> {
    for d in [2, 3] {
        let mine: Vec<&SystemResult> = results.iter().filter(|r| r.system.d == d).collect();
        if mine.is_empty() {
            continue;
        }
        for which in ["all", "nr"] {
            let mut curves = Vec::new();
            for r in &mine {
                let file = if which == "all" {
                    all_curve(r)
                } else {
                    "sq_nr.csv"
                };
                let path = out.join(r.system.name()).join(file);
                let label = format!(
                    "β = {}, λ = {}, N = {}",
                    r.system.beta, r.system.lambda, r.row.N
                );
                curves.push(Curve::read_csv(&path)?.with_label(label));
            }
            let what = if which == "all" {
                "all particles"
            } else {
                "non-rattlers"
            };
            let fits = vec![None; curves.len()];
            crate::plot::tables::sq_chart(&format!("S(q), {d}d, {what}"), &curves, &fits)
                .save(&out.join(format!("sq_{d}d_{which}.png")))?;
        }
    }
    for d in [2, 3] {
        df_against_beta(d, results).save(&out.join(format!("df_beta_{d}d.png")))?;
    }
    let mut three: Vec<&SystemResult> = results.iter().filter(|r| r.system.d == 3).collect();
    if three.len() >= 2 {
        three.sort_by(|a, b| b.system.beta.total_cmp(&a.system.beta));
        // the paper collapses the S(q) of all particles (its Fig. 3)
        let files: Vec<PathBuf> = three
            .iter()
            .map(|r| out.join(r.system.name()).join(all_curve(r)))
            .collect();
        let label = three
            .iter()
            .map(|r| format!("β = {}, λ = {}", r.system.beta, r.system.lambda))
            .collect();
        let collapsed = crate::app::collapse::run(crate::app::collapse::Args {
            files,
            reference: None,
            label,
            alpha_min: 0.1,
            alpha_max: 10.0,
            qstar_min: None,
            qstar_max: None,
            output: Some(out.join("collapse_3d.png")),
            csv: Some(out.join("collapse_3d.csv")),
            json: false,
        });
        // a refused collapse is a result: its reason replaces the figure, which would be stale
        let note = out.join("collapse_3d.txt");
        let stale: &[&str] = match &collapsed {
            Ok(()) => &["collapse_3d.txt"],
            Err(_) => &["collapse_3d.png", "collapse_3d.csv"],
        };
        for f in stale
            .iter()
            .map(|name| out.join(name))
            .filter(|f| f.is_file())
        {
            std::fs::remove_file(&f).with_context(|| format!("cannot remove {}", f.display()))?;
        }
        if let Err(e) = collapsed {
            eprintln!("collapse of the 3d curves refused: {e:#}");
            crate::output::write_atomic(&note, |w| {
                writeln!(w, "collapse of the 3d S(q) curves refused: {e:#}")
            })?;
        }
    }
    Ok(())
}

/// d_f against β in dimension `d`: ours where a fractal regime was found (the window fit of all
/// particles, as in `table1.csv`) beside every Table 1 value, so that the paper's trend shows
/// where this run has no system.
fn df_against_beta(d: usize, results: &[SystemResult]) -> crate::plot::Chart {
    use crate::plot::{Chart, Series, Style};
    let mut chart = Chart::new(format!("fractal dimension, {d}d"), "β", "d_f");
    // d_f rises with β: the lower right corner is free
    chart.legend_lower = true;
    let series = |label: &str, pts: Vec<(f64, f64, f64)>, color: usize| {
        Series::new(
            label,
            pts.iter().map(|p| p.0).collect(),
            pts.iter().map(|p| p.1).collect(),
            Style::Points,
        )
        .with_err(pts.iter().map(|p| p.2).collect())
        .with_color(color)
    };
    let paper: Vec<(f64, f64, f64)> = TABLE1
        .iter()
        .filter(|r| r.d == d)
        .filter_map(|r| Some((r.beta, r.d_f?, r.d_f_err?)))
        .collect();
    chart.push(series("Monti et al., Table 1", paper, 1));
    let ours: Vec<(f64, f64, f64)> = results
        .iter()
        .filter(|r| r.system.d == d)
        .filter_map(|r| Some((r.system.beta, r.row.d_f?, r.row.d_f_err?)))
        .collect();
    if !ours.is_empty() {
        chart.push(series("powerjam (reduced N)", ours, 0));
    }
    chart
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--max-one-large` brings in only the rows that `--max-particles` leaves out, each at one
    /// large particle; every other row keeps the system `--max-particles` gives it (so finished
    /// systems are reused when the limit is raised).
    #[test]
    fn one_large_particle_limit_adds_rows_and_keeps_the_others() {
        let base = table1_plan(40_000, 40_000, 40_000).unwrap();
        let more = table1_plan(40_000, 70_000, 40_000).unwrap();
        let mut added = 0;
        for (a, b) in base.iter().zip(&more) {
            match (a, b) {
                (Ok(x), Ok(y)) => assert_eq!((x.n, x.n_big), (y.n, y.n_big)),
                (Err((_, need)), Ok(y)) => {
                    assert!(*need > 40_000 && *need <= 70_000);
                    assert_eq!((y.n, y.n_big, y.multiplier), (*need, 1, 1.0));
                    added += 1;
                }
                (Err((_, x)), Err((_, y))) => assert!(x == y && *y > 70_000),
                (Ok(_), Err(_)) => panic!("a row that ran without the option is dropped"),
            }
        }
        // 2d β = 2.9 λ = 100 (61,629), 3d β = 2.75 λ = 150 (68,448) and both 3d β = 3.3 λ = 50
        // rows (64,554)
        assert_eq!(added, 4);
        let ns: Vec<usize> = more
            .iter()
            .filter_map(|p| p.as_ref().ok())
            .map(|s| s.n)
            .collect();
        for n in [61_629, 68_448, 64_554] {
            assert!(ns.contains(&n), "{n} not planned: {ns:?}");
        }
    }

    /// `--max-full` raises only the rows whose paper N fits to that N; the others keep the
    /// systems of the smaller limits (the finished reduced systems are reused).
    #[test]
    fn full_n_limit_raises_only_the_rows_that_fit() {
        let base = table1_plan(40_000, 70_000, 40_000).unwrap();
        let full = table1_plan(40_000, 70_000, 240_000).unwrap();
        let mut raised = Vec::new();
        for ((a, b), r) in base.iter().zip(&full).zip(TABLE1.iter()) {
            match (a, b) {
                (Ok(x), Ok(y)) if x.n == y.n => assert_eq!(x.n_big, y.n_big),
                (_, Ok(y)) => {
                    // the paper's multiplier and large-particle count, not a reduced system
                    let paper_n = y.multiplier == r.multiplier && y.n_big == default_n_big(r.d);
                    assert!(y.n <= 240_000 && paper_n, "{y:?}");
                    // the particle-count rule gives the paper's N within its sampling
                    assert!((y.n as f64 / r.n as f64 - 1.0).abs() < 0.01, "{y:?} {r:?}");
                    raised.push((y.d, y.lambda, y.n));
                }
                (_, Err((_, need))) => assert!(*need > 70_000, "{b:?}"),
            }
        }
        // only 3d β = 3.3 λ = 32 at L = 5.4 λσ (232,797 in the paper)
        assert_eq!(raised.len(), 1, "{raised:?}");
        assert_eq!((raised[0].0, raised[0].1), (3, 32.0));
    }

    /// The cage-sampled state stands for the row in 2d and in 3d, the jammed state where there
    /// is no stage; either way d_f is empty where the automatic search of that state refuses.
    #[test]
    fn the_cage_stage_stands_for_the_row_in_both_dimensions() {
        // a stored system with a cage stage (the schema, not its numbers, is what is used)
        let kept = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("docs/reproduction/3d-beta3.3-lambda32-n23123/system.json");
        let mut r: SystemResult =
            serde_json::from_str(&std::fs::read_to_string(kept).unwrap()).unwrap();
        let fit = |d_f: Option<f64>| FitOutcome {
            d_f,
            d_f_err: d_f.map(|_| 0.05),
            q_min: d_f.map(|_| 0.1),
            q_max: d_f.map(|_| 1.0),
            refusal: d_f.is_none().then(|| "no fractal regime".into()),
        };
        (r.fit_all, r.fit_auto) = (fit(Some(1.0)), fit(Some(1.1)));
        let mut c = r.cages.take().expect("the stored system has a cage stage");
        (c.fit, c.fit_auto) = (fit(Some(2.0)), fit(Some(2.1)));
        let mut refused = c.clone();
        refused.fit_auto = fit(None);
        for d in [2, 3] {
            r.system.d = d;
            let row = r.clone().with_cages(Some(c.clone()), "minimize");
            assert_eq!(row.row.d_f, Some(2.0), "{d}d");
            assert_eq!(row.row.d_f_err, Some(0.05), "{d}d");
            assert_eq!(row.row.protocol, "minimize + cages 2000", "{d}d");
            assert_eq!(all_curve(&row), "sq_cages.csv", "{d}d");
            // without a stage the jammed state stands for the row
            let bare = r.clone().with_cages(None, "minimize");
            assert_eq!(bare.row.d_f, Some(1.0), "{d}d");
            assert_eq!(bare.row.protocol, "minimize", "{d}d");
            assert_eq!(all_curve(&bare), "sq_all.csv", "{d}d");
            // the refusal of the state that stands for the row empties d_f, whatever the
            // other state's fits
            assert_eq!(
                r.clone().with_cages(Some(refused.clone()), "m").row.d_f,
                None
            );
        }
        r.fit_auto = fit(None);
        assert_eq!(r.clone().with_cages(None, "m").row.d_f, None);
        assert_eq!(r.with_cages(Some(c), "m").row.d_f, Some(2.0));
    }

    /// Before any system has finished, the tables already hold every row of the plan: the
    /// planned systems as pending with their N, the others as not run with the N they need.
    #[test]
    fn tables_list_every_row_while_systems_are_pending() {
        let dir = tempfile::tempdir().unwrap();
        let plan = table1_plan(40_000, 40_000, 40_000).unwrap();
        write_tables(dir.path(), &[], &plan, 40_000).unwrap();
        let mut table = csv::Reader::from_path(dir.path().join("table1.csv")).unwrap();
        let rows: Vec<csv::StringRecord> = table.records().map(|r| r.unwrap()).collect();
        assert_eq!(rows.len(), TABLE1.len());
        for (r, p) in rows.iter().zip(&plan) {
            let (n, protocol) = match p {
                Ok(s) => (s.n, "pending"),
                Err((_, need)) => (*need, "not run"),
            };
            assert_eq!(&r[3], n.to_string().as_str(), "{r:?}");
            assert_eq!(&r[10], protocol, "{r:?}");
            assert!(r[5].is_empty(), "{r:?}");
        }
        let systems = std::fs::read_to_string(dir.path().join("systems.csv")).unwrap();
        assert_eq!(
            systems.matches("pending: not finished").count(),
            7,
            "{systems}"
        );
        // a system an earlier run finished is reported from its folder wherever it comes
        let name = "3d-beta3.3-lambda32-n23123";
        let kept = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("docs/reproduction")
            .join(name);
        std::fs::create_dir(dir.path().join(name)).unwrap();
        std::fs::copy(
            kept.join("system.json"),
            dir.path().join(name).join("system.json"),
        )
        .unwrap();
        write_tables(dir.path(), &[], &plan, 40_000).unwrap();
        // the expected row is the one the folder holds, whatever jam or stage made it
        let kept_row: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(kept.join("system.json")).unwrap())
                .unwrap();
        let kept_row = &kept_row["row"];
        let mut table = csv::Reader::from_path(dir.path().join("table1.csv")).unwrap();
        let done: Vec<csv::StringRecord> = table
            .records()
            .map(|r| r.unwrap())
            .filter(|r| r[10].starts_with("minimize"))
            .collect();
        // both λ = 32 rows of Table 1 share that system
        assert_eq!(done.len(), 2);
        for r in &done {
            assert_eq!((&r[2], &r[3]), ("32.0", "23123"), "{r:?}");
            assert_eq!(&r[10], kept_row["protocol"].as_str().unwrap(), "{r:?}");
            let rho = kept_row["rho"].as_f64().unwrap();
            assert!(rho > 0.8 && rho < 0.86, "{rho}");
            assert!((r[5].parse::<f64>().unwrap() - rho).abs() < 1e-12, "{r:?}");
        }
    }
}
