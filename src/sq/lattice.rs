//! The q-lattice of a periodic triclinic cell.
//!
//! A periodic cell with matrix `H` (columns `L_a` are the cell vectors) admits exactly the
//! wave vectors `q = 2π H⁻ᵀ n`, `n ∈ ℤᵈ`, and then `q · r = 2π n · s` with `s = H⁻¹ r` the
//! reduced coordinates (the paper's appendix). Two facts shape this module:
//!
//! * **Bounds per axis come from the real-space cell vectors.** Since `Hᵀ q = 2π n`, each
//!   component is `n_a = L_a · q / 2π`, so a vector with `|q| ≤ q_max` has
//!   `|n_a| ≤ q_max |L_a| / 2π`. Bounding `|n_a|` by `q_max / |q_a|` (the length of the a-th
//!   reciprocal vector), as freud does, is only right for orthogonal cells: in a sheared cell
//!   `|L_a| |q_a| / 2π > 1` and that box misses part of the sphere.
//! * **The sphere is enumerated exactly.** `B = 2π H⁻ᵀ` is lower triangular for LAMMPS's
//!   upper-triangular `H`, so `q_a` depends on `n_0 … n_a` only. Choosing `n_0, n_1, …` in turn,
//!   each range follows from what is left of `q_max² − Σ_{b<a} q_b²` — no bounding box is
//!   scanned and the innermost axis gives contiguous rows.
//!
//! `S(q) = S(−q)` for real weights, so each pair `±n` is counted once: the half space keeps
//! the `n` whose last non-zero component (scanning from the last axis) is positive, which is
//! what a real-to-complex FFT along the last axis delivers. `n = 0` (the forward peak `S = N`)
//! is never included.

use crate::cell::{Cell, Matrix, Vector};
use crate::error::{Error, Result};

const TAU: f64 = 2.0 * std::f64::consts::PI;

/// True when `n` is the representative of the pair `±n` that is kept: its last non-zero
/// component is positive. False for `n = 0`.
pub fn in_half_space<const D: usize>(n: &[i64; D]) -> bool {
    for a in (0..D).rev() {
        if n[a] != 0 {
            return n[a] > 0;
        }
    }
    false
}

/// Lengths `|L_a|` of the cell vectors (columns of `H`).
pub fn cell_vector_lengths<const D: usize>(cell: &Cell<D>) -> [f64; D] {
    let h = cell.h();
    std::array::from_fn(|a| h.column(a).norm())
}

/// The wave vectors of a cell with `q_min ≤ |q| ≤ q_max`, one of each pair `±n`.
#[derive(Clone, Debug)]
pub struct QLattice<const D: usize> {
    recip: Matrix<D>,
    lengths: [f64; D],
    q_min: f64,
    q_max: f64,
}

impl<const D: usize> QLattice<D> {
    /// The lattice of `cell` restricted to `q_min ≤ |q| ≤ q_max`.
    pub fn new(cell: &Cell<D>, q_min: f64, q_max: f64) -> Result<Self> {
        if !(q_max.is_finite() && q_max > 0.0) {
            return Err(Error::Param(format!(
                "--qmax {q_max}: the largest wavenumber must be a positive finite number"
            )));
        }
        if !(q_min.is_finite() && q_min >= 0.0 && q_min < q_max) {
            return Err(Error::Param(format!(
                "--qmin {q_min}: the smallest wavenumber must be finite, ≥ 0 and below --qmax {q_max}"
            )));
        }
        Ok(QLattice {
            recip: cell.reciprocal(),
            lengths: cell_vector_lengths(cell),
            q_min,
            q_max,
        })
    }

    /// The same lattice with another lower bound (unchecked: `q_min < q_max` is the caller's).
    pub fn with_q_min(&self, q_min: f64) -> Self {
        QLattice {
            q_min,
            ..self.clone()
        }
    }

    /// `B = 2π H⁻ᵀ`: `q = B n`.
    pub fn reciprocal(&self) -> &Matrix<D> {
        &self.recip
    }
    /// `|L_a|`, the lengths of the cell vectors.
    pub fn cell_vector_lengths(&self) -> [f64; D] {
        self.lengths
    }
    pub fn q_min(&self) -> f64 {
        self.q_min
    }
    pub fn q_max(&self) -> f64 {
        self.q_max
    }

    /// The wave vector of `n`.
    pub fn q_vector(&self, n: &[i64; D]) -> Vector<D> {
        let nv = Vector::<D>::from_fn(|a, _| n[a] as f64);
        self.recip * nv
    }
    /// `|q|` of `n`.
    pub fn q(&self, n: &[i64; D]) -> f64 {
        self.q_vector(n).norm()
    }

    /// The largest `|n_a|` of any vector with `|q| ≤ q`: `⌊q |L_a| / 2π⌋`.
    pub fn axis_bound(&self, q: f64) -> [i64; D] {
        std::array::from_fn(|a| (q * self.lengths[a] / TAU * (1.0 + 1e-12)).floor() as i64)
    }

    /// No non-zero wave vector is shorter than `2π / max_a |L_a|` (some `|n_a| ≥ 1`).
    pub fn q_floor(&self) -> f64 {
        TAU / self.lengths.iter().cloned().fold(0.0, f64::max)
    }

    /// Expected number of half-space vectors with `|q| ≤ q` (sphere volume over the volume
    /// of a reciprocal cell, halved).
    pub fn count_estimate(&self, q: f64) -> f64 {
        let det: f64 = (0..D).map(|a| self.recip[(a, a)]).product::<f64>().abs();
        let ball = match D {
            2 => std::f64::consts::PI * q * q,
            _ => 4.0 / 3.0 * std::f64::consts::PI * q.powi(3),
        };
        0.5 * ball / det
    }

    /// Calls `f(n, |q|)` for every half-space vector with `q_min ≤ |q| ≤ q_max`, in
    /// lexicographic order of `n` (so consecutive calls along the last axis form rows).
    pub fn for_each(&self, mut f: impl FnMut(&[i64; D], f64)) {
        let mut n = [0i64; D];
        let mut q = [0.0f64; D];
        self.recurse(0, &mut n, &mut q, 0.0, &mut f);
    }

    fn recurse(
        &self,
        a: usize,
        n: &mut [i64; D],
        q: &mut [f64; D],
        partial: f64,
        f: &mut impl FnMut(&[i64; D], f64),
    ) {
        let qmax2 = self.q_max * self.q_max;
        if a == D {
            let q2 = partial;
            if q2 > qmax2 * (1.0 + 1e-12) || !in_half_space(n) {
                return;
            }
            let qn = q2.sqrt();
            if qn >= self.q_min * (1.0 - 1e-12) && qn > 0.0 {
                f(n, qn);
            }
            return;
        }
        let rest = qmax2 * (1.0 + 1e-12) - partial;
        if rest < 0.0 {
            return;
        }
        let r = rest.sqrt();
        // q_a = c + B_aa n_a with c from the axes already chosen
        let mut c = 0.0;
        for b in 0..a {
            c += self.recip[(a, b)] * n[b] as f64;
        }
        let baa = self.recip[(a, a)];
        let lo = ((-r - c) / baa).ceil() as i64;
        let hi = ((r - c) / baa).floor() as i64;
        // the half space needs only n_last ≥ 0
        let lo = if a == D - 1 { lo.max(0) } else { lo };
        for v in lo..=hi {
            n[a] = v;
            let qa = c + baa * v as f64;
            q[a] = qa;
            self.recurse(a + 1, n, q, partial + qa * qa, f);
        }
        n[a] = 0;
    }

    /// Every half-space vector with `q_min ≤ |q| ≤ q_max` and its `|q|`.
    pub fn vectors(&self) -> Vec<([i64; D], f64)> {
        let mut out = Vec::new();
        self.for_each(|n, q| out.push((*n, q)));
        out
    }

    /// Number of half-space vectors with `q_min ≤ |q| ≤ q_max`.
    pub fn count(&self) -> u64 {
        let mut k = 0u64;
        self.for_each(|_, _| k += 1);
        k
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};

    fn brute<const D: usize>(lat: &QLattice<D>, box_n: i64) -> Vec<[i64; D]> {
        let mut out = Vec::new();
        let side = (2 * box_n + 1) as usize;
        let total = side.pow(D as u32);
        for k in 0..total {
            let mut m = k;
            let mut n = [0i64; D];
            for a in 0..D {
                n[a] = (m % side) as i64 - box_n;
                m /= side;
            }
            let q = lat.q(&n);
            if in_half_space(&n) && q <= lat.q_max() && q >= lat.q_min() {
                out.push(n);
            }
        }
        out.sort();
        out
    }

    #[test]
    fn half_space_keeps_one_of_each_pair() {
        let mut kept = 0;
        for x in -2i64..=2 {
            for y in -2i64..=2 {
                for z in -2i64..=2 {
                    let n = [x, y, z];
                    let m = [-x, -y, -z];
                    if n == [0, 0, 0] {
                        assert!(!in_half_space(&n));
                        continue;
                    }
                    assert_ne!(in_half_space(&n), in_half_space(&m), "{n:?}");
                    kept += in_half_space(&n) as usize;
                }
            }
        }
        assert_eq!(kept, (125 - 1) / 2);
    }

    #[test]
    fn enumeration_is_the_exact_sphere_in_sheared_cells() {
        // strongly sheared, including a tilt beyond half the box (LAMMPS `flip no`)
        for tilts in [[0.0, 0.0, 0.0], [4.0, -3.0, 2.5], [13.0, 7.0, -9.0]] {
            let cell =
                Cell::<3>::new(Vector3::zeros(), Vector3::new(10.0, 8.0, 6.0), &tilts).unwrap();
            let lat = QLattice::new(&cell, 0.3, 3.1).unwrap();
            let bound = lat.axis_bound(lat.q_max());
            let mut got: Vec<_> = lat.vectors().into_iter().map(|(n, _)| n).collect();
            got.sort();
            let want = brute(&lat, 3 * bound.iter().max().unwrap());
            assert_eq!(got, want, "tilts {tilts:?}");
            // the real-space bound holds for every vector, and is reached
            for a in 0..3 {
                assert!(got.iter().all(|n| n[a].abs() <= bound[a]));
            }
            let est = lat.count_estimate(3.1) - lat.count_estimate(0.3);
            assert!(
                (got.len() as f64 - est).abs() < 0.1 * est,
                "{} vs {est}",
                got.len()
            );
        }
    }

    #[test]
    fn reciprocal_length_bound_would_undersample_a_sheared_cell() {
        // freud bounds |n_a| by q_max / |q_a|; the sphere reaches beyond that box
        let cell = Cell::<2>::new(Vector2::zeros(), Vector2::new(10.0, 10.0), &[8.0]).unwrap();
        let lat = QLattice::new(&cell, 0.0, 4.0).unwrap();
        let b = lat.reciprocal();
        let recip_bound: Vec<i64> = (0..2)
            .map(|a| (4.0 / b.column(a).norm()).floor() as i64)
            .collect();
        let all = lat.vectors();
        let missed = all
            .iter()
            .filter(|(n, _)| (0..2).any(|a| n[a].abs() > recip_bound[a]))
            .count();
        assert!(
            missed > 0,
            "expected vectors outside the reciprocal-length box"
        );
        let real = lat.axis_bound(4.0);
        assert!(all
            .iter()
            .all(|(n, _)| (0..2).all(|a| n[a].abs() <= real[a])));
    }

    #[test]
    fn shortest_vector_respects_floor_and_rows_are_contiguous() {
        let cell = Cell::<2>::new(Vector2::zeros(), Vector2::new(7.0, 5.0), &[3.0]).unwrap();
        let lat = QLattice::new(&cell, 0.0, 2.0).unwrap();
        let v = lat.vectors();
        let qmin = v.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        assert!(qmin >= lat.q_floor() * (1.0 - 1e-12));
        // lexicographic order
        assert!(v.windows(2).all(|w| w[0].0 < w[1].0));
        assert!(v.iter().all(|(n, _)| in_half_space(n)));
    }

    #[test]
    fn bad_ranges_are_refused() {
        let cell = Cell::<3>::cube(5.0).unwrap();
        assert!(QLattice::new(&cell, 0.0, 0.0).is_err());
        assert!(QLattice::new(&cell, 2.0, 1.0).is_err());
        assert!(QLattice::new(&cell, f64::NAN, 1.0).is_err());
        assert!(QLattice::new(&cell, 0.0, f64::INFINITY).is_err());
    }
}
