//! Fractal dimension from the static structure factor, and the collapse of S(q) curves.
//!
//! Between the rollover at `q ≈ 2π/λ` (the largest particles set the only large length) and
//! `q ≈ 1` (the smallest), jammed power-law packings have `S(q) ~ q^−d_f`. The exponent is the
//! slope of `ln S` against `ln q`, fitted by **weighted least squares** over a window:
//! each point's error on `ln S` is `err/S` from the binned standard error (delta method), or
//! `1/√count` where only the number of wave vectors is known (`|ρ_q|²/N` of one vector is
//! exponentially distributed, so a mean of `n` of them has relative error `1/√n`), or uniform.
//! The regression error is scaled by `max(1, χ²_red)` (by `χ²_red` for unweighted points), so
//! that a curve that is not a pure power law in the window reports a larger error rather than a
//! false precision. Two further
//! uncertainties are reported: a seeded **pairs bootstrap** over the window's points, and the
//! **window variation** (half the spread of `d_f` when each end moves by ±0.1 decade).
//!
//! **Automatic window.** The local slope at each point is the weighted slope over a sliding
//! window (default 0.25 decades). Within the search range `[2π/λ, ~1]` the widest contiguous
//! run of points whose local slopes all lie within `±tol` of each other's midpoint is the
//! fractal regime; when it spans fewer decades than required the fit is refused with
//! "no fractal regime: …" instead of returning an exponent fitted to a crossover (the paper's
//! β = 3.3, λ = 32 packings in 3d are such a case).
//!
//! **Collapse.** Curves collapse onto a reference when plotted against `q* = α q`: `α` minimises
//! the weighted mean squared difference between `ln S(q)` and the reference's `ln S_ref(α q)`
//! (linear interpolation in log–log) over the overlap, found by a grid search in `ln α` refined
//! by golden section; its error comes from the curvature of χ² at the minimum and a bootstrap.
//!
//! S(q) tables are read by column name with aliases (`q`; `S`, `s`, `sq`; `S_err`, `err`, `sem`,
//! `stderr`; `count`, `n`), so the CSV written by `powerjam sq` and hand-made tables both work.

use std::path::Path;

use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::error::{Error, Result};

/// A structure-factor curve: `S` at `q`, optionally with standard errors and vector counts.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    pub label: String,
    pub q: Vec<f64>,
    pub s: Vec<f64>,
    /// Standard error of each `S`.
    pub err: Option<Vec<f64>>,
    /// Number of wave vectors averaged into each `S`.
    pub count: Option<Vec<f64>>,
}

/// Column-name aliases accepted in S(q) tables (compared case-insensitively).
pub const Q_ALIASES: &[&str] = &["q", "q_mean", "mean_q", "qmean", "k"];
pub const S_ALIASES: &[&str] = &["s", "sq", "s(q)", "s_mean", "mean_s", "smean", "s_q"];
pub const ERR_ALIASES: &[&str] = &[
    "err", "sem", "stderr", "std_err", "s_err", "se", "error", "sigma",
];
pub const COUNT_ALIASES: &[&str] = &["count", "n", "nvec", "n_vectors", "vectors", "nq"];

impl Curve {
    /// A curve from `q` and `S` (equal lengths, finite values).
    pub fn new(q: Vec<f64>, s: Vec<f64>) -> Result<Self> {
        check_column("q", &q, q.len(), false)?;
        check_column("S", &s, q.len(), false)?;
        Ok(Curve {
            label: String::new(),
            q,
            s,
            err: None,
            count: None,
        })
    }

    /// From slices, with optional errors and counts.
    pub fn from_slices(
        q: &[f64],
        s: &[f64],
        err: Option<&[f64]>,
        count: Option<&[f64]>,
    ) -> Result<Self> {
        let mut c = Curve::new(q.to_vec(), s.to_vec())?;
        if let Some(e) = err {
            c = c.with_err(e.to_vec())?;
        }
        if let Some(n) = count {
            c = c.with_count(n.to_vec())?;
        }
        Ok(c)
    }

    /// Standard errors of S (NaN where unknown: such points get the median relative error).
    pub fn with_err(mut self, err: Vec<f64>) -> Result<Self> {
        check_column("err", &err, self.q.len(), true)?;
        self.err = Some(err);
        Ok(self)
    }

    /// Wave vectors per point (NaN where unknown).
    pub fn with_count(mut self, count: Vec<f64>) -> Result<Self> {
        check_column("count", &count, self.q.len(), true)?;
        self.count = Some(count);
        Ok(self)
    }

    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.q.len()
    }
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }

    /// Reads a CSV table by column names (see [`Q_ALIASES`] …); `#` lines are comments.
    /// Extra columns (e.g. `level`) are ignored. The label is the file stem.
    pub fn read_csv(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse_csv(path, &text)
    }

    /// Parses CSV text (see [`Curve::read_csv`]); `path` names the source in errors.
    pub fn parse_csv(path: &Path, text: &str) -> Result<Self> {
        let mut rdr = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .flexible(false)
            .from_reader(text.as_bytes());
        let headers = rdr
            .headers()
            .map_err(|e| Error::parse(path, 1, format!("cannot read the CSV header: {e}")))?
            .clone();
        let names: Vec<String> = headers.iter().map(|h| h.to_ascii_lowercase()).collect();
        let find = |aliases: &[&str]| names.iter().position(|h| aliases.contains(&h.as_str()));
        let header_line = text
            .lines()
            .position(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
            .map(|k| k as u64 + 1)
            .unwrap_or(1);
        let qi = find(Q_ALIASES).ok_or_else(|| {
            Error::parse(
                path,
                header_line,
                format!(
                    "no q column among {:?}; name it one of {Q_ALIASES:?}",
                    headers.iter().collect::<Vec<_>>()
                ),
            )
        })?;
        let si = find(S_ALIASES).ok_or_else(|| {
            Error::parse(
                path,
                header_line,
                format!(
                    "no S column among {:?}; name it one of S, s, sq, s_mean",
                    headers.iter().collect::<Vec<_>>()
                ),
            )
        })?;
        let ei = find(ERR_ALIASES);
        let ni = find(COUNT_ALIASES);
        let (mut q, mut s, mut e, mut n) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for rec in rdr.records() {
            let rec = rec.map_err(|err| {
                let line = err.position().map(|p| p.line()).unwrap_or(0);
                Error::parse(path, line, format!("malformed CSV row: {err}"))
            })?;
            let line = rec.position().map(|p| p.line()).unwrap_or(0);
            let get = |k: usize, name: &str, optional: bool| -> Result<f64> {
                let field = rec.get(k).unwrap_or("");
                // `powerjam sq` leaves S_err empty where it does not apply (a single vector)
                if optional && field.is_empty() {
                    return Ok(f64::NAN);
                }
                let v: f64 = field.parse().map_err(|_| {
                    Error::parse(
                        path,
                        line,
                        format!("column {name}: {field:?} is not a number"),
                    )
                })?;
                if !v.is_finite() {
                    return Err(Error::parse(
                        path,
                        line,
                        format!("column {name}: {field} is not finite; remove the row or recompute S(q)"),
                    ));
                }
                Ok(v)
            };
            q.push(get(qi, &headers[qi], false)?);
            s.push(get(si, &headers[si], false)?);
            if let Some(k) = ei {
                e.push(get(k, &headers[k], true)?);
            }
            if let Some(k) = ni {
                n.push(get(k, &headers[k], true)?);
            }
        }
        if q.is_empty() {
            return Err(Error::parse(path, header_line, "the table has no rows"));
        }
        let label = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        Ok(Curve {
            label,
            q,
            s,
            err: ei.map(|_| e),
            count: ni.map(|_| n),
        })
    }

    /// Standard error of `ln S` at each point and the weighting scheme it came from.
    pub fn sigma_log(&self) -> (Vec<f64>, Weighting) {
        let n = self.len();
        let mut scheme = Weighting::Uniform;
        let mut sig = vec![1.0; n];
        if let Some(err) = &self.err {
            scheme = Weighting::StandardError;
            for i in 0..n {
                let rel = err[i] / self.s[i];
                sig[i] = if rel.is_finite() && rel > 0.0 {
                    rel
                } else {
                    match &self.count {
                        Some(c) if c[i] >= 1.0 => 1.0 / c[i].sqrt(),
                        _ => f64::NAN,
                    }
                };
            }
            // points whose error is unknown get the median relative error of the others
            let mut known: Vec<f64> = sig.iter().copied().filter(|v| v.is_finite()).collect();
            known.sort_by(|a, b| a.total_cmp(b));
            let fill = known.get(known.len() / 2).copied().unwrap_or(1.0);
            for v in sig.iter_mut() {
                if !v.is_finite() {
                    *v = fill;
                }
            }
        } else if let Some(c) = &self.count {
            scheme = Weighting::VectorCount;
            for i in 0..n {
                sig[i] = 1.0 / c[i].max(1.0).sqrt();
            }
        }
        (sig, scheme)
    }

    /// Indices of points usable in log space (`q > 0`, `S > 0`), sorted by `q`.
    fn usable(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.len())
            .filter(|&i| self.q[i] > 0.0 && self.s[i] > 0.0)
            .collect();
        idx.sort_by(|&a, &b| self.q[a].total_cmp(&self.q[b]));
        idx
    }

    /// `(ln q, ln S, σ_lnS)` of the usable points, sorted by `q`.
    fn log_points(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Weighting) {
        let (sig, scheme) = self.sigma_log();
        let idx = self.usable();
        (
            idx.iter().map(|&i| self.q[i].ln()).collect(),
            idx.iter().map(|&i| self.s[i].ln()).collect(),
            idx.iter().map(|&i| sig[i]).collect(),
            scheme,
        )
    }
}

fn check_column(name: &str, v: &[f64], n: usize, nan_is_unknown: bool) -> Result<()> {
    if v.len() != n {
        return Err(Error::Param(format!(
            "column {name} has {} values but q has {n}",
            v.len()
        )));
    }
    if let Some(k) = v
        .iter()
        .position(|x| !(x.is_finite() || nan_is_unknown && x.is_nan()))
    {
        return Err(Error::Param(format!(
            "column {name}: value {} at row {k} is not finite",
            v[k]
        )));
    }
    Ok(())
}

/// How the points of a fit were weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Weighting {
    /// From the standard errors of S (σ_lnS = err/S).
    StandardError,
    /// From the vector counts (σ_lnS = 1/√count).
    VectorCount,
    /// All points equal.
    Uniform,
}

/// Weighted straight line `y = a + b x`.
#[derive(Clone, Copy, Debug)]
struct Line {
    a: f64,
    b: f64,
    /// Variance of `b` from the weights alone (absolute σ).
    var_b: f64,
    chi2: f64,
    points: usize,
}

fn wls(x: &[f64], y: &[f64], sig: &[f64]) -> Option<Line> {
    let n = x.len();
    if n < 2 {
        return None;
    }
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let w = 1.0 / (sig[i] * sig[i]);
        sw += w;
        sx += w * x[i];
        sy += w * y[i];
    }
    let (mx, my) = (sx / sw, sy / sw);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for i in 0..n {
        let w = 1.0 / (sig[i] * sig[i]);
        sxx += w * (x[i] - mx) * (x[i] - mx);
        sxy += w * (x[i] - mx) * (y[i] - my);
    }
    // also catches a NaN sum
    if sxx.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let chi2 = (0..n)
        .map(|i| ((y[i] - a - b * x[i]) / sig[i]).powi(2))
        .sum();
    Some(Line {
        a,
        b,
        var_b: 1.0 / sxx,
        chi2,
        points: n,
    })
}

/// A power-law fit `S = A q^−d_f` over a window.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PowerLawFit {
    /// The fractal dimension `d_f` (minus the log–log slope).
    pub d_f: f64,
    /// Regression standard error of `d_f`, scaled by `max(1, χ²_red)` (by `χ²_red` when the
    /// points carry no errors).
    pub stderr: f64,
    /// Standard deviation of `d_f` over bootstrap resamples of the window's points.
    pub bootstrap_err: f64,
    /// Half the spread of `d_f` when each window end moves by ±0.1 decade.
    pub window_err: f64,
    /// Combined uncertainty `√(max(stderr, bootstrap)² + window_err²)`.
    pub uncertainty: f64,
    /// Amplitude `A`.
    pub amplitude: f64,
    pub q_min: f64,
    pub q_max: f64,
    /// Width of the window in decades, `log₁₀(q_max/q_min)` over the points used.
    pub decades: f64,
    pub points: usize,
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
/// Bootstrap resamples.
const BOOTSTRAP: usize = 1000;
/// Shift of each window end in the window-variation uncertainty (decades).
const WINDOW_SHIFT: f64 = 0.1;

/// Fits `S = A q^−d_f` over `q_min ≤ q ≤ q_max`.
pub fn fit_power_law(curve: &Curve, q_min: f64, q_max: f64) -> Result<PowerLawFit> {
    if !(q_min.is_finite() && q_max.is_finite() && q_min > 0.0 && q_max > q_min) {
        return Err(Error::Param(format!(
            "fit window --qmin {q_min} --qmax {q_max}: need 0 < qmin < qmax (the paper uses \
             0.08 and 0.8 in 3d)"
        )));
    }
    let (x, y, sig, scheme) = curve.log_points();
    let (lo, hi) = (q_min.ln(), q_max.ln());
    let sel: Vec<usize> = (0..x.len()).filter(|&i| x[i] >= lo && x[i] <= hi).collect();
    if sel.len() < MIN_FIT_POINTS {
        return Err(Error::Param(format!(
            "fit window {q_min} ≤ q ≤ {q_max} holds {} usable points of {}{}; widen it (at \
             least {MIN_FIT_POINTS} are needed)",
            sel.len(),
            curve.label_or("the curve"),
            data_range(&x)
        )));
    }
    let main = fit_indices(&x, &y, &sig, &sel).ok_or_else(|| {
        Error::Param(format!(
            "all points of the window {q_min} ≤ q ≤ {q_max} share one q; widen it"
        ))
    })?;
    let boot = bootstrap(&x, &y, &sig, &sel);
    // window variation: each end moved by -shift, 0, +shift (in decades)
    let mut spread: Vec<f64> = Vec::new();
    let step = WINDOW_SHIFT * std::f64::consts::LN_10;
    for dl in [-step, 0.0, step] {
        for dh in [-step, 0.0, step] {
            let (l, h) = (lo + dl, hi + dh);
            let s: Vec<usize> = (0..x.len()).filter(|&i| x[i] >= l && x[i] <= h).collect();
            if s.len() >= MIN_FIT_POINTS {
                if let Some(f) = fit_indices(&x, &y, &sig, &s) {
                    spread.push(-f.b);
                }
            }
        }
    }
    let window_err = if spread.len() > 1 {
        let mx = spread.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mn = spread.iter().cloned().fold(f64::INFINITY, f64::min);
        0.5 * (mx - mn)
    } else {
        0.0
    };
    let dof = main.points.saturating_sub(2);
    let chi2_red = if dof > 0 {
        main.chi2 / dof as f64
    } else {
        f64::NAN
    };
    // uniform weights carry no scale: the residuals set it; known errors are only inflated
    let scale = match (chi2_red.is_finite(), scheme) {
        (false, _) => 1.0,
        (true, Weighting::Uniform) => chi2_red,
        (true, _) => chi2_red.max(1.0),
    };
    let stderr = (main.var_b * scale).sqrt();
    let xs: Vec<f64> = sel.iter().map(|&i| x[i]).collect();
    let (xmin, xmax) = (xs[0], xs[xs.len() - 1]);
    Ok(PowerLawFit {
        d_f: -main.b,
        stderr,
        bootstrap_err: boot,
        window_err,
        uncertainty: (stderr.max(boot).powi(2) + window_err.powi(2)).sqrt(),
        amplitude: main.a.exp(),
        q_min: xmin.exp(),
        q_max: xmax.exp(),
        decades: (xmax - xmin) / std::f64::consts::LN_10,
        points: main.points,
        chi2_red,
        weighting: scheme,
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

fn fit_indices(x: &[f64], y: &[f64], sig: &[f64], sel: &[usize]) -> Option<Line> {
    let xs: Vec<f64> = sel.iter().map(|&i| x[i]).collect();
    let ys: Vec<f64> = sel.iter().map(|&i| y[i]).collect();
    let ss: Vec<f64> = sel.iter().map(|&i| sig[i]).collect();
    wls(&xs, &ys, &ss)
}

fn bootstrap(x: &[f64], y: &[f64], sig: &[f64], sel: &[usize]) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed_f4ac);
    let m = sel.len();
    let mut slopes = Vec::with_capacity(BOOTSTRAP);
    let mut pick = vec![0usize; m];
    for _ in 0..BOOTSTRAP {
        for p in pick.iter_mut() {
            *p = sel[rng.random_range(0..m)];
        }
        if let Some(f) = fit_indices(x, y, sig, &pick) {
            slopes.push(f.b);
        }
    }
    if slopes.len() < 2 {
        return f64::NAN;
    }
    let mean = slopes.iter().sum::<f64>() / slopes.len() as f64;
    (slopes.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (slopes.len() - 1) as f64).sqrt()
}

fn data_range(x: &[f64]) -> String {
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

impl Curve {
    fn label_or<'a>(&'a self, default: &'a str) -> &'a str {
        if self.label.is_empty() {
            default
        } else {
            &self.label
        }
    }
}

/// Settings of the automatic fractal-window search.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct AutoWindow {
    /// Lower end of the search range (`2π/λ`; the data's smallest q when `None`).
    pub q_lo: Option<f64>,
    /// Upper end of the search range (~1, the smallest particle).
    pub q_hi: f64,
    /// Half-width of the band the local slopes must stay in.
    pub slope_tol: f64,
    /// Minimum width of the regime, in decades.
    pub min_decades: f64,
    /// Width of the sliding window of the local slope, in decades.
    pub local_decades: f64,
}

impl Default for AutoWindow {
    fn default() -> Self {
        AutoWindow {
            q_lo: None,
            q_hi: 1.0,
            slope_tol: 0.1,
            min_decades: 0.6,
            local_decades: 0.25,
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

/// Local slopes of `curve` over a sliding window `width` decades wide.
pub fn local_slopes(curve: &Curve, width: f64) -> LocalSlopes {
    let (x, y, sig, _) = curve.log_points();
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
            if let Some(l) = wls(&x[a..b], &y[a..b], &sig[a..b]) {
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
    /// The widest constant-slope range found inside the search range (NaN when none).
    pub q_min: f64,
    pub q_max: f64,
    /// Its width in decades (0 when none).
    pub decades: f64,
    /// The width required.
    pub required: f64,
    /// Search range actually used.
    pub search_lo: f64,
    pub search_hi: f64,
    /// True when the range is wide enough to fit.
    pub accepted: bool,
    pub local: LocalSlopes,
}

impl WindowSearch {
    /// The refusal message when no regime was found.
    pub fn refusal(&self) -> String {
        let mut s = format!(
            "no fractal regime: the constant-slope range spans {:.2} decades, less than the {:.2} \
             required",
            self.decades, self.required
        );
        if self.decades > 0.0 {
            s.push_str(&format!(
                " (local slope constant between q = {:.4} and {:.4}",
                self.q_min, self.q_max
            ));
        } else {
            s.push_str(" (");
        }
        s.push_str(&format!(
            "{}searched {:.4} ≤ q ≤ {:.4}); a larger λ widens the regime, or lower --min-decades \
             / raise --slope-tol at your own risk",
            if self.decades > 0.0 { "; " } else { "" },
            self.search_lo,
            self.search_hi
        ));
        s
    }
}

/// Finds the widest range of the search interval where the local slope is constant within
/// `±slope_tol`.
pub fn find_window(curve: &Curve, opts: &AutoWindow) -> Result<WindowSearch> {
    opts.validate()?;
    let local = local_slopes(curve, opts.local_decades);
    let lo = opts
        .q_lo
        .unwrap_or_else(|| local.q.first().copied().unwrap_or(f64::NAN));
    let hi = opts.q_hi;
    let idx: Vec<usize> = (0..local.q.len())
        .filter(|&i| local.q[i] >= lo * (1.0 - 1e-12) && local.q[i] <= hi * (1.0 + 1e-12))
        .collect();
    let (mut best, mut best_w) = (None, 0.0);
    // widest run [a, b] of consecutive points with finite slopes within a band of 2·tol
    for (ka, &a) in idx.iter().enumerate() {
        if !local.slope[a].is_finite() {
            continue;
        }
        let (mut mn, mut mx) = (local.slope[a], local.slope[a]);
        for &b in &idx[ka + 1..] {
            let s = local.slope[b];
            if !s.is_finite() {
                break;
            }
            mn = mn.min(s);
            mx = mx.max(s);
            if mx - mn > 2.0 * opts.slope_tol {
                break;
            }
            let w = (local.q[b] / local.q[a]).log10();
            if w > best_w {
                best_w = w;
                best = Some((a, b));
            }
        }
    }
    let (q_min, q_max) = match best {
        Some((a, b)) => (local.q[a], local.q[b]),
        None => (f64::NAN, f64::NAN),
    };
    Ok(WindowSearch {
        q_min,
        q_max,
        decades: best_w,
        required: opts.min_decades,
        search_lo: lo,
        search_hi: hi,
        accepted: best.is_some() && best_w >= opts.min_decades,
        local,
    })
}

/// Finds the fractal window and fits it, or refuses with "no fractal regime: …".
pub fn auto_fit(curve: &Curve, opts: &AutoWindow) -> Result<(PowerLawFit, WindowSearch)> {
    let search = find_window(curve, opts)?;
    if !search.accepted {
        return Err(Error::Param(search.refusal()));
    }
    let fit = fit_power_law(curve, search.q_min, search.q_max)?;
    Ok((fit, search))
}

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
    use rand_distr_free::gamma_mean;

    /// Means of `n` exponential variates have a Gamma(n, S/n) law: the noise of a binned S(q).
    mod rand_distr_free {
        use rand::Rng;
        pub fn gamma_mean<R: Rng>(rng: &mut R, mean: f64, n: usize) -> f64 {
            let mut s = 0.0;
            for _ in 0..n {
                s -= (1.0 - rng.random::<f64>()).ln();
            }
            mean * s / n as f64
        }
    }

    /// Orientation-averaged S(q) of a discrete Gaussian chain of `n` beads with bond length b:
    /// `1 + (2/n) Σ_k (n − k) exp(−k q² b²/6)`, a mass fractal of dimension 2 between
    /// `1/R_g` and `1/b`.
    fn gaussian_chain(q: f64, n: usize, b: f64) -> f64 {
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

    fn log_grid(q0: f64, q1: f64, m: usize) -> Vec<f64> {
        (0..m)
            .map(|k| q0 * (q1 / q0).powf(k as f64 / (m - 1) as f64))
            .collect()
    }

    /// A noisy binned S(q): `count ∝ q²` vectors per bin (shells), standard errors from the
    /// Gamma law.
    fn noisy(q: &[f64], s: &[f64], seed: u64) -> Curve {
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

    #[test]
    fn exact_power_law_is_recovered_with_tiny_errors() {
        let q = log_grid(0.01, 1.0, 40);
        let s: Vec<f64> = q.iter().map(|v| 3.0 * v.powf(-1.34)).collect();
        let f = fit_slices(&q, &s, None, None, 0.02, 0.5).unwrap();
        assert!((f.d_f - 1.34).abs() < 1e-12);
        assert!((f.amplitude - 3.0).abs() < 1e-10);
        assert!(f.stderr < 1e-10 && f.window_err < 1e-10);
        assert_eq!(f.weighting, Weighting::Uniform);
        assert!((f.decades - (f.q_max / f.q_min).log10()).abs() < 1e-12);
        assert!(f.q_min >= 0.02 && f.q_max <= 0.5);
    }

    #[test]
    fn noisy_power_law_error_bars_cover_the_truth() {
        // 40 independent noisy curves: the stated error must cover the truth most of the time
        let q = log_grid(0.02, 2.0, 50);
        let s: Vec<f64> = q.iter().map(|v| 0.5 * v.powf(-2.0)).collect();
        let mut covered = 0;
        let mut bias = 0.0;
        for seed in 0..40 {
            let c = noisy(&q, &s, seed);
            let f = fit_power_law(&c, 0.05, 1.0).unwrap();
            assert_eq!(f.weighting, Weighting::StandardError);
            if (f.d_f - 2.0).abs() < 2.0 * f.stderr.max(f.bootstrap_err) {
                covered += 1;
            }
            bias += f.d_f - 2.0;
            assert!((f.d_f - 2.0).abs() < 0.05);
        }
        assert!(covered >= 34, "2σ covered only {covered}/40");
        assert!((bias / 40.0).abs() < 0.01);
    }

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
            msg.starts_with("no fractal regime: the constant-slope range spans"),
            "{msg}"
        );
        assert!(msg.contains("less than the 0.60 required"), "{msg}");
        // the same chain made long enough fits (λ = 200 ⇒ R_g ≈ 32)
        let n = 6000;
        let s: Vec<f64> = q.iter().map(|&v| gaussian_chain(v, n, 1.0)).collect();
        let c = noisy(&q, &s, 13);
        let (f, _) = auto_fit(&c, &AutoWindow::for_lambda(200.0)).unwrap();
        assert!((f.d_f - 2.0).abs() < 0.1, "d_f = {}", f.d_f);
    }

    #[test]
    fn csv_is_read_by_column_name() {
        let p = Path::new("sq.csv");
        let text = "# from powerjam sq\nlevel,q,S,sem,count\n1,0.1,10,0.5,12\n1,0.2,4,0.1,40\n";
        let c = Curve::parse_csv(p, text).unwrap();
        assert_eq!(c.q, vec![0.1, 0.2]);
        assert_eq!(c.s, vec![10.0, 4.0]);
        assert_eq!(c.err, Some(vec![0.5, 0.1]));
        assert_eq!(c.count, Some(vec![12.0, 40.0]));
        assert_eq!(c.label, "sq");
        // the table `powerjam sq` writes, with an empty S_err where a bin holds one vector
        let sq = "q_lo,q_hi,q,S,S_err,count,level,alias_bias\n\
                  0.1,0.12,0.11,5.0,,1,1,\n0.12,0.14,0.13,4.0,0.4,6,1,1e-9\n";
        let c = Curve::parse_csv(p, sq).unwrap();
        assert_eq!(c.q, vec![0.11, 0.13]);
        assert!(c.err.as_ref().unwrap()[0].is_nan());
        assert_eq!(c.err.as_ref().unwrap()[1], 0.4);
        assert_eq!(c.count, Some(vec![1.0, 6.0]));
        let (sig, w) = c.sigma_log();
        assert_eq!(w, Weighting::StandardError);
        assert_eq!(sig, vec![1.0, 0.1], "a lone vector has relative error 1");
        let e = Curve::parse_csv(p, "q,S\n1,\n").unwrap_err().to_string();
        assert!(e.contains("sq.csv:2"), "{e}");
        let c = Curve::parse_csv(p, "Q, s\n1,2\n").unwrap();
        assert!(c.err.is_none() && c.count.is_none());
        let e = Curve::parse_csv(p, "x,y\n1,2\n").unwrap_err().to_string();
        assert!(e.contains("sq.csv:1") && e.contains("no q column"), "{e}");
        let e = Curve::parse_csv(p, "q,S\n1,2\n2,nan\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sq.csv:3") && e.contains("not finite"), "{e}");
        let e = Curve::parse_csv(p, "q,S\n1,2\n2,abc\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sq.csv:3") && e.contains("not a number"), "{e}");
        let e = Curve::parse_csv(p, "q,S\n1,2\n2\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sq.csv:3"), "{e}");
        assert!(Curve::parse_csv(p, "q,S\n").is_err());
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

    /// A paper-like S(q): plateau below 2π/λ, q^−2 regime, crossover to 1 and a bump at q ~ 2π.
    fn paper_like(q: f64) -> f64 {
        let xi = 20.0;
        1.0 + 300.0 / (1.0 + (q * xi).powi(2)) + 0.6 * (-(q - 6.0).powi(2) / 0.8).exp()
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
