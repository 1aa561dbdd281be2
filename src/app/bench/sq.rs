//! `powerjam bench sq`: speed, memory and accuracy of the structure-factor methods on a
//! realistic configuration — `N` points at the number density of a jammed power-law packing
//! (Table 1's β, λ and φ; uniform positions, or `--config dilute`: the dilute placement of
//! `generate` compressed affinely to φ), in a cubic cell with `q` from `2π/L` to `--qmax`.
//!
//! * default: one timed `StructureFactor::compute` (the figure for docs/BENCHMARKS.md; run it
//!   under `/usr/bin/time -v` for the peak memory);
//! * `--compare-direct`: the same vectors again by the exact direct sum: speed ratio and the
//!   largest per-vector error `|ΔS| / max(S, 1)`;
//! * `--chart FILE`: the speed–accuracy sweep (direct, NUFFT at 1e-2 … 1e-10, CIC and TSC at
//!   σ = 1 and 2) on one level of vectors, as a PNG or SVG;
//! * `--export DIR`: the configuration as a LAMMPS dump plus our values, for the peer script
//!   (`scripts/bench_sq.sh` runs freud and dynasor on it).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::cell::{Cell, Vector};
use crate::packing::{place_dilute, Packing};
use crate::plot::{Chart, Series, Style};
use crate::psd::PowerLaw;
use crate::sq::{dims, direct, human_bytes, Binning, Method, StructureFactor};

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Config {
    /// Uniform random positions at the packing's number density.
    Uniform,
    /// Dilute random sequential placement (as `generate`), compressed affinely to φ.
    Dilute,
}

/// Arguments of `powerjam bench sq`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: u8,
    /// Number of particles.
    #[arg(short = 'n', long, default_value_t = 1_000_000)]
    pub n: usize,
    /// Size exponent (default: 3.3 in 3d, 2.5 in 2d, as in Table 1).
    #[arg(long)]
    pub beta: Option<f64>,
    /// Size ratio (default: 100 in 3d, 200 in 2d).
    #[arg(long)]
    pub lambda: Option<f64>,
    /// Packing fraction that sets the number density (default: 0.857 in 3d, 0.95 in 2d).
    #[arg(long)]
    pub phi: Option<f64>,
    #[arg(long, value_enum, default_value = "uniform")]
    pub config: Config,
    #[arg(long, value_enum, default_value = "nufft")]
    pub method: Method,
    #[arg(long, default_value_t = 1e-6)]
    pub tol: f64,
    #[arg(long, default_value_t = 10.0)]
    pub qmax: f64,
    /// Modes per folding level (default: 63 in 3d, 1023 in 2d).
    #[arg(long)]
    pub modes: Option<usize>,
    #[arg(long)]
    pub sigma: Option<f64>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also evaluate the same vectors by the exact direct sum (speed ratio and agreement).
    #[arg(long)]
    pub compare_direct: bool,
    /// Run the speed–accuracy sweep and draw it here (PNG or SVG) instead.
    #[arg(long)]
    pub chart: Option<PathBuf>,
    /// Write the configuration and our values for the peer programs into this folder.
    #[arg(long)]
    pub export: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    dim: usize,
    n: usize,
    box_length: f64,
    config: String,
    method: String,
    tol: f64,
    q_min: f64,
    q_max: f64,
    levels: Vec<String>,
    vectors: u64,
    bins: usize,
    memory_estimate: String,
    wall_s: f64,
    /// Process CPU time (user + system, all threads) of the computation.
    cpu_s: Option<f64>,
    direct: Option<DirectComparison>,
}

#[derive(Serialize)]
struct DirectComparison {
    vectors: usize,
    direct_s: f64,
    direct_cpu_s: Option<f64>,
    ratio: f64,
    cpu_ratio: Option<f64>,
    max_error: f64,
}

/// CPU time of this process so far (user + system, all threads), from `/proc/self/stat`
/// (Linux; clock ticks of 1/100 s). `None` elsewhere.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // fields after the parenthesised command name; utime and stime are fields 14 and 15
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.dim {
        2 => run_dim::<2>(&args),
        _ => run_dim::<3>(&args),
    }
}

fn run_dim<const D: usize>(args: &Args) -> anyhow::Result<()> {
    let (cell, s, diameters) = configuration::<D>(args)?;
    if let Some(path) = &args.chart {
        return chart(args, &cell, &s, path);
    }
    if let Some(dir) = &args.export {
        return export(args, &cell, &s, diameters, dir);
    }
    let sf = StructureFactor {
        method: args.method,
        tol: args.tol,
        q_max: args.qmax,
        modes: args.modes,
        sigma: args.sigma,
        keep_vectors: args.compare_direct,
        progress: !args.json,
        ..StructureFactor::default()
    };
    let plan = sf.plan(&cell, s.len())?;
    eprintln!(
        "bench sq: {} particles, L = {:.1}, estimated peak memory {}",
        s.len(),
        cell.lengths()[0],
        human_bytes(plan.memory_bytes)
    );
    let cpu0 = cpu_seconds();
    let res = sf.compute_reduced(&cell, &s, None)?;
    let cpu_s = cpu0.zip(cpu_seconds()).map(|(a, b)| b - a);
    let mut report = Report {
        dim: D,
        n: s.len(),
        box_length: cell.lengths()[0],
        config: format!("{:?}", args.config).to_lowercase(),
        method: args.method.to_string(),
        tol: args.tol,
        q_min: res.q_min,
        q_max: res.q_max,
        levels: res
            .levels
            .iter()
            .map(|l| {
                format!(
                    "f = {}: grid {}, {}, σ = {:.2}, q < {:.3}, {} vectors, {} bins",
                    l.fold,
                    dims(&l.grid),
                    l.kernel,
                    l.sigma,
                    l.q_cover,
                    l.vectors,
                    l.bins
                )
            })
            .collect(),
        vectors: res.vectors_used,
        bins: res.bins.len(),
        memory_estimate: human_bytes(res.memory_estimate_bytes),
        wall_s: res.wall_seconds,
        cpu_s,
        direct: None,
    };
    if args.compare_direct {
        let vecs = res.vectors.as_ref().expect("kept");
        let ns: Vec<[i64; D]> = vecs
            .iter()
            .map(|v| std::array::from_fn(|a| v.n[a]))
            .collect();
        eprintln!("bench sq: direct sum over the same {} vectors", ns.len());
        let pb = crate::progress::bar(s.len() as u64, "direct");
        let t = Instant::now();
        let c0 = cpu_seconds();
        let rho = direct::rho(&s, None, &ns, Some(&pb as &dyn crate::progress::Progress));
        let direct_s = t.elapsed().as_secs_f64();
        let direct_cpu_s = c0.zip(cpu_seconds()).map(|(a, b)| b - a);
        pb.finish_and_clear();
        let nn = s.len() as f64;
        let max_error = vecs
            .iter()
            .zip(&rho)
            .map(|(v, r)| {
                let e = r.norm_sqr() / nn;
                (v.s - e).abs() / e.max(1.0)
            })
            .fold(0.0f64, f64::max);
        report.direct = Some(DirectComparison {
            vectors: ns.len(),
            direct_s,
            direct_cpu_s,
            ratio: direct_s / res.wall_seconds,
            cpu_ratio: direct_cpu_s.zip(cpu_s).map(|(d, n)| d / n.max(0.01)),
            max_error,
        });
    }
    if args.json {
        crate::app::print_json(&report)?;
    } else {
        println!(
            "sq {}d N = {} L = {:.2} ({}): {} tol {:e}, q in [{:.4}, {}]: {:.3} s wall{}, {} vectors in {} bins, est. memory {}",
            D,
            report.n,
            report.box_length,
            report.config,
            report.method,
            report.tol,
            report.q_min,
            report.q_max,
            report.wall_s,
            report.cpu_s.map(|c| format!(" ({c:.2} s CPU)")).unwrap_or_default(),
            report.vectors,
            report.bins,
            report.memory_estimate
        );
        for l in &report.levels {
            println!("  level {l}");
        }
        if let Some(d) = &report.direct {
            println!(
                "  direct on the same {} vectors: {:.3} s wall{}, {:.1}× slower{}; max |ΔS|/max(S,1) = {:.2e}",
                d.vectors,
                d.direct_s,
                d.direct_cpu_s.map(|c| format!(" ({c:.2} s CPU)")).unwrap_or_default(),
                d.ratio,
                d.cpu_ratio.map(|r| format!(" ({r:.1}× in CPU time)")).unwrap_or_default(),
                d.max_error
            );
        }
    }
    Ok(())
}

/// Positions (reduced) in a cube at the number density of the power-law packing.
fn configuration<const D: usize>(
    args: &Args,
) -> anyhow::Result<(Cell<D>, Vec<Vector<D>>, Vec<f64>)> {
    let beta = args.beta.unwrap_or(if D == 3 { 3.3 } else { 2.5 });
    let lambda = args.lambda.unwrap_or(if D == 3 { 100.0 } else { 200.0 });
    let phi = args.phi.unwrap_or(if D == 3 { 0.857 } else { 0.95 });
    let law = PowerLaw::new(beta, lambda)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let diameters = law.sample(args.n, &mut rng);
    match args.config {
        Config::Uniform => {
            let l = law.box_length(D, args.n, phi);
            let cell = Cell::<D>::cube(l)?;
            let s = (0..args.n)
                .map(|_| Vector::<D>::from_fn(|_, _| rng.random::<f64>()))
                .collect();
            Ok((cell, s, diameters))
        }
        Config::Dilute => {
            let (p, _) = place_dilute::<D, _>(&diameters, 0.2, &mut rng)?;
            let l = p.cell.lengths()[0] * (0.2 / phi).powf(1.0 / D as f64);
            let cell = Cell::<D>::cube(l)?;
            Ok((cell, p.reduced_positions(), p.diameters))
        }
    }
}

#[derive(Serialize)]
struct ChartPoint {
    method: String,
    setting: String,
    wall_s: f64,
    max_error: f64,
}

/// The speed–accuracy sweep on the vectors of one level (|q| ≤ qmax, no folding).
fn chart<const D: usize>(
    args: &Args,
    cell: &Cell<D>,
    s: &[Vector<D>],
    path: &Path,
) -> anyhow::Result<()> {
    let lat = crate::sq::QLattice::new(cell, 0.0, args.qmax)?;
    let modes = *lat.axis_bound(args.qmax).iter().max().unwrap() as usize;
    let base = StructureFactor {
        q_max: args.qmax,
        modes: Some(modes.max(1)),
        keep_vectors: true,
        binning: Binning::Log { per_decade: 10.0 },
        ..StructureFactor::default()
    };
    // each setting runs three times and keeps its fastest wall time (the box is shared)
    let timed = |sf: StructureFactor| -> anyhow::Result<(f64, crate::sq::SqResult)> {
        let mut best: Option<(f64, crate::sq::SqResult)> = None;
        for _ in 0..3 {
            let t = Instant::now();
            let r = sf.compute_reduced(cell, s, None)?;
            let w = t.elapsed().as_secs_f64();
            if best.as_ref().map_or(true, |b| w < b.0) {
                best = Some((w, r));
            }
        }
        Ok(best.expect("three runs"))
    };
    // the exact values: direct sum (its own error measured against per-term sin/cos sums)
    let (direct_s, exact) = timed(StructureFactor {
        method: Method::Direct,
        ..base.clone()
    })?;
    let ev = exact.vectors.as_ref().expect("kept");
    let truth: std::collections::HashMap<[i64; 3], f64> = ev.iter().map(|v| (v.n, v.s)).collect();
    let sample: Vec<[i64; D]> = ev
        .iter()
        .step_by((ev.len() / 400).max(1))
        .map(|v| std::array::from_fn(|a| v.n[a]))
        .collect();
    let reference = direct::rho_reference(s, None, &sample);
    let nn = s.len() as f64;
    let direct_err = sample
        .iter()
        .zip(&reference)
        .map(|(n, r)| {
            let e = r.norm_sqr() / nn;
            let got = truth[&pad3(n)];
            (got - e).abs() / e.max(1.0)
        })
        .fold(0.0f64, f64::max)
        .max(1e-16);
    let mut points = vec![ChartPoint {
        method: "direct".into(),
        setting: "recurrences".into(),
        wall_s: direct_s,
        max_error: direct_err,
    }];
    let err_of = |res: &crate::sq::SqResult| -> f64 {
        res.vectors
            .as_ref()
            .expect("kept")
            .iter()
            .map(|v| {
                let e = truth[&v.n];
                (v.s - e).abs() / e.max(1.0)
            })
            .fold(0.0f64, f64::max)
            .max(1e-16)
    };
    for k in 2..=10 {
        let tol = 10f64.powi(-k);
        let (wall, res) = timed(StructureFactor {
            method: Method::Nufft,
            tol,
            ..base.clone()
        })?;
        points.push(ChartPoint {
            method: "nufft".into(),
            setting: format!("tol 1e-{k}"),
            wall_s: wall,
            max_error: err_of(&res),
        });
    }
    for m in [Method::Cic, Method::Tsc] {
        for sigma in [1.0, 2.0] {
            let (wall, res) = timed(StructureFactor {
                method: m,
                sigma: Some(sigma),
                ..base.clone()
            })?;
            points.push(ChartPoint {
                method: m.to_string(),
                setting: format!("σ = {sigma}"),
                wall_s: wall,
                max_error: err_of(&res),
            });
        }
    }
    let mut c = Chart::new(
        format!(
            "S(q) speed vs accuracy: {}d, N = {}, {} vectors with |q| ≤ {}",
            D,
            s.len(),
            ev.len(),
            args.qmax
        ),
        "wall time (s, fastest of 3)",
        "max over vectors |ΔS| / max(S, 1)",
    )
    .log_log();
    let series = |name: &str, style: Style, colour: usize, pts: Vec<&ChartPoint>| {
        Series::new(
            name,
            pts.iter().map(|p| p.wall_s).collect(),
            pts.iter().map(|p| p.max_error).collect(),
            style,
        )
        .with_color(colour)
    };
    c.push(series(
        "direct (exact sum, recurrences)",
        Style::Points,
        0,
        points.iter().filter(|p| p.method == "direct").collect(),
    ));
    c.push(series(
        "NUFFT, tol 1e-2 … 1e-10",
        Style::LinePoints,
        1,
        points.iter().filter(|p| p.method == "nufft").collect(),
    ));
    for (i, m) in ["cic", "tsc"].iter().enumerate() {
        c.push(series(
            &format!("{} (σ = 1, 2), fails near Nyquist", m.to_uppercase()),
            Style::LinePoints,
            2 + i,
            points.iter().filter(|p| p.method == *m).collect(),
        ));
    }
    c.save(path)?;
    if args.json {
        crate::app::print_json(&points)?;
    } else {
        println!(
            "sq speed–accuracy, {}d N = {}, {} vectors (|q| ≤ {}), chart {}",
            D,
            s.len(),
            ev.len(),
            args.qmax,
            path.display()
        );
        for p in &points {
            println!(
                "  {:<7} {:<12} {:>9.4} s  max error {:.2e}",
                p.method, p.setting, p.wall_s, p.max_error
            );
        }
    }
    Ok(())
}

fn pad3<const D: usize>(n: &[i64; D]) -> [i64; 3] {
    let mut o = [0i64; 3];
    o[..D].copy_from_slice(n);
    o
}

/// Writes the configuration (LAMMPS dump), our binned values for freud's bins, and a sample of
/// vectors with direct values and timings for dynasor.
fn export<const D: usize>(
    args: &Args,
    cell: &Cell<D>,
    s: &[Vector<D>],
    diameters: Vec<f64>,
    dir: &Path,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        D == 3,
        "--export writes the 3d cubic configuration the peers compare on"
    );
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let positions = s.iter().map(|p| cell.to_cartesian(p)).collect();
    let packing = Packing::new(cell.clone(), positions, diameters);
    // two identical frames: dynasor's reader needs a second one to check the cell
    crate::output::write_atomic(&dir.join("config.dump"), |w| {
        crate::lammps::dump::write_frame(w, &packing, 0, &[])?;
        crate::lammps::dump::write_frame(w, &packing, 1, &[])
    })?;
    // freud bins k linearly on [0, qmax): ours on the same edges, NUFFT over the full sphere
    let bins = 20usize;
    let width = args.qmax / bins as f64;
    let sf = StructureFactor {
        tol: args.tol,
        q_max: args.qmax,
        binning: Binning::Linear { width },
        ..StructureFactor::default()
    };
    let lin = sf.compute_reduced(cell, s, None)?;
    lin.write_csv(&dir.join("ours_linear.csv"))?;
    // a sample of vectors: direct values, for a per-vector comparison
    let lat = crate::sq::QLattice::new(cell, 0.0, args.qmax)?;
    let all = lat.vectors();
    let step = (all.len() / 2000).max(1);
    let ns: Vec<[i64; D]> = all.iter().step_by(step).map(|v| v.0).collect();
    let t = Instant::now();
    let rho = direct::rho(s, None, &ns, None);
    let direct_s = t.elapsed().as_secs_f64();
    let nn = s.len() as f64;
    let mut text = String::from("n0,n1,n2,qx,qy,qz,S\n");
    for (n, r) in ns.iter().zip(&rho) {
        let q = lat.q_vector(n);
        let n3 = pad3(n);
        text.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            n3[0],
            n3[1],
            n3[2],
            q[0],
            q[1],
            q.get(2).copied().unwrap_or(0.0),
            r.norm_sqr() / nn
        ));
    }
    crate::output::write_atomic(&dir.join("vectors.csv"), |w| {
        std::io::Write::write_all(w, text.as_bytes())
    })?;
    let meta = serde_json::json!({
        "n": s.len(),
        "box_length": cell.lengths()[0],
        "q_max": args.qmax,
        "bins": bins,
        "nufft_linear_s": lin.wall_seconds,
        "nufft_vectors": lin.vectors_used,
        "direct_sample_vectors": ns.len(),
        "direct_sample_s": direct_s,
    });
    crate::output::write_json(&dir.join("ours.json"), &meta)?;
    println!(
        "exported {} particles (L = {:.3}) to {}: NUFFT {:.3} s for {} vectors; direct {:.3} s for {} sampled vectors",
        s.len(),
        cell.lengths()[0],
        dir.display(),
        lin.wall_seconds,
        lin.vectors_used,
        direct_s,
        ns.len()
    );
    Ok(())
}
