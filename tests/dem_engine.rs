//! Physics and robustness of the native engine: Newton's third law and the virial against an
//! independent brute-force evaluation, energy conservation and its Δt² scaling, the stability
//! edges (Δt, τ), blow-up detection, bitwise checkpoints and thread determinism.

#[path = "common/dem.rs"]
mod dem_common;

use dem_common::*;
use powerjam::cell::Vector;
use powerjam::dem::minimize::{MinimizeObserver, MinimizeParams, Minimizer, Quiet as MinQuiet};
use powerjam::dem::{checkpoint, BarostatKind, Engine, EngineOptions, Observer};
use powerjam::packing::Packing;
use powerjam::protocol::{stable_tau, JamParams};
use powerjam::Error;

fn fixed() -> EngineOptions {
    EngineOptions {
        barostat: BarostatKind::None,
        ..Default::default()
    }
}

/// Brute-force forces and virial of the paper's law (minimum image, all pairs).
fn brute<const D: usize>(p: &Packing<D>, prm: &JamParams) -> (Vec<Vector<D>>, [f64; 6]) {
    let n = p.len();
    let v = p.velocities.clone().unwrap();
    let m: Vec<f64> = (0..n)
        .map(|i| powerjam::dem::lammps_mass(p.diameters[i], 1.0))
        .collect();
    let mut f = vec![Vector::<D>::zeros(); n];
    let mut w = [0.0; 6];
    for i in 0..n {
        for j in i + 1..n {
            let r = p.cell.minimum_image(&(p.positions[i] - p.positions[j]));
            let d = r.norm();
            let sum = 0.5 * (p.diameters[i] + p.diameters[j]);
            if d < sum {
                let nrm = r / d;
                let meff = m[i] * m[j] / (m[i] + m[j]);
                let vn = (v[i] - v[j]).dot(&nrm);
                let fij = nrm * (prm.kn * (sum - d) - meff * prm.gamma_n * vn);
                f[i] += fij;
                f[j] -= fij;
                let idx: &[(usize, usize, usize)] = if D == 3 {
                    &[
                        (0, 0, 0),
                        (1, 1, 1),
                        (2, 2, 2),
                        (3, 0, 1),
                        (4, 0, 2),
                        (5, 1, 2),
                    ]
                } else {
                    &[(0, 0, 0), (1, 1, 1), (3, 0, 1)]
                };
                for &(k, a, b) in idx {
                    w[k] += r[a] * fij[b];
                }
            }
        }
    }
    (f, w)
}

fn forces_match_brute_force<const D: usize>(seed: u64) {
    let pk = squeezed::<D>(seed, 250, 6.0, if D == 3 { 0.72 } else { 0.88 }, 0.1);
    let prm = JamParams::paper(D, 1e-4);
    let e = Engine::new(&pk, &prm, &fixed()).unwrap();
    let (f, w) = brute(&pk, &prm);
    let ours = e.forces();
    let scale = f.iter().map(|x| x.norm()).fold(0.0, f64::max);
    assert!(scale > 1e-3, "the test packing must be overlapping");
    let mut total = Vector::<D>::zeros();
    for i in 0..pk.len() {
        assert!((ours[i] - f[i]).norm() < 1e-12 * scale, "particle {i}");
        total += ours[i];
    }
    assert!(
        total.norm() < 1e-12 * scale,
        "Σf = {total:?}: Newton's third law"
    );
    let wv = e.virial();
    let ws = w.iter().map(|x| x.abs()).fold(0.0, f64::max);
    for k in 0..6 {
        assert!(
            (wv[k] - w[k]).abs() < 1e-12 * ws,
            "virial {k}: {} vs {}",
            wv[k],
            w[k]
        );
    }
}

#[test]
fn forces_and_virial_match_brute_force_3d() {
    forces_match_brute_force::<3>(21);
}

#[test]
fn forces_and_virial_match_brute_force_2d() {
    forces_match_brute_force::<2>(22);
}

/// Kinetic plus elastic energy of an engine's state.
fn energy<const D: usize>(e: &Engine<D>, prm: &JamParams) -> f64 {
    let pk = e.packing().unwrap();
    let v = pk.velocities.as_ref().unwrap();
    let mut en = 0.0;
    for i in 0..pk.len() {
        en += 0.5 * powerjam::dem::lammps_mass(pk.diameters[i], 1.0) * v[i].norm_squared();
        for j in i + 1..pk.len() {
            let d = pk
                .cell
                .minimum_image(&(pk.positions[i] - pk.positions[j]))
                .norm();
            let ov = 0.5 * (pk.diameters[i] + pk.diameters[j]) - d;
            if ov > 0.0 {
                en += 0.5 * prm.kn * ov * ov;
            }
        }
    }
    en
}

#[test]
fn energy_is_conserved_and_converges_with_dt_without_damping() {
    let pk = squeezed::<2>(23, 200, 4.0, 0.86, 0.2);
    let mut spread = Vec::new();
    for dt in [0.04, 0.02] {
        let mut prm = JamParams::paper(2, 1e-4);
        prm.gamma_n = 0.0;
        prm.dt = dt;
        prm.tau = stable_tau(2, prm.pressure, dt, 1.0);
        let mut e = Engine::new(&pk, &prm, &fixed()).unwrap();
        let e0 = energy(&e, &prm);
        let mut worst = 0.0f64;
        let steps = (20.0 / dt) as u64;
        for _ in 0..10 {
            e.advance(steps / 10).unwrap();
            worst = worst.max((energy(&e, &prm) - e0).abs() / e0);
        }
        spread.push(worst);
    }
    assert!(spread[1] < 1e-3, "energy drift {spread:?}");
    // Verlet is second order for smooth forces; a Hookean contact switches on within a step,
    // which adds a first-order part, so halving Δt shrinks the error between 2× and 4×
    let ratio = spread[0] / spread[1];
    assert!(
        ratio > 1.8 && ratio < 6.0,
        "halving Δt shrinks the error {ratio}×"
    );
}

#[test]
fn damping_only_removes_energy() {
    let pk = squeezed::<3>(24, 200, 4.0, 0.70, 0.2);
    let prm = JamParams::paper(3, 1e-4);
    let mut e = Engine::new(&pk, &prm, &fixed()).unwrap();
    let mut last = energy(&e, &prm);
    for _ in 0..10 {
        e.advance(50).unwrap();
        let now = energy(&e, &prm);
        assert!(now < last, "energy rose from {last} to {now}");
        last = now;
    }
}

#[test]
fn time_step_just_above_the_limit_is_refused_and_just_below_runs() {
    let pk = squeezed::<3>(25, 200, 4.0, 0.70, 0.0);
    let mut prm = JamParams::paper(3, 1e-4);
    let probe = Engine::new(&pk, &prm, &fixed()).unwrap();
    let safe = probe.time_step_limit().safe;
    prm.dt = safe * 1.01;
    prm.tau = stable_tau(3, prm.pressure, prm.dt, 1.0);
    let err = Engine::new(&pk, &prm, &fixed())
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("--dt") && err.contains("critical"), "{err}");
    assert!(
        err.contains(&format!("{:.6}", safe)),
        "the message names the limit: {err}"
    );
    prm.dt = safe * 0.99;
    prm.tau = stable_tau(3, prm.pressure, prm.dt, 1.0);
    let mut e = Engine::new(&pk, &prm, &fixed()).unwrap();
    e.advance(3000).unwrap();
    let ke = e.ke_per_particle();
    assert!(
        ke.is_finite() && ke < 1e-3,
        "stable just below the limit: KE/N = {ke}"
    );
}

struct Quiet;
impl<const D: usize> Observer<D> for Quiet {}

#[test]
fn an_unstable_time_step_is_detected_during_the_run() {
    let pk = squeezed::<3>(26, 200, 4.0, 0.70, 0.0);
    let mut prm = JamParams::paper(3, 1e-4);
    let probe = Engine::new(&pk, &prm, &fixed()).unwrap();
    prm.dt = 1.3 * probe.time_step_limit().critical;
    prm.tau = stable_tau(3, prm.pressure, prm.dt, 1.0);
    prm.max_steps = 100_000;
    let opts = EngineOptions {
        unsafe_params: true,
        ..fixed()
    };
    let mut e = Engine::new(&pk, &prm, &opts).unwrap();
    match e.run(&mut Quiet) {
        Err(Error::Unstable(m)) => assert!(m.contains("blew up"), "{m}"),
        other => panic!("expected a blow-up, got {other:?}"),
    }
    assert!(e.step() < 5000, "detected late, at step {}", e.step());
}

#[test]
fn a_too_small_tau_oscillates_and_is_reported() {
    // fast compression to jamming, where the too-small τ makes the controller overshoot
    let pk = dilute::<2>(27, 300, 2.5, 4.0, 0.3);
    let mut prm = JamParams::paper(2, 1e-2);
    prm.rate_max = 1e-2;
    prm.tau = stable_tau(2, prm.pressure, prm.dt, 1.0) / 50.0;
    prm.max_steps = 30_000;
    let e = prm.validate().unwrap_err().to_string();
    assert!(e.contains("--tau"), "validate refuses: {e}");
    for kind in [BarostatKind::DeformVariable, BarostatKind::DeformPressure] {
        let opts = EngineOptions {
            barostat: kind,
            unsafe_params: true,
            ..Default::default()
        };
        let mut eng = Engine::new(&pk, &prm, &opts).unwrap();
        match eng.run(&mut Quiet) {
            Err(Error::Unstable(m)) => {
                assert!(m.contains("oscillates") && m.contains("--tau"), "{m}")
            }
            other => panic!(
                "{}: expected the oscillation to be reported, got {other:?}",
                kind.name()
            ),
        }
        // the same packing with the stable τ settles without oscillating
        let mut ok = prm.clone();
        ok.tau = stable_tau(2, prm.pressure, prm.dt, 1.0);
        ok.max_steps = 20_000;
        let mut eng = Engine::new(&pk, &ok, &opts).unwrap();
        eng.run(&mut Quiet).unwrap();
    }
}

struct SaveAt {
    step: u64,
    path: std::path::PathBuf,
}
impl<const D: usize> Observer<D> for SaveAt {
    fn checkpoint(&mut self, e: &Engine<D>) -> powerjam::Result<()> {
        if e.step() == self.step {
            checkpoint::save(e, serde_json::json!({"k": 1}), &self.path)?;
        }
        Ok(())
    }
}

fn same_state<const D: usize>(a: &Packing<D>, b: &Packing<D>) {
    assert_eq!(a.cell, b.cell);
    for i in 0..a.len() {
        for k in 0..D {
            assert_eq!(
                a.positions[i][k].to_bits(),
                b.positions[i][k].to_bits(),
                "x {i}"
            );
            let (va, vb) = (
                a.velocities.as_ref().unwrap(),
                b.velocities.as_ref().unwrap(),
            );
            assert_eq!(va[i][k].to_bits(), vb[i][k].to_bits(), "v {i}");
        }
    }
    assert_eq!(a.images, b.images);
}

#[test]
fn a_checkpoint_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.bin");
    let pk = dilute::<3>(28, 300, 3.0, 4.0, 0.3);
    let mut prm = JamParams::paper(3, 1e-4);
    prm.max_steps = 3000;
    prm.thermo_every = 500;
    for threads in [1, 2] {
        let opts = EngineOptions {
            threads,
            sort_every: 3,
            ..Default::default()
        };
        let mut whole = Engine::new(&pk, &prm, &opts).unwrap();
        let mut obs = SaveAt {
            step: 1700,
            path: path.clone(),
        };
        whole.run(&mut obs).unwrap();
        let (mut resumed, meta) = checkpoint::load::<3>(&path, None).unwrap();
        assert_eq!(meta["k"], 1);
        assert_eq!(resumed.step(), 1700);
        resumed.run(&mut Quiet).unwrap();
        same_state(&whole.packing().unwrap(), &resumed.packing().unwrap());
        assert_eq!(whole.thermo_rows(), resumed.thermo_rows());
    }
    // a damaged checkpoint is refused, not half-read
    let mut bytes = std::fs::read(&path).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 1;
    std::fs::write(&path, &bytes).unwrap();
    let e = checkpoint::load::<3>(&path, None)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("checksum"), "{e}");
    std::fs::write(&path, &bytes[..k]).unwrap();
    assert!(checkpoint::load::<3>(&path, None).is_err());
    // the engine's state is saved whole: the dimension is in the header and is checked
    let e = Engine::new(&pk, &prm, &EngineOptions::default()).unwrap();
    checkpoint::save(&e, serde_json::Value::Null, &path).unwrap();
    assert_eq!(checkpoint::dimension(&path).unwrap(), 3);
    assert!(!checkpoint::is_minimizer(&path));
    let e = checkpoint::load::<2>(&path, None)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("3d, expected 2d"), "{e}");
    let e = checkpoint::load_minimizer(&path).err().unwrap().to_string();
    assert!(e.contains("engine"), "{e}");
}

struct SaveMinAt {
    iteration: u64,
    path: std::path::PathBuf,
}
impl<const D: usize> MinimizeObserver<D> for SaveMinAt {
    fn checkpoint(&mut self, m: &Minimizer<D>) -> powerjam::Result<()> {
        if m.iterations() == self.iteration {
            checkpoint::save_minimizer(m, serde_json::json!({"k": 2}), &self.path)?;
        }
        Ok(())
    }
}

/// The minimiser's checkpoint goes through the same format as the engine's, and a resumed
/// minimisation ends where the uninterrupted one does, bit for bit; neither kind loads as the
/// other.
#[test]
fn a_minimizer_checkpoint_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.bin");
    let pk = dilute::<2>(31, 120, 2.5, 3.0, 0.4);
    let mut prm = MinimizeParams::new(1e-3);
    prm.thermo_every = 20;
    let mut whole = Minimizer::new(&pk, &prm, 1).unwrap();
    let mut obs = SaveMinAt {
        iteration: 60,
        path: path.clone(),
    };
    whole.run(&mut obs).unwrap();
    assert!(
        whole.iterations() > 60,
        "the run must outlast the checkpoint"
    );
    assert!(checkpoint::is_minimizer(&path));
    assert_eq!(checkpoint::dimension(&path).unwrap(), 2);
    let (dim, state, meta) = checkpoint::load_minimizer(&path).unwrap();
    assert_eq!((dim, meta["k"].as_u64()), (2, Some(2)));
    assert_eq!(state.iterations(), 60);
    let mut resumed = Minimizer::<2>::from_state(state, 1).unwrap();
    resumed.run(&mut MinQuiet).unwrap();
    same_state(&whole.packing().unwrap(), &resumed.packing().unwrap());
    assert_eq!(whole.thermo_rows(), resumed.thermo_rows());
    let e = checkpoint::load::<2>(&path, None)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("minimiser"), "{e}");
}

#[test]
fn runs_are_deterministic_per_thread_count_and_close_across_counts() {
    let pk = squeezed::<3>(29, 400, 5.0, 0.68, 0.05);
    let prm = JamParams::paper(3, 1e-4);
    let run = |threads| {
        let opts = EngineOptions {
            threads,
            barostat: BarostatKind::DeformVariable,
            ..Default::default()
        };
        let mut e = Engine::new(&pk, &prm, &opts).unwrap();
        e.advance(1500).unwrap();
        e.packing().unwrap()
    };
    let (a, b, c) = (run(2), run(2), run(1));
    same_state(&a, &b);
    let worst = (0..a.len())
        .map(|i| {
            a.cell
                .minimum_image(&(a.positions[i] - c.positions[i]))
                .norm()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "1 vs 2 threads differ by {worst}");
}
