//! Point sets with known structure factors, for the `sq` tests.
#![allow(dead_code)]

use nalgebra::SVector;
use powerjam::cell::{Cell, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Uniform random reduced coordinates.
pub fn uniform<const D: usize>(n: usize, seed: u64) -> Vec<Vector<D>> {
    let mut r = rng(seed);
    (0..n)
        .map(|_| SVector::<f64, D>::from_fn(|_, _| r.random::<f64>()))
        .collect()
}

/// Clustered reduced coordinates: `clusters` Gaussian blobs of width `width` holding 90 % of
/// the points, the rest uniform.
pub fn clustered<const D: usize>(
    n: usize,
    clusters: usize,
    width: f64,
    seed: u64,
) -> Vec<Vector<D>> {
    let mut r = rng(seed);
    let centres: Vec<Vector<D>> = (0..clusters)
        .map(|_| SVector::<f64, D>::from_fn(|_, _| r.random::<f64>()))
        .collect();
    (0..n)
        .map(|i| {
            if i % 10 == 9 {
                SVector::<f64, D>::from_fn(|_, _| r.random::<f64>())
            } else {
                let c = centres[r.random_range(0..clusters)];
                SVector::<f64, D>::from_fn(|a, _| {
                    let g = gauss(&mut r);
                    (c[a] + width * g).rem_euclid(1.0)
                })
            }
        })
        .collect()
}

pub fn gauss(r: &mut ChaCha8Rng) -> f64 {
    // Box–Muller
    let u1: f64 = 1.0 - r.random::<f64>();
    let u2: f64 = r.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// A cubic cell of side `l`.
pub fn cube<const D: usize>(l: f64) -> Cell<D> {
    Cell::<D>::cube(l).unwrap()
}

/// A strongly sheared cell: tilts beyond half the box (LAMMPS `flip no`).
pub fn sheared<const D: usize>(l: f64) -> Cell<D> {
    if D == 3 {
        Cell::<D>::new(
            SVector::<f64, D>::from_fn(|a, _| -0.3 * a as f64),
            SVector::<f64, D>::from_fn(|a, _| l * [1.0, 0.9, 1.1][a]),
            &[0.7 * l, -0.6 * l, 0.55 * 0.9 * l],
        )
        .unwrap()
    } else {
        Cell::<D>::new(
            SVector::<f64, D>::zeros(),
            SVector::<f64, D>::from_fn(|a, _| l * [1.0, 0.85][a]),
            &[0.8 * l],
        )
        .unwrap()
    }
}
