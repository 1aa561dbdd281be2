//! The power-law fit `S = A q^−d_f` over a window, and its uncertainty.
//!
//! **Estimator.** `d_f` is minus the slope of a straight line through `(ln q, ln S)`. By default
//! every log-spaced bin weighs the same ([`Weighting::LogBins`]): ordinary least squares on
//! the bins `powerjam sq` writes, with points that share a bin splitting its weight. Weighting by
//! the statistical errors instead lets the bins near the top of the window, which hold the most
//! wave vectors and so the smallest errors, carry nearly all the weight; when the power law
//! holds only approximately (log-periodic ripples of a hierarchical structure, the bend towards
//! a crossover) the result then follows those few bins and its error, built on the statistical
//! noise, does not cover the truth. Calibrated on random Cantor dusts of known dimension (see
//! `docs/FIT_CALIBRATION.md`), equal weight per bin is unbiased where the standard-error fit
//! missed by up to 0.2. The other weightings remain available.
//!
//! **Data.** Each bin's `ln S` is corrected for the bias of the log of a mean: a bin of `n` wave
//! vectors averages `n` exponentially distributed `|ρ_q|²/N`, whose log lies `ψ(n) − ln n ≈
//! −1/(2n)` below the log of their expectation. Uncorrected, the bins of a few vectors at small
//! q sag and the fitted `d_f` drops (by 0.01–0.04 on the calibration fixtures).
//!
//! **Uncertainty**, reported in parts:
//! - `stderr`: the regression error from the scatter of the residuals about the line
//!   (`Σ w r² / ((G − 2) Σ w (x − x̄)²)` over `G` bins), which contains the model's misfit;
//!   for the error weightings, the weighted error scaled by `max(1, χ²_red)`.
//! - `bootstrap_bins`: a moving-block bootstrap over the bins (blocks of
//!   [`BLOCK_BINS`] neighbouring bins, so that the correlated ripples of the misfit are
//!   resampled together rather than averaged away).
//! - `bootstrap_vectors`: a parametric bootstrap over the wave vectors: each bin's `S` is
//!   redrawn as the mean of its `count` exponentially distributed `|ρ_q|²/N` (a Gamma law),
//!   with the count implied by the standard error where only that is known.
//! - `window_err`: the root-mean-square change of `d_f` over the nine windows with each end
//!   moved by −0.1, 0 or +0.1 decade.
//!
//! The combined `uncertainty` is `√(stderr² + window_err²)`: the residuals hold the noise of
//! the wave vectors and the misfit of the power law, the window variation the systematic bend
//! of the curve towards its ends. The two bootstraps are reported as checks and not added:
//! they measure the same scatter as the residuals, and on the calibration fixtures
//! (`docs/FIT_CALIBRATION.md`) taking the largest of the three made the ±1σ interval cover the
//! truth in 82–91 % of the realisations instead of about 68 % (on the windows of `--auto`,
//! which begin in bins of a handful of vectors, the vector bootstrap exceeds the actual
//! scatter by half).

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Gamma};
use serde::Serialize;

use super::curve::Curve;
use crate::error::{Error, Result};

/// How the points of a fit are weighted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Weighting {
    /// Equal weight per log-spaced bin ([`FitOptions::bins_per_decade`]), shared by the points
    /// in it: ordinary least squares on the bins of `powerjam sq` (the default).
    #[default]
    #[value(name = "log-bins")]
    LogBins,
    /// Equal weight per point (shells or linear bins then weigh large q more).
    Points,
    /// `1/σ²` from the standard errors of S (`σ_lnS = err/S`; `1/√count` where a bin has no
    /// error), the regression error inflated by `max(1, χ²_red)`.
    #[value(name = "stderr")]
    StandardError,
    /// `1/σ²` with `σ_lnS = 1/√count`.
    #[value(name = "counts")]
    VectorCount,
}

impl Weighting {
    /// A short description for text output.
    pub fn describe(self) -> &'static str {
        match self {
            Weighting::LogBins => "equal weight per log bin",
            Weighting::Points => "equal weight per point",
            Weighting::StandardError => "weighted by standard errors",
            Weighting::VectorCount => "weighted by vector counts",
        }
    }
}

/// Settings of a power-law fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitOptions {
    pub weighting: Weighting,
    /// Width of the bins of [`Weighting::LogBins`]: this many per decade (the default of
    /// `powerjam sq`).
    pub bins_per_decade: f64,
    /// Resamples of each bootstrap.
    pub resamples: usize,
    /// Seed of the bootstraps (results are reproducible).
    pub seed: u64,
    /// Shift of each window end in the window variation, in decades.
    pub window_shift: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            weighting: Weighting::LogBins,
            bins_per_decade: 10.0,
            resamples: 400,
            seed: 0x5eed_f4ac,
            window_shift: 0.1,
        }
    }
}

impl FitOptions {
    fn validate(&self) -> Result<()> {
        if !(self.bins_per_decade.is_finite() && self.bins_per_decade > 0.0) {
            return Err(Error::Param(format!(
                "bins per decade {} must be positive",
                self.bins_per_decade
            )));
        }
        if !(self.window_shift.is_finite() && self.window_shift >= 0.0) {
            return Err(Error::Param(format!(
                "window shift {} must be ≥ 0 decades",
                self.window_shift
            )));
        }
        Ok(())
    }
}

/// A power-law fit `S = A q^−d_f` over a window.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PowerLawFit {
    /// The fractal dimension `d_f` (minus the log–log slope).
    pub d_f: f64,
    /// Combined uncertainty `√(stderr² + window_err²)` (the regression error falls back to the
    /// vector bootstrap where two bins leave no residual degree of freedom).
    pub uncertainty: f64,
    /// Regression standard error of `d_f` from the residuals (with the error weightings: the
    /// weighted error scaled by `max(1, χ²_red)`).
    pub stderr: f64,
    /// Standard deviation of `d_f` over a moving-block bootstrap of the window's bins.
    pub bootstrap_bins: f64,
    /// Standard deviation of `d_f` when each bin's S is redrawn from its wave vectors' noise
    /// (0 when the curve carries neither errors nor counts).
    pub bootstrap_vectors: f64,
    /// Root-mean-square change of `d_f` over the windows with each end moved by −0.1, 0 or
    /// +0.1 decade.
    pub window_err: f64,
    /// Amplitude `A`.
    pub amplitude: f64,
    pub q_min: f64,
    pub q_max: f64,
    /// Width of the window in decades, `log₁₀(q_max/q_min)` over the points used.
    pub decades: f64,
    pub points: usize,
    /// Log-spaced bins the points fall in.
    pub bins: usize,
    /// Mean squared residual over the statistical variance of `ln S` (1 where unknown): how
    /// far the misfit of the power law exceeds the noise.
    pub chi2_red: f64,
    pub weighting: Weighting,
}

impl PowerLawFit {
    /// `A q^−d_f`.
    pub fn eval(&self, q: f64) -> f64 {
        self.amplitude * q.powf(-self.d_f)
    }
}

/// Smallest number of points a fit accepts.
pub const MIN_FIT_POINTS: usize = 3;
/// Neighbouring bins resampled together by the bin bootstrap.
pub const BLOCK_BINS: usize = 3;

/// Weighted straight line `y = a + b x`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Line {
    pub a: f64,
    pub b: f64,
    /// `Σ w (x − x̄)²`.
    pub sxx: f64,
    /// `Σ w r²`.
    pub rss: f64,
}

pub(crate) fn line(x: &[f64], y: &[f64], w: &[f64]) -> Option<Line> {
    if x.len() < 2 {
        return None;
    }
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for i in 0..x.len() {
        sw += w[i];
        sx += w[i] * x[i];
        sy += w[i] * y[i];
    }
    let (mx, my) = (sx / sw, sy / sw);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for i in 0..x.len() {
        sxx += w[i] * (x[i] - mx) * (x[i] - mx);
        sxy += w[i] * (x[i] - mx) * (y[i] - my);
    }
    // also catches a NaN sum
    if sxx.partial_cmp(&(1e-300 * sw)) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let rss = (0..x.len())
        .map(|i| w[i] * (y[i] - a - b * x[i]).powi(2))
        .sum();
    Some(Line { a, b, sxx, rss })
}

/// The usable points of a curve in log space, with their bins and statistical errors.
pub(crate) struct LogData {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Statistical error of `ln S` (1 where the curve carries none).
    pub sig: Vec<f64>,
    /// Log-spaced bin of each point.
    pub bin: Vec<i64>,
    /// Effective wave vectors behind each point (`None` where unknown).
    pub count: Vec<Option<f64>>,
    /// The weighting actually used (an error weighting falls back to what the curve carries).
    pub scheme: Weighting,
}

impl LogData {
    pub fn new(curve: &Curve, opts: &FitOptions) -> Self {
        let (x, y, sig, known) = curve.log_points();
        let idx = curve.usable();
        let bin = x
            .iter()
            .map(|v| (v / std::f64::consts::LN_10 * opts.bins_per_decade + 1e-9).floor() as i64)
            .collect();
        let count = idx
            .iter()
            .zip(&sig)
            .map(|(&i, &s)| match (&curve.count, &curve.err) {
                (Some(c), _) if c[i] >= 1.0 => Some(c[i]),
                // the standard error of a mean of exponentials implies its count
                (_, Some(_)) if known != Weighting::Points => Some((1.0 / (s * s)).max(1.0)),
                _ => None,
            })
            .collect();
        let scheme = match (opts.weighting, known) {
            (Weighting::StandardError, k) if k != Weighting::Points => k,
            (Weighting::VectorCount, _) if curve.count.is_some() => Weighting::VectorCount,
            (Weighting::StandardError | Weighting::VectorCount, _) => Weighting::Points,
            (w, _) => w,
        };
        // the log of a mean of n exponential |ρ_q|²/N lies ψ(n) − ln n ≈ −1/(2n) below the log
        // of its expectation: at small q, where bins hold a few vectors, ln S sags and the
        // fitted slope flattens (by 0.01–0.04 on the calibration dusts); only true vector
        // counts are corrected, not counts implied by standard errors
        let y = match &curve.count {
            Some(c) => idx
                .iter()
                .zip(y)
                .map(|(&i, y)| {
                    if c[i] >= 1.0 {
                        y - log_mean_bias(c[i])
                    } else {
                        y
                    }
                })
                .collect(),
            None => y,
        };
        let sig = match scheme {
            Weighting::VectorCount => idx
                .iter()
                .map(|&i| 1.0 / curve.count.as_ref().unwrap()[i].max(1.0).sqrt())
                .collect(),
            _ => sig,
        };
        LogData {
            x,
            y,
            sig,
            bin,
            count,
            scheme,
        }
    }

    /// Indices of the points with `lo ≤ ln q ≤ hi`.
    pub fn select(&self, lo: f64, hi: f64) -> Vec<usize> {
        (0..self.x.len())
            .filter(|&i| self.x[i] >= lo && self.x[i] <= hi)
            .collect()
    }

    /// Weights of the points `sel` (a point listed twice counts twice).
    pub fn weights_of(&self, sel: &[usize]) -> Vec<f64> {
        match self.scheme {
            Weighting::LogBins => {
                // a bin's weight is shared by its distinct points; a bin the bootstrap draws
                // twice weighs twice
                let mut distinct = sel.to_vec();
                distinct.sort_unstable();
                distinct.dedup();
                let mut per_bin = std::collections::HashMap::new();
                for &i in &distinct {
                    *per_bin.entry(self.bin[i]).or_insert(0usize) += 1;
                }
                sel.iter()
                    .map(|&i| 1.0 / per_bin[&self.bin[i]] as f64)
                    .collect()
            }
            Weighting::Points => vec![1.0; sel.len()],
            Weighting::StandardError | Weighting::VectorCount => sel
                .iter()
                .map(|&i| 1.0 / (self.sig[i] * self.sig[i]))
                .collect(),
        }
    }

    /// Degrees of freedom of the points `sel`: their bins with [`Weighting::LogBins`], else
    /// their number.
    pub fn dof(&self, sel: &[usize]) -> usize {
        match self.scheme {
            Weighting::LogBins => self.bins_of(sel).len(),
            _ => sel.len(),
        }
    }

    /// The line through the points `sel`, with `y` replaced by `ys` when given.
    pub fn fit(&self, sel: &[usize], ys: Option<&[f64]>) -> Option<Line> {
        let x: Vec<f64> = sel.iter().map(|&i| self.x[i]).collect();
        let y: Vec<f64> = match ys {
            Some(v) => sel.iter().map(|&i| v[i]).collect(),
            None => sel.iter().map(|&i| self.y[i]).collect(),
        };
        line(&x, &y, &self.weights_of(sel))
    }

    /// The distinct bins of the points `sel`, in order, each with its points.
    fn bins_of(&self, sel: &[usize]) -> Vec<Vec<usize>> {
        let mut out: Vec<Vec<usize>> = Vec::new();
        for &i in sel {
            match out.last_mut() {
                Some(g) if self.bin[g[0]] == self.bin[i] => g.push(i),
                _ => out.push(vec![i]),
            }
        }
        out
    }
}

/// Fits `S = A q^−d_f` over `q_min ≤ q ≤ q_max` with the default options.
pub fn fit_power_law(curve: &Curve, q_min: f64, q_max: f64) -> Result<PowerLawFit> {
    fit_power_law_with(curve, q_min, q_max, &FitOptions::default())
}

/// Fits `S = A q^−d_f` over `q_min ≤ q ≤ q_max`.
pub fn fit_power_law_with(
    curve: &Curve,
    q_min: f64,
    q_max: f64,
    opts: &FitOptions,
) -> Result<PowerLawFit> {
    if !(q_min.is_finite() && q_max.is_finite() && q_min > 0.0 && q_max > q_min) {
        return Err(Error::Param(format!(
            "fit window --qmin {q_min} --qmax {q_max}: need 0 < qmin < qmax (the paper uses \
             0.08 and 0.8 in 3d for λ = 100)"
        )));
    }
    opts.validate()?;
    let data = LogData::new(curve, opts);
    let (lo, hi) = (q_min.ln(), q_max.ln());
    let sel = data.select(lo, hi);
    if sel.len() < MIN_FIT_POINTS {
        return Err(Error::Param(format!(
            "fit window {q_min} ≤ q ≤ {q_max} holds {} usable points of {}{}; widen it (at \
             least {MIN_FIT_POINTS} are needed)",
            sel.len(),
            curve.label_or("the curve"),
            data_range(&data.x)
        )));
    }
    let main = data.fit(&sel, None).ok_or_else(|| {
        Error::Param(format!(
            "all points of the window {q_min} ≤ q ≤ {q_max} share one q; widen it"
        ))
    })?;
    let bins = data.bins_of(&sel);
    let g = bins.len();
    let n = sel.len();
    let stderr = match data.scheme {
        Weighting::LogBins | Weighting::Points => {
            let dof = if data.scheme == Weighting::LogBins {
                g
            } else {
                n
            };
            if dof > 2 {
                (main.rss / ((dof - 2) as f64 * main.sxx)).sqrt()
            } else {
                f64::NAN
            }
        }
        _ => {
            let chi2 = if n > 2 {
                main.rss / (n - 2) as f64
            } else {
                1.0
            };
            (chi2.max(1.0) / main.sxx).sqrt()
        }
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    let bootstrap_bins = block_bootstrap(&data, &bins, opts.resamples, &mut rng);
    let bootstrap_vectors = vector_bootstrap(&data, &sel, opts.resamples, &mut rng);
    let window_err = window_variation(&data, lo, hi, opts.window_shift);
    let chi2_red = if n > 2 {
        sel.iter()
            .map(|&i| ((data.y[i] - main.a - main.b * data.x[i]) / stat_sigma(&data, i)).powi(2))
            .sum::<f64>()
            / (n - 2) as f64
    } else {
        f64::NAN
    };
    let scatter = [stderr, bootstrap_vectors]
        .into_iter()
        .find(|v| v.is_finite())
        .unwrap_or(0.0);
    let (xmin, xmax) = (data.x[sel[0]], data.x[sel[n - 1]]);
    Ok(PowerLawFit {
        d_f: -main.b,
        uncertainty: (scatter * scatter + window_err * window_err).sqrt(),
        stderr,
        bootstrap_bins,
        bootstrap_vectors,
        window_err,
        amplitude: main.a.exp(),
        q_min: xmin.exp(),
        q_max: xmax.exp(),
        decades: (xmax - xmin) / std::f64::consts::LN_10,
        points: n,
        bins: g,
        chi2_red,
        weighting: data.scheme,
    })
}

/// [`fit_power_law`] on plain slices (errors and counts optional).
pub fn fit_slices(
    q: &[f64],
    s: &[f64],
    err: Option<&[f64]>,
    count: Option<&[f64]>,
    q_min: f64,
    q_max: f64,
) -> Result<PowerLawFit> {
    fit_power_law(&Curve::from_slices(q, s, err, count)?, q_min, q_max)
}

/// `E[ln X̄] = ψ(n) − ln n` for `X̄` the mean of `n` exponential variates of mean 1: the bias
/// of the log of a binned S(q) of `n` wave vectors. The digamma function by its recurrence up
/// to 10 and its asymptotic series beyond (error below 1e-10).
pub(crate) fn log_mean_bias(n: f64) -> f64 {
    let (mut x, mut shift) = (n, 0.0);
    while x < 10.0 {
        shift -= 1.0 / x;
        x += 1.0;
    }
    let x2 = 1.0 / (x * x);
    let psi = x.ln() - 0.5 / x - x2 * (1.0 / 12.0 - x2 * (1.0 / 120.0 - x2 / 252.0));
    psi + shift - n.ln()
}

/// Statistical σ of `ln S` at point `i` for χ²: from the count where known, else 1.
fn stat_sigma(data: &LogData, i: usize) -> f64 {
    match data.count[i] {
        Some(c) => 1.0 / c.sqrt(),
        None => 1.0,
    }
}

fn std_dev(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Moving-block bootstrap over the bins: `⌈G/BLOCK_BINS⌉` blocks of neighbouring bins drawn
/// with replacement (circularly, so the ends are drawn as often as the middle).
fn block_bootstrap<R: Rng>(
    data: &LogData,
    bins: &[Vec<usize>],
    resamples: usize,
    rng: &mut R,
) -> f64 {
    let g = bins.len();
    if g < MIN_FIT_POINTS {
        return f64::NAN;
    }
    let block = BLOCK_BINS.min(g);
    let blocks = g.div_ceil(block);
    let mut slopes = Vec::with_capacity(resamples);
    let mut pick = Vec::new();
    for _ in 0..resamples {
        pick.clear();
        for _ in 0..blocks {
            let start = rng.random_range(0..g);
            for k in 0..block {
                pick.extend_from_slice(&bins[(start + k) % g]);
            }
        }
        if let Some(l) = data.fit(&pick, None) {
            slopes.push(l.b);
        }
    }
    std_dev(&slopes)
}

/// Parametric bootstrap over the wave vectors: `S_i → S_i · Γ(n_i, 1/n_i)`, the law of a mean
/// of `n_i` exponential variates of mean 1.
fn vector_bootstrap<R: Rng>(data: &LogData, sel: &[usize], resamples: usize, rng: &mut R) -> f64 {
    if sel.iter().any(|&i| data.count[i].is_none()) {
        return 0.0;
    }
    let laws: Vec<(usize, Gamma<f64>)> = sel
        .iter()
        .map(|&i| {
            let c = data.count[i].unwrap();
            (i, Gamma::new(c, 1.0 / c).expect("count ≥ 1"))
        })
        .collect();
    let mut ys = data.y.clone();
    let mut slopes = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        for (i, law) in &laws {
            ys[*i] = data.y[*i] + law.sample(rng).max(1e-300).ln();
        }
        if let Some(l) = data.fit(sel, Some(&ys)) {
            slopes.push(l.b);
        }
    }
    std_dev(&slopes)
}

/// Root-mean-square change of `d_f` over the nine windows with each end at −shift, 0, +shift
/// decades (the unshifted window counting with its zero change): a standard deviation, as
/// the regression error it is added to (half the range of the nine, used before, is about 1.5
/// times that and over-covered the Cantor dusts).
pub(crate) fn window_variation(data: &LogData, lo: f64, hi: f64, shift: f64) -> f64 {
    let step = shift * std::f64::consts::LN_10;
    let mut d_f: Vec<f64> = Vec::new();
    let mut main = f64::NAN;
    for dl in [-step, 0.0, step] {
        for dh in [-step, 0.0, step] {
            let s = data.select(lo + dl, hi + dh);
            if s.len() >= MIN_FIT_POINTS {
                if let Some(f) = data.fit(&s, None) {
                    d_f.push(-f.b);
                    if dl == 0.0 && dh == 0.0 {
                        main = -f.b;
                    }
                }
            }
        }
    }
    if d_f.len() > 1 && main.is_finite() {
        (d_f.iter().map(|v| (v - main).powi(2)).sum::<f64>() / d_f.len() as f64).sqrt()
    } else {
        0.0
    }
}

pub(crate) fn data_range(x: &[f64]) -> String {
    if x.is_empty() {
        " (no point has q > 0 and S > 0)".into()
    } else {
        format!(
            " (data span {:.4} ≤ q ≤ {:.4})",
            x[0].exp(),
            x[x.len() - 1].exp()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fractal::testutil::*;

    #[test]
    fn exact_power_law_is_recovered_with_tiny_errors() {
        let q = log_grid(0.01, 1.0, 40);
        let s: Vec<f64> = q.iter().map(|v| 3.0 * v.powf(-1.34)).collect();
        let f = fit_slices(&q, &s, None, None, 0.02, 0.5).unwrap();
        assert!((f.d_f - 1.34).abs() < 1e-12);
        assert!((f.amplitude - 3.0).abs() < 1e-10);
        assert!(f.stderr < 1e-10 && f.window_err < 1e-10);
        assert_eq!(f.weighting, Weighting::LogBins);
        assert!(f.bins < f.points, "two points share each tenth of a decade");
        assert!((f.decades - (f.q_max / f.q_min).log10()).abs() < 1e-12);
        assert!(f.q_min >= 0.02 && f.q_max <= 0.5);
    }

    #[test]
    fn noisy_power_law_error_bars_cover_the_truth() {
        // 40 independent noisy curves: the stated error must cover the truth most of the time
        let q = log_grid(0.02, 2.0, 50);
        let s: Vec<f64> = q.iter().map(|v| 0.5 * v.powf(-2.0)).collect();
        let (mut one, mut two, mut bias) = (0, 0, 0.0);
        for seed in 0..40 {
            let c = noisy(&q, &s, seed);
            let f = fit_power_law(&c, 0.05, 1.0).unwrap();
            assert_eq!(f.weighting, Weighting::LogBins);
            assert!(f.bootstrap_vectors > 0.0 && f.bootstrap_bins > 0.0);
            let e = (f.d_f - 2.0).abs();
            one += (e < f.uncertainty) as usize;
            two += (e < 2.0 * f.uncertainty) as usize;
            bias += f.d_f - 2.0;
            assert!(e < 0.1, "{} ± {}", f.d_f, f.uncertainty);
            // the standard-error weighting is still there and agrees on a pure power law
            let opts = FitOptions {
                weighting: Weighting::StandardError,
                ..Default::default()
            };
            let g = fit_power_law_with(&c, 0.05, 1.0, &opts).unwrap();
            assert_eq!(g.weighting, Weighting::StandardError);
            assert!((g.d_f - 2.0).abs() < 0.05);
        }
        assert!(one >= 24, "1σ covered only {one}/40");
        assert!(two >= 36, "2σ covered only {two}/40");
        assert!((bias / 40.0).abs() < 0.02);
    }

    #[test]
    fn rippled_power_law_defeats_error_weights_not_equal_bin_weights() {
        // a hierarchy's log-periodic ripple (period ln 4) on q^−1.5, and vector counts ∝ q³ as
        // in a 3d shell: the few large-q bins hold nearly all the vectors
        let q = log_grid(0.03, 1.0, 16);
        let s: Vec<f64> = q
            .iter()
            .map(|v| {
                v.powf(-1.5) * (1.0 + 0.3 * (std::f64::consts::TAU * v.ln() / 4f64.ln()).sin())
            })
            .collect();
        let count: Vec<f64> = q
            .iter()
            .map(|v| (3e5 * v.powi(3)).max(2.0).round())
            .collect();
        let err: Vec<f64> = s.iter().zip(&count).map(|(s, c)| s / c.sqrt()).collect();
        let c = Curve::from_slices(&q, &s, Some(&err), Some(&count)).unwrap();
        let bins = fit_power_law(&c, 0.03, 1.0).unwrap();
        let opts = FitOptions {
            weighting: Weighting::StandardError,
            ..Default::default()
        };
        let se = fit_power_law_with(&c, 0.03, 1.0, &opts).unwrap();
        assert!((bins.d_f - 1.5).abs() < 0.05, "log bins: {}", bins.d_f);
        assert!((bins.d_f - 1.5).abs() < 2.0 * bins.uncertainty);
        assert!(
            bins.stderr > 0.01,
            "the ripple is misfit and must show in the error"
        );
        // the error weights either miss or give an error too wide to use (here ± 0.35)
        assert!(
            (se.d_f - 1.5).abs() > 0.1 || se.uncertainty > 3.0 * bins.uncertainty,
            "stderr weights: {} ± {}",
            se.d_f,
            se.uncertainty
        );
        assert!(se.chi2_red > 100.0, "χ²_red = {}", se.chi2_red);
        // the same counts read as points of equal weight
        let pts = fit_power_law_with(
            &c,
            0.03,
            1.0,
            &FitOptions {
                weighting: Weighting::Points,
                ..Default::default()
            },
        )
        .unwrap();
        assert!((pts.d_f - bins.d_f).abs() < 1e-12, "one point per bin");
    }

    #[test]
    fn points_sharing_a_bin_share_its_weight() {
        // shells: many points in the top bin must not outweigh a single point below
        let mut q = vec![0.1, 0.2, 0.4];
        let mut s: Vec<f64> = q.iter().map(|v: &f64| v.powf(-2.0)).collect();
        for k in 0..50 {
            let v = 0.8 + 0.001 * k as f64;
            q.push(v);
            s.push(v.powf(-2.0) * 1.5);
        }
        let c = Curve::new(q, s).unwrap();
        let f = fit_power_law(&c, 0.05, 1.0).unwrap();
        let p = fit_power_law_with(
            &c,
            0.05,
            1.0,
            &FitOptions {
                weighting: Weighting::Points,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(f.bins, 4);
        assert!(f.d_f > p.d_f - 0.3 && (f.d_f - 2.0).abs() < (p.d_f - 2.0).abs());
        assert_eq!(
            f.bootstrap_vectors, 0.0,
            "no errors or counts: no vector noise"
        );
    }

    #[test]
    fn log_of_a_binned_mean_is_corrected_for_its_bias() {
        // ψ(1) = −γ, ψ(2) = 1 − γ, and −1/(2n) − 1/(12n²) for large n
        let gamma = 0.577_215_664_901_532_9;
        assert!((log_mean_bias(1.0) + gamma).abs() < 1e-10);
        assert!((log_mean_bias(2.0) - (1.0 - gamma - 2f64.ln())).abs() < 1e-10);
        let n = 1e4;
        assert!((log_mean_bias(n) + 0.5 / n + 1.0 / (12.0 * n * n)).abs() < 1e-14);
        // a power law sampled by bins of 2–40 vectors: without the correction the small-q
        // bins sag by up to 0.27 in ln S and d_f drops
        let q = log_grid(0.01, 1.0, 21);
        let s: Vec<f64> = q.iter().map(|v| v.powf(-1.7)).collect();
        let count: Vec<f64> = q
            .iter()
            .map(|v| (40.0 * v.powf(0.8)).max(2.0).round())
            .collect();
        let (mut with, mut without) = (0.0, 0.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let runs = 200;
        for _ in 0..runs {
            let sm: Vec<f64> = s
                .iter()
                .zip(&count)
                .map(|(&v, &c)| gamma_mean(&mut rng, v, c as usize))
                .collect();
            let c = Curve::from_slices(&q, &sm, None, Some(&count)).unwrap();
            with += fit_power_law(&c, 0.01, 1.0).unwrap().d_f - 1.7;
            let c = Curve::from_slices(&q, &sm, None, None).unwrap();
            without += fit_power_law(&c, 0.01, 1.0).unwrap().d_f - 1.7;
        }
        let (with, without) = (with / runs as f64, without / runs as f64);
        assert!(with.abs() < 0.01, "corrected bias {with}");
        assert!(without < -0.02, "uncorrected bias {without}");
    }

    #[test]
    fn window_errors_are_clear() {
        let q = log_grid(0.1, 1.0, 10);
        let s: Vec<f64> = q.iter().map(|v| v.powf(-2.0)).collect();
        let e = fit_slices(&q, &s, None, None, 2.0, 3.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("holds 0 usable points") && e.contains("data span"),
            "{e}"
        );
        assert!(fit_slices(&q, &s, None, None, 0.5, 0.1).is_err());
        assert!(fit_slices(&q, &s[..3], None, None, 0.1, 1.0).is_err());
    }
}
