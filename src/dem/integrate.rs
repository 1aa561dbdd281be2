//! Velocity Verlet exactly as LAMMPS `fix nve/sphere` performs it, minus the rotations.
//!
//! Each step is `initial_integrate` (half-kick `v += (Δt/2) f/m`, then drift `x += Δt v`), the
//! force evaluation, and `final_integrate` (half-kick with the new forces). `fix nve/sphere`
//! also integrates the angular velocity with the torques; frictionless contacts exert no torque,
//! so the spins stay at their initial values and play no part in the forces: the engine carries
//! no rotational state at all. `Δt/(2m)` is formed as LAMMPS forms it (`dtf / rmass`).

use rayon::prelude::*;

use crate::cell::Vector;
use crate::dem::force::Particle;

const CHUNK: usize = 2048;

/// `dtf / m` for every particle, with `dtf = Δt/2` (LJ units, `ftm2v = 1`).
pub fn half_kick_factors<const D: usize>(p: &[Particle<D>], dt: f64) -> Vec<f64> {
    let dtf = 0.5 * dt;
    p.iter().map(|q| dtf / q.mass).collect()
}

/// Half-kick and drift. Returns the largest squared non-affine displacement since the last
/// neighbor build, `|x − (A x₀ + b)|²`, where `A x₀ + b` is where the box deformation alone
/// would have carried the position `x₀` held at the build (the rebuild test, fused here).
///
/// With `pending`, the previous step's final half-kick (whose forces are still in `f`) was
/// deferred to this pass: it is applied first, as a separate addition, so the velocities are
/// bit for bit those of two passes, and one stream over the particles is saved.
#[allow(clippy::too_many_arguments)]
pub fn initial<const D: usize>(
    p: &mut [Particle<D>],
    f: &[Vector<D>],
    dtfm: &[f64],
    dt: f64,
    held: &[Vector<D>],
    affine: &(crate::cell::Matrix<D>, Vector<D>),
    parallel: bool,
    pending: bool,
) -> f64 {
    let body = |p: &mut [Particle<D>], f: &[Vector<D>], m: &[f64], h: &[Vector<D>]| {
        if pending {
            kick_drift::<D, true>(p, f, m, h, dt, affine)
        } else {
            kick_drift::<D, false>(p, f, m, h, dt, affine)
        }
    };
    if !parallel {
        return body(p, f, dtfm, held);
    }
    p.par_chunks_mut(CHUNK)
        .zip(f.par_chunks(CHUNK))
        .zip(dtfm.par_chunks(CHUNK))
        .zip(held.par_chunks(CHUNK))
        .map(|(((p, f), m), h)| body(p, f, m, h))
        .reduce(|| 0.0, f64::max)
}

#[inline(always)]
fn kick_drift<const D: usize, const PENDING: bool>(
    p: &mut [Particle<D>],
    f: &[Vector<D>],
    m: &[f64],
    h: &[Vector<D>],
    dt: f64,
    (a, b): &(crate::cell::Matrix<D>, Vector<D>),
) -> f64 {
    let mut worst = 0.0f64;
    for k in 0..p.len() {
        let q = &mut p[k];
        if PENDING {
            for c in 0..D {
                q.v[c] += m[k] * f[k][c];
            }
        }
        for c in 0..D {
            q.v[c] += m[k] * f[k][c];
        }
        for c in 0..D {
            q.x[c] += dt * q.v[c];
        }
        // |x − (A x₀ + b)|², summed in nalgebra's order (A x₀ column by column, then + b)
        // but unrolled over the const dimension
        let mut u2 = 0.0;
        for r in 0..D {
            let mut y = a[(r, 0)] * h[k][0];
            for c in 1..D {
                y += a[(r, c)] * h[k][c];
            }
            let d = q.x[r] - (y + b[r]);
            u2 += d * d;
        }
        if u2 > worst {
            worst = u2;
        }
    }
    worst
}

/// Second half-kick. Returns `Σ m v²` (twice the kinetic energy) after the kick.
/// The sum is formed per block of 2048 particles, then over blocks, in either mode, so serial
/// and parallel runs agree bit for bit.
pub fn final_kick<const D: usize>(
    p: &mut [Particle<D>],
    f: &[Vector<D>],
    dtfm: &[f64],
    parallel: bool,
) -> f64 {
    let body = |p: &mut [Particle<D>], f: &[Vector<D>], m: &[f64]| {
        let mut mv2 = 0.0;
        for k in 0..p.len() {
            let q = &mut p[k];
            for c in 0..D {
                q.v[c] += m[k] * f[k][c];
            }
            mv2 += q.mass * q.v.norm_squared();
        }
        mv2
    };
    if !parallel {
        return p
            .chunks_mut(CHUNK)
            .zip(f.chunks(CHUNK))
            .zip(dtfm.chunks(CHUNK))
            .map(|((p, f), m)| body(p, f, m))
            .sum();
    }
    p.par_chunks_mut(CHUNK)
        .zip(f.par_chunks(CHUNK))
        .zip(dtfm.par_chunks(CHUNK))
        .map(|((p, f), m)| body(p, f, m))
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}
