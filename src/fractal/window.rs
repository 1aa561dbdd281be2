//! Where the fractal regime lies: the default window from λ, and the automatic search.
//!
//! **Default window.** A packing's S(q) rolls over to a plateau below `q ≈ 2π/λ` (the largest
//! particles are the only large length) and bends away from the power law towards `q ≈ 1` (the
//! smallest). With λ known, the default window is `[`[`LAMBDA_FACTOR`]` · 2π/λ, 1]` in 2d and
//! 3d; the paper's `0.08 ≤ q ≤ 0.8` for β = 3.3, λ = 100 in 3d starts at `1.27 · 2π/λ`.
//!
//! **Automatic window.** Inside the search range `[2π/λ, q_hi]` every window of at least
//! `min_decades` between two data points is a candidate. On each, a parabola in `ln q` is fitted
//! to `ln S` with the fit's weights; the slope of that parabola changes across the window by
//! `2|c₂|W` (`W` the window's width in `ln q`). A window is straight when that change, less its
//! standard error (from the residuals), is at most `2 · slope_tol`; the widest straight window is
//! the fractal regime. A parabola, rather than the
//! spread of local slopes, sees through the scatter of real S(q) (few wave vectors per bin at
//! small q) and the log-periodic ripples of hierarchical structures, which scatter local slopes
//! by more than any useful tolerance, yet it still catches a crossover, whose slope drifts
//! steadily. The fit is refused with "no fractal regime: …" when no straight window is wide
//! enough, when the search range itself is too short (the paper's β = 3.3, λ = 32 packings in
//! 3d, a packing at small λ), or when S(q) does not fall with q (`d_f <` `min_d_f`: Poisson points,
//! the hyperuniform rise of a jammed packing's S(q) at small q).

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use super::curve::Curve;
use super::fit::{fit_power_law_with, FitOptions, LogData, PowerLawFit};
use crate::error::{Error, Result};

/// The default window starts at this multiple of `2π/λ`.
pub const LAMBDA_FACTOR: f64 = 1.5;
/// The default window ends here (the smallest particles, of diameter 1).
pub const Q_TOP: f64 = 1.0;

/// The default window `[LAMBDA_FACTOR · 2π/λ, 1]` of a system with size ratio λ.
pub fn lambda_window(lambda: f64) -> Result<(f64, f64)> {
    let lo = LAMBDA_FACTOR * std::f64::consts::TAU / lambda;
    if !(lambda.is_finite() && lambda > 0.0) || lo >= Q_TOP {
        return Err(Error::Param(format!(
            "λ = {lambda}: the default window would run from {LAMBDA_FACTOR} · 2π/λ = {lo:.4} \
             to q = {Q_TOP}, which is empty; a fractal regime needs λ > {:.1} (give --qmin/--qmax \
             to fit anyway)",
            LAMBDA_FACTOR * std::f64::consts::TAU / Q_TOP
        )));
    }
    Ok((lo, Q_TOP))
}

/// Settings of the automatic fractal-window search.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct AutoWindow {
    /// Lower end of the search range (`2π/λ`; the data's smallest q when `None`).
    pub q_lo: Option<f64>,
    /// Upper end of the search range (~1, the smallest particle).
    pub q_hi: f64,
    /// The slope may drift by at most ± this across the window.
    pub slope_tol: f64,
    /// Minimum width of the regime, in decades.
    pub min_decades: f64,
    /// Width of the sliding window of the reported local slopes, in decades.
    pub local_decades: f64,
    /// Smallest d_f accepted: flatter S(q) is no fractal.
    pub min_d_f: f64,
    /// The fit on the window found.
    pub fit: FitOptions,
}

impl Default for AutoWindow {
    fn default() -> Self {
        AutoWindow {
            q_lo: None,
            q_hi: Q_TOP,
            slope_tol: 0.05,
            min_decades: 0.8,
            local_decades: 0.25,
            min_d_f: 0.5,
            fit: FitOptions::default(),
        }
    }
}

impl AutoWindow {
    /// Search range starting at `2π/λ`.
    pub fn for_lambda(lambda: f64) -> Self {
        AutoWindow {
            q_lo: Some(std::f64::consts::TAU / lambda),
            ..Default::default()
        }
    }

    fn validate(&self) -> Result<()> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(self.q_hi) && self.q_lo.map_or(true, |l| ok(l) && l < self.q_hi)) {
            let lo = self.q_lo.map_or_else(
                || "the smallest q".to_string(),
                |l| format!("2π/λ = {l:.4}"),
            );
            return Err(Error::Param(format!(
                "no fractal regime can exist: the search would run from {lo} up to q_hi = {}, \
                 and needs 0 < 2π/λ < q_hi (the largest particles must be at least 2π/q_hi \
                 across; raise λ or --q-hi)",
                self.q_hi
            )));
        }
        if !(ok(self.slope_tol) && ok(self.min_decades) && ok(self.local_decades)) {
            return Err(Error::Param(
                "--slope-tol, --min-decades and --local-decades must be positive".into(),
            ));
        }
        Ok(())
    }
}

/// Local log–log slope of a curve.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LocalSlopes {
    pub q: Vec<f64>,
    /// `d ln S / d ln q` (NaN where the sliding window holds fewer than 3 points).
    pub slope: Vec<f64>,
}

/// Local slopes of `curve` over a sliding window `width` decades wide (default weighting).
pub fn local_slopes(curve: &Curve, width: f64) -> LocalSlopes {
    let data = LogData::new(curve, &FitOptions::default());
    let x = &data.x;
    let half = 0.5 * width * std::f64::consts::LN_10;
    let mut slope = vec![f64::NAN; x.len()];
    let (mut a, mut b) = (0usize, 0usize);
    for i in 0..x.len() {
        while x[a] < x[i] - half {
            a += 1;
        }
        while b < x.len() && x[b] <= x[i] + half {
            b += 1;
        }
        if b - a >= 3 {
            let sel: Vec<usize> = (a..b).collect();
            if let Some(l) = data.fit(&sel, None) {
                slope[i] = l.b;
            }
        }
    }
    LocalSlopes {
        q: x.iter().map(|v| v.exp()).collect(),
        slope,
    }
}

/// The outcome of the window search.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct WindowSearch {
    /// The widest straight window found inside the search range (NaN when none).
    pub q_min: f64,
    pub q_max: f64,
    /// Its width in decades (0 when none).
    pub decades: f64,
    /// Drift of the slope across it, `2|c₂|W` (NaN when none).
    pub slope_drift: f64,
    /// The width required.
    pub required: f64,
    /// Search range actually used.
    pub search_lo: f64,
    pub search_hi: f64,
    /// True when the window is wide enough to fit.
    pub accepted: bool,
    pub local: LocalSlopes,
}

impl WindowSearch {
    /// The refusal message when no regime was found.
    pub fn refusal(&self) -> String {
        let range = (self.search_hi / self.search_lo).log10();
        if range < self.required {
            return format!(
                "no fractal regime: the search range {:.4} ≤ q ≤ {:.4} (2π/λ to q_hi) spans \
                 {range:.2} decades, less than the {:.2} required; a larger λ widens it",
                self.search_lo, self.search_hi, self.required
            );
        }
        let mut s = format!(
            "no fractal regime: the widest straight range spans {:.2} decades, less than the \
             {:.2} required",
            self.decades, self.required
        );
        if self.decades > 0.0 {
            s.push_str(&format!(
                " (ln S straight between q = {:.4} and {:.4}; ",
                self.q_min, self.q_max
            ));
        } else {
            s.push_str(" (");
        }
        s.push_str(&format!(
            "searched {:.4} ≤ q ≤ {:.4}); a larger λ widens the regime, or lower --min-decades \
             / raise --slope-tol at your own risk",
            self.search_lo, self.search_hi
        ));
        s
    }
}

/// Weighted parabola `y = c₀ + c₁ u + c₂ u²` in `u = x − x̄`: `c₂` and its standard error
/// from the residuals (`dof` degrees of freedom before the three parameters).
fn curvature(x: &[f64], y: &[f64], w: &[f64], dof: usize) -> Option<(f64, f64)> {
    let sw: f64 = w.iter().sum();
    let mx = x.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() / sw;
    let (mut m, mut r) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
    for i in 0..x.len() {
        let u = x[i] - mx;
        let f = Vector3::new(1.0, u, u * u);
        m += w[i] * f * f.transpose();
        r += w[i] * y[i] * f;
    }
    let inv = m.try_inverse()?;
    let c = inv * r;
    let rss: f64 = (0..x.len())
        .map(|i| {
            let u = x[i] - mx;
            w[i] * (y[i] - c[0] - c[1] * u - c[2] * u * u).powi(2)
        })
        .sum();
    let var = if dof > 3 {
        rss / (dof - 3) as f64 * inv[(2, 2)]
    } else {
        f64::INFINITY
    };
    Some((c[2], var.max(0.0).sqrt()))
}

/// Finds the widest window of the search range where ln S is straight in ln q (see the module
/// docs).
pub fn find_window(curve: &Curve, opts: &AutoWindow) -> Result<WindowSearch> {
    opts.validate()?;
    let local = local_slopes(curve, opts.local_decades);
    let data = LogData::new(curve, &opts.fit);
    let lo = opts
        .q_lo
        .unwrap_or_else(|| data.x.first().map_or(f64::NAN, |v| v.exp()));
    let hi = opts.q_hi;
    let idx = data.select(lo.ln() - 1e-12, hi.ln() + 1e-12);
    let (mut best, mut best_w, mut best_drift) = (None, 0.0, f64::NAN);
    for (ka, &a) in idx.iter().enumerate() {
        for &b in &idx[ka + 1..] {
            let width = data.x[b] - data.x[a];
            // candidates narrower than the best so far cannot win; below the required width
            // they only matter for the refusal message
            if width <= best_w * std::f64::consts::LN_10 {
                continue;
            }
            let sel: Vec<usize> = idx[ka..].iter().copied().take_while(|&i| i <= b).collect();
            if sel.len() < 4 {
                continue;
            }
            let x: Vec<f64> = sel.iter().map(|&i| data.x[i]).collect();
            let y: Vec<f64> = sel.iter().map(|&i| data.y[i]).collect();
            let w = data.weights_of(&sel);
            let dof = data.dof(&sel);
            let Some((c2, c2_err)) = curvature(&x, &y, &w, dof) else {
                continue;
            };
            let drift = 2.0 * c2.abs() * width;
            // within the tolerance, or within it give or take one standard error: the scatter
            // of real S(q) bends any parabola a little
            if drift - 2.0 * c2_err * width <= 2.0 * opts.slope_tol {
                best = Some((a, b));
                best_w = width / std::f64::consts::LN_10;
                best_drift = drift;
            }
        }
    }
    let (q_min, q_max) = match best {
        Some((a, b)) => (data.x[a].exp(), data.x[b].exp()),
        None => (f64::NAN, f64::NAN),
    };
    Ok(WindowSearch {
        q_min,
        q_max,
        decades: best_w,
        slope_drift: best_drift,
        required: opts.min_decades,
        search_lo: lo,
        search_hi: hi,
        accepted: best.is_some() && best_w >= opts.min_decades - 1e-12,
        local,
    })
}

/// Finds the fractal window and fits it, or refuses with "no fractal regime: …".
pub fn auto_fit(curve: &Curve, opts: &AutoWindow) -> Result<(PowerLawFit, WindowSearch)> {
    let search = find_window(curve, opts)?;
    if !search.accepted {
        return Err(Error::Param(search.refusal()));
    }
    let fit = fit_power_law_with(curve, search.q_min, search.q_max, &opts.fit)?;
    if fit.d_f < opts.min_d_f {
        return Err(Error::Param(format!(
            "no fractal regime: ln S is straight over {:.4} ≤ q ≤ {:.4} ({:.2} decades) but \
             falls with slope {:.3}, flatter than −{} (d_f = {:.3} ± {:.3}); uncorrelated or \
             homogeneous structure has no fractal dimension",
            fit.q_min, fit.q_max, fit.decades, -fit.d_f, opts.min_d_f, fit.d_f, fit.uncertainty,
        )));
    }
    Ok((fit, search))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fractal::testutil::*;

    #[test]
    fn gaussian_chain_has_fractal_dimension_two() {
        // a long chain: R_g = b √(n/6) ≈ 130 b, a regime of about two decades
        let (n, b) = (100_000, 1.0);
        let q = log_grid(1e-3, 3.0, 120);
        let s: Vec<f64> = q.iter().map(|&v| gaussian_chain(v, n, b)).collect();
        let c = noisy(&q, &s, 11);
        let rg = b * (n as f64 / 6.0).sqrt();
        let opts = AutoWindow {
            q_lo: Some(1.0 / rg),
            ..Default::default()
        };
        let (f, w) = auto_fit(&c, &opts).unwrap();
        assert!(
            (f.d_f - 2.0).abs() < 0.05,
            "d_f = {} ± {}",
            f.d_f,
            f.uncertainty
        );
        assert!(w.decades > 0.8, "regime of {} decades", w.decades);
        // the regime starts well above the rollover and ends before the bond scale
        assert!(
            w.q_min * rg > 2.0 && w.q_max < 1.5,
            "{} … {}",
            w.q_min,
            w.q_max
        );
        assert!(f.uncertainty < 0.05);
    }

    #[test]
    fn short_regime_is_refused() {
        // crossovers where λ = 32 puts them in 3d: 2π/λ ≈ 0.2 and ~1 (R_g = 5 b, b = 1)
        let lambda = 32.0;
        let n = 150;
        let q = log_grid(0.01, 3.0, 100);
        let s: Vec<f64> = q.iter().map(|&v| gaussian_chain(v, n, 1.0)).collect();
        let c = noisy(&q, &s, 12);
        let e = auto_fit(&c, &AutoWindow::for_lambda(lambda)).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("no fractal regime: the search range"),
            "{msg}"
        );
        assert!(msg.contains("less than the 0.80 required"), "{msg}");
        // searched from far below: the plateau is straight but flat, the crossover is not straight
        let e = auto_fit(&c, &AutoWindow::for_lambda(1000.0))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("no fractal regime"), "{e}");
        // the same chain made long enough fits (λ = 200 ⇒ R_g ≈ 32)
        let n = 6000;
        let s: Vec<f64> = q.iter().map(|&v| gaussian_chain(v, n, 1.0)).collect();
        let c = noisy(&q, &s, 13);
        let (f, _) = auto_fit(&c, &AutoWindow::for_lambda(200.0)).unwrap();
        assert!((f.d_f - 2.0).abs() < 0.1, "d_f = {}", f.d_f);
    }
}
