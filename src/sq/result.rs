//! The result: radially averaged `S(q)` bins with how they were obtained (levels, memory,
//! wall time, warnings), optionally every wave vector used, and the bins as CSV; and the
//! aliasing warning of the grid estimators, from the white-noise bias of their bins.

use serde::Serialize;

use super::{Binning, LevelInfo, Method, Plan, SqBin, StructureFactor};
use crate::error::Result;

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

impl StructureFactor {
    pub(super) fn result_shell(
        &self,
        d: usize,
        n: usize,
        norm: f64,
        q_lo: f64,
        plan: Plan,
    ) -> SqResult {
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
}

/// The aliasing warning of a grid estimator: where its white-noise bias passes 5 %.
pub(super) fn alias_warning(method: Method, bins: &[SqBin]) -> Option<String> {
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

pub(super) fn pad3<const D: usize>(n: &[i64; D]) -> [i64; 3] {
    let mut o = [0i64; 3];
    o[..D].copy_from_slice(n);
    o
}
