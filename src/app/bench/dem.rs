//! `powerjam bench dem`: throughput of the native engine against LAMMPS on the same data file,
//! steps and neighbor skin, and the Δt chart (deviation from a small-Δt reference against wall
//! time, with the instability edge).
//!
//! Throughput: the native engine runs `--steps` steps with a fixed box (LAMMPS's reference
//! setting, [`crate::lammps::deck::fixed_box_deck`]: `gran/hooke`, `nve/sphere`, `neighbor
//! multi`) at each `--threads`
//! count, and again with the deform-pressure barostat to show what box control costs; with
//! `--lammps` Debian's `lmp` (one MPI rank) runs the same steps, interleaved so that machine noise
//! hits both. Figures are particle-steps per second and each engine's time split.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use crate::app::input::InputArgs;
use crate::dem::{BarostatKind, Engine, EngineOptions};
use crate::lammps::deck::fixed_box_deck;
use crate::lammps::log::parse_timing;
use crate::lammps::runner::{Lammps, Target};
use crate::packing::{AnyPacking, Packing};
use crate::plot::{Chart, Series, Style};
use crate::protocol::{stable_tau, JamParams};

/// Arguments of `powerjam bench dem`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Steps per timed run.
    #[arg(long, default_value_t = 5000)]
    pub steps: u64,
    /// Thread counts of the native engine.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Also time Debian's LAMMPS (one rank, fixed box, neighbor multi).
    #[arg(long)]
    pub lammps: bool,
    /// Repetitions (the best of each is reported).
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Verlet skin (both engines).
    #[arg(long, default_value_t = 0.3)]
    pub skin: f64,
    /// Instead of throughput: chart Δt against the deviation from a small-Δt reference and wall
    /// time, written to this PNG or SVG (plus a CSV beside it).
    #[arg(long)]
    pub dt_chart: Option<PathBuf>,
    /// Simulated time after which the Δt chart measures the deviation from the reference
    /// (short, before chaos amplifies every difference).
    #[arg(long, default_value_t = 10.0)]
    pub time: f64,
    /// Simulated time over which each Δt must stay stable (and whose wall time is charted).
    #[arg(long, default_value_t = 300.0)]
    pub horizon: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct EngineRun {
    engine: String,
    threads: usize,
    barostat: String,
    seconds: f64,
    /// CPU seconds the run used (the host is shared: this is the robust figure for one thread).
    cpu_seconds: f64,
    particle_steps_per_s: f64,
    /// Particle-steps per CPU second.
    particle_steps_per_cpu_s: f64,
    /// Fractions of the run time: pair, neighbor, integrate, barostat, other.
    split: Vec<(String, f64)>,
    neighbor_builds: Option<u64>,
}

#[derive(Debug, Serialize)]
struct Report {
    dim: usize,
    particles: usize,
    lambda: f64,
    rho: f64,
    steps: u64,
    skin: f64,
    runs: Vec<EngineRun>,
    /// Native 1-thread fixed-box throughput over LAMMPS's (per CPU second and per wall second).
    speedup_1_thread_cpu: Option<f64>,
    speedup_1_thread_wall: Option<f64>,
    /// Native 2 threads over LAMMPS 1 rank, wall time.
    speedup_2_threads_wall: Option<f64>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let loaded = args.input.load()?;
    match loaded.packing {
        AnyPacking::Two(p) => go::<2>(&args, p),
        AnyPacking::Three(p) => go::<3>(&args, p),
    }
}

fn params(dim: usize, steps: u64, skin: f64) -> JamParams {
    let mut p = JamParams::paper(dim, 1e-4);
    p.max_steps = steps;
    p.skin = skin;
    p
}

fn native<const D: usize>(
    pk: &Packing<D>,
    prm: &JamParams,
    threads: usize,
    barostat: BarostatKind,
) -> anyhow::Result<EngineRun> {
    let opts = EngineOptions {
        barostat,
        threads,
        ..Default::default()
    };
    let mut e = Engine::new(pk, prm, &opts)?;
    let before = *e.timing();
    let b0 = e.neighbor_builds();
    let t0 = Instant::now();
    let c0 = cpu_seconds();
    e.advance(prm.max_steps)?;
    let secs = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - c0;
    let t = e.timing();
    let parts = [
        ("pair", t.pair - before.pair),
        ("neighbor", t.neighbor - before.neighbor),
        ("integrate", t.integrate - before.integrate),
        ("barostat", t.barostat - before.barostat),
    ];
    let counted: f64 = parts.iter().map(|p| p.1).sum();
    let mut split: Vec<(String, f64)> = parts
        .iter()
        .map(|(k, v)| (k.to_string(), v / secs))
        .collect();
    split.push(("other".into(), ((secs - counted) / secs).max(0.0)));
    Ok(EngineRun {
        engine: "rust".into(),
        threads,
        barostat: barostat.name().into(),
        seconds: secs,
        cpu_seconds: cpu,
        particle_steps_per_s: (pk.len() as u64 * prm.max_steps) as f64 / secs,
        particle_steps_per_cpu_s: (pk.len() as u64 * prm.max_steps) as f64 / cpu,
        split,
        neighbor_builds: Some(e.neighbor_builds() - b0),
    })
}

/// The LAMMPS reference run: fixed box, same force law, integrator, skin and steps.
fn lammps<const D: usize>(
    lmp: &Lammps,
    pk: &Packing<D>,
    prm: &JamParams,
) -> anyhow::Result<EngineRun> {
    let dir = tempfile::tempdir()?;
    crate::lammps::data::write_data(&dir.path().join("in.data"), pk, "powerjam bench dem")?;
    let dmin = pk.diameters.iter().cloned().fold(f64::INFINITY, f64::min);
    let dmax = pk.diameters.iter().cloned().fold(0.0, f64::max);
    let deck = fixed_box_deck(prm, dmin, dmax, prm.max_steps);
    let out = lmp.run(&deck, dir.path(), &[], 1)?;
    let timing = parse_timing(&out.log).context("LAMMPS printed no loop time")?;
    let secs = timing.loop_seconds;
    let cpu = secs * timing.cpu_percent.unwrap_or(100.0) / 100.0;
    let split = timing
        .sections
        .iter()
        .map(|(name, avg)| (name.to_lowercase(), avg / secs))
        .collect();
    Ok(EngineRun {
        engine: format!("lammps {}", lmp.version),
        threads: 1,
        barostat: "none".into(),
        seconds: secs,
        cpu_seconds: cpu,
        particle_steps_per_s: (pk.len() as u64 * prm.max_steps) as f64 / secs,
        particle_steps_per_cpu_s: (pk.len() as u64 * prm.max_steps) as f64 / cpu,
        split,
        neighbor_builds: None,
    })
}

/// CPU time of this process so far (user + system, Linux `/proc/self/stat`, 100 ticks/s).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    let Some(tail) = stat.rsplit(')').next() else {
        return f64::NAN;
    };
    let f: Vec<&str> = tail.split_whitespace().collect();
    // after "pid (comm)": state is field 3, utime 14, stime 15 (1-based)
    let tick = |k: usize| {
        f.get(k - 3)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (tick(14) + tick(15)) / 100.0
}

fn best(runs: Vec<EngineRun>) -> EngineRun {
    runs.into_iter()
        .min_by(|a, b| a.seconds.total_cmp(&b.seconds))
        .expect("at least one repetition")
}

fn go<const D: usize>(args: &Args, pk: Packing<D>) -> anyhow::Result<()> {
    if let Some(path) = &args.dt_chart {
        return dt_chart(args, &pk, path);
    }
    let prm = params(D, args.steps, args.skin);
    let lmp = if args.lammps {
        Some(Lammps::find(Target::Lammps2021)?)
    } else {
        None
    };
    let mut runs = Vec::new();
    let rep = args.repeat.max(1);
    let mut lmp_runs = Vec::new();
    let mut native_runs: Vec<Vec<EngineRun>> = args.threads.iter().map(|_| Vec::new()).collect();
    let mut baro_runs = Vec::new();
    for _ in 0..rep {
        if let Some(l) = &lmp {
            lmp_runs.push(lammps(l, &pk, &prm)?);
        }
        for (k, &t) in args.threads.iter().enumerate() {
            native_runs[k].push(native(&pk, &prm, t, BarostatKind::None)?);
        }
        baro_runs.push(native(&pk, &prm, 1, BarostatKind::DeformPressure)?);
    }
    let lmp_best = (!lmp_runs.is_empty()).then(|| best(lmp_runs));
    let natives: Vec<EngineRun> = native_runs.into_iter().map(best).collect();
    let ratio = |threads: usize, cpu: bool| {
        let l = lmp_best.as_ref()?;
        natives.iter().find(|r| r.threads == threads).map(|r| {
            if cpu {
                r.particle_steps_per_cpu_s / l.particle_steps_per_cpu_s
            } else {
                r.particle_steps_per_s / l.particle_steps_per_s
            }
        })
    };
    let (s1c, s1w, s2w) = (ratio(1, true), ratio(1, false), ratio(2, false));
    if let Some(l) = lmp_best {
        runs.push(l);
    }
    runs.extend(natives);
    runs.push(best(baro_runs));
    let lambda = {
        let dmin = pk.diameters.iter().cloned().fold(f64::INFINITY, f64::min);
        pk.diameters.iter().cloned().fold(0.0, f64::max) / dmin
    };
    let report = Report {
        dim: D,
        particles: pk.len(),
        lambda,
        rho: pk.rho(),
        steps: args.steps,
        skin: args.skin,
        runs,
        speedup_1_thread_cpu: s1c,
        speedup_1_thread_wall: s1w,
        speedup_2_threads_wall: s2w,
    };
    if args.json {
        crate::app::print_json(&report)?;
    }
    println!(
        "{}d, N = {}, λ = {:.1}, φ = {:.4}, {} steps, skin {}",
        D, report.particles, report.lambda, report.rho, report.steps, report.skin
    );
    for r in &report.runs {
        let split: Vec<String> = r
            .split
            .iter()
            .map(|(k, v)| format!("{k} {:.0}%", 100.0 * v))
            .collect();
        println!(
            "  {:<28} threads {} barostat {:<15} {:8.3} s wall {:8.3} s CPU  {:.3e} /s wall  {:.3e} /CPU-s  [{}]",
            r.engine,
            r.threads,
            r.barostat,
            r.seconds,
            r.cpu_seconds,
            r.particle_steps_per_s,
            r.particle_steps_per_cpu_s,
            split.join(", ")
        );
    }
    if let (Some(c), Some(w)) = (report.speedup_1_thread_cpu, report.speedup_1_thread_wall) {
        println!("  native/LAMMPS, 1 thread: {c:.2}× per CPU second, {w:.2}× per wall second");
    }
    if let Some(s) = report.speedup_2_threads_wall {
        println!("  native (2 threads)/LAMMPS (1 rank), wall: {s:.2}×");
    }
    Ok(())
}

#[derive(Debug, Serialize)]
struct DtRow {
    dt: f64,
    dt_over_critical: f64,
    steps: u64,
    wall_s: f64,
    /// RMS position deviation from the reference after `--time`, over the smallest diameter
    /// (NaN: the run blew up within `--horizon`).
    deviation: f64,
    /// Relative deviation of the pressure trace from the reference.
    pressure_deviation: f64,
    status: String,
}

/// Δt chart: the same simulated time at several Δt, each against a Δt_ref = Δt_min/4 reference.
fn dt_chart<const D: usize>(
    args: &Args,
    pk: &Packing<D>,
    path: &std::path::Path,
) -> anyhow::Result<()> {
    let probe = Engine::new(pk, &params(D, 1, args.skin), &EngineOptions::default())?;
    let lim = *probe.time_step_limit();
    let crit = lim.critical;
    let fractions = [
        0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 0.9, 1.0, 1.1, 1.25, 1.5,
    ];
    let run = |dt: f64, time: f64| -> anyhow::Result<(Packing<D>, f64, f64, u64, String)> {
        let mut prm = params(D, 0, args.skin);
        prm.dt = dt;
        prm.tau = stable_tau(D, prm.pressure, dt, prm.kn);
        let steps = (time / dt).round().max(1.0) as u64;
        prm.max_steps = steps;
        prm.halt_every = (steps / 20).max(1);
        prm.tol_ke = 1e-300;
        // a fixed box: the barostat's τ follows Δt, which would mix protocol into accuracy
        let opts = EngineOptions {
            barostat: BarostatKind::None,
            unsafe_params: true,
            ..Default::default()
        };
        let mut e = Engine::new(pk, &prm, &opts)?;
        let t0 = Instant::now();
        let status = match e.run(&mut crate::dem::Silent) {
            Ok(_) => "ok".to_string(),
            Err(err) => format!("{err}"),
        };
        let wall = t0.elapsed().as_secs_f64();
        let p = e.pressure();
        Ok((e.packing()?, p[0] + p[1], wall, steps, status))
    };
    // Δt = time/steps exactly, so every run ends at the same simulated time
    let exact = |dt: f64| args.time / (args.time / dt).ceil();
    let dt_ref = exact(fractions[0] * crit / 4.0);
    let (reference, p_ref, _, _, st) = run(dt_ref, args.time)?;
    anyhow::ensure!(st == "ok", "the reference run failed: {st}");
    let dmin = pk.diameters.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut rows = Vec::new();
    for &fr in &fractions {
        let dt = exact(fr * crit);
        let (p, pr, _, _, short) = run(dt, args.time)?;
        let (_, _, wall, steps, status) = run(dt, args.horizon)?;
        let ok = status == "ok" && short == "ok";
        let dev = if ok {
            let s: f64 = (0..p.len())
                .map(|i| {
                    reference
                        .cell
                        .minimum_image(&(p.positions[i] - reference.positions[i]))
                        .norm_squared()
                })
                .sum();
            (s / p.len() as f64).sqrt() / dmin
        } else {
            f64::NAN
        };
        rows.push(DtRow {
            dt,
            dt_over_critical: dt / crit,
            steps,
            wall_s: wall,
            deviation: dev,
            pressure_deviation: if ok {
                ((pr - p_ref) / p_ref).abs()
            } else {
                f64::NAN
            },
            status: if ok {
                "ok".into()
            } else {
                status.lines().next().unwrap_or("").to_string()
            },
        });
        eprintln!(
            "Δt = {dt:.4} ({fr} Δt_c): {} steps, {wall:.2} s, deviation {dev:.3e}",
            steps
        );
    }
    let csv = path.with_extension("csv");
    crate::output::write_csv(&csv, &rows)?;
    let good: Vec<&DtRow> = rows
        .iter()
        .filter(|r| r.deviation.is_finite() && r.deviation > 0.0)
        .collect();
    let mut chart = Chart::new(
        format!(
            "{D}d DEM, N = {}: deviation from Δt_ref = {:.1e} at t = {}, wall time of t = {}",
            pk.len(),
            dt_ref,
            args.time,
            args.horizon
        ),
        "Δt",
        "RMS deviation / D_min   and   wall time (s)",
    )
    .log_log();
    chart.push(Series::new(
        "deviation from reference",
        good.iter().map(|r| r.dt).collect(),
        good.iter().map(|r| r.deviation).collect(),
        Style::LinePoints,
    ));
    chart.push(Series::new(
        "wall time (s) of the horizon",
        good.iter().map(|r| r.dt).collect(),
        good.iter().map(|r| r.wall_s).collect(),
        Style::LinePoints,
    ));
    chart.vline(crit, "instability edge Δt_c (one damped contact)");
    chart.vline(lim.safe, "largest Δt accepted (Δt_c/√z_max)");
    if let Some(r) = rows.iter().find(|r| !r.deviation.is_finite()) {
        chart.vline(r.dt, "first Δt that blew up in this packing");
    }
    chart.save(path)?;
    if args.json {
        crate::app::print_json(&rows)?;
    }
    eprintln!("wrote {} and {}", path.display(), csv.display());
    Ok(())
}
