//! Tests of the minimiser: gradients, cell moves, the halt and its refusals.

use super::*;
use rand::{Rng, SeedableRng};

/// A dense packing (a jittered lattice with overlaps everywhere) in a sheared cell.
fn dense<const D: usize>(per_side: usize, seed: u64) -> Packing<D> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let a = 1.25;
    let l = a * per_side as f64;
    let lo = Vector::<D>::from_fn(|k, _| -0.3 * k as f64);
    let tilts: Vec<f64> = if D == 3 {
        vec![0.4, -0.3, 0.2]
    } else {
        vec![0.5]
    };
    let cell = Cell::new(lo, Vector::<D>::repeat(l), &tilts).unwrap();
    let n = per_side.pow(D as u32);
    let pos = (0..n)
        .map(|i| {
            let s = Vector::<D>::from_fn(|k, _| {
                let c = (i / per_side.pow(k as u32)) % per_side;
                (c as f64 + 0.5 + 0.15 * (rng.random::<f64>() - 0.5)) / per_side as f64
            });
            cell.to_cartesian(&s)
        })
        .collect();
    let diam = (0..n).map(|_| 1.2 + 0.4 * rng.random::<f64>()).collect();
    Packing::new(cell, pos, diam)
}

fn params() -> MinimizeParams {
    let mut p = MinimizeParams::new(1e-2);
    p.overlap_fraction = 1.0;
    p
}

/// The gradient is the derivative of the enthalpy, for particle and cell variables alike.
fn gradient_matches_finite_differences<const D: usize>() {
    let pk = dense::<D>(if D == 3 { 5 } else { 7 }, 3);
    let mut m = Minimizer::<D>::new(&pk, &params(), 1).unwrap();
    // move off the reference so that A ≠ I
    let mut z = m.st.z.clone();
    let nv = z.len();
    for k in 0..Minimizer::<D>::ncell() {
        z[nv - 1 - k] = 0.003 * (k as f64 + 1.0) * if k % 2 == 0 { 1.0 } else { -1.0 };
    }
    m.evaluate(&z, true).unwrap();
    let g = m.g.clone();
    let h = 1e-6;
    let picks: Vec<usize> = (0..D)
        .chain([5 * D + 1, 17 * D])
        .chain(nv - Minimizer::<D>::ncell()..nv)
        .collect();
    for &k in &picks {
        let mut zp = z.clone();
        zp[k] += h;
        m.evaluate(&zp, true).unwrap();
        let hp = m.eval.enthalpy;
        let mut zm = z.clone();
        zm[k] -= h;
        m.evaluate(&zm, true).unwrap();
        let hm = m.eval.enthalpy;
        let fd = (hp - hm) / (2.0 * h);
        assert!(
            (fd - g[k]).abs() <= 1e-6 * (1.0 + g[k].abs()),
            "variable {k}: finite difference {fd} against gradient {}",
            g[k]
        );
    }
}

#[test]
fn gradient_is_exact_2d() {
    gradient_matches_finite_differences::<2>();
}

#[test]
fn gradient_is_exact_3d() {
    gradient_matches_finite_differences::<3>();
}
