//! `powerjam bench minimize CHECKPOINT`: what one iteration of the minimiser costs at the state a
//! long jam has reached, split as the minimiser's own timing (force, neighbor lists, L-BFGS
//! vector work, the rest), for each thread count.
//!
//! The cost of an evaluation depends on the state (contacts, rebuild rate, how often the line
//! search backtracks), so the figures of a dilute start say little about a jam at 2·10⁵
//! particles near its end; a checkpoint of that jam is the state to time. Every thread count
//! continues the same saved state for the same number of evaluations, so the runs do the same
//! work (bit for bit at one count) and their ratio is the parallel speed-up. The checkpoint is
//! only read.

use std::path::PathBuf;

use anyhow::{bail, Context};
use serde::Serialize;

use crate::dem::checkpoint;
use crate::dem::minimize::{MinimizeState, MinimizeTiming, Minimizer, Quiet};

/// Arguments of `powerjam bench minimize`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A minimiser checkpoint (`OUT/checkpoint.bin` of `jam --protocol minimize`).
    pub checkpoint: PathBuf,
    /// Force evaluations per timed run.
    #[arg(long, default_value_t = 500)]
    pub evaluations: u64,
    /// Thread counts.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Repetitions of each thread count, alternating (the median is reported).
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    #[arg(long)]
    pub json: bool,
}

/// One thread count's figures, per evaluation.
#[derive(Debug, Serialize)]
struct Row {
    threads: usize,
    particles: usize,
    evaluations: u64,
    iterations: u64,
    wall_ms: f64,
    force_ms: f64,
    neighbor_ms: f64,
    lbfgs_ms: f64,
    other_ms: f64,
    neighbor_builds: u64,
}

fn time_one<const D: usize>(mut st: MinimizeState, n: u64, threads: usize) -> anyhow::Result<Row> {
    let (e0, it0) = (st.evaluations(), st.iterations());
    st.params.max_evaluations = e0 + n;
    let particles = st.len();
    let mut m = Minimizer::<D>::from_state(st, threads)?;
    let b0 = m.state().builds();
    let out = m.run(&mut Quiet)?;
    let done = (out.evaluations - e0).max(1);
    let per = |s: f64| 1e3 * s / done as f64;
    let MinimizeTiming {
        force,
        neighbor,
        lbfgs,
        other,
    } = out.timing;
    Ok(Row {
        threads,
        particles,
        evaluations: done,
        iterations: out.iterations - it0,
        wall_ms: per(out.wall),
        force_ms: per(force),
        neighbor_ms: per(neighbor),
        lbfgs_ms: per(lbfgs),
        other_ms: per(other),
        neighbor_builds: out.neighbor_builds - b0,
    })
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.evaluations == 0 || a.repeat == 0 || a.threads.is_empty() {
        bail!("--evaluations, --repeat and --threads must be positive");
    }
    let (dim, st, _) = checkpoint::load_minimizer(&a.checkpoint).with_context(|| {
        format!(
            "{}: cannot load the minimiser checkpoint",
            a.checkpoint.display()
        )
    })?;
    if st.halted() {
        bail!(
            "{}: the jam in this checkpoint has halted; time a checkpoint of a running jam",
            a.checkpoint.display()
        );
    }
    let mut runs: Vec<Vec<Row>> = a.threads.iter().map(|_| Vec::new()).collect();
    for _ in 0..a.repeat {
        for (k, &t) in a.threads.iter().enumerate() {
            let row = match dim {
                2 => time_one::<2>(st.clone(), a.evaluations, t)?,
                _ => time_one::<3>(st.clone(), a.evaluations, t)?,
            };
            runs[k].push(row);
        }
    }
    let rows: Vec<Row> = runs
        .into_iter()
        .map(|mut r| {
            r.sort_by(|x, y| x.wall_ms.total_cmp(&y.wall_ms));
            r.swap_remove(r.len() / 2)
        })
        .collect();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "{}d, {} particles, from evaluation {}; per evaluation (median of {}):",
        dim,
        st.len(),
        st.evaluations(),
        a.repeat
    );
    println!("threads  evals  iters  builds   wall ms  force  neighbor  lbfgs  other");
    for r in &rows {
        println!(
            "{:>7} {:>6} {:>6} {:>7} {:>9.2} {:>6.2} {:>9.2} {:>6.2} {:>6.2}",
            r.threads,
            r.evaluations,
            r.iterations,
            r.neighbor_builds,
            r.wall_ms,
            r.force_ms,
            r.neighbor_ms,
            r.lbfgs_ms,
            r.other_ms
        );
    }
    Ok(())
}
