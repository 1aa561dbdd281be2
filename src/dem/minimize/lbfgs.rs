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
//!
//! **The pairs are stored in single precision.** The direction reads every pair twice per
//! iteration, and at 456,270 disks (`m = 10`, 146 MB of pairs in double precision) those reads
//! from memory were 44 % of an evaluation; in `f32` they take half the time. The recursion
//! itself runs in `f64` on the rounded pairs, and `1/(s·y)` and the curvature test are taken
//! from the rounded values, so the estimate is exactly the BFGS matrix of the stored pairs:
//! positive definite, and satisfying their secant condition. What the rounding changes is which
//! matrix that is, by one part in 10⁷ of each pair (the unit test bounds the direction's change)
//! — far below what a quasi-Newton estimate resolves. Checkpoints store the pairs widened to
//! `f64`, the format of before, so older checkpoints load (rounded) and newer ones round-trip
//! exactly.

use std::collections::VecDeque;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Block size of the deterministic reductions.
const BLOCK: usize = 4096;

/// One correction pair.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Pair {
    #[serde(with = "widened")]
    s: Vec<f32>,
    #[serde(with = "widened")]
    y: Vec<f32>,
    /// `1 / (s·y)` of the stored values.
    rho: f64,
}

/// The pairs' `f32` vectors as sequences of `f64` (checkpoint format 4's layout).
mod widened {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[f32], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&x| x as f64))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f32>, D::Error> {
        let wide = Vec::<f64>::deserialize(d)?;
        Ok(wide.into_iter().map(|x| x as f32).collect())
    }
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

/// Four independent partial sums per block, so that a reduction streams at memory speed
/// instead of waiting on one chain of additions (the lanes are added in a fixed order).
#[derive(Clone, Copy, Default)]
struct Lanes([f64; 4]);

impl Lanes {
    fn total(self) -> f64 {
        (self.0[0] + self.0[1]) + (self.0[2] + self.0[3])
    }
}

/// A deterministic dot product (fixed blocks, summed in order); `a` is a variable vector or a
/// stored pair.
pub fn dot<T: Copy + Into<f64> + Sync>(a: &[T], b: &[f64]) -> f64 {
    block_sum(a.par_chunks(BLOCK).zip(b.par_chunks(BLOCK)).map(|(x, y)| {
        let mut acc = Lanes::default();
        let n = x.len() / 4 * 4;
        for (x, y) in x[..n].chunks_exact(4).zip(y[..n].chunks_exact(4)) {
            for l in 0..4 {
                acc.0[l] += x[l].into() * y[l];
            }
        }
        acc.total()
            + x[n..]
                .iter()
                .zip(&y[n..])
                .map(|(&p, q)| p.into() * q)
                .sum::<f64>()
    }))
}

/// `y ← y + a x`, returning `y_new · w` (one pass over the three vectors; `x` and `w` are
/// stored pairs).
fn axpy_dot(y: &mut [f64], a: f64, x: &[f32], w: &[f32]) -> f64 {
    block_sum(
        y.par_chunks_mut(BLOCK)
            .zip(x.par_chunks(BLOCK))
            .zip(w.par_chunks(BLOCK))
            .map(|((y, x), w)| {
                let mut acc = Lanes::default();
                let n = y.len() / 4 * 4;
                let (yh, yt) = y.split_at_mut(n);
                for ((y, x), w) in yh
                    .chunks_exact_mut(4)
                    .zip(x[..n].chunks_exact(4))
                    .zip(w[..n].chunks_exact(4))
                {
                    for l in 0..4 {
                        y[l] += a * x[l] as f64;
                        acc.0[l] += y[l] * w[l] as f64;
                    }
                }
                let mut s = acc.total();
                for ((p, q), r) in yt.iter_mut().zip(&x[n..]).zip(&w[n..]) {
                    *p += a * *q as f64;
                    s += *p * *r as f64;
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
    /// `v ← c H₀ v`.
    fn apply_scaled(&self, v: &mut [f64], c: f64);
    /// `v · H₀ v` of a stored vector.
    fn quad(&self, v: &[f32]) -> f64;
}

/// A diagonal `H₀`.
pub struct Diagonal<'a>(pub &'a [f64]);

impl Preconditioner for Diagonal<'_> {
    fn apply_scaled(&self, v: &mut [f64], c: f64) {
        v.par_iter_mut()
            .zip(self.0.par_iter())
            .for_each(|(x, p)| *x *= c * p);
    }
    fn quad(&self, v: &[f32]) -> f64 {
        block_sum(
            v.par_chunks(BLOCK)
                .zip(self.0.par_chunks(BLOCK))
                .map(|(y, q)| {
                    y.iter()
                        .zip(q)
                        .map(|(a, b)| {
                            let a = *a as f64;
                            a * a * b
                        })
                        .sum::<f64>()
                }),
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
        precond.apply_scaled(d, gamma);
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
                            s[k] = (z1[o + k] - z0[o + k]) as f32;
                            y[k] = (g1[o + k] - g0[o + k]) as f32;
                            let (a, b) = (s[k] as f64, y[k] as f64);
                            acc.0 += a * a;
                            acc.1 += b * b;
                            acc.2 += a * b;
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

    /// The small matrix repeated along a vector: a block-diagonal operator.
    fn operator(x: &[f64]) -> Vec<f64> {
        let k = 12;
        let a = matrix(k);
        x.chunks(k)
            .flat_map(|c| {
                let mut v = c.to_vec();
                v.resize(k, 0.0);
                let r = apply(&a, &v);
                r[..c.len()].to_vec()
            })
            .collect()
    }

    /// The two-loop recursion in double precision on unrounded pairs `(s, y)`, written out
    /// plainly: the reference for what single-precision storage changes.
    fn two_loop_f64(pairs: &[(Vec<f64>, Vec<f64>)], g: &[f64], pre: &[f64]) -> Vec<f64> {
        let dotp = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let mut q = g.to_vec();
        let m = pairs.len();
        let rho: Vec<f64> = pairs.iter().map(|(s, y)| 1.0 / dotp(s, y)).collect();
        let mut alpha = vec![0.0; m];
        for i in (0..m).rev() {
            alpha[i] = rho[i] * dotp(&pairs[i].0, &q);
            for (q, y) in q.iter_mut().zip(&pairs[i].1) {
                *q -= alpha[i] * y;
            }
        }
        let gamma = match pairs.last() {
            Some((s, y)) => dotp(s, y) / y.iter().zip(pre).map(|(y, w)| y * y * w).sum::<f64>(),
            None => 1.0,
        };
        for (q, w) in q.iter_mut().zip(pre) {
            *q *= gamma * w;
        }
        for i in 0..m {
            let b = rho[i] * dotp(&pairs[i].1, &q);
            for (q, s) in q.iter_mut().zip(&pairs[i].0) {
                *q += (alpha[i] - b) * s;
            }
        }
        q.iter().map(|v| -v).collect()
    }

    /// Steps on a quadratic: the newest stored pair's secant condition `H y = s` holds to
    /// round-off in double precision (the estimate is the BFGS matrix of the stored, rounded
    /// pairs), for every memory length and a non-trivial preconditioner; and the direction
    /// differs from the double-precision recursion on the unrounded pairs by no more than the
    /// rounding of the pairs can explain (3·10⁻⁸ of its size here; the bound is 10⁻⁶).
    #[test]
    fn secant_condition_holds_and_rounding_moves_the_direction_little() {
        let n = 9000; // spans several reduction blocks
        let k = 12;
        let pre: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + (i % k) as f64)).collect();
        for memory in [1, 3, 7] {
            let mut h = Lbfgs::new(memory);
            let mut exact: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
            let mut z: Vec<f64> = (0..n)
                .map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0)
                .collect();
            let mut g = operator(&z);
            let mut d = Vec::new();
            let mut worst = 0.0f64;
            for it in 0..10 {
                h.direction(&g, &Diagonal(&pre), &mut d);
                assert!(dot(&d, &g) < 0.0, "not a descent direction at {it}");
                let reference = two_loop_f64(&exact, &g, &pre);
                let size = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let change = d
                    .iter()
                    .zip(&reference)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                worst = worst.max(change / size);
                // exact line search on the quadratic
                let ad = operator(&d);
                let t = -dot(&g, &d) / dot(&d, &ad);
                let z1: Vec<f64> = z.iter().zip(&d).map(|(p, q)| p + t * q).collect();
                let g1 = operator(&z1);
                assert!(h.update(&z, &z1, &g, &g1));
                assert_eq!(h.len(), memory.min(it + 1));
                let s: Vec<f64> = z1.iter().zip(&z).map(|(p, q)| p - q).collect();
                let y: Vec<f64> = g1.iter().zip(&g).map(|(p, q)| p - q).collect();
                exact.push((s, y));
                if exact.len() > memory {
                    exact.remove(0);
                }
                // H ỹ must give s̃ for the stored pair: apply the recursion to −ỹ
                let newest = h.pairs.back().unwrap().clone();
                let ys: Vec<f64> = newest.y.iter().map(|&v| v as f64).collect();
                let mut hy = Vec::new();
                h.direction(&ys, &Diagonal(&pre), &mut hy);
                for i in (0..n).step_by(97) {
                    let s = newest.s[i] as f64;
                    assert!(
                        (-hy[i] - s).abs() <= 1e-9 * (1.0 + s.abs()),
                        "memory {memory}, step {it}, entry {i}: H y = {} against s = {s}",
                        -hy[i]
                    );
                }
                z = z1;
                g = g1;
            }
            assert!(
                worst < 1e-6,
                "memory {memory}: single-precision pairs move the direction by {worst:.2e} of \
                 its size"
            );
            assert!(worst > 0.0, "memory {memory}: the pairs were not rounded");
        }
    }

    /// A checkpoint stores the pairs widened to `f64` and reads them back to the same bits.
    #[test]
    fn history_round_trips_through_a_checkpoint() {
        let mut h = Lbfgs::new(3);
        let z0 = [0.1, 0.2, 0.3];
        let z1 = [0.1 + 1.0 / 3.0, 0.2, 0.3 - 1e-9];
        assert!(h.update(&z0, &z1, &[0.0; 3], &[0.7, 1e-20, -1.0 / 7.0]));
        let bytes = postcard::to_stdvec(&h).unwrap();
        let back: Lbfgs = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(back.pairs[0].s, h.pairs[0].s);
        assert_eq!(back.pairs[0].y, h.pairs[0].y);
        assert_eq!(back.pairs[0].rho, h.pairs[0].rho);
        // the layout is that of f64 pairs: 3 + 3 widened values of 8 bytes
        assert!(bytes.len() >= 48);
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
