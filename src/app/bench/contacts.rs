//! `powerjam bench contacts`: time contacts + rattlers on a packing (optionally replicated
//! periodically to reach a million particles), and the per-particle cost of a neighbor-list
//! build against N at λ = 300 (the O(N) check).
//!
//! A periodic replica of a jammed packing is itself jammed (same contacts, same forces), so
//! replicating a LAMMPS-jammed cell `n×n×n` gives a realistic large packing without jamming
//! it; `--write-replicated` saves it so that LAMMPS can time `compute rattlers/atom` on the very
//! same particles (see `scripts/bench_contacts.sh`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use rand::SeedableRng;
use serde::Serialize;

use crate::app::input::InputArgs;
use crate::cell::{Cell, Matrix, Vector};
use crate::contacts::{ContactNetwork, Rattlers};
use crate::neighbor::{NeighborList, NeighborSettings};
use crate::packing::{place_dilute, Packing};
use crate::psd::PowerLaw;

/// Arguments of `powerjam bench contacts`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(Debug, clap::Subcommand)]
pub enum What {
    /// Contacts + rattlers of a packing (data file or dump), replicated if asked.
    Run(RunArgs),
    /// Neighbor-list build time per particle against N on dilute power-law packings.
    NeighborScaling(ScalingArgs),
}

/// Arguments of `powerjam bench contacts run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Periodic replicas per axis, e.g. `3` or `3,3,2`.
    #[arg(long, default_value = "1")]
    pub replicate: String,
    /// Save the replicated packing as a LAMMPS data file (for the LAMMPS timing).
    #[arg(long)]
    pub write_replicated: Option<PathBuf>,
    /// Timed repetitions (the minimum and median are reported).
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Rattler threshold (default d + 1).
    #[arg(long)]
    pub zmin: Option<usize>,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `powerjam bench contacts neighbor-scaling`.
#[derive(Debug, clap::Args)]
pub struct ScalingArgs {
    /// Largest size ratio.
    #[arg(long, default_value_t = 300.0)]
    pub lambda: f64,
    /// Power-law exponent.
    #[arg(long, default_value_t = 2.5)]
    pub beta: f64,
    /// Dimension.
    #[arg(long, default_value_t = 2)]
    pub dim: usize,
    /// Packing fraction of the random placement.
    #[arg(long, default_value_t = 0.3)]
    pub phi: f64,
    /// Particle counts.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "10000,30000,100000,300000,1000000"
    )]
    pub n: Vec<usize>,
    /// Also time a single-collection grid (one bin size for all) up to this N.
    #[arg(long, default_value_t = 100_000)]
    pub single_up_to: usize,
    /// Timed repetitions per size.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        What::Run(a) => run_contacts(a),
        What::NeighborScaling(a) => run_scaling(a),
    }
}

/// Minimum and median of timings.
#[derive(Clone, Debug, Serialize)]
pub struct Timing {
    pub min_s: f64,
    pub median_s: f64,
}

fn timing(mut t: Vec<f64>) -> Timing {
    t.sort_by(|a, b| a.total_cmp(b));
    Timing {
        min_s: t[0],
        median_s: t[t.len() / 2],
    }
}

#[derive(Debug, Serialize)]
struct ContactsBench {
    source: String,
    dim: usize,
    replicas: [usize; 3],
    n: usize,
    lambda: f64,
    threads: usize,
    contacts: usize,
    rattlers: usize,
    phi_r: f64,
    z_nr: f64,
    peel_sweeps: u32,
    /// Neighbor list (skin 0).
    neighbor: Timing,
    /// Contact network from that list (the δ > 0 test and the symmetric adjacency).
    network: Timing,
    /// Worklist peel.
    peel: Timing,
    /// Contacts + rattlers, everything from particle positions to flags.
    total: Timing,
    particles_per_s: f64,
}

fn parse_replicas(s: &str, dim: usize) -> anyhow::Result<[usize; 3]> {
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .with_context(|| {
            format!("--replicate {s}: expected N or NX,NY[,NZ] (positive integers)")
        })?;
    let mut r = [1usize; 3];
    match v.len() {
        1 => r[..dim].fill(v[0]),
        n if n == dim => r[..dim].copy_from_slice(&v),
        _ => anyhow::bail!("--replicate {s}: give 1 or {dim} numbers for a {dim}d packing"),
    }
    anyhow::ensure!(
        r.iter().all(|&k| k >= 1),
        "--replicate {s}: counts must be ≥ 1"
    );
    Ok(r)
}

/// The packing repeated `reps[a]` times along each cell vector (ids renumbered 1..N).
pub fn replicate<const D: usize>(p: &Packing<D>, reps: &[usize]) -> anyhow::Result<Packing<D>> {
    let mut scale = Matrix::<D>::identity();
    for a in 0..D {
        scale[(a, a)] = reps[a] as f64;
    }
    let cell = Cell::from_h(*p.cell.lo(), p.cell.h() * scale)?;
    let copies: usize = reps[..D].iter().product();
    let n = p.len();
    let mut out = Packing::new(
        cell,
        Vec::with_capacity(n * copies),
        Vec::with_capacity(n * copies),
    );
    out.ids.clear();
    out.types.clear();
    out.densities.clear();
    let mut velocities = p
        .velocities
        .as_ref()
        .map(|_| Vec::with_capacity(n * copies));
    for k in 0..copies {
        let mut m = k;
        let mut shift = Vector::<D>::zeros();
        for a in 0..D {
            shift[a] = (m % reps[a]) as f64;
            m /= reps[a];
        }
        let offset = p.cell.h() * shift;
        for i in 0..n {
            out.positions.push(p.positions[i] + offset);
            out.diameters.push(p.diameters[i]);
            out.types.push(p.types[i]);
            out.densities.push(p.densities[i]);
            out.ids.push((k * n + i + 1) as u64);
            if let (Some(v), Some(src)) = (velocities.as_mut(), p.velocities.as_ref()) {
                v.push(src[i]);
            }
        }
    }
    out.velocities = velocities;
    Ok(out)
}

fn run_contacts(args: RunArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.repeat >= 1, "--repeat must be at least 1");
    let loaded = args.input.load()?;
    let reps = parse_replicas(&args.replicate, loaded.packing.dim())?;
    let source = loaded.source.display().to_string();
    let report = crate::with_packing!(&loaded.packing, p => {
        let big = replicate(p, &reps)?;
        if let Some(path) = &args.write_replicated {
            crate::lammps::data::write_data(path, &big, "replicated jammed packing (powerjam bench contacts)")?;
        }
        bench_packing(&big, &args, reps, source)?
    });
    if args.json {
        crate::app::print_json(&report)?;
    } else {
        println!(
            "{}d, N = {} ({} × {} × {} replicas of {}), λ = {:.1}, {} threads",
            report.dim,
            report.n,
            report.replicas[0],
            report.replicas[1],
            report.replicas[2],
            report.source,
            report.lambda,
            report.threads
        );
        println!(
            "  contacts {}  rattlers {} (φ_R = {:.4})  Z_NR = {:.3}  peel sweeps {}",
            report.contacts, report.rattlers, report.phi_r, report.z_nr, report.peel_sweeps
        );
        for (name, t) in [
            ("neighbor list (skin 0)", &report.neighbor),
            ("contacts from the list", &report.network),
            ("rattler peel", &report.peel),
            ("contacts + rattlers", &report.total),
        ] {
            println!(
                "  {name:<24} min {:>8.3} s   median {:>8.3} s",
                t.min_s, t.median_s
            );
        }
        println!(
            "  {:.3e} particles/s (contacts + rattlers, best run)",
            report.particles_per_s
        );
    }
    Ok(())
}

fn bench_packing<const D: usize>(
    p: &Packing<D>,
    args: &RunArgs,
    reps: [usize; 3],
    source: String,
) -> anyhow::Result<ContactsBench> {
    let zmin = args.zmin.unwrap_or(D + 1);
    let (mut tn, mut tc, mut tp, mut tt) = (vec![], vec![], vec![], vec![]);
    let mut last = None;
    let bar = crate::progress::bar(args.repeat as u64, "timing");
    for _ in 0..args.repeat {
        let t0 = Instant::now();
        let nl = NeighborList::build(
            &p.cell,
            &p.positions,
            &p.diameters,
            NeighborSettings {
                skin: 0.0,
                collection_ratio: 2.0,
            },
        )?;
        let t1 = Instant::now();
        let net = ContactNetwork::from_neighbor_list(p, &nl, 0.0)?;
        let t2 = Instant::now();
        let r = Rattlers::compute(&net, zmin);
        let t3 = Instant::now();
        tn.push((t1 - t0).as_secs_f64());
        tc.push((t2 - t1).as_secs_f64());
        tp.push((t3 - t2).as_secs_f64());
        tt.push((t3 - t0).as_secs_f64());
        last = Some((net.contact_count(), r));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let (contacts, r) = last.expect("at least one repetition");
    let total = timing(tt);
    Ok(ContactsBench {
        source,
        dim: D,
        replicas: reps,
        n: p.len(),
        lambda: p.diameters.iter().cloned().fold(0.0, f64::max)
            / p.diameters.iter().cloned().fold(f64::INFINITY, f64::min),
        threads: rayon::current_num_threads(),
        contacts,
        rattlers: r.count(),
        phi_r: r.count() as f64 / p.len().max(1) as f64,
        z_nr: 2.0 * r.backbone_contacts() as f64 / r.backbone_count().max(1) as f64,
        peel_sweeps: r.sweeps(),
        neighbor: timing(tn),
        network: timing(tc),
        peel: timing(tp),
        particles_per_s: p.len() as f64 / total.min_s,
        total,
    })
}

#[derive(Debug, Serialize)]
struct ScalingRow {
    n: usize,
    d_max: f64,
    pairs: usize,
    collections: usize,
    /// Size-aware collections (ratio 2).
    multi: Timing,
    multi_us_per_particle: f64,
    /// One bin grid sized for the largest particle (absent above --single-up-to).
    single: Option<Timing>,
    single_us_per_particle: Option<f64>,
}

fn run_scaling(args: ScalingArgs) -> anyhow::Result<()> {
    match args.dim {
        2 => scaling::<2>(&args),
        3 => scaling::<3>(&args),
        d => anyhow::bail!("--dim {d}: use 2 or 3"),
    }
}

fn scaling<const D: usize>(args: &ScalingArgs) -> anyhow::Result<()> {
    let law = PowerLaw::new(args.beta, args.lambda)?;
    let mut rows = Vec::new();
    let settings = NeighborSettings::default();
    for &n in &args.n {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(n as u64);
        // one particle near λ guaranteed, so every size has the same largest cut-off
        let d = law.sample_guaranteed(n, 1, &mut rng)?;
        let (p, _) = place_dilute::<D, _>(&d, args.phi, &mut rng)?;
        let mut tm = Vec::new();
        let mut pairs = 0;
        let mut collections = 0;
        for _ in 0..args.repeat.max(1) {
            let t = Instant::now();
            let nl = NeighborList::build(&p.cell, &p.positions, &p.diameters, settings)?;
            tm.push(t.elapsed().as_secs_f64());
            pairs = nl.pair_count();
            collections = nl.collections().len();
        }
        let multi = timing(tm);
        let single = if n <= args.single_up_to {
            let one = NeighborSettings {
                skin: settings.skin,
                collection_ratio: 2.0 * args.lambda,
            };
            let mut ts = Vec::new();
            for _ in 0..args.repeat.max(1) {
                let t = Instant::now();
                let nl = NeighborList::build(&p.cell, &p.positions, &p.diameters, one)?;
                ts.push(t.elapsed().as_secs_f64());
                anyhow::ensure!(nl.pair_count() == pairs, "single-grid list differs");
            }
            Some(timing(ts))
        } else {
            None
        };
        let row = ScalingRow {
            n,
            d_max: p.diameters.iter().cloned().fold(0.0, f64::max),
            pairs,
            collections,
            multi_us_per_particle: multi.min_s / n as f64 * 1e6,
            multi,
            single_us_per_particle: single.as_ref().map(|t| t.min_s / n as f64 * 1e6),
            single,
        };
        if !args.json {
            println!(
                "N = {:>8}  D_max = {:>6.1}  pairs {:>9}  {} collections: {:>8.4} s ({:.3} µs/particle){}",
                row.n,
                row.d_max,
                row.pairs,
                row.collections,
                row.multi.min_s,
                row.multi_us_per_particle,
                match (&row.single, row.single_us_per_particle) {
                    (Some(t), Some(u)) => format!(
                        "   single grid: {:.4} s ({u:.3} µs/particle)",
                        t.min_s
                    ),
                    _ => String::new(),
                }
            );
        }
        rows.push(row);
    }
    if args.json {
        crate::app::print_json(&rows)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replication_keeps_every_contact() {
        // contacts per particle are unchanged by periodic replication; the box volume scales
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let law = PowerLaw::new(3.0, 3.0).unwrap();
        let d = law.sample(400, &mut rng);
        let cell = Cell::<3>::new(
            Vector::<3>::zeros(),
            Vector::<3>::repeat(9.0),
            &[1.0, -0.8, 0.6],
        )
        .unwrap();
        let pos = (0..400)
            .map(|_| {
                use rand::Rng;
                cell.to_cartesian(&Vector::<3>::from_fn(|_, _| rng.random::<f64>()))
            })
            .collect();
        let p = Packing::new(cell, pos, d);
        let big = replicate(&p, &[2, 3, 1]).unwrap();
        assert_eq!(big.len(), 2400);
        assert!((big.cell.volume() / p.cell.volume() - 6.0).abs() < 1e-12);
        let small = ContactNetwork::compute(&p, 0.0).unwrap();
        let large = ContactNetwork::compute(&big, 0.0).unwrap();
        assert_eq!(large.contact_count(), 6 * small.contact_count());
        for i in 0..big.len() {
            assert_eq!(large.degree(i), small.degree(i % 400));
        }
        assert!(parse_replicas("2,3", 3).is_err());
        assert_eq!(parse_replicas("2", 2).unwrap(), [2, 2, 1]);
    }
}
