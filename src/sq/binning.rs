//! Radial averaging of `S(q)` over `|q|`.
//!
//! Vectors are averaged in log-spaced bins (`per_decade` bins per decade, edges at
//! `10^{i/per_decade}`, so bins of different runs line up), in linear bins of a given width, or
//! per shell of distinct `|q|` (vectors whose `|q|` agree to 1e-10 relative; in a cubic cell a
//! shell is one value of `|n|²`). Each bin reports the mean `q` of its vectors, the mean `S`,
//! the standard error of that mean (`std / √count`, the vectors of a shell being close to
//! independent for a disordered packing), the number of vectors, and the folding level they
//! came from.

use serde::Serialize;

/// How `|q|` is binned.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Binning {
    /// Log-spaced bins, edges at `10^{i / per_decade}`.
    Log { per_decade: f64 },
    /// Linear bins of this width, edges at multiples of it.
    Linear { width: f64 },
    /// One bin per distinct `|q|`.
    Shells,
}

impl Default for Binning {
    fn default() -> Self {
        Binning::Log { per_decade: 10.0 }
    }
}

/// One radial bin of the result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SqBin {
    /// Bin edges (clipped to the requested range); equal for a shell.
    pub q_lo: f64,
    pub q_hi: f64,
    /// Mean `|q|` of the vectors in the bin.
    pub q: f64,
    /// Mean `S` over the vectors.
    pub s: f64,
    /// Standard error of the mean; `None` for a single vector.
    pub s_err: Option<f64>,
    /// Number of vectors (each ±n pair once).
    pub count: u64,
    /// Folding level `f` the vectors came from (1 = unfolded).
    pub level: u64,
    /// Grid estimators only: the mean relative bias that aliasing adds to an uncorrelated
    /// signal at these vectors (`Σ_r W²(k + r m)/W²(k) − 1`).
    pub alias_bias: Option<f64>,
}

/// Running mean and variance (Welford), with the mean `q` and aliasing bias.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Stats {
    pub n: u64,
    mean_q: f64,
    mean_s: f64,
    m2: f64,
    alias: f64,
    has_alias: bool,
}

impl Stats {
    #[inline]
    pub fn add(&mut self, q: f64, s: f64, alias: Option<f64>) {
        self.n += 1;
        let n = self.n as f64;
        self.mean_q += (q - self.mean_q) / n;
        let d = s - self.mean_s;
        self.mean_s += d / n;
        self.m2 += d * (s - self.mean_s);
        if let Some(a) = alias {
            self.alias += a;
            self.has_alias = true;
        }
    }

    pub fn bin(&self, q_lo: f64, q_hi: f64, level: u64) -> SqBin {
        let s_err = if self.n > 1 {
            Some((self.m2 / (self.n as f64 - 1.0) / self.n as f64).sqrt())
        } else {
            None
        };
        SqBin {
            q_lo,
            q_hi,
            q: self.mean_q,
            s: self.mean_s,
            s_err,
            count: self.n,
            level,
            alias_bias: self.has_alias.then(|| self.alias / self.n as f64),
        }
    }
}

/// Edges of log or linear bins over `[q_min, q_max]`.
#[derive(Clone, Debug)]
pub(crate) struct Edges {
    log: bool,
    step: f64,
    first: i64,
    count: usize,
    q_min: f64,
    q_max: f64,
    /// `count + 1` edges, unclipped.
    at: Vec<f64>,
}

impl Edges {
    /// `None` for shells.
    pub fn new(binning: Binning, q_min: f64, q_max: f64) -> Option<Edges> {
        let (log, step) = match binning {
            Binning::Log { per_decade } => (true, per_decade),
            Binning::Linear { width } => (false, width),
            Binning::Shells => return None,
        };
        let pos = |q: f64| if log { step * q.log10() } else { q / step };
        let first = pos(q_min).floor() as i64;
        let last = (pos(q_max).ceil() as i64).max(first + 1);
        let edge = |i: i64| {
            if log {
                10f64.powf(i as f64 / step)
            } else {
                i as f64 * step
            }
        };
        Some(Edges {
            log,
            step,
            first,
            count: (last - first) as usize,
            q_min,
            q_max,
            at: (first..=last).map(edge).collect(),
        })
    }

    pub fn len(&self) -> usize {
        self.count
    }

    /// Bin of `q` (which must lie in `[q_min, q_max]`).
    #[inline]
    pub fn index(&self, q: f64) -> usize {
        let p = if self.log {
            self.step * q.log10()
        } else {
            q / self.step
        };
        let i = (super::kernel::floor(p) as i64 - self.first).clamp(0, self.count as i64 - 1);
        let mut i = i as usize;
        // the floor of a value computed in floating point can land one bin off at an edge
        if i > 0 && q < self.at[i] {
            i -= 1;
        } else if i + 1 < self.count && q >= self.at[i + 1] {
            i += 1;
        }
        i
    }

    /// Edges of bin `i`, clipped to `[q_min, q_max]`.
    pub fn bounds(&self, i: usize) -> (f64, f64) {
        let lo = self.at[i].max(self.q_min);
        let hi = self.at[i + 1].min(self.q_max);
        (lo, hi)
    }
}

/// Groups `(q, S, alias)` triples into shells of equal `|q|` (sorted by q on return).
pub(crate) fn shells(mut items: Vec<(f64, f64, Option<f64>, u64)>) -> Vec<SqBin> {
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let q0 = items[i].0;
        let mut st = Stats::default();
        let mut j = i;
        let mut level = items[i].3;
        while j < items.len() && items[j].0 - q0 <= 1e-10 * q0 {
            st.add(items[j].0, items[j].1, items[j].2);
            level = level.max(items[j].3);
            j += 1;
        }
        out.push(st.bin(q0, items[j - 1].0, level));
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_edges_align_to_decades_and_index_is_exact_at_edges() {
        let e = Edges::new(Binning::Log { per_decade: 10.0 }, 0.05, 10.0).unwrap();
        assert_eq!(e.len(), 24);
        let (lo, hi) = e.bounds(0);
        assert_eq!(lo, 0.05);
        assert!((hi - 10f64.powf(-13.0 / 10.0)).abs() < 1e-15);
        for i in 0..e.len() {
            let (lo, hi) = e.bounds(i);
            assert!(lo < hi);
            assert_eq!(e.index(lo), i, "bin {i} lower edge {lo}");
        }
        assert_eq!(e.index(1.0), e.index(1.0000001));
        assert_eq!(e.index(10.0), e.len() - 1);
        let l = Edges::new(Binning::Linear { width: 0.5 }, 0.3, 2.0).unwrap();
        assert_eq!(l.len(), 4);
        assert_eq!(l.index(0.5), 1);
        assert_eq!(l.bounds(0), (0.3, 0.5));
        assert!(Edges::new(Binning::Shells, 0.1, 1.0).is_none());
    }

    #[test]
    fn welford_mean_and_standard_error() {
        let mut st = Stats::default();
        for (q, s) in [(1.0, 2.0), (2.0, 4.0), (3.0, 6.0), (4.0, 8.0)] {
            st.add(q, s, None);
        }
        let b = st.bin(0.0, 5.0, 1);
        assert_eq!(b.count, 4);
        assert!((b.q - 2.5).abs() < 1e-15);
        assert!((b.s - 5.0).abs() < 1e-15);
        // sample std of 2,4,6,8 is sqrt(20/3)
        assert!((b.s_err.unwrap() - (20.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-14);
        assert!(b.alias_bias.is_none());
    }

    #[test]
    fn shells_group_equal_lengths() {
        let items = vec![
            (1.0, 1.0, None, 1),
            (2.0f64.sqrt(), 3.0, None, 1),
            (1.0 + 1e-13, 2.0, None, 1),
            (2.0f64.sqrt(), 5.0, None, 1),
        ];
        let b = shells(items);
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].count, 2);
        assert!((b[0].s - 1.5).abs() < 1e-15);
        assert!((b[1].s - 4.0).abs() < 1e-15);
    }
}
