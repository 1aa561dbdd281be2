//! Planning a computation before it runs: the folding levels ([`super::fold`]), the one grid
//! and kernel every level shares — for the NUFFT the upsampling `σ` that minimises a cost model
//! of spreading (`N wᵈ` kernel terms per level) against the FFT (`M log M` per level), with the
//! kernel width from the tolerance — and the peak-memory estimate the `--max-memory` refusal
//! reads.

use serde::Serialize;

use super::binning::Edges;
use super::kernel::{self, BSpline};
use super::nufft::Type1;
use super::{fold, Method, QLattice, StructureFactor};
use crate::cell::Cell;
use crate::error::{Error, Result};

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
    pub(super) fn default_modes<const D: usize>(&self) -> usize {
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

    pub(super) fn plan_lattice<const D: usize>(&self, lat: &QLattice<D>, n: usize) -> Result<Plan> {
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

    pub(super) fn refuse_memory(&self, plan: &Plan) -> Result<()> {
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
}

pub(super) fn plan_k<const D: usize>(plan: &Plan) -> [usize; D] {
    std::array::from_fn(|a| plan.levels[0].modes[a])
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
