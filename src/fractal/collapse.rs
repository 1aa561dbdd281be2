//! The collapse of S(q) curves onto a reference: the paper's α(β).
//!
//! Curves of different β share one shape when plotted against `q* = α q`. `α` minimises the
//! weighted mean squared difference between `ln S(q)` and the reference's `ln S_ref(α q)`
//! (linear interpolation in log–log) over the overlap, found by a grid search in `ln α` refined
//! by golden section; its error is the larger of the one from the curvature of χ² at the minimum
//! (scaled by `max(1, χ²_red)`) and a bootstrap over the curve's points.

use rand::{Rng, SeedableRng};
use serde::Serialize;

use super::curve::Curve;
use crate::error::{Error, Result};

/// Settings of the collapse search.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CollapseOptions {
    /// Search interval of α.
    pub alpha_min: f64,
    pub alpha_max: f64,
    /// Only points with `q* = α q` in this range are compared (`None`: the reference's span).
    pub q_star_min: Option<f64>,
    pub q_star_max: Option<f64>,
    /// Fewest overlapping points accepted.
    pub min_overlap: usize,
}

impl Default for CollapseOptions {
    fn default() -> Self {
        CollapseOptions {
            alpha_min: 0.1,
            alpha_max: 10.0,
            q_star_min: None,
            q_star_max: None,
            min_overlap: 5,
        }
    }
}

/// The scale factor that collapses one curve onto the reference.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CollapseFit {
    pub label: String,
    /// `q* = α q` puts this curve on the reference.
    pub alpha: f64,
    /// Combined uncertainty of α (larger of the curvature and bootstrap errors).
    pub alpha_err: f64,
    /// From the curvature of χ² at the minimum (scaled by max(1, χ²_red)).
    pub curvature_err: f64,
    pub bootstrap_err: f64,
    /// Points compared at the optimum.
    pub overlap: usize,
    /// Root-mean-square difference in ln S at the optimum.
    pub rms_ln: f64,
    pub chi2_red: f64,
}

impl CollapseFit {
    /// The reference's own entry: α = 1 exactly.
    pub fn identity(curve: &Curve) -> Self {
        CollapseFit {
            label: curve.label.clone(),
            alpha: 1.0,
            alpha_err: 0.0,
            curvature_err: 0.0,
            bootstrap_err: 0.0,
            overlap: curve.usable().len(),
            rms_ln: 0.0,
            chi2_red: 0.0,
        }
    }
}

/// Log–log interpolant of the reference.
struct Reference {
    x: Vec<f64>,
    y: Vec<f64>,
    sig: Vec<f64>,
}

impl Reference {
    fn new(c: &Curve) -> Self {
        let (x, y, sig, _) = c.log_points();
        // merge points of equal q (shells of one |q| from two folding levels)
        let (mut xs, mut ys, mut ss): (Vec<f64>, Vec<f64>, Vec<f64>) = (vec![], vec![], vec![]);
        for i in 0..x.len() {
            if xs.last() == Some(&x[i]) {
                let k = ys.len() - 1;
                ys[k] = 0.5 * (ys[k] + y[i]);
                ss[k] = 0.5 * (ss[k] + sig[i]);
            } else {
                xs.push(x[i]);
                ys.push(y[i]);
                ss.push(sig[i]);
            }
        }
        Reference {
            x: xs,
            y: ys,
            sig: ss,
        }
    }

    /// `(ln S_ref, σ)` at `ln q = x`, `None` outside its span.
    fn at(&self, x: f64) -> Option<(f64, f64)> {
        let n = self.x.len();
        if n < 2 || x < self.x[0] || x > self.x[n - 1] {
            return None;
        }
        let k = self.x.partition_point(|&v| v <= x).clamp(1, n - 1);
        let t = (x - self.x[k - 1]) / (self.x[k] - self.x[k - 1]);
        Some((
            self.y[k - 1] + t * (self.y[k] - self.y[k - 1]),
            self.sig[k - 1] + t * (self.sig[k] - self.sig[k - 1]),
        ))
    }
}

struct Objective<'a> {
    reference: &'a Reference,
    x: Vec<f64>,
    y: Vec<f64>,
    sig: Vec<f64>,
    lo: f64,
    hi: f64,
}

impl Objective<'_> {
    /// (χ², weight sum, overlap, Σ r²) at `a = ln α` over the points `sel`.
    fn eval(&self, a: f64, sel: &[usize]) -> (f64, f64, usize, f64) {
        let (mut chi2, mut wsum, mut m, mut r2) = (0.0, 0.0, 0usize, 0.0);
        for &i in sel {
            let xs = self.x[i] + a;
            if xs < self.lo || xs > self.hi {
                continue;
            }
            if let Some((yr, sr)) = self.reference.at(xs) {
                let var = self.sig[i].powi(2) + sr.powi(2);
                let r = self.y[i] - yr;
                chi2 += r * r / var;
                wsum += 1.0 / var;
                r2 += r * r;
                m += 1;
            }
        }
        (chi2, wsum, m, r2)
    }

    /// Weighted mean squared residual, +∞ with too little overlap.
    fn score(&self, a: f64, sel: &[usize], min_overlap: usize) -> f64 {
        let (chi2, wsum, m, _) = self.eval(a, sel);
        if m < min_overlap {
            f64::INFINITY
        } else {
            chi2 / wsum
        }
    }

    fn best(&self, sel: &[usize], a0: f64, a1: f64, min_overlap: usize) -> Option<f64> {
        let steps = (((a1 - a0) / 0.002).ceil() as usize).max(10);
        let h = (a1 - a0) / steps as f64;
        let (mut best_a, mut best_f) = (f64::NAN, f64::INFINITY);
        for k in 0..=steps {
            let a = a0 + h * k as f64;
            let f = self.score(a, sel, min_overlap);
            if f < best_f {
                best_f = f;
                best_a = a;
            }
        }
        if !best_f.is_finite() {
            return None;
        }
        // golden-section refinement within one grid step either side
        let (mut l, mut r) = (best_a - h, best_a + h);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let mut c = r - g * (r - l);
        let mut d = l + g * (r - l);
        let (mut fc, mut fd) = (
            self.score(c, sel, min_overlap),
            self.score(d, sel, min_overlap),
        );
        for _ in 0..60 {
            if fc < fd {
                r = d;
                d = c;
                fd = fc;
                c = r - g * (r - l);
                fc = self.score(c, sel, min_overlap);
            } else {
                l = c;
                c = d;
                fc = fd;
                d = l + g * (r - l);
                fd = self.score(d, sel, min_overlap);
            }
        }
        let a = 0.5 * (l + r);
        Some(if self.score(a, sel, min_overlap) <= best_f {
            a
        } else {
            best_a
        })
    }
}

/// The α that puts `curve` (plotted against `q* = α q`) on `reference`.
pub fn collapse_alpha(
    reference: &Curve,
    curve: &Curve,
    opts: &CollapseOptions,
) -> Result<CollapseFit> {
    if !(opts.alpha_min > 0.0 && opts.alpha_max > opts.alpha_min && opts.alpha_max.is_finite()) {
        return Err(Error::Param(format!(
            "α search interval [{}, {}]: need 0 < min < max",
            opts.alpha_min, opts.alpha_max
        )));
    }
    let r = Reference::new(reference);
    if r.x.len() < 2 {
        return Err(Error::Param(format!(
            "reference {} has fewer than 2 points with q > 0 and S > 0",
            reference.label_or("curve")
        )));
    }
    let (x, y, sig, _) = curve.log_points();
    let obj = Objective {
        reference: &r,
        x,
        y,
        sig,
        lo: opts.q_star_min.map(f64::ln).unwrap_or(f64::NEG_INFINITY),
        hi: opts.q_star_max.map(f64::ln).unwrap_or(f64::INFINITY),
    };
    let all: Vec<usize> = (0..obj.x.len()).collect();
    let (a0, a1) = (opts.alpha_min.ln(), opts.alpha_max.ln());
    let a = obj.best(&all, a0, a1, opts.min_overlap).ok_or_else(|| {
        Error::Param(format!(
            "{}: no α in [{}, {}] overlaps {} points with the reference; widen --alpha-min/max \
             or the q ranges",
            curve.label_or("curve"),
            opts.alpha_min,
            opts.alpha_max,
            opts.min_overlap
        ))
    })?;
    // a best α on the edge of the search is the search's limit, not a collapse
    let edge = 1e-3 * (a1 - a0);
    if a - a0 < edge || a1 - a < edge {
        return Err(Error::Param(format!(
            "{}: the best α ({:.4}) is at the edge of the search interval [{}, {}]: the curve does \
             not collapse onto the reference inside it (widen --alpha-min/max if a collapse is \
             expected there; a curve without the reference's shape, e.g. noise, has none)",
            curve.label_or("curve"),
            a.exp(),
            opts.alpha_min,
            opts.alpha_max
        )));
    }
    let (chi2, _, m, r2) = obj.eval(a, &all);
    let chi2_red = if m > 1 {
        chi2 / (m - 1) as f64
    } else {
        f64::NAN
    };
    // curvature of χ²(a): σ_a² = 2 / χ²''
    let h = 0.01;
    let c = |t: f64| obj.eval(t, &all).0;
    let d2 = (c(a + h) - 2.0 * chi2 + c(a - h)) / (h * h);
    let curvature = if d2 > 0.0 {
        (2.0 / d2 * chi2_red.max(1.0)).sqrt()
    } else {
        f64::NAN
    };
    // bootstrap over the curve's points
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xc011_a95e);
    let n = all.len();
    let mut boots = Vec::new();
    let mut pick = vec![0usize; n];
    let (b0, b1) = ((a - 0.5).max(a0), (a + 0.5).min(a1));
    for _ in 0..200 {
        for p in pick.iter_mut() {
            *p = rng.random_range(0..n);
        }
        if let Some(ab) = obj.best(&pick, b0, b1, opts.min_overlap) {
            boots.push(ab);
        }
    }
    let boot = if boots.len() > 1 {
        let mean = boots.iter().sum::<f64>() / boots.len() as f64;
        (boots.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (boots.len() - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    let alpha = a.exp();
    let sig_a = curvature.max(boot);
    Ok(CollapseFit {
        label: curve.label.clone(),
        alpha,
        alpha_err: alpha * if sig_a.is_finite() { sig_a } else { f64::NAN },
        curvature_err: alpha * curvature,
        bootstrap_err: alpha * boot,
        overlap: m,
        rms_ln: (r2 / m.max(1) as f64).sqrt(),
        chi2_red,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fractal::testutil::*;

    /// A paper-like S(q): plateau below 2π/λ, q^−2 regime, crossover to 1 and a bump at q ~ 2π.
    fn paper_like(q: f64) -> f64 {
        let xi = 20.0;
        1.0 + 300.0 / (1.0 + (q * xi).powi(2)) + 0.6 * (-(q - 6.0).powi(2) / 0.8).exp()
    }

    /// A curve whose shift lies outside the search interval is refused, not reported at the edge.
    #[test]
    fn alpha_beyond_the_search_interval_is_refused() {
        let qr = log_grid(0.01, 10.0, 150);
        let sr: Vec<f64> = qr.iter().map(|&v| paper_like(v)).collect();
        let reference = noisy(&qr, &sr, 20).with_label("β = 3.8");
        let q = log_grid(0.002, 8.0, 130);
        let s: Vec<f64> = q.iter().map(|&v| paper_like(20.0 * v)).collect();
        let c = noisy(&q, &s, 41).with_label("α = 20");
        let e = collapse_alpha(&reference, &c, &CollapseOptions::default()).unwrap_err();
        assert!(e.to_string().contains("edge of the search interval"), "{e}");
        let wide = CollapseOptions {
            alpha_max: 40.0,
            ..CollapseOptions::default()
        };
        let f = collapse_alpha(&reference, &c, &wide).unwrap();
        assert!((f.alpha / 20.0 - 1.0).abs() < 0.05, "{}", f.alpha);
    }

    #[test]
    fn collapse_recovers_the_papers_alphas() {
        let qr = log_grid(0.01, 10.0, 150);
        let sr: Vec<f64> = qr.iter().map(|&v| paper_like(v)).collect();
        let reference = noisy(&qr, &sr, 20).with_label("β = 3.8");
        for (k, alpha) in [1.00, 1.06, 1.13, 1.46, 2.21, 3.61].into_iter().enumerate() {
            // a different q grid per curve, S(α q) of the reference
            let q = log_grid(0.013 + 0.001 * k as f64, 8.0, 110);
            let s: Vec<f64> = q.iter().map(|&v| paper_like(alpha * v)).collect();
            let c = noisy(&q, &s, 30 + k as u64).with_label(format!("α = {alpha}"));
            let f = collapse_alpha(&reference, &c, &CollapseOptions::default()).unwrap();
            assert!(
                (f.alpha / alpha - 1.0).abs() < 0.02,
                "α = {alpha}: found {} ± {}",
                f.alpha,
                f.alpha_err
            );
            assert!(
                (f.alpha - alpha).abs() < 4.0 * f.alpha_err + 1e-3,
                "α = {alpha}: {} ± {} does not cover the truth",
                f.alpha,
                f.alpha_err
            );
            assert!(f.overlap >= 50);
        }
        // no overlap at all is an error, not a number
        let far: Vec<f64> = log_grid(1e3, 1e4, 20);
        let s: Vec<f64> = far.iter().map(|_| 1.0).collect();
        let c = Curve::new(far, s).unwrap();
        assert!(collapse_alpha(&reference, &c, &CollapseOptions::default()).is_err());
    }
}
