//! Calibration of the fit on fractals of known dimension: bias and coverage of `d_f ± σ`.
//!
//! Each [`Fixture`] is a dust of known dimension with a size ratio λ (its largest length over
//! its smallest, as for a packing). A realisation is generated, its S(q) computed by
//! [`crate::sq`] as `powerjam sq` does (NUFFT, 10 log-spaced bins per decade), and fitted both
//! over the default window of its λ and by the automatic search. Over many realisations an
//! honest estimator has a small mean error (bias) and its `±1σ` interval covers the truth in
//! about 68 % of them, `±2σ` in about 95 %.

use serde::Serialize;

use super::curve::Curve;
use super::dust::{CantorDust, LevyDust};
use super::fit::{fit_power_law_with, FitOptions, PowerLawFit};
use super::window::{auto_fit, lambda_window, AutoWindow};
use crate::error::Result;
use crate::packing::Packing;
use crate::sq::{SqResult, StructureFactor, Weights};

/// A point set of known dimension.
#[derive(Clone, Debug, PartialEq)]
pub enum Fixture {
    Cantor2(CantorDust<2>),
    Cantor3(CantorDust<3>),
    Levy2(LevyDust<2>),
    Levy3(LevyDust<3>),
}

impl Fixture {
    /// Spatial dimension.
    pub fn dim(&self) -> usize {
        match self {
            Fixture::Cantor2(_) | Fixture::Levy2(_) => 2,
            Fixture::Cantor3(_) | Fixture::Levy3(_) => 3,
        }
    }

    /// The true fractal dimension.
    pub fn dimension(&self) -> f64 {
        match self {
            Fixture::Cantor2(d) => d.dimension(),
            Fixture::Cantor3(d) => d.dimension(),
            Fixture::Levy2(d) => d.dimension(),
            Fixture::Levy3(d) => d.dimension(),
        }
    }

    /// The largest length of the structure, the analogue of a packing's λ (in units where
    /// the fit window ends at q = 1).
    pub fn lambda(&self) -> f64 {
        match self {
            Fixture::Cantor2(d) => d.lambda(),
            Fixture::Cantor3(d) => d.lambda(),
            Fixture::Levy2(d) => d.lambda(),
            Fixture::Levy3(d) => d.lambda(),
        }
    }

    /// A short name: kind, dimension and true d_f.
    pub fn name(&self) -> String {
        let kind = match self {
            Fixture::Cantor2(_) | Fixture::Cantor3(_) => "cantor",
            Fixture::Levy2(_) | Fixture::Levy3(_) => "levy",
        };
        format!("{kind}-{}d-df{:.3}", self.dim(), self.dimension())
    }

    /// Realisation `seed`'s fixture: a Cantor dust scaled by `b^u`, `u` uniform in
    /// `[−½, ½)` drawn from the seed, so that the window's fixed end at q = 1 meets the
    /// log-periodic ripples (period `ln b`) at a random phase, as a packing's window does.
    pub fn realisation(&self, seed: u64) -> Fixture {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
        let u = rng.random::<f64>() - 0.5;
        match self {
            Fixture::Cantor2(d) => Fixture::Cantor2(CantorDust {
                cell: d.cell * (d.base as f64).powf(u),
                ..d.clone()
            }),
            Fixture::Cantor3(d) => Fixture::Cantor3(CantorDust {
                cell: d.cell * (d.base as f64).powf(u),
                ..d.clone()
            }),
            other => other.clone(),
        }
    }

    /// Writes realisation `seed` as a LAMMPS dump.
    pub fn write_dump(&self, path: &std::path::Path, seed: u64) -> Result<()> {
        use crate::lammps::dump::write_dump;
        match self {
            Fixture::Cantor2(d) => write_dump(path, &d.packing(seed)?, 0, &[]),
            Fixture::Cantor3(d) => write_dump(path, &d.packing(seed)?, 0, &[]),
            Fixture::Levy2(d) => write_dump(path, &d.packing(seed)?, 0, &[]),
            Fixture::Levy3(d) => write_dump(path, &d.packing(seed)?, 0, &[]),
        }
    }

    /// S(q) of realisation `seed` as `powerjam sq --qmax q_max` computes it.
    pub fn structure_factor(&self, seed: u64, q_max: f64) -> Result<SqResult> {
        fn sq<const D: usize>(p: Packing<D>, q_max: f64) -> Result<SqResult> {
            StructureFactor {
                q_max,
                ..Default::default()
            }
            .compute(&p, &Weights::Unit)
        }
        match self {
            Fixture::Cantor2(d) => sq(d.packing(seed)?, q_max),
            Fixture::Cantor3(d) => sq(d.packing(seed)?, q_max),
            Fixture::Levy2(d) => sq(d.packing(seed)?, q_max),
            Fixture::Levy3(d) => sq(d.packing(seed)?, q_max),
        }
    }
}

/// The calibration set: random Cantor dusts in 2d (b = 4, five levels) and 3d (b = 3, five
/// levels) at several dimensions, and Lévy dusts in 2d and 3d. Their self-similarity reaches
/// below the end of the window at q = 1 (smallest cubes of side 1/4 and 1/3, Lévy steps from
/// 0.02), so the window tests the estimator on the power law, its ripples and the rollover at
/// 2π/λ, not on the end of the structure at the smallest scale.
pub fn calibration_set() -> Vec<Fixture> {
    let c2 = |m| {
        Fixture::Cantor2(CantorDust {
            base: 4,
            keep: m,
            levels: 5,
            cell: 0.25,
            tiles: 2,
        })
    };
    let c3 = |m| {
        Fixture::Cantor3(CantorDust {
            base: 3,
            keep: m,
            levels: 5,
            cell: 1.0 / 3.0,
            tiles: 1,
        })
    };
    vec![
        c2(6),
        c2(8),
        c3(6),
        c3(9),
        Fixture::Levy2(LevyDust {
            alpha: 1.2,
            points: 50_000,
            step: 0.02,
            box_side: 2000.0,
            flights: 2,
        }),
        Fixture::Levy3(LevyDust {
            alpha: 1.3,
            points: 50_000,
            step: 0.02,
            box_side: 1000.0,
            flights: 2,
        }),
    ]
}

/// One realisation's fits.
#[derive(Clone, Debug, Serialize)]
pub struct Realisation {
    pub fixture: String,
    pub dim: usize,
    pub truth: f64,
    pub lambda: f64,
    pub seed: u64,
    /// Over the default window of λ.
    pub window: Option<PowerLawFit>,
    /// By the automatic search (None: refused).
    pub auto: Option<PowerLawFit>,
    /// Why the automatic search refused.
    pub refusal: Option<String>,
}

/// S(q) up to this q: the default window ends at 1 and its variation reaches 10^0.1.
pub const Q_MAX: f64 = 2.0;

/// Fits realisation `seed` of `f` over the default window of its λ and by the automatic search.
pub fn realise(fixture: &Fixture, seed: u64, opts: &FitOptions) -> Result<Realisation> {
    let f = &fixture.realisation(seed);
    let lambda = f.lambda();
    let sq = f.structure_factor(seed, Q_MAX)?;
    let curve = Curve::from(&sq);
    let (lo, hi) = lambda_window(lambda)?;
    let window = fit_power_law_with(&curve, lo, hi, opts).ok();
    let auto_opts = AutoWindow {
        fit: opts.clone(),
        ..AutoWindow::for_lambda(lambda)
    };
    let (auto, refusal) = match auto_fit(&curve, &auto_opts) {
        Ok((fit, _)) => (Some(fit), None),
        Err(e) => (None, Some(e.to_string())),
    };
    Ok(Realisation {
        fixture: fixture.name(),
        dim: f.dim(),
        truth: f.dimension(),
        lambda,
        seed,
        window,
        auto,
        refusal,
    })
}

/// Bias and coverage of one estimator over a set of realisations.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Coverage {
    /// Realisations fitted (refusals excluded).
    pub fitted: usize,
    pub refused: usize,
    /// Mean of `d_f − truth`.
    pub bias: f64,
    /// Root-mean-square of `d_f − truth`.
    pub rms_error: f64,
    /// Mean stated uncertainty.
    pub mean_sigma: f64,
    /// Fraction with `|d_f − truth| ≤ σ`.
    pub within_1sigma: f64,
    /// Fraction with `|d_f − truth| ≤ 2σ`.
    pub within_2sigma: f64,
}

impl Coverage {
    /// Statistics of the fits `(estimate, truth)`; `None` entries count as refusals.
    pub fn of<'a>(fits: impl IntoIterator<Item = (Option<&'a PowerLawFit>, f64)>) -> Self {
        let mut c = Coverage::default();
        let (mut e1, mut e2, mut s, mut s2, mut sig) = (0, 0, 0.0, 0.0, 0.0);
        for (f, truth) in fits {
            let Some(f) = f else {
                c.refused += 1;
                continue;
            };
            let e = f.d_f - truth;
            c.fitted += 1;
            s += e;
            s2 += e * e;
            sig += f.uncertainty;
            e1 += (e.abs() <= f.uncertainty) as usize;
            e2 += (e.abs() <= 2.0 * f.uncertainty) as usize;
        }
        if c.fitted > 0 {
            let n = c.fitted as f64;
            c.bias = s / n;
            c.rms_error = (s2 / n).sqrt();
            c.mean_sigma = sig / n;
            c.within_1sigma = e1 as f64 / n;
            c.within_2sigma = e2 as f64 / n;
        }
        c
    }
}

/// [`realise`] for seeds `0..realisations` of every fixture, in parallel.
pub fn calibrate(
    fixtures: &[Fixture],
    realisations: u64,
    opts: &FitOptions,
) -> Result<Vec<Realisation>> {
    use rayon::prelude::*;
    let jobs: Vec<(&Fixture, u64)> = fixtures
        .iter()
        .flat_map(|f| (0..realisations).map(move |s| (f, s)))
        .collect();
    jobs.par_iter().map(|(f, s)| realise(f, *s, opts)).collect()
}

/// Window-fit and `--auto` coverage of the realisations whose fixture passes `keep`.
pub fn summarise(
    rows: &[Realisation],
    keep: impl Fn(&Realisation) -> bool,
) -> (Coverage, Coverage) {
    let sel: Vec<&Realisation> = rows.iter().filter(|r| keep(r)).collect();
    (
        Coverage::of(sel.iter().map(|r| (r.window.as_ref(), r.truth))),
        Coverage::of(sel.iter().map(|r| (r.auto.as_ref(), r.truth))),
    )
}
