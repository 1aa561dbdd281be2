//! Spreading kernels of the grid methods and their Fourier transforms.
//!
//! A grid method spreads each point onto the `w` nearest grid nodes per axis with weights
//! `ψ(l − x)` (x the point in grid units), takes an FFT, and divides mode `k` by the kernel's
//! transform `ψ̂(k/m)`. What is left over is aliasing: the images `ψ̂(k/m + r)`, `r ≠ 0`, that
//! the grid folds onto mode `k`.
//!
//! * [`EsKernel`], the "exponential of semicircle" `φ(z) = exp(β(√(1−z²) − 1))` on `|z| ≤ 1`
//!   scaled to width `w` (Barnett, Magland & af Klinteberg, the FINUFFT kernel). Its transform
//!   is concentrated in `|ξ| < β/(2π w)·…`, so with an upsampled grid (`σ = m / modes > 1`)
//!   the aliased images are ≈ `e^{−β}` of the main term: the width is set by the tolerance,
//!   `w ≈ ln(1/ε) / (π √(1 − 1/σ))` (`⌈log₁₀(1/ε)⌉ + 1` at `σ = 2`) and
//!   `β = 0.97 π w (1 − 1/(2σ))` (`≈ 2.30 w` at `σ = 2`). Weights are evaluated per axis by
//!   piecewise polynomials (Horner) fitted once per kernel, so a point costs `d·w` polynomial
//!   evaluations and no `exp`; `ψ̂` is integrated numerically by Gauss–Legendre quadrature.
//! * [`BSpline`] of order 2 (cloud-in-cell) or 3 (triangular-shaped cloud), whose transform is
//!   `sinc^p(πξ)`. They are the classical cheap estimators: with no upsampling their aliasing
//!   near the Nyquist mode is of order one, and [`Kernel::white_noise_alias`] gives its size
//!   for an uncorrelated signal, `Σ_r ψ̂²(ξ + r)/ψ̂²(ξ) − 1`, in closed form.

use std::f64::consts::PI;

/// Widest kernel supported (FINUFFT's limit; enough for 1e-14).
pub const MAX_WIDTH: usize = 16;

/// A separable spreading kernel, evaluated per axis.
pub trait Kernel: Sync + Send {
    /// Number of grid nodes a point touches per axis.
    fn width(&self) -> usize;
    /// For a point at grid coordinate `x`, fills `out[i] = ψ(l0 + i − x)` for `i < width` and
    /// returns the first node `l0` (not yet wrapped into the grid).
    fn weights(&self, x: f64, out: &mut [f64; MAX_WIDTH]) -> i64;
    /// `ψ̂(ξ) = ∫ ψ(u) e^{2πiξu} du` (real and even).
    fn fourier(&self, xi: f64) -> f64;
    /// `Σ_r ψ̂²(ξ + r) / ψ̂²(ξ)` — the factor by which aliasing multiplies the power of an
    /// uncorrelated signal at `ξ = k/m` — when it is not negligible by construction.
    fn white_noise_alias(&self, _xi: f64) -> Option<f64> {
        None
    }
    /// Short description for reports.
    fn describe(&self) -> String;
}

/// Width and shape `(w, β)` of the ES kernel for tolerance `tol` on a grid upsampled by
/// `sigma`.
pub fn es_parameters(tol: f64, sigma: f64) -> (usize, f64) {
    let tol = tol.clamp(1e-15, 0.5);
    let sigma = sigma.max(1.05);
    let w = ((1.0 / tol).ln() / (PI * (1.0 - 1.0 / sigma).sqrt())).ceil() as usize;
    let w = w.clamp(2, MAX_WIDTH);
    let beta = 0.97 * PI * w as f64 * (1.0 - 0.5 / sigma);
    (w, beta)
}

/// The exponential-of-semicircle kernel of width `w` (grid nodes) and shape `β`.
#[derive(Clone, Debug)]
pub struct EsKernel {
    w: usize,
    beta: f64,
    /// Horner coefficients, highest degree first: weight `i` at offset `t ∈ [0, 1)` is
    /// `Σ_k coef[k][i] v^(deg−k)` with `v = 2t − 1`.
    coef: Vec<[f64; MAX_WIDTH]>,
    /// Gauss–Legendre nodes and weights on `[0, 1]` for `ψ̂`.
    quad: Vec<(f64, f64)>,
    fit_error: f64,
}

impl EsKernel {
    /// The kernel for tolerance `tol` at upsampling `sigma`.
    pub fn for_tolerance(tol: f64, sigma: f64) -> Self {
        let (w, beta) = es_parameters(tol, sigma);
        Self::new(w, beta, (0.01 * tol).max(1e-15))
    }

    /// Kernel of width `w` and shape `beta`, with the polynomial weights fitted to
    /// `fit_tol` (absolute, the kernel's maximum being 1) or as close as degree 24 allows.
    pub fn new(w: usize, beta: f64, fit_tol: f64) -> Self {
        assert!(
            (2..=MAX_WIDTH).contains(&w),
            "kernel width {w} out of 2..=16"
        );
        // The weights have a square-root edge of height e^{−β} at the ends of the support, so
        // the error levels off at a fraction of that; take the lowest degree near the floor.
        let fits: Vec<(Vec<[f64; MAX_WIDTH]>, f64)> = ((w + 1).min(24)..=24)
            .map(|deg| {
                let coef = fit_horner(w, beta, deg);
                let err = horner_error(w, beta, &coef);
                (coef, err)
            })
            .collect();
        let floor = fits.iter().map(|f| f.1).fold(f64::INFINITY, f64::min);
        let goal = fit_tol.max(1.25 * floor);
        let best = fits.into_iter().find(|f| f.1 <= goal);
        let (coef, fit_error) = best.expect("at least one degree tried");
        EsKernel {
            w,
            beta,
            coef,
            quad: gauss_legendre_01(100),
            fit_error,
        }
    }

    /// `β`.
    pub fn beta(&self) -> f64 {
        self.beta
    }
    /// Largest deviation of the polynomial weights from the exact kernel.
    pub fn fit_error(&self) -> f64 {
        self.fit_error
    }
    /// Degree of the fitted polynomials.
    pub fn degree(&self) -> usize {
        self.coef.len() - 1
    }
    /// The exact kernel at offset `u` grid nodes from the point.
    pub fn exact(&self, u: f64) -> f64 {
        es(2.0 * u / self.w as f64, self.beta)
    }

    #[inline(always)]
    fn horner<const L: usize>(&self, v: f64, out: &mut [f64; MAX_WIDTH]) {
        let mut acc = [0.0f64; L];
        acc.copy_from_slice(&self.coef[0][..L]);
        for c in &self.coef[1..] {
            for i in 0..L {
                acc[i] = acc[i] * v + c[i];
            }
        }
        out[..L].copy_from_slice(&acc);
    }
}

/// `⌊x⌋` by truncation (|x| < 2⁶³): the baseline x86-64 target has no rounding instruction,
/// and `f64::floor` is a library call in the spreading loops.
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// `⌈x⌉` by truncation (|x| < 2⁶³).
#[inline(always)]
pub fn ceil(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t < x {
        t + 1.0
    } else {
        t
    }
}

/// Lanes of the Horner evaluation for width `w` (the width rounded up to 4, 8, 12 or 16).
pub fn horner_lanes(w: usize) -> usize {
    w.div_ceil(4) * 4
}

fn es(z: f64, beta: f64) -> f64 {
    if z.abs() >= 1.0 {
        0.0
    } else {
        (beta * ((1.0 - z * z).sqrt() - 1.0)).exp()
    }
}

/// Chebyshev interpolation of each weight on `v ∈ [−1, 1]`, converted to monomials.
fn fit_horner(w: usize, beta: f64, deg: usize) -> Vec<[f64; MAX_WIDTH]> {
    let n = deg + 1;
    let mut mono = vec![[0.0f64; MAX_WIDTH]; n]; // lowest degree first
    for i in 0..w {
        let f = |v: f64| {
            let t = 0.5 * (v + 1.0);
            es(2.0 * (t + i as f64) / w as f64 - 1.0, beta)
        };
        let vals: Vec<f64> = (0..n)
            .map(|j| f((PI * (j as f64 + 0.5) / n as f64).cos()))
            .collect();
        let cheb: Vec<f64> = (0..n)
            .map(|k| {
                let s: f64 = (0..n)
                    .map(|j| vals[j] * (PI * k as f64 * (j as f64 + 0.5) / n as f64).cos())
                    .sum();
                let c = 2.0 * s / n as f64;
                if k == 0 {
                    0.5 * c
                } else {
                    c
                }
            })
            .collect();
        // monomial coefficients of T_k via T_{k+1} = 2v T_k − T_{k−1}
        let mut t_prev = vec![0.0; n];
        let mut t_cur = vec![0.0; n];
        t_prev[0] = 1.0;
        if n > 1 {
            t_cur[1] = 1.0;
        }
        for (k, &ck) in cheb.iter().enumerate() {
            let tk = if k == 0 { &t_prev } else { &t_cur };
            for d in 0..n {
                mono[d][i] += ck * tk[d];
            }
            if k >= 1 {
                let mut next = vec![0.0; n];
                for d in 0..n {
                    if d + 1 < n {
                        next[d + 1] += 2.0 * t_cur[d];
                    }
                    next[d] -= t_prev[d];
                }
                t_prev = std::mem::replace(&mut t_cur, next);
            }
        }
    }
    mono.reverse();
    mono
}

fn horner_error(w: usize, beta: f64, coef: &[[f64; MAX_WIDTH]]) -> f64 {
    let mut err = 0.0f64;
    for j in 0..=200 {
        let t = j as f64 / 200.0 * (1.0 - 1e-12);
        let v = 2.0 * t - 1.0;
        for i in 0..w {
            let mut acc = coef[0][i];
            for c in &coef[1..] {
                acc = acc * v + c[i];
            }
            let exact = es(2.0 * (t + i as f64) / w as f64 - 1.0, beta);
            err = err.max((acc - exact).abs());
        }
    }
    err
}

impl Kernel for EsKernel {
    fn width(&self) -> usize {
        self.w
    }

    #[inline]
    fn weights(&self, x: f64, out: &mut [f64; MAX_WIDTH]) -> i64 {
        let a = x - 0.5 * self.w as f64;
        let l0 = ceil(a);
        let v = 2.0 * (l0 - a) - 1.0;
        match self.w {
            0..=4 => self.horner::<4>(v, out),
            5..=8 => self.horner::<8>(v, out),
            9..=12 => self.horner::<12>(v, out),
            _ => self.horner::<16>(v, out),
        }
        l0 as i64
    }

    fn fourier(&self, xi: f64) -> f64 {
        // ψ̂(ξ) = w ∫₀¹ φ(z) cos(π w ξ z) dz
        let w = self.w as f64;
        let s: f64 = self
            .quad
            .iter()
            .map(|&(z, g)| g * es(z, self.beta) * (PI * w * xi * z).cos())
            .sum();
        w * s
    }

    fn describe(&self) -> String {
        format!("ES kernel w = {}, β = {:.3}", self.w, self.beta)
    }
}

/// Cardinal B-spline assignment: order 2 is cloud-in-cell (CIC), order 3 triangular-shaped
/// cloud (TSC).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BSpline {
    order: usize,
}

impl BSpline {
    pub fn cic() -> Self {
        BSpline { order: 2 }
    }
    pub fn tsc() -> Self {
        BSpline { order: 3 }
    }
    pub fn order(&self) -> usize {
        self.order
    }
}

fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

impl Kernel for BSpline {
    fn width(&self) -> usize {
        self.order
    }

    #[inline]
    fn weights(&self, x: f64, out: &mut [f64; MAX_WIDTH]) -> i64 {
        if self.order == 2 {
            let l0 = floor(x);
            let t = x - l0;
            out[0] = 1.0 - t;
            out[1] = t;
            l0 as i64
        } else {
            let r = floor(x + 0.5);
            let d = x - r;
            out[0] = 0.5 * (0.5 - d) * (0.5 - d);
            out[1] = 0.75 - d * d;
            out[2] = 0.5 * (0.5 + d) * (0.5 + d);
            r as i64 - 1
        }
    }

    fn fourier(&self, xi: f64) -> f64 {
        sinc(PI * xi).powi(self.order as i32)
    }

    fn white_noise_alias(&self, xi: f64) -> Option<f64> {
        // Σ_r sinc^{2p}(π(ξ + r)) in closed form (p = 2: 1 − ⅔ sin²; p = 3: 1 − sin² + 2/15 sin⁴)
        let s2 = (PI * xi).sin().powi(2);
        let sum = if self.order == 2 {
            1.0 - 2.0 / 3.0 * s2
        } else {
            1.0 - s2 + 2.0 / 15.0 * s2 * s2
        };
        Some(sum / self.fourier(xi).powi(2))
    }

    fn describe(&self) -> String {
        if self.order == 2 {
            "CIC (cloud-in-cell)".into()
        } else {
            "TSC (triangular-shaped cloud)".into()
        }
    }
}

/// Gauss–Legendre nodes and weights on `[0, 1]` (Newton iteration on `P_n`).
pub fn gauss_legendre_01(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let wgt = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push((0.5 * (x + 1.0), 0.5 * wgt));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncating_floor_and_ceil_agree_with_std() {
        for &x in &[
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999999,
            -2.999999,
            1e15 + 0.5,
            -7.0,
            3.0,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
            assert_eq!(ceil(x), x.ceil(), "{x}");
        }
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_and_smooth_functions() {
        let q = gauss_legendre_01(20);
        let sum_w: f64 = q.iter().map(|p| p.1).sum();
        assert!((sum_w - 1.0).abs() < 1e-14);
        let x7: f64 = q.iter().map(|&(x, w)| w * x.powi(7)).sum();
        assert!((x7 - 0.125).abs() < 1e-15);
        let c: f64 = q.iter().map(|&(x, w)| w * (3.0 * x).cos()).sum();
        assert!((c - 3f64.sin() / 3.0).abs() < 1e-14);
    }

    #[test]
    fn parameters_follow_the_finufft_rule_at_sigma_two() {
        for (tol, w) in [(1e-3, 4), (1e-6, 7), (1e-9, 10), (1e-12, 13)] {
            let (wk, beta) = es_parameters(tol, 2.0);
            assert_eq!(wk, w, "tol {tol}");
            assert!((beta / wk as f64 - 2.30).abs() < 0.02);
        }
        // less upsampling needs a wider kernel
        assert!(es_parameters(1e-6, 1.25).0 > es_parameters(1e-6, 2.0).0);
    }

    #[test]
    fn horner_weights_match_the_exact_kernel() {
        for tol in [1e-3, 1e-6, 1e-9, 1e-12] {
            let k = EsKernel::for_tolerance(tol, 2.0);
            eprintln!(
                "tol {tol}: w {} degree {} fit error {:e}",
                k.width(),
                k.degree(),
                k.fit_error()
            );
            assert!(k.fit_error() <= 0.2 * tol, "tol {tol}: {}", k.fit_error());
            let mut out = [0.0; MAX_WIDTH];
            for &x in &[3.0, 3.2, 7.999, 100.5, 0.01] {
                let l0 = k.weights(x, &mut out);
                let mut sum = 0.0;
                for i in 0..k.width() {
                    let exact = k.exact(l0 as f64 + i as f64 - x);
                    assert!((out[i] - exact).abs() <= 1e-13 + 0.2 * tol);
                    sum += out[i];
                }
                // the support is centred on x
                assert!(x - (l0 as f64) <= 0.5 * k.width() as f64 + 1e-12);
                assert!(sum > 0.0);
            }
        }
    }

    #[test]
    fn es_fourier_transform_matches_a_fine_riemann_sum() {
        let k = EsKernel::for_tolerance(1e-9, 2.0);
        let w = k.width() as f64;
        for xi in [0.0, 0.1, 0.25, 0.37] {
            let n = 200_000;
            let h = w / n as f64;
            let riemann: f64 = (0..n)
                .map(|j| {
                    let u = -0.5 * w + (j as f64 + 0.5) * h;
                    k.exact(u) * (2.0 * PI * xi * u).cos() * h
                })
                .sum();
            assert!(
                (k.fourier(xi) - riemann).abs() < 1e-8 * riemann.abs().max(1e-3),
                "ξ = {xi}: {} vs {riemann}",
                k.fourier(xi)
            );
        }
    }

    #[test]
    fn bsplines_are_partitions_of_unity_with_sinc_transforms() {
        for b in [BSpline::cic(), BSpline::tsc()] {
            let mut out = [0.0; MAX_WIDTH];
            for &x in &[0.0, 0.3, 0.5, 0.77, 12.49] {
                b.weights(x, &mut out);
                let s: f64 = out[..b.width()].iter().sum();
                assert!((s - 1.0).abs() < 1e-15);
                // first moment: Σ w_i (l0 + i) = x
            }
            let x = 5.3;
            let l0 = b.weights(x, &mut out);
            let m1: f64 = (0..b.width())
                .map(|i| out[i] * (l0 + i as i64) as f64)
                .sum();
            assert!((m1 - x).abs() < 1e-14);
            assert_eq!(b.fourier(0.0), 1.0);
            // aliasing sum: brute force over images
            for xi in [0.05, 0.25, 0.5] {
                let brute: f64 = (-2000..=2000)
                    .map(|r| b.fourier(xi + r as f64).powi(2))
                    .sum::<f64>()
                    / b.fourier(xi).powi(2);
                let closed = b.white_noise_alias(xi).unwrap();
                assert!(
                    (brute - closed).abs() < 1e-6 * closed,
                    "{brute} vs {closed}"
                );
            }
        }
        // at the Nyquist mode CIC doubles the white-noise power per axis
        let a = BSpline::cic().white_noise_alias(0.5).unwrap();
        assert!((a - (1.0 / 3.0) / (2.0 / PI).powi(4)).abs() < 1e-12);
    }
}
