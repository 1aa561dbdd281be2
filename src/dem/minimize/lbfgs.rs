//! Limited-memory BFGS (Nocedal 1980) with a diagonal preconditioner, on flat `f64` vectors.
//!
//! The two-loop recursion applies the inverse-Hessian estimate built from the last `m` steps
//! `s_k = z_{k+1} − z_k` and gradient changes `y_k = g_{k+1} − g_k` to the gradient, starting
//! from `γ P` where `P` is the caller's diagonal preconditioner and `γ = (s·y)/(y·P y)` of the
//! newest pair scales it to the curvature actually seen. The recursion makes the estimate satisfy
//! the secant condition `H y_k = s_k` for the newest pair exactly (the unit test checks it).
//!
//! At the paper's sizes a variable vector holds millions of entries, and the recursion is a
//! dozen passes over memory for each force evaluation: the passes are fused (each axpy carries the
//! next dot product), and the correction pairs reuse their buffers once the memory is full, so an
//! iteration allocates nothing. Sums are taken over fixed blocks in order, so results do not
//! depend on the thread count's scheduling.

use std::collections::VecDeque;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Block size of the deterministic reductions.
const BLOCK: usize = 4096;

/// One correction pair.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Pair {
    s: Vec<f64>,
    y: Vec<f64>,
    /// `1 / (s·y)`.
    rho: f64,
}

/// The history of an L-BFGS run.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Lbfgs {
    memory: usize,
    pairs: VecDeque<Pair>,
    /// Buffers of dropped pairs, reused by the next ones (not part of the state).
    #[serde(skip)]
    spare: Vec<Pair>,
    #[serde(skip)]
    alpha: Vec<f64>,
}

/// A deterministic dot product (fixed blocks, summed in order).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    block_sum(
        a.par_chunks(BLOCK)
            .zip(b.par_chunks(BLOCK))
            .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>()),
    )
}

/// `y ← y + a x`, returning `y_new · w` (one pass over the three vectors).
fn axpy_dot(y: &mut [f64], a: f64, x: &[f64], w: &[f64]) -> f64 {
    block_sum(
        y.par_chunks_mut(BLOCK)
            .zip(x.par_chunks(BLOCK))
            .zip(w.par_chunks(BLOCK))
            .map(|((y, x), w)| {
                let mut s = 0.0;
                for ((p, q), r) in y.iter_mut().zip(x).zip(w) {
                    *p += a * q;
                    s += *p * r;
                }
                s
            }),
    )
}

/// `z ← z0 + a d`, in one pass (the values of copying `z0` and adding `a d`).
pub fn step_from(z: &mut [f64], z0: &[f64], a: f64, d: &[f64]) {
    z.par_chunks_mut(BLOCK)
        .zip(z0.par_chunks(BLOCK))
        .zip(d.par_chunks(BLOCK))
        .for_each(|((z, z0), d)| {
            for ((p, q), r) in z.iter_mut().zip(z0).zip(d) {
                *p = q + a * r;
            }
        });
}

fn block_sum(blocks: impl IndexedParallelIterator<Item = f64>) -> f64 {
    let mut parts = Vec::new();
    blocks.collect_into_vec(&mut parts);
    parts.iter().sum()
}

/// The initial inverse-Hessian estimate `H₀` (symmetric positive definite).
pub trait Preconditioner: Sync {
    /// `v ← H₀ v`.
    fn apply(&self, v: &mut [f64]);
    /// `v · H₀ v`.
    fn quad(&self, v: &[f64]) -> f64;
}

/// A diagonal `H₀`.
pub struct Diagonal<'a>(pub &'a [f64]);

impl Preconditioner for Diagonal<'_> {
    fn apply(&self, v: &mut [f64]) {
        v.par_iter_mut()
            .zip(self.0.par_iter())
            .for_each(|(x, p)| *x *= p);
    }
    fn quad(&self, v: &[f64]) -> f64 {
        block_sum(
            v.par_chunks(BLOCK)
                .zip(self.0.par_chunks(BLOCK))
                .map(|(y, q)| y.iter().zip(q).map(|(a, b)| a * a * b).sum::<f64>()),
        )
    }
}

impl Lbfgs {
    /// An empty history that keeps `memory` pairs.
    pub fn new(memory: usize) -> Self {
        Lbfgs {
            memory,
            ..Default::default()
        }
    }

    /// Pairs held.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True before the first accepted pair (the direction is preconditioned steepest descent).
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// An empty history with this one's memory.
    pub fn emptied(&self) -> Self {
        Lbfgs::new(self.memory)
    }

    /// Drops the history (after a restart of the variables or a failed line search).
    pub fn clear(&mut self) {
        while let Some(p) = self.pairs.pop_back() {
            self.spare.push(p);
        }
    }

    /// Writes the search direction `−H g` into `d`.
    pub fn direction(&mut self, g: &[f64], precond: &dyn Preconditioner, d: &mut Vec<f64>) {
        d.clear();
        d.extend_from_slice(g);
        let m = self.pairs.len();
        self.alpha.clear();
        self.alpha.resize(m, 0.0);
        // first loop, newest to oldest; each axpy also forms the next pair's s·q
        if m > 0 {
            let mut sq = dot(&self.pairs[m - 1].s, d);
            for i in (0..m).rev() {
                let a = self.pairs[i].rho * sq;
                self.alpha[i] = a;
                let w = if i > 0 {
                    &self.pairs[i - 1].s
                } else {
                    &self.pairs[i].s
                };
                sq = axpy_dot(d, -a, &self.pairs[i].y, w);
            }
        }
        // the preconditioner, scaled to the newest pair's curvature
        let gamma = match self.pairs.back() {
            Some(p) => (1.0 / p.rho) / precond.quad(&p.y),
            None => 1.0,
        };
        precond.apply(d);
        d.par_iter_mut().for_each(|v| *v *= gamma);
        // second loop, oldest to newest
        if m > 0 {
            let mut yr = dot(&self.pairs[0].y, d);
            for i in 0..m {
                let b = self.pairs[i].rho * yr;
                let w = if i + 1 < m {
                    &self.pairs[i + 1].y
                } else {
                    &self.pairs[i].y
                };
                yr = axpy_dot(d, self.alpha[i] - b, &self.pairs[i].s, w);
            }
        }
        d.par_iter_mut().for_each(|v| *v = -*v);
    }

    /// Records the step from `z0` to `z1` with gradients `g0`, `g1`, when its curvature is
    /// positive (a pair of negative curvature would make the estimate indefinite). Returns
    /// whether the pair was kept.
    pub fn update(&mut self, z0: &[f64], z1: &[f64], g0: &[f64], g1: &[f64]) -> bool {
        let n = z0.len();
        let mut p = self.spare.pop().unwrap_or_else(|| Pair {
            s: Vec::new(),
            y: Vec::new(),
            rho: 0.0,
        });
        p.s.resize(n, 0.0);
        p.y.resize(n, 0.0);
        let (ss, yy, sy) = {
            let parts: Vec<(f64, f64, f64)> =
                p.s.par_chunks_mut(BLOCK)
                    .zip(p.y.par_chunks_mut(BLOCK))
                    .enumerate()
                    .map(|(b, (s, y))| {
                        let o = b * BLOCK;
                        let mut acc = (0.0, 0.0, 0.0);
                        for k in 0..s.len() {
                            s[k] = z1[o + k] - z0[o + k];
                            y[k] = g1[o + k] - g0[o + k];
                            acc.0 += s[k] * s[k];
                            acc.1 += y[k] * y[k];
                            acc.2 += s[k] * y[k];
                        }
                        acc
                    })
                    .collect();
            parts
                .iter()
                .fold((0.0, 0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2))
        };
        if !(sy > 0.0 && sy > 1e-12 * (ss * yy).sqrt()) {
            self.spare.push(p);
            return false;
        }
        p.rho = 1.0 / sy;
        if self.pairs.len() == self.memory {
            if let Some(old) = self.pairs.pop_front() {
                self.spare.push(old);
            }
        }
        self.pairs.push_back(p);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric positive definite matrix with a spread of curvatures.
    fn matrix(n: usize) -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if i == j {
                            1.0 + 10.0 * i as f64
                        } else {
                            0.3 / (1.0 + (i as f64 - j as f64).abs())
                        }
                    })
                    .collect()
            })
            .collect()
    }

    fn apply(a: &[Vec<f64>], x: &[f64]) -> Vec<f64> {
        a.iter()
            .map(|r| r.iter().zip(x).map(|(p, q)| p * q).sum())
            .collect()
    }

    /// Steps on a quadratic: the newest pair's secant condition `H y = s` holds exactly, for
    /// every memory length and a non-trivial preconditioner.
    #[test]
    fn secant_condition_holds() {
        let n = 9000; // spans several reduction blocks
        let k = 12;
        let a: Vec<Vec<f64>> = matrix(k);
        // a block-diagonal operator: the small matrix repeated along the vector
        let op = |x: &[f64]| -> Vec<f64> {
            x.chunks(k)
                .flat_map(|c| {
                    let mut v = c.to_vec();
                    v.resize(k, 0.0);
                    let r = apply(&a, &v);
                    r[..c.len()].to_vec()
                })
                .collect()
        };
        let pre: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + (i % k) as f64)).collect();
        for memory in [1, 3, 7] {
            let mut h = Lbfgs::new(memory);
            let mut z: Vec<f64> = (0..n)
                .map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0)
                .collect();
            let mut g = op(&z);
            let mut d = Vec::new();
            for it in 0..10 {
                h.direction(&g, &Diagonal(&pre), &mut d);
                assert!(dot(&d, &g) < 0.0, "not a descent direction at {it}");
                // exact line search on the quadratic
                let ad = op(&d);
                let t = -dot(&g, &d) / dot(&d, &ad);
                let z1: Vec<f64> = z.iter().zip(&d).map(|(p, q)| p + t * q).collect();
                let g1 = op(&z1);
                assert!(h.update(&z, &z1, &g, &g1));
                assert_eq!(h.len(), memory.min(it + 1));
                // H y must give s: apply the recursion to −y
                let y: Vec<f64> = g1.iter().zip(&g).map(|(p, q)| p - q).collect();
                let mut hy = Vec::new();
                h.direction(&y, &Diagonal(&pre), &mut hy);
                for i in (0..n).step_by(97) {
                    let s = z1[i] - z[i];
                    assert!(
                        (-hy[i] - s).abs() <= 1e-9 * (1.0 + s.abs()),
                        "memory {memory}, step {it}, entry {i}: H y = {} against s = {s}",
                        -hy[i]
                    );
                }
                z = z1;
                g = g1;
            }
        }
    }

    /// A pair of negative curvature is refused and the history is unchanged.
    #[test]
    fn negative_curvature_is_refused() {
        let mut h = Lbfgs::new(4);
        assert!(!h.update(&[0.0, 0.0], &[1.0, 0.0], &[0.0, 0.0], &[-1.0, 0.0]));
        assert!(h.is_empty());
        assert!(h.update(&[0.0, 0.0], &[1.0, 0.0], &[0.0, 0.0], &[2.0, 0.0]));
        // with one pair and a unit preconditioner, the direction of g = y is −s
        let mut d = Vec::new();
        h.direction(&[2.0, 0.0], &Diagonal(&[1.0, 1.0]), &mut d);
        assert!((d[0] + 1.0).abs() < 1e-15 && d[1].abs() < 1e-15);
    }
}
