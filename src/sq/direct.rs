//! The exact structure-factor sum, the reference every faster method is checked against.
//!
//! `ρ(n) = Σ_j b_j e^{−2πi n·s_j}` for an explicit list of integer vectors, in f64. Phases are
//! never evaluated by sin/cos per (particle, vector) term: for a block of particles each axis
//! gets a table `e^{−2πi k s_a}`, `k = 0 … max|n_a|`, built by the complex recurrence
//! `e^{−2πi (k+1) s} = e^{−2πi k s} · e^{−2πi s}`. Round-off in a recurrence grows linearly
//! with `k`, so every [`RESEED`]-th entry is recomputed exactly from `frac(k s)`, which bounds
//! the phase error by a few tens of ulps at any `k`. Vectors are grouped in rows that share
//! all but the last component: the product of the leading axes' phases (times `b_j`) is
//! formed once per row and particle, and each vector of the row then costs one complex
//! multiply-add per particle, in a loop the compiler vectorises. Particles are split evenly
//! over the rayon threads, each accumulating every vector; the partial sums are added at the
//! end. Cost `O(N · #vectors)`: the reference, and the method of choice for a few hundred
//! vectors per shell (with seeded subsampling, see [`super::StructureFactor::max_per_bin`]).

use rayon::prelude::*;
use rustfft::num_complex::Complex64;

use crate::cell::Vector;
use crate::progress::Progress;

/// Particles per block (one phase table per block and axis).
const BLOCK: usize = 256;
/// Table entries between exact recomputations of the phase.
pub const RESEED: usize = 64;
const TAU: f64 = 2.0 * std::f64::consts::PI;

/// `ρ(n) = Σ_j b_j e^{−2πi n·s_j}` for each `n` in `ns` (`b_j = 1` when `b` is `None`).
/// `progress` advances by one per particle.
pub fn rho<const D: usize>(
    s: &[Vector<D>],
    b: Option<&[f64]>,
    ns: &[[i64; D]],
    progress: Option<&dyn Progress>,
) -> Vec<Complex64> {
    if let Some(b) = b {
        assert_eq!(b.len(), s.len());
    }
    if ns.is_empty() {
        return Vec::new();
    }
    // ρ(−n) = ρ(n)*: evaluate every vector with n_last ≥ 0
    let mut order: Vec<(usize, [i64; D], bool)> = ns
        .iter()
        .enumerate()
        .map(|(i, n)| {
            if n[D - 1] < 0 {
                (i, std::array::from_fn(|a| -n[a]), true)
            } else {
                (i, *n, false)
            }
        })
        .collect();
    order.sort_by_key(|x| x.1);
    let sorted: Vec<[i64; D]> = order.iter().map(|o| o.1).collect();
    let mut rows: Vec<(usize, usize)> = Vec::new();
    let mut start = 0;
    for i in 1..=sorted.len() {
        if i == sorted.len() || sorted[i][..D - 1] != sorted[start][..D - 1] {
            rows.push((start, i));
            start = i;
        }
    }
    let kmax: [usize; D] =
        std::array::from_fn(|a| sorted.iter().map(|n| n[a].unsigned_abs()).max().unwrap() as usize);

    let nblocks = s.len().div_ceil(BLOCK);
    let parts = rayon::current_num_threads().clamp(1, nblocks.max(1));
    let per = nblocks.div_ceil(parts.max(1)).max(1);
    let partials: Vec<Vec<Complex64>> = (0..parts)
        .into_par_iter()
        .map(|p| {
            let mut acc = vec![Complex64::default(); sorted.len()];
            let mut tab = Tables::<D>::new(&kmax);
            let blocks = (p * per)..((p + 1) * per).min(nblocks);
            for blk in blocks {
                let lo = blk * BLOCK;
                let hi = (lo + BLOCK).min(s.len());
                tab.fill(&s[lo..hi], b.map(|b| &b[lo..hi]));
                tab.accumulate(&sorted, &rows, &mut acc);
                if let Some(pb) = progress {
                    pb.inc((hi - lo) as u64);
                }
            }
            acc
        })
        .collect();
    let mut total = vec![Complex64::default(); sorted.len()];
    for part in partials {
        for (t, v) in total.iter_mut().zip(part) {
            *t += v;
        }
    }
    let mut out = vec![Complex64::default(); ns.len()];
    for (k, (i, _, flip)) in order.into_iter().enumerate() {
        out[i] = if flip { total[k].conj() } else { total[k] };
    }
    out
}

/// Phase tables of one block: `re[a][k·BLOCK + j] + i·im[a][k·BLOCK + j] = e^{−2πi k s_ja}`.
struct Tables<const D: usize> {
    kmax: [usize; D],
    re: Vec<Vec<f64>>,
    im: Vec<Vec<f64>>,
    weight: [f64; BLOCK],
    pre_re: [f64; BLOCK],
    pre_im: [f64; BLOCK],
}

impl<const D: usize> Tables<D> {
    fn new(kmax: &[usize; D]) -> Self {
        Tables {
            kmax: *kmax,
            re: (0..D).map(|a| vec![0.0; (kmax[a] + 1) * BLOCK]).collect(),
            im: (0..D).map(|a| vec![0.0; (kmax[a] + 1) * BLOCK]).collect(),
            weight: [0.0; BLOCK],
            pre_re: [0.0; BLOCK],
            pre_im: [0.0; BLOCK],
        }
    }

    fn fill(&mut self, s: &[Vector<D>], b: Option<&[f64]>) {
        let n = s.len();
        for j in 0..BLOCK {
            // padding particles carry zero weight
            self.weight[j] = if j < n { b.map_or(1.0, |b| b[j]) } else { 0.0 };
        }
        for a in 0..D {
            let (re, im) = (&mut self.re[a], &mut self.im[a]);
            let sa: [f64; BLOCK] = std::array::from_fn(|j| if j < n { s[j][a] } else { 0.0 });
            re[..BLOCK].fill(1.0);
            im[..BLOCK].fill(0.0);
            if self.kmax[a] == 0 {
                continue;
            }
            let mut c1 = [0.0f64; BLOCK];
            let mut s1 = [0.0f64; BLOCK];
            for j in 0..BLOCK {
                let (sn, cs) = (TAU * sa[j]).sin_cos();
                c1[j] = cs;
                s1[j] = -sn;
            }
            re[BLOCK..2 * BLOCK].copy_from_slice(&c1);
            im[BLOCK..2 * BLOCK].copy_from_slice(&s1);
            for k in 2..=self.kmax[a] {
                let (head, tail) = re.split_at_mut(k * BLOCK);
                let (ihead, itail) = im.split_at_mut(k * BLOCK);
                let (pr, pi) = (&head[(k - 1) * BLOCK..], &ihead[(k - 1) * BLOCK..]);
                let (dr, di) = (&mut tail[..BLOCK], &mut itail[..BLOCK]);
                if k % RESEED == 0 {
                    for j in 0..BLOCK {
                        let ph = (k as f64 * sa[j]).fract();
                        let (sn, cs) = (TAU * ph).sin_cos();
                        dr[j] = cs;
                        di[j] = -sn;
                    }
                } else {
                    for j in 0..BLOCK {
                        dr[j] = pr[j] * c1[j] - pi[j] * s1[j];
                        di[j] = pr[j] * s1[j] + pi[j] * c1[j];
                    }
                }
            }
        }
    }

    fn accumulate(&mut self, ns: &[[i64; D]], rows: &[(usize, usize)], acc: &mut [Complex64]) {
        let last = D - 1;
        for &(r0, r1) in rows {
            let head = &ns[r0];
            self.pre_re.copy_from_slice(&self.weight);
            self.pre_im.fill(0.0);
            for a in 0..last {
                let k = head[a].unsigned_abs() as usize;
                if k == 0 {
                    continue;
                }
                let sign = if head[a] < 0 { -1.0 } else { 1.0 };
                let tr = &self.re[a][k * BLOCK..(k + 1) * BLOCK];
                let ti = &self.im[a][k * BLOCK..(k + 1) * BLOCK];
                for j in 0..BLOCK {
                    let (xr, xi) = (self.pre_re[j], self.pre_im[j]);
                    let yi = sign * ti[j];
                    self.pre_re[j] = xr * tr[j] - xi * yi;
                    self.pre_im[j] = xr * yi + xi * tr[j];
                }
            }
            for (v, n) in acc[r0..r1].iter_mut().zip(&ns[r0..r1]) {
                let k = n[last] as usize;
                let tr = &self.re[last][k * BLOCK..(k + 1) * BLOCK];
                let ti = &self.im[last][k * BLOCK..(k + 1) * BLOCK];
                let (sr, si) = cdot(&self.pre_re, &self.pre_im, tr, ti);
                v.re += sr;
                v.im += si;
            }
        }
    }
}

/// `Σ_j p_j t_j` for complex `p, t` in split form, with independent lanes so it vectorises.
#[inline(always)]
fn cdot(pr: &[f64; BLOCK], pi: &[f64; BLOCK], tr: &[f64], ti: &[f64]) -> (f64, f64) {
    const L: usize = 8;
    let mut ar = [0.0f64; L];
    let mut ai = [0.0f64; L];
    for (((pr, pi), tr), ti) in pr
        .chunks_exact(L)
        .zip(pi.chunks_exact(L))
        .zip(tr.chunks_exact(L))
        .zip(ti.chunks_exact(L))
    {
        for l in 0..L {
            ar[l] += pr[l] * tr[l] - pi[l] * ti[l];
            ai[l] += pr[l] * ti[l] + pi[l] * tr[l];
        }
    }
    (ar.iter().sum(), ai.iter().sum())
}

/// The same sum with one sin/cos per term and compensated (Neumaier) summation: slow, used
/// only to measure the round-off of [`rho`] (tests and the speed–accuracy chart).
pub fn rho_reference<const D: usize>(
    s: &[Vector<D>],
    b: Option<&[f64]>,
    ns: &[[i64; D]],
) -> Vec<Complex64> {
    ns.par_iter()
        .map(|n| {
            let (mut sr, mut cr, mut si, mut ci) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            for (j, p) in s.iter().enumerate() {
                // reduce the phase exactly enough: n·s mod 1 in f64
                let mut ph = 0.0;
                for a in 0..D {
                    ph += (n[a] as f64 * p[a]).fract();
                }
                let (sn, cs) = (TAU * ph.fract()).sin_cos();
                let w = b.map_or(1.0, |b| b[j]);
                neumaier(&mut sr, &mut cr, w * cs);
                neumaier(&mut si, &mut ci, -w * sn);
            }
            Complex64::new(sr + cr, si + ci)
        })
        .collect()
}

fn neumaier(sum: &mut f64, comp: &mut f64, x: f64) {
    let t = *sum + x;
    if sum.abs() >= x.abs() {
        *comp += (*sum - t) + x;
    } else {
        *comp += (x - t) + *sum;
    }
    *sum = t;
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};
    use rand::{Rng, SeedableRng};

    #[test]
    fn recurrences_match_the_per_term_reference_to_round_off() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // more than one block, a partial last block, large |n| (many reseeds)
        let s: Vec<Vector3<f64>> = (0..700)
            .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        let b: Vec<f64> = (0..700).map(|_| rng.random_range(0.1..3.0)).collect();
        let mut ns = vec![
            [1i64, 0, 0],
            [0, 0, 1],
            [-3, 5, 0],
            [7, -2, -9],
            [400, -311, 250],
        ];
        for _ in 0..200 {
            ns.push([
                rng.random_range(-300..300),
                rng.random_range(-300..300),
                rng.random_range(-300..300),
            ]);
        }
        let fast = rho(&s, Some(&b), &ns, None);
        let slow = rho_reference(&s, Some(&b), &ns);
        let scale: f64 = b.iter().sum();
        for (i, (f, r)) in fast.iter().zip(&slow).enumerate() {
            assert!((f - r).norm() < 1e-12 * scale, "{:?}: {f} vs {r}", ns[i]);
        }
    }

    #[test]
    fn conjugate_symmetry_and_forward_peak() {
        let s = vec![
            Vector2::new(0.1, 0.7),
            Vector2::new(0.35, 0.2),
            Vector2::new(0.9, 0.5),
        ];
        let ns = vec![[0i64, 0], [2, -3], [-2, 3], [0, -1]];
        let r = rho(&s, None, &ns, None);
        assert!((r[0] - Complex64::new(3.0, 0.0)).norm() < 1e-15);
        assert!((r[1] - r[2].conj()).norm() < 1e-14);
        // one particle: |ρ| = 1 for every n
        let one = rho(&s[..1], None, &ns, None);
        assert!(one.iter().all(|z| (z.norm() - 1.0).abs() < 1e-14));
        // exact value
        let want = Complex64::from_polar(1.0, TAU * 0.7);
        assert!((one[3] - want).norm() < 1e-14);
    }
}
