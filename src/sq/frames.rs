//! S(q) averaged over the frames of a trajectory.
//!
//! A jammed packing is one sample of a disordered structure; averaging `S(q)` over frames (a
//! multi-frame dump, or a `dump.*` series) lowers the noise of every bin. Each frame's `S(q)`
//! is computed on its own ([`super::StructureFactor::compute`]) and binned as usual; then, bin
//! by bin,
//!
//! * `S̄ = (1/F) Σ_f S_f`, summed in frame order: for a fixed box every frame has the same
//!   wave vectors and the same bins, so `S̄` is exactly the mean of the per-frame values;
//! * `S_err = sd_f(S_f) / √F`, the standard error of that mean from the spread *between*
//!   frames (with one frame, the frame's own within-bin standard error is kept). Successive
//!   frames of a trajectory can be correlated, which makes this an underestimate; frames far
//!   enough apart (or independent packings as a series) make it honest;
//! * `q` the mean over frames of each frame's mean `|q|`, `count` the total number of vectors
//!   over all frames, `level` the highest folding level any frame used.
//!
//! **A box that changes between frames** (a barostat at work) changes the wave vectors: each
//! frame uses its own `q = 2π H_f⁻ᵀ n`, and `|q|` no longer lands on the same values. The bins
//! still line up, because log and linear bin edges are fixed numbers in `|q|`
//! (`10^{i/per_decade}` or multiples of the width) that do not depend on the box: a bin
//! averages `S` over the same interval of `|q|` in every frame, which is what a radially
//! averaged `S(|q|)` compares. Bins are matched by their upper edge; a bin at the ends of the
//! range that only some frames reach (the smallest `|q| = 2π/L` moves with the box) is left out
//! and counted in [`FrameAverage::dropped_bins`]. Shells (one bin per distinct `|q|`) do not
//! line up across boxes and are refused. The result's warnings say when the box changed.

use std::path::Path;

use serde::Serialize;

use super::{Binning, SqBin, SqResult};
use crate::error::{Error, Result};
use crate::lammps::dump::{self, DumpReader, FramePacking};

/// Which frames to average: Python slice semantics on 0-based frame indices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameSelection {
    pub start: Option<i64>,
    /// Excluded; `None` = to the end.
    pub stop: Option<i64>,
    pub step: usize,
}

impl FrameSelection {
    /// Every frame.
    pub const ALL: FrameSelection = FrameSelection {
        start: None,
        stop: None,
        step: 1,
    };

    /// Parses `all`, `A:B` or `A:B:S` (0-based, `B` excluded, negative values count from the
    /// end, empty parts take their defaults: `:` is all, `::10` every tenth).
    pub fn parse(text: &str) -> std::result::Result<FrameSelection, String> {
        let t = text.trim();
        if t.eq_ignore_ascii_case("all") {
            return Ok(Self::ALL);
        }
        let bad = |why: &str| {
            format!(
                "--frames {text:?}: {why}; expected all, A:B or A:B:S (0-based frame indices, B \
                 excluded, negative from the end, S a positive step; e.g. 10:, -5:, 0:100:10)"
            )
        };
        let parts: Vec<&str> = t.split(':').map(str::trim).collect();
        if parts.len() < 2 || parts.len() > 3 {
            return Err(bad("not a range"));
        }
        let int = |s: &str| -> std::result::Result<Option<i64>, String> {
            if s.is_empty() {
                Ok(None)
            } else {
                s.parse::<i64>()
                    .map(Some)
                    .map_err(|_| bad(&format!("{s:?} is not an integer")))
            }
        };
        let step = match parts.get(2) {
            None => 1,
            Some(s) => match int(s)? {
                None => 1,
                Some(k) if k >= 1 => k as usize,
                Some(k) => return Err(bad(&format!("step {k} must be at least 1"))),
            },
        };
        Ok(FrameSelection {
            start: int(parts[0])?,
            stop: int(parts[1])?,
            step,
        })
    }

    /// The selected indices among `n` frames.
    pub fn indices(&self, n: usize) -> Vec<usize> {
        let n = n as i64;
        let clamp = |v: i64| if v < 0 { (v + n).max(0) } else { v.min(n) };
        let a = self.start.map_or(0, clamp);
        let b = self.stop.map_or(n, clamp);
        (a..b).step_by(self.step).map(|k| k as usize).collect()
    }
}

impl std::fmt::Display for FrameSelection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if *self == Self::ALL {
            return f.write_str("all");
        }
        let o = |v: Option<i64>| v.map(|k| k.to_string()).unwrap_or_default();
        write!(f, "{}:{}", o(self.start), o(self.stop))?;
        if self.step != 1 {
            write!(f, ":{}", self.step)?;
        }
        Ok(())
    }
}

/// One averaged frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameRecord {
    /// 0-based index in the dump or series.
    pub index: usize,
    pub timestep: u64,
    /// Particles in the frame and used for S(q) (rattlers excluded, if asked).
    pub particles: usize,
    pub used: usize,
    /// Volume (area in 2d) of the cell.
    pub volume: f64,
    /// The cell matrix `H`, row by row.
    pub h: Vec<f64>,
}

/// The frame average and what went into it.
#[derive(Clone, Debug, Serialize)]
pub struct FrameAverage {
    pub frames: Vec<FrameRecord>,
    /// True when `H` differs between frames (see the module notes).
    pub box_changes: bool,
    /// Bins only some frames reach (changing box), left out.
    pub dropped_bins: usize,
    /// How `S_err` was estimated.
    pub error_estimate: String,
    /// The averaged S(q), with the columns and meaning of a one-frame result.
    pub result: SqResult,
}

/// Averages per-frame results (see the module notes). `frames[k]` describes `results[k]`.
pub fn average(frames: Vec<FrameRecord>, results: Vec<SqResult>) -> Result<FrameAverage> {
    if results.is_empty() || frames.len() != results.len() {
        return Err(Error::Param(
            "no frames to average: the selection is empty".into(),
        ));
    }
    let nf = results.len();
    let box_changes = frames.iter().any(|f| f.h != frames[0].h);
    let binning = results[0].binning;
    if results.iter().any(|r| r.binning != binning) {
        return Err(Error::Param(
            "frames were binned differently; average results of one setting".into(),
        ));
    }
    if box_changes && binning == Binning::Shells {
        return Err(Error::Param(format!(
            "--shells: the box changes between frames (frames {} and {} differ), so the shells \
             of distinct |q| differ too; use log bins (--bins-per-decade) or --bin-width, whose \
             edges do not depend on the box",
            frames[0].index,
            frames
                .iter()
                .find(|f| f.h != frames[0].h)
                .map_or(0, |f| f.index)
        )));
    }
    // shells are keyed by their |q| (identical in every frame of a fixed box), bins by their
    // upper edge, a fixed number for a given binning
    let key = |b: &SqBin| {
        if binning == Binning::Shells {
            b.q_lo.to_bits()
        } else {
            b.q_hi.to_bits()
        }
    };
    let mut keys: Vec<u64> = results[0].bins.iter().map(key).collect();
    let mut seen: std::collections::BTreeMap<u64, usize> = Default::default();
    for r in &results {
        for b in &r.bins {
            *seen.entry(key(b)).or_default() += 1;
        }
    }
    keys.retain(|k| seen.get(k) == Some(&nf));
    let dropped_bins = seen.values().filter(|&&c| c != nf).count();
    let index: Vec<std::collections::HashMap<u64, &SqBin>> = results
        .iter()
        .map(|r| r.bins.iter().map(|b| (key(b), b)).collect())
        .collect();
    let f = nf as f64;
    let bins: Vec<SqBin> = keys
        .iter()
        .map(|k| {
            let per: Vec<&SqBin> = index.iter().map(|m| m[k]).collect();
            let mut s_sum = 0.0;
            let mut q_sum = 0.0;
            for b in &per {
                s_sum += b.s;
                q_sum += b.q;
            }
            let s = s_sum / f;
            let s_err = if nf >= 2 {
                let var = per.iter().map(|b| (b.s - s) * (b.s - s)).sum::<f64>() / (f - 1.0);
                Some((var / f).sqrt())
            } else {
                per[0].s_err
            };
            let alias_bias = if per.iter().all(|b| b.alias_bias.is_some()) {
                Some(per.iter().map(|b| b.alias_bias.unwrap_or(0.0)).sum::<f64>() / f)
            } else {
                None
            };
            SqBin {
                q_lo: per.iter().map(|b| b.q_lo).fold(f64::INFINITY, f64::min),
                q_hi: per.iter().map(|b| b.q_hi).fold(f64::NEG_INFINITY, f64::max),
                q: q_sum / f,
                s,
                s_err,
                count: per.iter().map(|b| b.count).sum(),
                level: per.iter().map(|b| b.level).max().unwrap_or(1),
                alias_bias,
            }
        })
        .collect();
    let mut out = results[0].clone();
    out.vectors = None;
    out.q_min = results
        .iter()
        .map(|r| r.q_min)
        .fold(f64::INFINITY, f64::min);
    out.wall_seconds = results.iter().map(|r| r.wall_seconds).sum();
    out.vectors_used = results.iter().map(|r| r.vectors_used).sum();
    out.bins = bins;
    let mut warnings: Vec<String> = Vec::new();
    for r in &results {
        for w in &r.warnings {
            if !warnings.contains(w) {
                warnings.push(w.clone());
            }
        }
    }
    let error_estimate = if nf >= 2 {
        format!("standard error over {nf} frames (spread between frames / √{nf})")
    } else {
        "one frame: the standard error within each bin of that frame".to_string()
    };
    if box_changes {
        let (vmin, vmax) = frames.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
            (a.min(r.volume), b.max(r.volume))
        });
        warnings.push(format!(
            "the box changes between the {nf} frames (volume {vmin:.6e} to {vmax:.6e}): each \
             frame used its own wave vectors q = 2π H⁻ᵀ n, averaged in bins of fixed |q| edges; \
             each bin's q is the mean over frames{}",
            if dropped_bins > 0 {
                format!(
                    "; {dropped_bins} bin(s) at the ends of the q range that only some frames \
                     reach were left out"
                )
            } else {
                String::new()
            }
        ));
    }
    out.warnings = warnings;
    Ok(FrameAverage {
        frames,
        box_changes,
        dropped_bins,
        error_estimate,
        result: out,
    })
}

/// S(q) averaged over the frames `sel` of the dump (or series) at `path`. Frames are read one
/// at a time (the memory of one frame), converted to packings of dimension `dim` (`None`:
/// detected) and handed to `per_frame`, which returns the frame's S(q) and how many particles
/// it used (it decides, e.g., which rattlers to leave out).
pub fn average_dump<E: From<Error>>(
    path: &Path,
    sel: &FrameSelection,
    dim: Option<usize>,
    mut per_frame: impl FnMut(usize, FramePacking) -> std::result::Result<(SqResult, usize), E>,
) -> std::result::Result<FrameAverage, E> {
    let n = dump::count_frames(path)?;
    let wanted = sel.indices(n);
    if wanted.is_empty() {
        return Err(Error::Param(format!(
            "--frames {sel} selects none of the {n} frames of {} (0-based; B is excluded)",
            path.display()
        ))
        .into());
    }
    let mut reader = DumpReader::open(path)?;
    let mut records = Vec::with_capacity(wanted.len());
    let mut results = Vec::with_capacity(wanted.len());
    let mut at = 0usize;
    for &k in &wanted {
        while at < k {
            reader.skip_frame()?;
            at += 1;
        }
        let frame = reader.next_frame()?.ok_or_else(|| {
            Error::Param(format!(
                "{}: frame {k} vanished while reading (the file changed?)",
                path.display()
            ))
        })?;
        at += 1;
        let fp = frame.to_packing(dim)?;
        let (h, volume, particles) = crate::with_packing!(&fp.packing, p => (
            p.cell.h().transpose().iter().copied().collect::<Vec<f64>>(),
            p.cell.volume(),
            p.len(),
        ));
        let timestep = fp.timestep;
        let (res, used) = per_frame(k, fp)?;
        records.push(FrameRecord {
            index: k,
            timestep,
            particles,
            used,
            volume,
            h,
        });
        results.push(res);
    }
    Ok(average(records, results)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selections_follow_python_slices() {
        let p = |s: &str| FrameSelection::parse(s).unwrap().indices(10);
        assert_eq!(p("all"), (0..10).collect::<Vec<_>>());
        assert_eq!(p(":"), (0..10).collect::<Vec<_>>());
        assert_eq!(p("2:5"), vec![2, 3, 4]);
        assert_eq!(p("0:10:3"), vec![0, 3, 6, 9]);
        assert_eq!(p("-3:"), vec![7, 8, 9]);
        assert_eq!(p("::4"), vec![0, 4, 8]);
        assert_eq!(p("5:100"), vec![5, 6, 7, 8, 9]);
        assert!(p("8:2").is_empty());
        for bad in ["", "3", "a:b", "1:2:0", "1:2:-1", "1:2:3:4", "1.5:3"] {
            let e = FrameSelection::parse(bad).unwrap_err();
            assert!(e.contains("A:B:S"), "{bad}: {e}");
        }
        assert_eq!(
            FrameSelection::parse("2:-1:5").unwrap().to_string(),
            "2:-1:5"
        );
    }
}
