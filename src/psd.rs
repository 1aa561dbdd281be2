//! The truncated power-law particle size distribution of the paper.
//!
//! Diameters follow `p(D) = (β − 1) D^−β / (1 − λ^{1−β})` on `σ ≤ D ≤ λσ` with `σ = 1`
//! (for `β = 1` the normalisation is `1 / (D ln λ)`). Sampling inverts the CDF,
//! `D = [1 − u (1 − λ^{1−β})]^{1/(1−β)}`.
//!
//! The paper sizes each system by its large particles: at least `n_big` diameters above
//! `0.95 λ` (10 in 3d, 50 in 2d). With `P_big = P(D > 0.95λ)` the particle count is
//! `N = ⌈m · n_big / P_big⌉`, `m ≥ 1` being a representativity multiplier. A sample of that size
//! is only *expected* to hold `m · n_big` large particles, so [`PowerLaw::sample_guaranteed`]
//! draws the number of large particles from its binomial law conditioned on `≥ n_big` and then
//! fills each stratum by inverse CDF: the result is distributed exactly as an i.i.d. sample
//! conditioned on the guarantee.

use rand::seq::SliceRandom;
use rand::Rng;
use rand_distr::{Binomial, Distribution};
use serde::Serialize;

use crate::error::{Error, Result};

/// Fraction of `λ` above which a particle counts as "large" for the particle-count rule.
pub const BIG_FRACTION: f64 = 0.95;

/// The paper's minimum number of large particles: 10 in 3d, 50 in 2d.
pub fn default_n_big(dim: usize) -> usize {
    if dim == 2 {
        50
    } else {
        10
    }
}

/// `k_d`: volume of a d-sphere of unit diameter (π/4 in 2d, π/6 in 3d).
pub fn unit_diameter_volume(dim: usize) -> f64 {
    match dim {
        2 => std::f64::consts::PI / 4.0,
        3 => std::f64::consts::PI / 6.0,
        _ => panic!("dimension {dim} not supported"),
    }
}

/// Truncated power law `∝ D^−β` on `[1, λ]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PowerLaw {
    pub beta: f64,
    pub lambda: f64,
}

/// `|β − 1|` below which the logarithmic form is used.
const LOG_FORM_EPS: f64 = 1e-9;

impl PowerLaw {
    /// Checks the parameters: `β` finite, `λ ≥ 1` finite.
    pub fn new(beta: f64, lambda: f64) -> Result<Self> {
        if !beta.is_finite() {
            return Err(Error::Param(format!(
                "--beta {beta} is not a finite number; the paper uses 2.1 ≤ β ≤ 3.8"
            )));
        }
        if !(lambda.is_finite() && lambda >= 1.0) {
            return Err(Error::Param(format!(
                "--lambda {lambda}: the size ratio λ = D_max/D_min must be a finite number ≥ 1 \
                 (σ = 1 is the smallest diameter)"
            )));
        }
        Ok(PowerLaw { beta, lambda })
    }

    fn is_log_form(&self) -> bool {
        (self.beta - 1.0).abs() < LOG_FORM_EPS
    }

    fn is_monodisperse(&self) -> bool {
        self.lambda == 1.0
    }

    /// `∫₁^x D^−β dD`.
    fn primitive(&self, x: f64) -> f64 {
        if self.is_log_form() {
            x.ln()
        } else {
            (1.0 - x.powf(1.0 - self.beta)) / (self.beta - 1.0)
        }
    }

    /// Probability density at `d` (zero outside `[1, λ]`).
    pub fn pdf(&self, d: f64) -> f64 {
        if !(1.0..=self.lambda).contains(&d) {
            return 0.0;
        }
        if self.is_monodisperse() {
            return f64::INFINITY;
        }
        d.powf(-self.beta) / self.primitive(self.lambda)
    }

    /// Cumulative probability `P(D ≤ d)`.
    pub fn cdf(&self, d: f64) -> f64 {
        if d < 1.0 {
            return 0.0;
        }
        if d >= self.lambda {
            return 1.0;
        }
        self.primitive(d) / self.primitive(self.lambda)
    }

    /// Inverse CDF: the diameter with `P(D ≤ d) = u`, `u ∈ [0, 1]`.
    pub fn quantile(&self, u: f64) -> f64 {
        if self.is_monodisperse() {
            return 1.0;
        }
        let d = if self.is_log_form() {
            (u * self.lambda.ln()).exp()
        } else {
            let a = 1.0 - self.beta;
            (1.0 - u * (1.0 - self.lambda.powf(a))).powf(1.0 / a)
        };
        d.clamp(1.0, self.lambda)
    }

    /// Raw moment `⟨D^k⟩`.
    pub fn moment(&self, k: f64) -> f64 {
        if self.is_monodisperse() {
            return 1.0;
        }
        let e = k + 1.0 - self.beta;
        let num = if e.abs() < LOG_FORM_EPS {
            self.lambda.ln()
        } else {
            (self.lambda.powf(e) - 1.0) / e
        };
        num / self.primitive(self.lambda)
    }

    /// Mean particle volume (area in 2d) `⟨v⟩ = k_d ⟨D^d⟩`.
    pub fn mean_volume(&self, dim: usize) -> f64 {
        unit_diameter_volume(dim) * self.moment(dim as f64)
    }

    /// `P_big = P(D > 0.95 λ)`.
    pub fn p_big(&self) -> f64 {
        1.0 - self.cdf(BIG_FRACTION * self.lambda)
    }

    /// The paper's particle count `N = ⌈m · n_big / P_big⌉`.
    pub fn particle_count(&self, n_big: usize, multiplier: f64) -> Result<usize> {
        if !(multiplier.is_finite() && multiplier >= 1.0) {
            return Err(Error::Param(format!(
                "--multiplier {multiplier}: the representativity multiplier m must be ≥ 1"
            )));
        }
        if n_big == 0 {
            return Err(Error::Param(
                "--n-big 0: at least one large particle is needed".into(),
            ));
        }
        let n = (multiplier * n_big as f64 / self.p_big()).ceil();
        if !(n.is_finite() && n < 1e10) {
            return Err(Error::Param(format!(
                "β = {}, λ = {} with n_big = {n_big} needs N = {n:.3e} particles; lower n_big or λ",
                self.beta, self.lambda
            )));
        }
        Ok(n as usize)
    }

    /// Cell length `L = (N ⟨v⟩ / ρ)^{1/d}` of `n` particles at packing fraction `rho`.
    pub fn box_length(&self, dim: usize, n: usize, rho: f64) -> f64 {
        (n as f64 * self.mean_volume(dim) / rho).powf(1.0 / dim as f64)
    }

    /// `n` i.i.d. diameters.
    pub fn sample<R: Rng>(&self, n: usize, rng: &mut R) -> Vec<f64> {
        (0..n).map(|_| self.quantile(rng.random::<f64>())).collect()
    }

    /// `n` diameters distributed as an i.i.d. sample conditioned on holding at least `n_big`
    /// diameters above `0.95 λ` (see the module docs). Fails when `n_big > n`.
    pub fn sample_guaranteed<R: Rng>(
        &self,
        n: usize,
        n_big: usize,
        rng: &mut R,
    ) -> Result<Vec<f64>> {
        if n_big > n {
            return Err(Error::Param(format!(
                "--n-big {n_big} is larger than the particle count N = {n}; raise N or lower n_big"
            )));
        }
        let p = self.p_big();
        // Number of large particles: Binomial(n, p) conditioned on ≥ n_big, by rejection. When
        // the condition is improbable (forced small N) the conditional law sits at n_big.
        let law = Binomial::new(n as u64, p).map_err(|e| {
            Error::Param(format!(
                "large-particle fraction {p}: {e} (expected 0 ≤ p ≤ 1)"
            ))
        })?;
        let k_big = (0..200)
            .map(|_| law.sample(rng) as usize)
            .find(|&k| k >= n_big)
            .unwrap_or(n_big);
        let u_cut = self.cdf(BIG_FRACTION * self.lambda);
        let mut d = Vec::with_capacity(n);
        for i in 0..n {
            let u: f64 = rng.random();
            // big stratum: u ∈ (u_cut, 1]; small stratum: u ∈ [0, u_cut]
            let uu = if i < k_big {
                u_cut + (1.0 - u_cut) * (1.0 - u)
            } else {
                u_cut * u
            };
            d.push(self.quantile(uu));
        }
        // a stratum boundary exactly at 0.95λ must not count as big
        for x in d.iter_mut().take(k_big) {
            if *x <= BIG_FRACTION * self.lambda {
                *x = (BIG_FRACTION * self.lambda).next_up_f64();
            }
        }
        // so the large particles are not all at the front of the file
        d.shuffle(rng);
        Ok(d)
    }
}

trait NextUp {
    fn next_up_f64(self) -> f64;
}
impl NextUp for f64 {
    fn next_up_f64(self) -> f64 {
        f64::from_bits(self.to_bits() + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn pdf_integrates_to_one_and_matches_cdf() {
        for &(b, l) in &[
            (3.3, 50.0),
            (2.1, 300.0),
            (1.0, 10.0),
            (0.5, 4.0),
            (4.0, 2.0),
        ] {
            let p = PowerLaw::new(b, l).unwrap();
            let n = 200_000;
            let (mut acc, h) = (0.0, (l - 1.0) / n as f64);
            for i in 0..n {
                let x = 1.0 + (i as f64 + 0.5) * h;
                acc += p.pdf(x) * h;
            }
            assert!((acc - 1.0).abs() < 1e-6, "β={b} λ={l}: ∫pdf = {acc}");
            for &u in &[0.0, 0.1, 0.5, 0.9, 1.0] {
                assert!((p.cdf(p.quantile(u)) - u).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn moments_match_quadrature_including_log_cases() {
        // k + 1 − β = 0 (k = 2.3 for β = 3.3) and β = 1 need the logarithmic forms
        for &(b, l, k) in &[
            (3.3, 50.0, 3.0),
            (3.3, 50.0, 2.3),
            (1.0, 10.0, 2.0),
            (2.5, 200.0, 2.0),
        ] {
            let p = PowerLaw::new(b, l).unwrap();
            let n = 400_000;
            let (mut acc, h) = (0.0, (l.ln()) / n as f64);
            for i in 0..n {
                // integrate in ln D to resolve the steep pdf
                let x = ((i as f64 + 0.5) * h).exp();
                acc += x.powf(k) * p.pdf(x) * x * h;
            }
            assert!((acc / p.moment(k) - 1.0).abs() < 1e-7, "β={b} λ={l} k={k}");
        }
    }

    #[test]
    fn sample_mean_agrees_with_moment() {
        let p = PowerLaw::new(2.5, 20.0).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let d = p.sample(400_000, &mut rng);
        let m1: f64 = d.iter().sum::<f64>() / d.len() as f64;
        let var = p.moment(2.0) - p.moment(1.0).powi(2);
        let se = (var / d.len() as f64).sqrt();
        assert!(
            (m1 - p.moment(1.0)).abs() < 5.0 * se,
            "{m1} vs {}",
            p.moment(1.0)
        );
        assert!(d.iter().all(|&x| (1.0..=20.0).contains(&x)));
    }

    #[test]
    fn guaranteed_sample_has_enough_big_particles_and_is_reproducible() {
        let p = PowerLaw::new(3.3, 32.0).unwrap();
        let n = p.particle_count(10, 1.0).unwrap();
        for seed in 0..20 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let d = p.sample_guaranteed(n, 10, &mut rng).unwrap();
            assert_eq!(d.len(), n);
            let big = d.iter().filter(|&&x| x > 0.95 * 32.0).count();
            assert!(big >= 10, "seed {seed}: {big} big");
            let mut rng2 = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            assert_eq!(d, p.sample_guaranteed(n, 10, &mut rng2).unwrap());
        }
        // forced tiny N still holds the guarantee
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let d = p.sample_guaranteed(30, 10, &mut rng).unwrap();
        assert!(d.iter().filter(|&&x| x > 0.95 * 32.0).count() >= 10);
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(PowerLaw::new(f64::NAN, 10.0).is_err());
        assert!(PowerLaw::new(3.0, 0.5).is_err());
        let p = PowerLaw::new(3.0, 10.0).unwrap();
        assert!(p.particle_count(10, 0.5).is_err());
        assert!(p.particle_count(0, 1.0).is_err());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let e = p.sample_guaranteed(5, 10, &mut rng).unwrap_err();
        assert!(e.to_string().contains("n-big"));
    }

    #[test]
    fn monodisperse_limit() {
        let p = PowerLaw::new(3.0, 1.0).unwrap();
        assert_eq!(p.quantile(0.3), 1.0);
        assert_eq!(p.moment(3.0), 1.0);
        assert_eq!(p.p_big(), 1.0);
    }
}
