//! The native engine against LAMMPS on the same data files: forces and pressure at step 0 and
//! 1000-step trajectories with a fixed box and the deform-variable barostat against Debian's
//! LAMMPS (29Sep2021), and with the deform-pressure barostat against LAMMPS ≥ 2024.

#[path = "common/dem.rs"]
mod dem_common;

use dem_common::*;
use powerjam::cell::Vector;
use powerjam::dem::barostat::TiltCap;
use powerjam::dem::{BarostatKind, Engine, EngineOptions};
use powerjam::packing::Packing;
use powerjam::protocol::JamParams;

fn params(dim: usize) -> JamParams {
    let mut p = JamParams::paper(dim, 1e-4);
    p.halt_every = 100;
    p
}

/// Runs LAMMPS on `packing` and returns its frames and thermo rows.
fn lammps<const D: usize>(
    packing: &Packing<D>,
    params: &JamParams,
    baro: BarostatKind,
    steps: u64,
    every: u64,
) -> (Vec<Frame>, Vec<Vec<f64>>) {
    let dir = tempfile::tempdir().unwrap();
    write_input(dir.path(), packing);
    let dmin = packing
        .diameters
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let dmax = packing.diameters.iter().cloned().fold(0.0, f64::max);
    let deck = powerjam::validate::trajectory_deck(D, params, dmin, dmax, baro, steps, every);
    let lmp = if baro == BarostatKind::DeformPressure {
        lmp2024()
    } else {
        lmp2021()
    };
    let out = lmp.run(&deck, dir.path(), &[], 1).unwrap();
    let frames = read_frames(&dir.path().join("out.dump"));
    (frames, out.thermo[0].rows.clone())
}

/// Largest force error relative to the particle's largest contact-force scale.
fn force_error<const D: usize>(ours: &[Vector<D>], frame: &Frame, ids: &[u64]) -> f64 {
    let fx = frame.col("fx");
    let scale = ours.iter().map(|f| f.norm()).fold(0.0, f64::max);
    let mut worst = 0.0f64;
    for (i, f) in ours.iter().enumerate() {
        let row = &frame.atoms[&ids[i]];
        let d = (0..D)
            .map(|a| (f[a] - row[fx + a]).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(d / scale);
    }
    worst
}

fn step0<const D: usize>(seed: u64, n: usize, lambda: f64, phi: f64) {
    let pk = squeezed::<D>(seed, n, lambda, phi, 0.05);
    let prm = params(D);
    let opts = EngineOptions {
        barostat: BarostatKind::None,
        ..Default::default()
    };
    let e = Engine::new(&pk, &prm, &opts).unwrap();
    let (frames, thermo) = lammps(&pk, &prm, BarostatKind::None, 0, 1);
    let ferr = force_error(&e.forces(), &frames[0], &pk.ids);
    let p = e.pressure();
    let lp = &thermo[0];
    let pscale = p.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let perr = (0..6)
        .map(|k| (p[k] - lp[1 + k]).abs() / pscale)
        .fold(0.0, f64::max);
    eprintln!(
        "{D}d λ={lambda} N={}: force error {ferr:.3e}, pressure error {perr:.3e}",
        pk.len()
    );
    assert!(
        ferr < 1e-12,
        "forces differ by {ferr:e} of the largest force"
    );
    assert!(
        perr < 1e-12,
        "pressure differs by {perr:e}: ours {p:?} lammps {lp:?}"
    );
}

#[test]
fn step0_forces_and_pressure_3d() {
    step0::<3>(1, 300, 6.0, 0.75);
}

#[test]
fn step0_forces_and_pressure_2d() {
    step0::<2>(2, 400, 8.0, 0.9);
}

/// Runs both engines `steps` steps and returns (position error / D_min, box error, pressure
/// error relative to the largest component) at the end.
fn trajectory<const D: usize>(
    pk: &Packing<D>,
    prm: &JamParams,
    kind: BarostatKind,
    steps: u64,
) -> (f64, f64, f64) {
    let opts = EngineOptions {
        barostat: kind,
        // the reference is the 2025.7.22 wheel, which caps tilt velocities at max/rate
        tilt_cap: TiltCap::Wheel2025,
        ..Default::default()
    };
    let mut e = Engine::new(pk, prm, &opts).unwrap();
    e.advance(steps).unwrap();
    let (frames, thermo) = lammps(pk, prm, kind, steps, steps);
    let last = frames.last().unwrap();
    assert_eq!(last.step, steps);
    let ours = e.packing().unwrap();
    let cell = &ours.cell;
    let x = last.col("x");
    let mut perr = 0.0f64;
    for i in 0..ours.len() {
        let row = &last.atoms[&ours.ids[i]];
        let theirs = Vector::<D>::from_fn(|a, _| row[x + a]);
        perr = perr.max(cell.minimum_image(&(ours.positions[i] - theirs)).norm());
    }
    let t = thermo.last().unwrap();
    assert_eq!(t[0] as u64, steps);
    let d = e.domain();
    let mut ours_box = vec![];
    let mut their_box = vec![];
    for a in 0..D {
        ours_box.push(d.prd(a));
        their_box.push(t[7 + a]);
    }
    let tilt_cols: &[(usize, usize)] = if D == 3 {
        &[(0, 10), (1, 11), (2, 12)]
    } else {
        &[(0, 10)]
    };
    for &(k, c) in tilt_cols {
        ours_box.push(d.tilt[k]);
        their_box.push(t[c]);
    }
    let berr = ours_box
        .iter()
        .zip(&their_box)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let p = e.pressure();
    let pscale = p.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let prerr = (0..6)
        .map(|k| (p[k] - t[1 + k]).abs() / pscale)
        .fold(0.0, f64::max);
    (perr, berr, prerr)
}

fn trajectories<const D: usize>(seed: u64, n: usize, lambda: f64, phi: f64) {
    let prm = params(D);
    let pk = squeezed::<D>(seed, n, lambda, phi, 0.05);
    for kind in [
        BarostatKind::None,
        BarostatKind::DeformVariable,
        BarostatKind::DeformPressure,
    ] {
        let (pe, be, pr) = trajectory(&pk, &prm, kind, 1000);
        eprintln!(
            "{D}d λ={lambda} N={} {}: 1000 steps, position error {pe:.3e}, box error {be:.3e}, \
             pressure error {pr:.3e}",
            pk.len(),
            kind.name()
        );
        assert!(pe < 1e-8, "{}: positions differ by {pe:e}", kind.name());
        assert!(be < 1e-8, "{}: box differs by {be:e}", kind.name());
        assert!(pr < 1e-8, "{}: pressure differs by {pr:e}", kind.name());
    }
}

#[test]
fn thousand_steps_3d() {
    trajectories::<3>(3, 250, 5.0, 0.70);
}

#[test]
fn thousand_steps_2d() {
    trajectories::<2>(4, 300, 10.0, 0.86);
}
