//! Fractal dimension from the static structure factor, and the collapse of S(q) curves.
//!
//! **The physics.** A mass fractal of dimension `d_f` holds `n(r) ~ r^{d_f}` particles within a
//! distance `r` of a particle; the static structure factor `S(q) = |Σ_j b_j e^{−iq·r_j}|²/N`
//! (the Fourier transform of the pair correlation) then falls as `S(q) ~ q^−d_f` for wave numbers
//! between the inverse of the largest and of the smallest length of the structure. Jammed
//! packings with power-law size distributions `N(D) ∝ D^−β` on `1 ≤ D ≤ λ` show such a regime
//! between the rollover at `q ≈ 2π/λ` (below it the packing is homogeneous, S(q) flat) and
//! `q ≈ 1`, where the smallest particles' own structure (the first peak near `2π`) begins; the
//! paper reads `d_f` from it, e.g. `d_f = 1.97 ± 0.01` over `0.08 ≤ q ≤ 0.8` for β = 3.3,
//! λ = 100 in 3d, and finds no regime wide enough for λ = 32.
//!
//! The module is split by concern:
//! - [`curve`]: S(q) tables read by column name, and [`crate::sq`] results taken over directly;
//! - [`fit`]: the power-law fit over a window and the parts of its uncertainty;
//! - [`window`]: the default window from λ and the automatic search for the straight range;
//! - [`collapse`]: the scale factors α that put curves on one another (`q* = α q`);
//! - [`calibration`]: bias and coverage of the fit over many realisations of the dusts;
//! - [`dust`]: point sets of known dimension (random Cantor dusts, Lévy dusts), the fixtures the
//!   fit and its uncertainty are calibrated on.

pub mod calibration;
pub mod collapse;
pub mod curve;
pub mod dust;
pub mod fit;
pub mod window;

pub use collapse::{collapse_alpha, CollapseFit, CollapseOptions};
pub use curve::{Curve, COUNT_ALIASES, ERR_ALIASES, Q_ALIASES, S_ALIASES};
pub use dust::{CantorDust, LevyDust};
pub use fit::{
    fit_power_law, fit_power_law_with, fit_slices, FitOptions, PowerLawFit, Weighting, BLOCK_BINS,
    MIN_FIT_POINTS,
};
pub use window::{
    auto_fit, find_window, lambda_window, local_slopes, AutoWindow, LocalSlopes, WindowSearch,
    LAMBDA_FACTOR, Q_TOP,
};

/// S(q) curves with a known answer, shared by the unit tests of the submodules.
#[cfg(test)]
pub(crate) mod testutil {
    use rand::{Rng, SeedableRng};

    use super::Curve;

    /// Means of `n` exponential variates have a Gamma(n, S/n) law: the noise of a binned S(q).
    pub fn gamma_mean<R: Rng>(rng: &mut R, mean: f64, n: usize) -> f64 {
        let mut s = 0.0;
        for _ in 0..n {
            s -= (1.0 - rng.random::<f64>()).ln();
        }
        mean * s / n as f64
    }

    /// Orientation-averaged S(q) of a discrete Gaussian chain of `n` beads with bond length b:
    /// `1 + (2/n) Σ_k (n − k) exp(−k q² b²/6)`, a mass fractal of dimension 2 between
    /// `1/R_g` and `1/b`.
    pub fn gaussian_chain(q: f64, n: usize, b: f64) -> f64 {
        let e = (-q * q * b * b / 6.0).exp();
        let mut s = 1.0;
        let mut ek = 1.0;
        for k in 1..n {
            ek *= e;
            if ek < 1e-300 {
                break;
            }
            s += 2.0 * (n - k) as f64 / n as f64 * ek;
        }
        s
    }

    pub fn log_grid(q0: f64, q1: f64, m: usize) -> Vec<f64> {
        (0..m)
            .map(|k| q0 * (q1 / q0).powf(k as f64 / (m - 1) as f64))
            .collect()
    }

    /// A noisy binned S(q): `count ∝ q²` vectors per bin (shells), standard errors from the
    /// Gamma law.
    pub fn noisy(q: &[f64], s: &[f64], seed: u64) -> Curve {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let count: Vec<f64> = q
            .iter()
            .map(|&v| (40.0 + 4e4 * v * v).round().min(5000.0))
            .collect();
        let sm: Vec<f64> = s
            .iter()
            .zip(&count)
            .map(|(&v, &c)| gamma_mean(&mut rng, v, c as usize))
            .collect();
        let err: Vec<f64> = sm.iter().zip(&count).map(|(v, c)| v / c.sqrt()).collect();
        Curve::from_slices(q, &sm, Some(&err), Some(&count)).unwrap()
    }
}
