//! The normalisation of a subset's S(q): by the subset's own `Σ b²` or by the whole packing's.
//!
//! `S(q) = |Σ_j b_j e^{−iq·r_j}|² / Σ_j b_j²` over the particles used. For the rattler-free
//! S(q) the sum runs over the `N_NR` non-rattlers, and the denominator is either `N_NR`
//! ([`Normalize::Subset`], so that `S → 1` at large q) or the `N` of the whole packing
//! ([`Normalize::All`], which scales `S` by `N_NR/N`). The paper normalises by `N_NR`: in the
//! fractal regime `|ρ_q|²` grows like the square of the number of particles that scatter
//! coherently, so `S = |ρ_q|²/N_NR` falls in proportion to `N_NR`, the "downwards shift of the
//! data" it attributes to "the reduction of N", while the large-q limit stays at 1, where it
//! sees the loss of small particles as a change of structure at `q ~ 1`; normalised by `N`, the
//! whole curve would shift down by a further factor `N_NR/N`, large q included.

use super::SqResult;

/// Which particle count divides `|ρ_q|²`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Normalize {
    /// By the particles used (`N_NR` for the rattler-free S(q)), as the paper does.
    #[default]
    Subset,
    /// By all the particles of the packing (`N`).
    All,
}

impl SqResult {
    /// Re-normalises by `norm` (`Σ b²` of the whole packing) instead of the subset's: every
    /// S, its error and every kept vector's S scale by `self.norm / norm`.
    pub fn renormalized(mut self, norm: f64) -> Self {
        let f = self.norm / norm;
        for b in &mut self.bins {
            b.s *= f;
            b.s_err = b.s_err.map(|e| e * f);
        }
        if let Some(v) = &mut self.vectors {
            for x in v {
                x.s *= f;
            }
        }
        self.norm = norm;
        self
    }
}

#[cfg(test)]
mod tests {
    use crate::cell::{Cell, Vector};
    use crate::packing::Packing;
    use crate::sq::{StructureFactor, Weights};

    #[test]
    fn all_scales_by_the_subset_fraction() {
        let cell = Cell::<2>::cube(10.0).unwrap();
        let pos: Vec<Vector<2>> = (0..40)
            .map(|k| Vector::<2>::new(0.37 * k as f64 % 10.0, 0.71 * k as f64 % 10.0))
            .collect();
        let p = Packing::new(cell, pos, vec![1.0; 40]);
        let r = StructureFactor {
            q_max: 3.0,
            ..Default::default()
        }
        .compute(&p, &Weights::Unit)
        .unwrap();
        let a = r.clone().renormalized(160.0);
        assert_eq!(a.norm, 160.0);
        for (x, y) in r.bins.iter().zip(&a.bins) {
            assert!((y.s - 0.25 * x.s).abs() <= 1e-15 * x.s);
            assert_eq!(x.s_err.map(|e| 0.25 * e), y.s_err);
        }
    }
}
