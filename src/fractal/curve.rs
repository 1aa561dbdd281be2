//! S(q) curves: the tables `powerjam sq` writes (or hand-made ones), read by column name, and
//! the S(q) results of the [`crate::sq`] module handed over directly.
//!
//! A curve is `S` at `q`, optionally with the standard error of each `S` and the number of wave
//! vectors averaged into it. In log space a point's error is `σ_lnS = err/S` (delta method), or
//! `1/√count` where only the count is known (`|ρ_q|²/N` of one vector is exponentially
//! distributed, so a mean of `n` of them has relative error `1/√n`).

use std::path::Path;

use super::fit::Weighting;
use crate::error::{Error, Result};
use crate::sq::SqResult;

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
        let mut scheme = Weighting::Points;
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
    pub(crate) fn usable(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.len())
            .filter(|&i| self.q[i] > 0.0 && self.s[i] > 0.0)
            .collect();
        idx.sort_by(|&a, &b| self.q[a].total_cmp(&self.q[b]));
        idx
    }

    /// `(ln q, ln S, σ_lnS)` of the usable points, sorted by `q`.
    pub(crate) fn log_points(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Weighting) {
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

impl Curve {
    pub(crate) fn label_or<'a>(&'a self, default: &'a str) -> &'a str {
        if self.label.is_empty() {
            default
        } else {
            &self.label
        }
    }
}

impl From<&SqResult> for Curve {
    /// The bins of an S(q) computation, with their standard errors and vector counts (a bin of
    /// one vector has no standard error: NaN, as in the CSV).
    fn from(r: &SqResult) -> Self {
        Curve {
            label: String::new(),
            q: r.bins.iter().map(|b| b.q).collect(),
            s: r.bins.iter().map(|b| b.s).collect(),
            err: Some(r.bins.iter().map(|b| b.s_err.unwrap_or(f64::NAN)).collect()),
            count: Some(r.bins.iter().map(|b| b.count as f64).collect()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
