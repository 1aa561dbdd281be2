//! Point sets of known fractal dimension: the fixtures the fit is calibrated on.
//!
//! - [`CantorDust`]: a random Cantor dust. A cube of side `λ` is cut into `b^D` sub-cubes, `m`
//!   of them are kept at random, and so on for `k` levels; one point lies at a uniform random
//!   place in each of the `m^k` smallest cubes (side `ℓ = λ/b^k`). Every realisation has the
//!   similarity dimension `d_f = ln m / ln b` exactly, and `S(q) ~ q^−d_f` between `2π/λ` and
//!   `2π/ℓ`, with the log-periodic ripples of a hierarchy of period `ln b` that make the power
//!   law only approximate. `T^D` independent dusts tile the periodic cell (`T` per side) so that
//!   below `q ≈ 2π/λ` S(q) rolls over to a plateau, as a packing's does below `2π/λ` (the size
//!   of its largest particles).
//! - [`LevyDust`]: the stops of a Lévy flight, steps of Pareto-distributed length
//!   (`P(l > x) = (x/ℓ)^−α`, `x ≥ ℓ`) in uniformly random directions: a fractal of dimension
//!   `α` (for `α < 2 ≤ D`) between `ℓ` and the flight's extent `ℓ N^{1/α}`. Its S(q) is smooth
//!   (no hierarchy), with corrections of relative order `(qℓ)^{2−α}` near the small-scale end
//!   and `(qλ)^{−α}` near the large one: its ensemble mean is
//!   `1 + 2φ/(1−φ) − 2φ(1−φ^N)/(N(1−φ)²)` with `φ(q)` the mean of `J₀(ql)` (2d) or
//!   `sin(ql)/(ql)` (3d) over the steps, whose log–log slope stays 0.01–0.05 below `α` for `qλ`
//!   from 10 to 100 (the rollover of a finite flight is slow). One flight's S(q) does not self-average: it is set by its few longest
//!   steps, so one flight differs from the next by far more than the noise of its wave
//!   vectors; many flights in one cell (`flights`) average that out, as the many regions of a
//!   packing do.
//!
//! Both are written as packings (every point a particle of diameter `ℓ`), so they go through
//! the same LAMMPS dump, `powerjam sq` and `powerjam fit` path as a jammed packing.

use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::cell::{Cell, Vector};
use crate::error::{Error, Result};
use crate::packing::Packing;

/// A random Cantor dust (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct CantorDust<const D: usize> {
    /// Sub-cubes per side at each level, `b ≥ 2`.
    pub base: usize,
    /// Sub-cubes kept at each level, `1 ≤ m ≤ b^D`.
    pub keep: usize,
    /// Levels `k`.
    pub levels: u32,
    /// Side `ℓ` of the smallest cubes (the smallest "particle").
    pub cell: f64,
    /// Independent dusts per side of the periodic cell.
    pub tiles: usize,
}

impl<const D: usize> CantorDust<D> {
    /// The similarity dimension `ln m / ln b`.
    pub fn dimension(&self) -> f64 {
        (self.keep as f64).ln() / (self.base as f64).ln()
    }

    /// The side of one dust, `λ = ℓ b^k`: the largest length of the structure.
    pub fn lambda(&self) -> f64 {
        self.cell * (self.base as f64).powi(self.levels as i32)
    }

    /// Points in all.
    pub fn len(&self) -> usize {
        self.tiles.pow(D as u32) * self.keep.pow(self.levels)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn validate(&self) -> Result<()> {
        let sub = self.base.checked_pow(D as u32).unwrap_or(usize::MAX);
        if self.base < 2 || self.keep == 0 || self.keep > sub {
            return Err(Error::Param(format!(
                "Cantor dust: need b ≥ 2 and 1 ≤ m ≤ b^{D} = {sub}, got b = {}, m = {}",
                self.base, self.keep
            )));
        }
        if !(self.cell.is_finite() && self.cell > 0.0) || self.tiles == 0 || self.levels == 0 {
            return Err(Error::Param(
                "Cantor dust: need ℓ > 0, at least one level and one tile".into(),
            ));
        }
        if self.len() > 50_000_000 {
            return Err(Error::Param(format!(
                "Cantor dust of {} points is too large; lower m, k or the tiles",
                self.len()
            )));
        }
        Ok(())
    }

    /// One realisation as a packing in a cubic periodic cell of side `T λ`.
    pub fn packing(&self, seed: u64) -> Result<Packing<D>> {
        self.validate()?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (b, sub) = (self.base as u64, self.base.pow(D as u32));
        let side = b.pow(self.levels);
        let mut positions = Vec::with_capacity(self.len());
        let mut cubes: Vec<[u64; D]> = Vec::new();
        let mut next = Vec::new();
        for tile in 0..self.tiles.pow(D as u32) {
            let mut origin = [0u64; D];
            let mut t = tile;
            for o in origin.iter_mut() {
                *o = (t % self.tiles) as u64 * side;
                t /= self.tiles;
            }
            cubes.clear();
            cubes.push(origin);
            // integer corners in units of ℓ: the cube of level j has side b^(k−j)
            for level in 1..=self.levels {
                let child = b.pow(self.levels - level);
                next.clear();
                for c in &cubes {
                    for k in sample(&mut rng, sub, self.keep) {
                        let mut corner = *c;
                        let mut r = k as u64;
                        for v in corner.iter_mut() {
                            *v += (r % b) * child;
                            r /= b;
                        }
                        next.push(corner);
                    }
                }
                std::mem::swap(&mut cubes, &mut next);
            }
            for c in &cubes {
                positions.push(Vector::<D>::from_fn(|a, _| {
                    (c[a] as f64 + rng.random::<f64>()) * self.cell
                }));
            }
        }
        let l = self.tiles as f64 * self.lambda();
        let n = positions.len();
        Ok(Packing::new(Cell::cube(l)?, positions, vec![self.cell; n]))
    }
}

/// The stops of a Lévy flight (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct LevyDust<const D: usize> {
    /// Tail exponent `α` of the step lengths, the dimension of the dust (`0 < α < 2`).
    pub alpha: f64,
    /// Stops (points).
    pub points: usize,
    /// Shortest step `ℓ`.
    pub step: f64,
    /// Side of the periodic cell; make it several times the extent `ℓ N^{1/α}`.
    pub box_side: f64,
    /// Independent flights of `points` stops each, started at random places: many of them,
    /// filling the cell, average out the variation from flight to flight that the few longest
    /// steps cause.
    pub flights: usize,
}

impl<const D: usize> LevyDust<D> {
    /// The dimension, `α`.
    pub fn dimension(&self) -> f64 {
        self.alpha
    }

    /// One flight's extent `ℓ N^{1/α}`: the largest length of the structure.
    pub fn lambda(&self) -> f64 {
        self.step * (self.points as f64).powf(1.0 / self.alpha)
    }

    /// The longest step: steps are cut at half the cell, beyond which they would wrap.
    fn longest_step(&self) -> f64 {
        0.5 * self.box_side
    }

    /// `1 − φ(q)`, `φ` the mean of `e^{iq·l}` over the steps: `J₀(ql)` averaged over the step
    /// lengths in 2d, `sin(ql)/(ql)` in 3d. Computed in `t = ln(l/ℓ)`, where the Pareto law
    /// is `α e^{−αt}` up to the cut (which holds the rest of the law), by Simpson's rule on a
    /// grid that resolves the oscillation of the longest steps.
    fn one_minus_phi(&self, q: f64) -> f64 {
        let (a, l0, cut) = (self.alpha, self.step, self.longest_step());
        let t_max = (cut / l0).ln().max(0.0);
        let per = std::f64::consts::TAU / (q * cut);
        let n = (((t_max / per.min(0.5)) * 16.0).ceil() as usize).max(64) & !1;
        let h = t_max / n as f64;
        let f = |t: f64| a * (-a * t).exp() * one_minus_kernel::<D>(q * l0 * t.exp());
        let mut sum = f(0.0) + f(t_max);
        for k in 1..n {
            sum += if k % 2 == 1 { 4.0 } else { 2.0 } * f(k as f64 * h);
        }
        sum * h / 3.0 + (-a * t_max).exp() * one_minus_kernel::<D>(q * cut)
    }

    /// The ensemble mean of S(q) of the cell: that of one flight of `N` stops,
    /// `1 + 2φ/(1−φ) − 2φ(1−φᴺ)/(N(1−φ)²)` (stops `k` steps apart contribute `φᵏ`), the
    /// cross terms of independent flights averaging to zero at every `q ≠ 0` of the cell.
    pub fn mean_structure_factor(&self, q: f64) -> f64 {
        let om = self.one_minus_phi(q);
        let phi = 1.0 - om;
        let n = self.points as f64;
        let one_minus_phi_n = -(n * (-om).ln_1p()).exp_m1();
        1.0 + 2.0 * phi / om - 2.0 * phi * one_minus_phi_n / (n * om * om)
    }

    /// One realisation as a packing (points of diameter `ℓ`) in a cubic periodic cell.
    pub fn packing(&self, seed: u64) -> Result<Packing<D>> {
        if !(self.alpha > 0.0 && self.alpha < 2.0 && self.alpha < D as f64) {
            return Err(Error::Param(format!(
                "Lévy dust: need 0 < α < min(2, {D}), got {}",
                self.alpha
            )));
        }
        if !(self.step > 0.0 && self.box_side > self.step) || self.points == 0 || self.flights == 0
        {
            return Err(Error::Param(
                "Lévy dust: need ℓ > 0, a box larger than ℓ and at least one point".into(),
            ));
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let cell = Cell::<D>::cube(self.box_side)?;
        let mut positions = Vec::with_capacity(self.points * self.flights);
        let mut r = Vector::<D>::zeros();
        for k in 0..self.points * self.flights {
            if k % self.points == 0 {
                r = Vector::<D>::from_fn(|_, _| rng.random::<f64>() * self.box_side);
            }
            positions.push(cell.wrap(&r).0);
            let u: f64 = 1.0 - rng.random::<f64>();
            // steps longer than half the box would wrap onto themselves
            let len = (self.step * u.powf(-1.0 / self.alpha)).min(self.longest_step());
            let dir = loop {
                let v = Vector::<D>::from_fn(|_, _| StandardNormal.sample(&mut rng));
                let n = v.norm();
                if n > 1e-12 {
                    break v / n;
                }
            };
            r += dir * len;
        }
        let n = positions.len();
        Ok(Packing::new(cell, positions, vec![self.step; n]))
    }
}

/// `1 − ⟨e^{i x n̂·ê}⟩` over the directions `n̂` of D dimensions: `1 − J₀(x)` in 2d (the
/// trapezoid rule over the circle, exact to rounding once its nodes outnumber the oscillations
/// of the integrand), `1 − sin(x)/x` in 3d; written as `2 sin²(·/2)` and a series so that small
/// `x` loses no digits.
fn one_minus_kernel<const D: usize>(x: f64) -> f64 {
    if D == 2 {
        let m = (x + 12.0 * x.cbrt() + 16.0).ceil() as usize;
        let s: f64 = (0..m)
            .map(|k| {
                let c = (std::f64::consts::TAU * k as f64 / m as f64).cos();
                2.0 * (0.5 * x * c).sin().powi(2)
            })
            .sum();
        s / m as f64
    } else if x < 1e-2 {
        x * x / 6.0 * (1.0 - x * x / 20.0)
    } else {
        1.0 - x.sin() / x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cantor_dust_has_m_to_the_k_points_one_per_kept_cube() {
        let d = CantorDust::<2> {
            base: 4,
            keep: 6,
            levels: 3,
            cell: 0.5,
            tiles: 2,
        };
        assert!((d.dimension() - 6f64.ln() / 4f64.ln()).abs() < 1e-15);
        assert_eq!(d.lambda(), 32.0);
        let p = d.packing(1).unwrap();
        assert_eq!(p.len(), 4 * 216);
        assert!((p.cell.lengths()[0] - 64.0).abs() < 1e-12);
        // at every level each occupied cube holds exactly m occupied children: count the
        // occupied cubes of side ℓ b^j, for j = 0..k
        for j in 0..=3u32 {
            let side = 0.5 * 4f64.powi(j as i32);
            let mut cubes: Vec<(i64, i64)> = p
                .positions
                .iter()
                .map(|r| ((r[0] / side).floor() as i64, (r[1] / side).floor() as i64))
                .collect();
            cubes.sort_unstable();
            cubes.dedup();
            assert_eq!(cubes.len(), 4 * 6usize.pow(3 - j), "level side {side}");
        }
        // seeded: the same seed gives the same dust, another seed another one
        assert_eq!(d.packing(1).unwrap().positions, p.positions);
        assert_ne!(d.packing(2).unwrap().positions, p.positions);
        let bad = CantorDust::<3> {
            keep: 28,
            base: 3,
            ..Default::default()
        };
        assert!(bad.packing(0).is_err());
    }

    impl<const D: usize> Default for CantorDust<D> {
        fn default() -> Self {
            CantorDust {
                base: 3,
                keep: 9,
                levels: 2,
                cell: 1.0,
                tiles: 1,
            }
        }
    }

    #[test]
    fn levy_steps_have_the_pareto_tail() {
        let d = LevyDust::<3> {
            alpha: 1.2,
            points: 20_000,
            step: 0.01,
            box_side: 1e6,
            flights: 1,
        };
        let p = d.packing(4).unwrap();
        assert_eq!(p.len(), 20_000);
        // fraction of steps longer than 10 ℓ: 10^−α
        let long = p
            .positions
            .windows(2)
            .filter(|w| (w[1] - w[0]).norm() > 0.1)
            .count() as f64
            / 19_999.0;
        assert!((long - 10f64.powf(-1.2)).abs() < 0.005, "{long}");
        assert!(LevyDust::<2> {
            alpha: 2.0,
            ..d.clone().into2()
        }
        .packing(0)
        .is_err());
    }

    #[test]
    fn direction_averages_are_bessel_and_sinc() {
        // J₀(1), J₀(10), J₀(100)
        for (x, j0) in [
            (1.0, 0.765_197_686_557_966_6),
            (10.0, -0.245_935_764_451_348_3),
            (100.0, 0.019_985_850_304_223_12),
        ] {
            assert!((one_minus_kernel::<2>(x) - (1.0 - j0)).abs() < 1e-13, "{x}");
        }
        assert!((one_minus_kernel::<3>(2.0) - (1.0 - 2f64.sin() / 2.0)).abs() < 1e-15);
        assert!((one_minus_kernel::<3>(1e-3) - (1e-6 / 6.0 - 1e-12 / 120.0)).abs() < 1e-20);
        let x: f64 = 1e-4;
        let series = x * x / 4.0 - x.powi(4) / 64.0;
        assert!((one_minus_kernel::<2>(x) / series - 1.0).abs() < 1e-12);
    }

    #[test]
    fn levy_mean_structure_factor_is_the_flights_average() {
        // 400 flights of 500 stops in 2d: the binned S(q) of the cell against the exact mean,
        // bin by bin within 4 of its standard errors; the finite-N term is 20 % at the smallest q
        let d = LevyDust::<2> {
            alpha: 1.2,
            points: 500,
            step: 0.5,
            box_side: 150.0,
            flights: 400,
        };
        let p = d.packing(5).unwrap();
        let sq = crate::sq::StructureFactor {
            q_max: 1.0,
            ..Default::default()
        }
        .compute(&p, &crate::sq::Weights::Unit)
        .unwrap();
        let mut checked = 0;
        for b in sq.bins.iter().filter(|b| b.q > 0.08 && b.count >= 20) {
            let want = d.mean_structure_factor(b.q);
            let err = b.s_err.unwrap();
            assert!(
                (b.s - want).abs() < 4.0 * err,
                "q {}: {} ± {err} against {want}",
                b.q,
                b.s
            );
            checked += 1;
        }
        assert!(checked >= 7, "{checked} bins");
        // the plateau N below the rollover and the power law above
        let tail = d.mean_structure_factor(1e-5);
        assert!((tail / 500.0 - 1.0).abs() < 1e-3, "S(0) = {tail}");
        let r = d.mean_structure_factor(0.4) / d.mean_structure_factor(0.8);
        assert!((r.log2() - 1.2).abs() < 0.1, "slope {}", r.log2());
    }

    impl LevyDust<3> {
        fn into2(self) -> LevyDust<2> {
            LevyDust {
                alpha: self.alpha,
                points: self.points,
                step: self.step,
                box_side: self.box_side,
                flights: self.flights,
            }
        }
    }
}
