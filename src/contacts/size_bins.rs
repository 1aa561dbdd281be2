//! The rattler fraction per logarithmic diameter bin.

use serde::Serialize;

/// Rattler fraction of one diameter bin.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SizeBin {
    /// Lower diameter edge (inclusive).
    pub d_lo: f64,
    /// Upper diameter edge (exclusive, inclusive for the last bin).
    pub d_hi: f64,
    pub particles: usize,
    pub rattlers: usize,
    /// `rattlers / particles` (NaN for an empty bin).
    pub rattler_fraction: f64,
}

/// Rattler fraction in `bins` logarithmically spaced diameter bins spanning the sample.
pub fn rattler_fraction_by_size(diameters: &[f64], flags: &[bool], bins: usize) -> Vec<SizeBin> {
    let bins = bins.max(1);
    let dmin = diameters.iter().cloned().fold(f64::INFINITY, f64::min);
    let dmax = diameters.iter().cloned().fold(0.0, f64::max);
    if diameters.is_empty() {
        return Vec::new();
    }
    let span = (dmax / dmin).ln();
    let edge = |k: usize| {
        if k == bins {
            dmax
        } else {
            dmin * (span * k as f64 / bins as f64).exp()
        }
    };
    let mut rows: Vec<SizeBin> = (0..bins)
        .map(|k| SizeBin {
            d_lo: edge(k),
            d_hi: edge(k + 1),
            particles: 0,
            rattlers: 0,
            rattler_fraction: f64::NAN,
        })
        .collect();
    for (d, &r) in diameters.iter().zip(flags) {
        let k = if span > 0.0 {
            (((d / dmin).ln() / span * bins as f64) as usize).min(bins - 1)
        } else {
            0
        };
        rows[k].particles += 1;
        rows[k].rattlers += r as usize;
    }
    for row in &mut rows {
        if row.particles > 0 {
            row.rattler_fraction = row.rattlers as f64 / row.particles as f64;
        }
    }
    rows
}
