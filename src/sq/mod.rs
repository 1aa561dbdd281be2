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
//!
//! A computation is planned first (`plan.rs`: levels, grid, kernel and memory, refused above
//! `max_memory` before anything is allocated), then run (`run.rs`), into an [`SqResult`]
//! (`result.rs`: the bins, how they were obtained, CSV).

pub mod normalize;
pub use normalize::Normalize;
pub mod binning;
pub mod direct;
pub mod fold;
pub mod frames;
pub mod kernel;
pub mod lattice;
pub mod nufft;
mod plan;
mod result;
mod run;

use std::time::Instant;

use serde::Serialize;

use crate::cell::{Cell, Vector};
use crate::error::{Error, Result};
use crate::packing::Packing;

pub use binning::{Binning, SqBin};
pub use lattice::QLattice;
pub use plan::{dims, fft_size, human_bytes, parse_bytes, LevelInfo, Plan, RHO_MARGIN};
pub use result::{SqResult, SqVector};

use binning::Edges;
use kernel::{BSpline, EsKernel};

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
}
