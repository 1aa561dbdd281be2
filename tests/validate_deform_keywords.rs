//! `fix deform/pressure` on the LAMMPS ≥ 2024 build (the 2025.7.22 PyPI wheel), measured: every
//! keyword our decks write is honoured in the order they write it, the wheel caps tilt
//! *velocities* at `max/rate` (before LAMMPS pull request #5191), and the native barostat
//! reproduces it in its `wheel2025` mode while its default (`fixed`) caps tilt rates at
//! `max/rate · l`.
//!
//! The state is a 200-sphere packing squeezed into a tilted cell (shear stresses present, the
//! pressure off target), so every controlled component is driven.

#[path = "common/dem.rs"]
mod dem_common;

use powerjam::dem::barostat::TiltCap;
use powerjam::dem::{BarostatKind, Engine, EngineOptions};
use powerjam::lammps::deck::{trajectory_deck, DeckSpec, NeighborStyle};
use powerjam::lammps::runner::Target;
use powerjam::packing::Packing;
use powerjam::protocol::JamParams;

const STEPS: u64 = 500;

/// A 200-sphere packing squeezed affinely into a tilted cell just above jamming: the affine
/// shear leaves shear stresses that keep the tilt controllers busy.
fn sheared() -> Packing<3> {
    dem_common::squeezed::<3>(3, 200, 2.0, 0.66, 0.01)
}

/// First and last thermo rows (step, P[1..6], lx ly lz xy xz yz) of `deck` on the wheel.
fn wheel(p: &Packing<3>, deck: &str) -> (Vec<f64>, Vec<f64>) {
    let lmp = dem_common::lmp2024();
    let dir = tempfile::tempdir().unwrap();
    powerjam::lammps::data::write_data(&dir.path().join("data.in"), p, "keywords").unwrap();
    let out = lmp.run(deck, dir.path(), &[], 1).unwrap();
    let rows = &out.thermo[0].rows;
    (rows[0].clone(), rows.last().unwrap().clone())
}

fn deck(p: &Packing<3>, prm: &JamParams) -> String {
    let dmin = p.diameters.iter().cloned().fold(f64::INFINITY, f64::min);
    let dmax = p.diameters.iter().cloned().fold(0.0, f64::max);
    trajectory_deck(
        3,
        prm,
        dmin,
        dmax,
        BarostatKind::DeformPressure,
        STEPS,
        STEPS,
    )
}

/// The native box (lx ly lz xy xz yz) after STEPS steps.
fn native(p: &Packing<3>, prm: &JamParams, cap: TiltCap) -> Vec<f64> {
    let opts = EngineOptions {
        barostat: BarostatKind::DeformPressure,
        tilt_cap: cap,
        ..Default::default()
    };
    let mut e = Engine::new(p, prm, &opts).unwrap();
    e.advance(STEPS).unwrap();
    let d = e.domain();
    vec![
        d.prd(0),
        d.prd(1),
        d.prd(2),
        d.tilt[0],
        d.tilt[1],
        d.tilt[2],
    ]
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_wheel_honours_our_keywords_and_caps_tilt_velocities() {
    let p = sheared();
    let mut prm = JamParams::paper(3, 1e-4);
    let t = STEPS as f64 * prm.dt;

    // the jamming deck writes the fix with the keywords in the order measured here
    let jam = DeckSpec::for_packing(Target::Lammps2024, prm.clone(), NeighborStyle::Multi, &p)
        .render()
        .unwrap();
    let order = "max/rate ${rmax} normalize/pressure no remap x flip no units box";
    assert!(
        jam.contains(order),
        "the 2024 deck changed its keyword order"
    );
    let traj = deck(&p, &prm);
    assert!(traj.contains("normalize/pressure no remap x flip no units box"));

    // capped run: max/rate 1e-6 everywhere
    prm.rate_max = 1e-6;
    let (first, last) = wheel(&p, &deck(&p, &prm));
    for a in 0..3 {
        let strain = (last[7 + a] / first[7 + a]).ln() / t;
        eprintln!(
            "axis {a}: strain rate {strain:.6e} (max/rate {:e})",
            prm.rate_max
        );
        // max/rate is honoured: the length strain rate sits at the cap, not at gain·(P − p_a)
        assert!(
            (strain.abs() - prm.rate_max).abs() < 1e-3 * prm.rate_max,
            "{strain}"
        );
    }
    let tilt_moves: Vec<f64> = (0..3)
        .map(|k| (last[10 + k] - first[10 + k]).abs())
        .collect();
    let l = first[7];
    eprintln!(
        "tilt moves {tilt_moves:?}; rate·t = {:e}, rate·L·t = {:e}",
        prm.rate_max * t,
        prm.rate_max * l * t
    );
    // the wheel's cap binds on the tilt velocity: no tilt moves more than rate·t …
    assert!(tilt_moves
        .iter()
        .all(|&m| m <= prm.rate_max * t * (1.0 + 1e-9)));
    // … and the controllers ask for more: every step moves each tilt by ±rate·Δt exactly, so
    // each total move is k·rate·Δt with k of the parity of the step count
    for &m in &tilt_moves {
        let k = m / (prm.rate_max * prm.dt);
        assert!(
            (k - k.round()).abs() < 1e-6,
            "tilt move {m} is not a multiple of rate·Δt"
        );
        assert_eq!(k.round() as u64 % 2, STEPS % 2, "{m}");
    }
    // the native barostat in wheel2025 mode is the wheel to round-off
    let ours = native(&p, &prm, TiltCap::Wheel2025);
    let dw = max_diff(&ours, &last[7..13]);
    eprintln!("native wheel2025 vs wheel: box {dw:e}");
    assert!(dw < 1e-10, "{dw}");
    // the intended cap lets tilts move up to rate·l·t: measurably more
    let fixed = native(&p, &prm, TiltCap::Fixed);
    let fixed_moves: Vec<f64> = (0..3)
        .map(|k| (fixed[3 + k] - first[10 + k]).abs())
        .collect();
    eprintln!("native fixed tilt moves {fixed_moves:?}");
    let dfix = max_diff(&fixed, &last[7..13]);
    eprintln!("native fixed vs wheel: box {dfix:e}");
    assert!(dfix > 10.0 * prm.rate_max * prm.dt, "{dfix}");
    assert!(fixed_moves.iter().any(|&m| m > prm.rate_max * t));
    assert!(fixed_moves
        .iter()
        .all(|&m| m <= prm.rate_max * l * 1.01 * t * (1.0 + 1e-9)));
    // max/rate again at twice the value: the lengths follow it
    let mut prm2 = prm.clone();
    prm2.rate_max = 2e-6;
    let (f2, l2) = wheel(&p, &deck(&p, &prm2));
    let strain2 = (l2[7] / f2[7]).ln() / t;
    assert!((strain2.abs() - 2e-6).abs() < 2e-9, "{strain2}");

    // uncapped run: the controller's own rates, where normalize/pressure, remap x and
    // fix_modify press decide the result; agreement with the native engine (virial-only
    // pressure, gain 1/(τ p_a), affine remap) to round-off says all three are honoured
    prm.rate_max = 1.0;
    let d = deck(&p, &prm);
    let (_, base) = wheel(&p, &d);
    let ours = native(&p, &prm, TiltCap::Fixed);
    let agree = max_diff(&ours, &base[7..13]);
    eprintln!("uncapped: native vs wheel box {agree:e}");
    assert!(agree < 1e-10, "{agree}");
    // and each keyword, changed in place, changes the run
    for (from, to) in [
        ("normalize/pressure no", "normalize/pressure yes"),
        ("remap x", "remap none"),
        ("fix_modify 3 press P\n", ""),
    ] {
        assert!(d.contains(from), "{from}");
        let (_, other) = wheel(&p, &d.replace(from, to));
        let dv = max_diff(&other[1..13], &base[1..13]);
        eprintln!("{from:?} -> {to:?}: box/pressure change {dv:e}");
        assert!(dv > 1e-9, "{from} has no effect in this position");
    }
    // both caps agree when no tilt reaches its cap
    let wheel_mode = native(&p, &prm, TiltCap::Wheel2025);
    assert_eq!(wheel_mode, ours);

    // the order the pull request warns about, for the record (not asserted: it is the bug)
    prm.rate_max = 1e-6;
    let r = powerjam::output::fmt_f64(prm.rate_max);
    let moved = deck(&p, &prm).replace(
        &format!("max/rate {r} normalize/pressure no remap x flip no units box"),
        &format!("remap x flip no units box max/rate {r} normalize/pressure no"),
    );
    if moved.contains("units box max/rate") {
        let (f3, l3) = wheel(&p, &moved);
        eprintln!(
            "max/rate after remap/flip/units: strain rate {:.6e}",
            (l3[7] / f3[7]).ln() / t
        );
    }
}
