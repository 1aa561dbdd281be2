//! # Static structure factor of a periodic triclinic packing
//!
//! `S(q) = |Σ_j b_j e^{−i q·r_j}|² / Σ_j b_j²` for the wave vectors `q = 2π H⁻ᵀ n` a periodic
//! cell admits (the paper's appendix). With `b_j = 1` this is the paper's
//! `(1/N) Σ_{ij} e^{−iq·(r_i − r_j)}`; dividing by `Σ b_j²` rather than `N` keeps `S → 1` for
//! uncorrelated positions whatever the weights (e.g. `b_j ∝ D_j^d`, [`Weights::Volume`]).
//! Because `q·r_j = 2π n·s_j` with `s_j` the reduced coordinates, everything is computed in
//! `s`: the cell enters only through `|q|` and the per-axis bounds of `n`
//! ([`lattice::QLattice`]). Each pair `±n` is counted once and `n = 0` is skipped.
//!
//! Methods ([`Method`]):
//! * **direct** ([`direct`]) — the exact f64 sum over chosen vectors, phases by complex
//!   recurrences; every vector up to `q_max`, or a seeded sample of at most
//!   [`StructureFactor::max_per_bin`] per bin. `O(N · vectors)`.
//! * **nufft** ([`nufft`]) — a type-1 non-uniform FFT with the exponential-of-semicircle kernel,
//!   width and shape from the tolerance, onto a box of modes per [`fold`] level; a level costs
//!   one spreading pass `O(N wᵈ)` and one FFT of the upsampled grid. Errors are controlled:
//!   with `ε` the tolerance, `|S̃ − S| ≲ ε · max(S, 1)` per vector (tested at ≤ 10 ε).
//! * **cic**, **tsc** — the classical grid estimators (B-spline assignment of order 2 or 3 on a
//!   grid whose Nyquist mode is just above the box, deconvolved by `sinc^p`). Cheap, but
//!   aliasing biases S by O(1) near Nyquist; the per-bin [`SqBin::alias_bias`] and the
//!   result's warnings report how much, for an uncorrelated signal.
//!
//! High wavenumbers are reached by folding ([`fold`]): level `f` transforms `frac(f s)` and
//! yields `ρ(f n')`, so `q` up to 10 in a box of side 10³ needs a few levels of a 256³ grid
//! rather than one 3000³ grid. Each radial bin ([`binning`]) is taken from the level covering it
//! with the most vectors, recorded in [`SqBin::level`].
//!
//! Trajectories: [`frames`] averages S(q) over the frames of a dump or a dump series, with the
//! spread between frames as the error.

pub mod normalize;
pub use normalize::Normalize;
pub mod binning;
pub mod direct;
pub mod fold;
pub mod frames;
pub mod kernel;
pub mod lattice;
pub mod nufft;

use std::time::Instant;

use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::cell::{Cell, Vector};
use crate::error::{Error, Result};
use crate::packing::Packing;
use crate::progress::Progress;

pub use binning::{Binning, SqBin};
pub use lattice::QLattice;

use binning::{Edges, Stats};
use kernel::{BSpline, EsKernel, Kernel};
use nufft::Type1;

/// How `ρ(q)` is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Non-uniform FFT with folding levels (default; error set by `--tol`).
    Nufft,
    /// Exact direct sum over the vectors (optionally subsampled per bin).
    Direct,
    /// Cloud-in-cell grid estimator (cheap baseline; aliased near Nyquist).
    Cic,
    /// Triangular-shaped-cloud grid estimator (cheap baseline; aliased near Nyquist).
    Tsc,
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Method::Nufft => "nufft",
            Method::Direct => "direct",
            Method::Cic => "cic",
            Method::Tsc => "tsc",
        })
    }
}

/// Scattering lengths `b_j`.
#[derive(Clone, Debug, PartialEq)]
pub enum Weights {
    /// `b_j = 1` (the paper).
    Unit,
    /// `b_j = D_j^d` (volume weighting).
    Volume,
    /// Given values, one per particle.
    Values(Vec<f64>),
}

impl Weights {
    /// The weights of `p`'s particles (`None` for unit weights).
    pub fn values<const D: usize>(&self, p: &Packing<D>) -> Result<Option<Vec<f64>>> {
        match self {
            Weights::Unit => Ok(None),
            Weights::Volume => Ok(Some(p.diameters.iter().map(|d| d.powi(D as i32)).collect())),
            Weights::Values(v) => {
                if v.len() != p.len() {
                    return Err(Error::Param(format!(
                        "{} weights given for {} particles",
                        v.len(),
                        p.len()
                    )));
                }
                Ok(Some(v.clone()))
            }
        }
    }
}

/// Settings of a structure-factor computation (freud style: configure, then
/// [`StructureFactor::compute`]).
#[derive(Clone, Debug)]
pub struct StructureFactor {
    pub method: Method,
    /// NUFFT tolerance ε (relative error of S where S ≥ 1, absolute below).
    pub tol: f64,
    pub q_min: f64,
    pub q_max: f64,
    pub binning: Binning,
    /// Modes per level along the longest cell vector (the level box); `None` picks 63 in 3d
    /// and 1023 in 2d (grids of 256³ and 4096² at σ = 2).
    pub modes: Option<usize>,
    /// Folding factor K between levels (f = 1, K, K², …).
    pub fold: u64,
    /// Upsampling σ = grid / modes; `None` picks it by a cost model (NUFFT) or 1 (CIC/TSC).
    pub sigma: Option<f64>,
    /// Direct method: at most this many vectors per bin, drawn with `seed`.
    pub max_per_bin: Option<usize>,
    pub seed: u64,
    /// Refuse to start when the estimated peak memory exceeds this many bytes.
    pub max_memory: Option<u64>,
    /// Keep every vector used (n, |q|, S, level) in [`SqResult::vectors`].
    pub keep_vectors: bool,
    /// Draw progress bars on stderr.
    pub progress: bool,
}

impl Default for StructureFactor {
    fn default() -> Self {
        StructureFactor {
            method: Method::Nufft,
            tol: 1e-6,
            q_min: 0.0,
            q_max: 10.0,
            binning: Binning::default(),
            modes: None,
            fold: 4,
            sigma: None,
            max_per_bin: None,
            seed: 1,
            max_memory: None,
            keep_vectors: false,
            progress: false,
        }
    }
}

/// One folding level as planned and run.
#[derive(Clone, Debug, Serialize)]
pub struct LevelInfo {
    pub fold: u64,
    /// Box half-widths `k_a` of `n'`.
    pub modes: Vec<usize>,
    /// Fine grid `m_a` (empty for direct).
    pub grid: Vec<usize>,
    /// Vectors with `|q| < q_cover` are all in this level.
    pub q_cover: f64,
    pub kernel: String,
    pub kernel_width: usize,
    /// ES kernel shape β (0 for the other methods).
    pub kernel_beta: f64,
    pub sigma: f64,
    /// Vectors evaluated at this level within `[q_min, q_max]` (after the run).
    pub vectors: u64,
    /// Bins taken from this level (after the run).
    pub bins: usize,
}

/// What a computation will do and need, before it runs.
#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    pub method: Method,
    pub levels: Vec<LevelInfo>,
    /// Estimated peak memory in bytes (inputs included).
    pub memory_bytes: u64,
}

/// One wave vector of the result (kept with [`StructureFactor::keep_vectors`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SqVector {
    /// `n` (unused trailing components are 0 in 2d).
    pub n: [i64; 3],
    pub q: f64,
    pub s: f64,
    pub level: u64,
}

/// The radially averaged structure factor and how it was obtained.
#[derive(Clone, Debug, Serialize)]
pub struct SqResult {
    pub method: Method,
    pub dim: usize,
    pub n_particles: usize,
    /// `Σ b_j²` (N for unit weights).
    pub norm: f64,
    pub tol: Option<f64>,
    pub q_min: f64,
    pub q_max: f64,
    pub binning: Binning,
    pub levels: Vec<LevelInfo>,
    pub memory_estimate_bytes: u64,
    pub wall_seconds: f64,
    /// Vectors averaged into the bins.
    pub vectors_used: u64,
    pub bins: Vec<SqBin>,
    pub warnings: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vectors: Option<Vec<SqVector>>,
}

impl SqResult {
    /// Mean q of each bin.
    pub fn q(&self) -> Vec<f64> {
        self.bins.iter().map(|b| b.q).collect()
    }
    /// Mean S of each bin.
    pub fn s(&self) -> Vec<f64> {
        self.bins.iter().map(|b| b.s).collect()
    }

    /// The bins as CSV text: `q_lo,q_hi,q,S,S_err,count,level,alias_bias` (empty fields where a
    /// value does not apply).
    pub fn to_csv(&self) -> String {
        use crate::output::push_f64;
        let mut s = String::from("q_lo,q_hi,q,S,S_err,count,level,alias_bias\n");
        for b in &self.bins {
            for v in [b.q_lo, b.q_hi, b.q, b.s] {
                push_f64(&mut s, v);
                s.push(',');
            }
            if let Some(e) = b.s_err {
                push_f64(&mut s, e);
            }
            s.push_str(&format!(",{},{},", b.count, b.level));
            if let Some(a) = b.alias_bias {
                push_f64(&mut s, a);
            }
            s.push('\n');
        }
        s
    }

    /// Writes [`SqResult::to_csv`] atomically.
    pub fn write_csv(&self, path: &std::path::Path) -> Result<()> {
        let text = self.to_csv();
        crate::output::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))
    }
}

/// Smallest even `n ≥ x` with no prime factor above 5 (fast FFT sizes).
pub fn fft_size(x: usize) -> usize {
    let mut n = x.max(2);
    loop {
        if n % 2 == 0 {
            let mut r = n;
            for p in [2, 3, 5] {
                while r % p == 0 {
                    r /= p;
                }
            }
            if r == 1 {
                return n;
            }
        }
        n += 1;
    }
}

/// The kernel is sized for a relative error `ε / RHO_MARGIN` in `ρ`: an error δ in `ρ` is about
/// 2δ in `S = |ρ|²/N`, and a maximum over 10⁴–10⁶ vectors sits a few standard deviations above
/// the RMS error that the FINUFFT width rule targets, so the margin keeps the largest per-vector
/// error of `S` near `ε · max(S, 1)`.
pub const RHO_MARGIN: f64 = 20.0;

/// Relative cost weights of the σ choice (per kernel term, and per grid node and log₂ size).
const COST_SPREAD: f64 = 1.0;
const COST_FFT: f64 = 1.5;

/// Per-level grid and kernel, shared by every level.
struct GridChoice<const D: usize> {
    m: [usize; D],
    sigma: f64,
    width: usize,
    beta: f64,
}

impl StructureFactor {
    fn check(&self) -> Result<()> {
        if !(self.tol.is_finite() && (1e-14..=0.1).contains(&self.tol)) {
            return Err(Error::Param(format!(
                "--tol {}: the NUFFT tolerance must lie in [1e-14, 0.1] (1e-6 is the default)",
                self.tol
            )));
        }
        match self.binning {
            Binning::Log { per_decade } if !(per_decade.is_finite() && per_decade > 0.0) => {
                return Err(Error::Param(format!(
                    "--bins-per-decade {per_decade}: must be a positive number (10 is typical)"
                )))
            }
            Binning::Linear { width } if !(width.is_finite() && width > 0.0) => {
                return Err(Error::Param(format!(
                    "--bin-width {width}: must be a positive number"
                )))
            }
            _ => {}
        }
        if let Some(s) = self.sigma {
            if !(s.is_finite() && (1.0..=4.0).contains(&s)) {
                return Err(Error::Param(format!(
                    "--sigma {s}: the upsampling factor must lie in [1, 4] (NUFFT needs > 1.1)"
                )));
            }
            if self.method == Method::Nufft && s < 1.1 {
                return Err(Error::Param(format!(
                    "--sigma {s}: the NUFFT kernel needs an upsampled grid, σ ≥ 1.1 (1.25–2 is fast)"
                )));
            }
            let needed =
                (RHO_MARGIN / self.tol).ln() / (std::f64::consts::PI * (1.0 - 1.0 / s).sqrt());
            if self.method == Method::Nufft && needed > kernel::MAX_WIDTH as f64 {
                return Err(Error::Param(format!(
                    "--tol {} at --sigma {s} needs a kernel wider than {} nodes: raise --sigma \
                     (2 reaches 1e-13) or leave it to be chosen",
                    self.tol,
                    kernel::MAX_WIDTH
                )));
            }
        }
        if self.max_per_bin == Some(0) {
            return Err(Error::Param(
                "--max-per-bin 0: keep at least one vector per bin".into(),
            ));
        }
        Ok(())
    }

    fn default_modes<const D: usize>(&self) -> usize {
        self.modes.unwrap_or(if D == 3 { 63 } else { 1023 })
    }

    fn grid_choice<const D: usize>(
        &self,
        k: &[usize; D],
        n: usize,
        levels: usize,
    ) -> GridChoice<D> {
        match self.method {
            Method::Cic | Method::Tsc => {
                let sigma = self.sigma.unwrap_or(1.0);
                let m = std::array::from_fn(|a| {
                    fft_size((sigma * (2 * k[a] + 2) as f64).ceil() as usize)
                });
                let width = if self.method == Method::Cic { 2 } else { 3 };
                GridChoice {
                    m,
                    sigma,
                    width,
                    beta: 0.0,
                }
            }
            _ => {
                let candidates: Vec<f64> = match self.sigma {
                    Some(s) => vec![s],
                    None => vec![1.25, 1.5, 1.75, 2.0],
                };
                let mut best: Option<(f64, GridChoice<D>)> = None;
                for s in candidates {
                    let m0: [usize; D] = std::array::from_fn(|a| {
                        fft_size((s * (2 * k[a] + 1) as f64).ceil() as usize)
                    });
                    let sig = (0..D)
                        .map(|a| m0[a] as f64 / (2 * k[a] + 1) as f64)
                        .fold(f64::INFINITY, f64::min);
                    let (w, beta) = kernel::es_parameters(self.tol / RHO_MARGIN, sig);
                    // a σ whose kernel would need more than the widest width cannot reach tol
                    let needed = (RHO_MARGIN / self.tol).ln()
                        / (std::f64::consts::PI * (1.0 - 1.0 / sig).sqrt());
                    if needed > kernel::MAX_WIDTH as f64 && self.sigma.is_none() && s < 2.0 {
                        continue;
                    }
                    let m: [usize; D] = std::array::from_fn(|a| m0[a].max(fft_size(2 * w)));
                    let nodes: f64 = m.iter().map(|&v| v as f64).product();
                    // per point: the tensor-product spread and D Horner evaluations
                    let per_point =
                        (w as f64).powi(D as i32) + (D * kernel::horner_lanes(w) * (w + 3)) as f64;
                    let cost = levels as f64
                        * (COST_SPREAD * n as f64 * per_point + COST_FFT * nodes * nodes.log2());
                    let memory = self.grid_memory(&m, k, w, n);
                    let fits = self.max_memory.map_or(true, |lim| memory <= lim);
                    let key = if fits { cost } else { 1e300 + memory as f64 };
                    if best.as_ref().map_or(true, |(c, _)| key < *c) {
                        best = Some((
                            key,
                            GridChoice {
                                m,
                                sigma: sig,
                                width: w,
                                beta,
                            },
                        ));
                    }
                }
                best.expect("one candidate").1
            }
        }
    }

    fn grid_memory<const D: usize>(
        &self,
        m: &[usize; D],
        k: &[usize; D],
        w: usize,
        n: usize,
    ) -> u64 {
        // the kernel shape does not change the memory; a B-spline stands in for sizing
        let _ = w;
        let t = Type1::new(*k, *m, BSpline::cic());
        let modes: u64 = (0..D)
            .map(|a| if a + 1 == D { k[a] + 1 } else { 2 * k[a] + 1 } as u64)
            .product();
        let inputs = n as u64 * (D as u64 + 1) * 8;
        t.memory_bytes(n) + modes * 16 + inputs + if self.keep_vectors { modes * 48 } else { 0 }
    }

    /// What [`StructureFactor::compute`] will do for `n_particles` particles in `cell`, with
    /// its estimated peak memory. Fails on invalid settings.
    pub fn plan<const D: usize>(&self, cell: &Cell<D>, n_particles: usize) -> Result<Plan> {
        self.check()?;
        let lat = QLattice::new(cell, self.q_min, self.q_max)?;
        self.plan_lattice(&lat, n_particles)
    }

    fn plan_lattice<const D: usize>(&self, lat: &QLattice<D>, n: usize) -> Result<Plan> {
        if self.method == Method::Direct {
            let q_lo = self.q_min.max(lat.q_floor() * 0.999);
            let all = lat.count_estimate(self.q_max) - lat.count_estimate(q_lo);
            let vectors = match (self.max_per_bin, Edges::new(self.binning, q_lo, self.q_max)) {
                (Some(mx), Some(e)) => all.min((mx * e.len()) as f64),
                _ => all,
            }
            .max(1.0) as u64;
            let threads = rayon::current_num_threads() as u64;
            let memory =
                vectors * (16 * (threads + 1) + 8 * D as u64 + 48) + n as u64 * (D as u64 + 1) * 8;
            return Ok(Plan {
                method: self.method,
                levels: vec![LevelInfo {
                    fold: 1,
                    modes: lat
                        .axis_bound(self.q_max)
                        .iter()
                        .map(|&v| v as usize)
                        .collect(),
                    grid: Vec::new(),
                    q_cover: f64::INFINITY,
                    kernel: "exact sum".into(),
                    kernel_width: 0,
                    kernel_beta: 0.0,
                    sigma: 0.0,
                    vectors,
                    bins: 0,
                }],
                memory_bytes: memory,
            });
        }
        let levels = fold::plan_levels(lat, self.default_modes::<D>(), self.fold)?;
        let k = levels[0].k;
        let g = self.grid_choice(&k, n, levels.len());
        let memory = self.grid_memory(&g.m, &k, g.width, n);
        let kernel = match self.method {
            Method::Nufft => format!("ES w = {}, β = {:.2}", g.width, g.beta),
            Method::Cic => "CIC".into(),
            _ => "TSC".into(),
        };
        Ok(Plan {
            method: self.method,
            levels: levels
                .iter()
                .map(|l| LevelInfo {
                    fold: l.fold,
                    modes: l.k.to_vec(),
                    grid: g.m.to_vec(),
                    q_cover: l.q_cover,
                    kernel: kernel.clone(),
                    kernel_width: g.width,
                    kernel_beta: g.beta,
                    sigma: g.sigma,
                    vectors: 0,
                    bins: 0,
                })
                .collect(),
            memory_bytes: memory,
        })
    }

    fn refuse_memory(&self, plan: &Plan) -> Result<()> {
        let Some(limit) = self.max_memory else {
            return Ok(());
        };
        if plan.memory_bytes <= limit {
            return Ok(());
        }
        let fix = match self.method {
            Method::Direct => "lower --qmax or sample vectors with --max-per-bin".to_string(),
            _ => format!(
                "lower --modes (now {}; more folding levels then cover the same q range) or raise it",
                plan.levels[0].modes.iter().max().unwrap_or(&0)
            ),
        };
        Err(Error::Param(format!(
            "S(q) by {} would need about {} of memory{}, above --max-memory {}: {fix}",
            self.method,
            human_bytes(plan.memory_bytes),
            if plan.levels[0].grid.is_empty() {
                String::new()
            } else {
                format!(" (level grid {})", dims(&plan.levels[0].grid))
            },
            human_bytes(limit),
        )))
    }

    /// S(q) of a packing with weights `w`.
    pub fn compute<const D: usize>(&self, p: &Packing<D>, w: &Weights) -> Result<SqResult> {
        let b = w.values(p)?;
        let s = p.reduced_positions();
        self.compute_reduced(&p.cell, &s, b.as_deref())
    }

    /// S(q) of points given by reduced coordinates `s` in `cell`, with weights `b` (`None` = 1).
    pub fn compute_reduced<const D: usize>(
        &self,
        cell: &Cell<D>,
        s: &[Vector<D>],
        b: Option<&[f64]>,
    ) -> Result<SqResult> {
        let t0 = Instant::now();
        self.check()?;
        if s.is_empty() {
            return Err(Error::Param("S(q) of an empty packing is undefined".into()));
        }
        if let Some(i) = s.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(Error::Param(format!(
                "particle {i} has a non-finite position; S(q) needs finite coordinates"
            )));
        }
        let norm = match b {
            None => s.len() as f64,
            Some(b) => {
                if b.len() != s.len() {
                    return Err(Error::Param(format!(
                        "{} weights for {} particles",
                        b.len(),
                        s.len()
                    )));
                }
                if let Some(v) = b.iter().find(|v| !v.is_finite()) {
                    return Err(Error::Param(format!("weight {v} is not finite")));
                }
                b.iter().map(|v| v * v).sum()
            }
        };
        if norm <= 0.0 {
            return Err(Error::Param("all weights are zero".into()));
        }
        let lat = QLattice::new(cell, self.q_min, self.q_max)?;
        let plan = self.plan_lattice(&lat, s.len())?;
        self.refuse_memory(&plan)?;
        let q_lo = self.q_min.max(lat.q_floor() * (1.0 - 1e-9));
        let edges = Edges::new(self.binning, q_lo, self.q_max);
        let mut out = match self.method {
            Method::Direct => self.run_direct(&lat, s, b, norm, q_lo, edges, plan)?,
            Method::Nufft => {
                let l = &plan.levels[0];
                let kern = EsKernel::new(
                    l.kernel_width,
                    l.kernel_beta,
                    (0.01 * self.tol / RHO_MARGIN).max(1e-15),
                );
                self.run_grid(&lat, s, b, norm, q_lo, edges, plan, &kern)
            }
            Method::Cic => self.run_grid(&lat, s, b, norm, q_lo, edges, plan, &BSpline::cic()),
            Method::Tsc => self.run_grid(&lat, s, b, norm, q_lo, edges, plan, &BSpline::tsc()),
        };
        out.wall_seconds = t0.elapsed().as_secs_f64();
        Ok(out)
    }

    fn result_shell(&self, d: usize, n: usize, norm: f64, q_lo: f64, plan: Plan) -> SqResult {
        SqResult {
            method: self.method,
            dim: d,
            n_particles: n,
            norm,
            tol: (self.method == Method::Nufft).then_some(self.tol),
            q_min: q_lo,
            q_max: self.q_max,
            binning: self.binning,
            levels: plan.levels,
            memory_estimate_bytes: plan.memory_bytes,
            wall_seconds: 0.0,
            vectors_used: 0,
            bins: Vec::new(),
            warnings: Vec::new(),
            vectors: None,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn run_direct<const D: usize>(
        &self,
        lat: &QLattice<D>,
        s: &[Vector<D>],
        b: Option<&[f64]>,
        norm: f64,
        q_lo: f64,
        edges: Option<Edges>,
        plan: Plan,
    ) -> Result<SqResult> {
        let sub = lat.with_q_min(q_lo);
        // choose the vectors: all, or a seeded reservoir sample per bin
        let mut chosen: Vec<([i64; D], f64)> = Vec::new();
        match self.max_per_bin {
            None => sub.for_each(|n, q| chosen.push((*n, q))),
            Some(mx) => {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
                // per bin: vectors seen so far and the reservoir
                type Reservoir<const D: usize> = (u64, Vec<([i64; D], f64)>);
                let mut res: std::collections::HashMap<i64, Reservoir<D>> =
                    std::collections::HashMap::new();
                sub.for_each(|n, q| {
                    let key = match &edges {
                        Some(e) => e.index(q) as i64,
                        None => (q.ln() * 1e10).round() as i64,
                    };
                    let slot = res.entry(key).or_insert_with(|| (0, Vec::new()));
                    slot.0 += 1;
                    if slot.1.len() < mx {
                        slot.1.push((*n, q));
                    } else {
                        let j = rng.random_range(0..slot.0);
                        if (j as usize) < mx {
                            slot.1[j as usize] = (*n, q);
                        }
                    }
                });
                let mut keys: Vec<_> = res.keys().cloned().collect();
                keys.sort();
                for k in keys {
                    chosen.extend(res.remove(&k).unwrap().1);
                }
            }
        }
        let ns: Vec<[i64; D]> = chosen.iter().map(|c| c.0).collect();
        let pb = self.progress.then(|| {
            let pb = crate::progress::bar(s.len() as u64, "S(q) direct");
            pb.set_prefix(format!("{} vectors", ns.len()));
            pb
        });
        let rho = direct::rho(s, b, &ns, pb.as_ref().map(|p| p as &dyn Progress));
        if let Some(pb) = pb {
            pb.finish_and_clear();
        }
        let mut res = self.result_shell(D, s.len(), norm, q_lo, plan);
        let vals: Vec<(f64, f64)> = chosen
            .iter()
            .zip(&rho)
            .map(|(c, r)| (c.1, r.norm_sqr() / norm))
            .collect();
        res.bins = match &edges {
            Some(e) => {
                let mut st = vec![Stats::default(); e.len()];
                for &(q, sv) in &vals {
                    st[e.index(q)].add(q, sv, None);
                }
                st.iter()
                    .enumerate()
                    .filter(|(_, x)| x.n > 0)
                    .map(|(i, x)| {
                        let (lo, hi) = e.bounds(i);
                        x.bin(lo, hi, 1)
                    })
                    .collect()
            }
            None => binning::shells(vals.iter().map(|&(q, sv)| (q, sv, None, 1)).collect()),
        };
        res.vectors_used = vals.len() as u64;
        res.levels[0].vectors = vals.len() as u64;
        res.levels[0].bins = res.bins.len();
        if self.keep_vectors {
            res.vectors = Some(
                chosen
                    .iter()
                    .zip(&vals)
                    .map(|(c, v)| SqVector {
                        n: pad3(&c.0),
                        q: v.0,
                        s: v.1,
                        level: 1,
                    })
                    .collect(),
            );
        }
        if let Some(mx) = self.max_per_bin {
            res.warnings.push(format!(
                "direct: at most {mx} vectors per bin, drawn with seed {}",
                self.seed
            ));
        }
        Ok(res)
    }

    #[allow(clippy::too_many_arguments)]
    fn run_grid<const D: usize, K: Kernel + Clone>(
        &self,
        lat: &QLattice<D>,
        s: &[Vector<D>],
        b: Option<&[f64]>,
        norm: f64,
        q_lo: f64,
        edges: Option<Edges>,
        plan: Plan,
        kern: &K,
    ) -> SqResult {
        let m: [usize; D] = std::array::from_fn(|a| plan.levels[0].grid[a]);
        let ones;
        let c: &[f64] = match b {
            Some(b) => b,
            None => {
                ones = vec![1.0; s.len()];
                &ones
            }
        };
        let nlev = plan.levels.len();
        let covers: Vec<f64> = plan.levels.iter().map(|l| l.q_cover).collect();
        let folds: Vec<u64> = plan.levels.iter().map(|l| l.fold).collect();
        let k: [usize; D] = plan_k(&plan);
        let t1 = Type1::new(k, m, kern.clone());
        let pb = self.progress.then(|| {
            let pb = crate::progress::bar(nlev as u64, "S(q) levels");
            pb.set_prefix(format!("grid {}", dims(&m)));
            pb
        });
        let alias_axis: Vec<Vec<Option<f64>>> = (0..D)
            .map(|a| {
                (0..=k[a])
                    .map(|j| kern.white_noise_alias(j as f64 / m[a] as f64))
                    .collect()
            })
            .collect();
        let nbins = edges.as_ref().map_or(0, |e| e.len());
        let mut per_level: Vec<Vec<Stats>> = vec![vec![Stats::default(); nbins]; nlev];
        let mut shell_items: Vec<(f64, f64, Option<f64>, u64)> = Vec::new();
        // candidate vectors per level: (vector, bin)
        let mut kept: Vec<Vec<(SqVector, usize)>> = vec![Vec::new(); nlev];
        let mut counted = vec![0u64; nlev];
        for (li, &f) in folds.iter().enumerate() {
            let modes = t1.execute(s, c, f);
            let cover = covers[li];
            let prev = if li == 0 { 0.0 } else { covers[li - 1] };
            modes.for_each_half(|n1, rho| {
                let q = f as f64 * lat.q(n1);
                if q < q_lo * (1.0 - 1e-12) || q > self.q_max * (1.0 + 1e-12) || q >= cover {
                    return;
                }
                // shells come from the lowest level holding them
                if edges.is_none() && q < prev {
                    return;
                }
                let sv = rho.norm_sqr() / norm;
                let alias = alias_axis[0][0].map(|_| {
                    (0..D)
                        .map(|a| alias_axis[a][n1[a].unsigned_abs() as usize].unwrap_or(1.0))
                        .product::<f64>()
                        - 1.0
                });
                counted[li] += 1;
                let bin = match &edges {
                    Some(e) => {
                        let i = e.index(q);
                        per_level[li][i].add(q, sv, alias);
                        i
                    }
                    None => {
                        shell_items.push((q, sv, alias, f));
                        0
                    }
                };
                if self.keep_vectors {
                    let n: [i64; D] = std::array::from_fn(|a| n1[a] * f as i64);
                    kept[li].push((
                        SqVector {
                            n: pad3(&n),
                            q,
                            s: sv,
                            level: f,
                        },
                        bin,
                    ));
                }
            });
            if let Some(pb) = &pb {
                pb.inc(1);
            }
        }
        if let Some(pb) = pb {
            pb.finish_and_clear();
        }
        let mut res = self.result_shell(D, s.len(), norm, q_lo, plan);
        for (li, l) in res.levels.iter_mut().enumerate() {
            l.vectors = counted[li];
        }
        let mut vectors_out: Vec<SqVector> = Vec::new();
        match &edges {
            Some(e) => {
                for i in 0..e.len() {
                    let (lo, hi) = e.bounds(i);
                    // levels covering the whole bin; the one with the most vectors wins
                    let mut best: Option<usize> = None;
                    for li in 0..nlev {
                        if hi >= covers[li] * (1.0 - 1e-12) || per_level[li][i].n == 0 {
                            continue;
                        }
                        if best.map_or(true, |bl| per_level[li][i].n > per_level[bl][i].n) {
                            best = Some(li);
                        }
                    }
                    if let Some(li) = best {
                        res.bins.push(per_level[li][i].bin(lo, hi, folds[li]));
                        res.levels[li].bins += 1;
                        if self.keep_vectors {
                            vectors_out.extend(
                                kept[li]
                                    .iter()
                                    .filter(|(_, bi)| *bi == i)
                                    .map(|(v, _)| v.clone()),
                            );
                        }
                    }
                }
            }
            None => {
                res.bins = binning::shells(shell_items);
                for bn in &res.bins {
                    if let Some(li) = folds.iter().position(|&f| f == bn.level) {
                        res.levels[li].bins += 1;
                    }
                }
                if self.keep_vectors {
                    vectors_out = kept.into_iter().flatten().map(|(v, _)| v).collect();
                }
            }
        }
        res.vectors_used = res.bins.iter().map(|b| b.count).sum();
        if self.keep_vectors {
            res.vectors = Some(vectors_out);
        }
        if let Some(warn) = alias_warning(self.method, &res.bins) {
            res.warnings.push(warn);
        }
        res
    }
}

/// The aliasing warning of a grid estimator: where its white-noise bias passes 5 %.
fn alias_warning(method: Method, bins: &[SqBin]) -> Option<String> {
    let first = bins
        .iter()
        .find(|b| b.alias_bias.is_some_and(|a| a > 0.05))?;
    let worst = bins
        .iter()
        .filter_map(|b| b.alias_bias)
        .fold(0.0f64, f64::max);
    Some(format!(
        "{method}: grid aliasing biases S upward by more than 5 % from q = {:.4} on (up to {:.0} % \
         for uncorrelated structure near the grid's Nyquist mode); see the alias_bias column, \
         or use --method nufft, which has no such bias",
        first.q_lo,
        100.0 * worst
    ))
}

fn plan_k<const D: usize>(plan: &Plan) -> [usize; D] {
    std::array::from_fn(|a| plan.levels[0].modes[a])
}

fn pad3<const D: usize>(n: &[i64; D]) -> [i64; 3] {
    let mut o = [0i64; 3];
    o[..D].copy_from_slice(n);
    o
}

/// `a×b×c` for a grid.
pub fn dims(m: &[usize]) -> String {
    m.iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join("×")
}

/// Bytes in binary units (KiB, MiB, GiB).
pub fn human_bytes(b: u64) -> String {
    bytesize::ByteSize::b(b).display().iec().to_string()
}

/// Parses a memory size: bytes, or a number with a unit as the `bytesize` crate reads them —
/// binary `KiB MiB GiB TiB` (also `Ki`, `Gi` …) and decimal `K KB M MB G GB T TB`.
pub fn parse_bytes(text: &str) -> std::result::Result<u64, String> {
    let v: bytesize::ByteSize = text.trim().parse().map_err(|e| {
        format!("'{text}' is not a memory size (e.g. 4GiB, 512MiB, 1073741824): {e}")
    })?;
    if v.as_u64() == 0 {
        return Err(format!("'{text}': a memory size must be positive"));
    }
    Ok(v.as_u64())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn fft_sizes_are_even_and_smooth() {
        assert_eq!(fft_size(255), 256);
        assert_eq!(fft_size(257), 270);
        assert_eq!(fft_size(1), 2);
        assert_eq!(fft_size(4098), 4320);
        for n in 2..2000 {
            let m = fft_size(n);
            assert!(m >= n && m % 2 == 0);
        }
    }

    #[test]
    fn memory_sizes_parse() {
        assert_eq!(parse_bytes("4GiB").unwrap(), 4 << 30);
        assert_eq!(parse_bytes("4Gi").unwrap(), 4 << 30);
        assert_eq!(parse_bytes("4G").unwrap(), 4_000_000_000);
        assert_eq!(parse_bytes("512MiB").unwrap(), 512 << 20);
        assert_eq!(parse_bytes("1000").unwrap(), 1000);
        assert_eq!(parse_bytes("1.5KiB").unwrap(), 1536);
        assert!(parse_bytes("0").is_err());
        assert_eq!(human_bytes(3 << 30), "3.0 GiB");
        assert!(parse_bytes("lots").is_err());
        assert!(parse_bytes("-1G").is_err());
    }

    #[test]
    fn default_plan_for_a_million_particles_is_small_and_refusal_names_the_option() {
        let cell = Cell::<3>::cube(367.0).unwrap();
        let sf = StructureFactor::default();
        let plan = sf.plan(&cell, 1_000_000).unwrap();
        assert_eq!(plan.levels.len(), 3);
        assert!(
            plan.memory_bytes < 1 << 30,
            "{}",
            human_bytes(plan.memory_bytes)
        );
        let tight = StructureFactor {
            max_memory: Some(1 << 20),
            ..StructureFactor::default()
        };
        let p = tight.plan(&cell, 1_000_000).unwrap();
        let err = tight.refuse_memory(&p).unwrap_err().to_string();
        assert!(
            err.contains("--modes") && err.contains("--max-memory"),
            "{err}"
        );
        let s = vec![Vector3::new(0.5, 0.5, 0.5)];
        let err = tight
            .compute_reduced(&cell, &s, None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("--max-memory"), "{err}");
    }
}
