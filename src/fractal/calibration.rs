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

    /// The d_f that a fit over the default window finds on the fixture's ensemble-mean S(q),
    /// the truth the calibration holds the estimators to. For a Cantor dust this is its
    /// similarity dimension (the random scale `b^u` of the realisations averages the ripples
    /// out). For a Lévy dust it is the log-bin fit of the exact mean S(q)
    /// ([`LevyDust::mean_structure_factor`]) over the window: a finite flight's S(q) bends
    /// slowly towards its plateau, so that slope lies 0.02–0.05 below α (the nominal
    /// dimension, [`Fixture::dimension`]).
    pub fn window_dimension(&self) -> Result<f64> {
        fn levy<const D: usize>(d: &LevyDust<D>) -> Result<f64> {
            let (lo, hi) = lambda_window(d.lambda())?;
            // centres of the log-spaced bins of `powerjam sq` inside the window
            let per = FitOptions::default().bins_per_decade;
            let q: Vec<f64> = ((lo.log10() * per).floor() as i64..=(hi.log10() * per) as i64)
                .map(|i| 10f64.powf((i as f64 + 0.5) / per))
                .filter(|&q| q >= lo && q <= hi)
                .collect();
            let s: Vec<f64> = q.iter().map(|&q| d.mean_structure_factor(q)).collect();
            Ok(fit_power_law_with(&Curve::new(q, s)?, lo, hi, &FitOptions::default())?.d_f)
        }
        match self {
            Fixture::Levy2(d) => levy(d),
            Fixture::Levy3(d) => levy(d),
            other => Ok(other.dimension()),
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
/// 0.2), so the window tests the estimator on the power law, its ripples and the rollover at
/// 2π/λ, not on the end of the structure at the smallest scale. Like a packing, every fixture
/// fills its periodic cell (side 2λ, or λ for the 3d dusts) with independent copies of the
/// structure, so that S(q) averages over many of them and its wave vectors are close to
/// independent: the premise of the fit's vector bootstrap. A lone Lévy flight in a cell a dozen
/// times its extent breaks it (its S(q) scatters from one flight to the next 4 to 50 times more
/// than the bins' standard errors say, see docs/FIT_CALIBRATION.md).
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
        // λ = 0.2 · 3154^(1/1.2) = 165, cell 2λ, 16 flights per λ²
        Fixture::Levy2(LevyDust {
            alpha: 1.2,
            points: 3154,
            step: 0.2,
            box_side: 330.0,
            flights: 64,
        }),
        // λ = 0.2 · 2505^(1/1.3) = 82, cell 2λ, 16 flights per λ³
        Fixture::Levy3(LevyDust {
            alpha: 1.3,
            points: 2505,
            step: 0.2,
            box_side: 165.0,
            flights: 128,
        }),
    ]
}

/// One realisation's fits.
#[derive(Clone, Debug, Serialize)]
pub struct Realisation {
    pub fixture: String,
    pub dim: usize,
    /// [`Fixture::window_dimension`]: what the bias and coverage are measured against.
    pub truth: f64,
    /// [`Fixture::dimension`]: the dimension of the construction.
    pub nominal: f64,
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

/// Fits realisation `seed` of `f` over the default window of its λ and by the automatic search;
/// `truth` is the fixture's [`Fixture::window_dimension`].
pub fn realise(fixture: &Fixture, seed: u64, opts: &FitOptions, truth: f64) -> Result<Realisation> {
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
        truth,
        nominal: f.dimension(),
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

/// [`realise`] for seeds `0..realisations` of every fixture, in parallel, against each
/// fixture's [`Fixture::window_dimension`].
pub fn calibrate(
    fixtures: &[Fixture],
    realisations: u64,
    opts: &FitOptions,
) -> Result<Vec<Realisation>> {
    use rayon::prelude::*;
    let truths: Vec<f64> = fixtures
        .par_iter()
        .map(Fixture::window_dimension)
        .collect::<Result<_>>()?;
    let jobs: Vec<(&Fixture, f64, u64)> = fixtures
        .iter()
        .zip(&truths)
        .flat_map(|(f, &t)| (0..realisations).map(move |s| (f, t, s)))
        .collect();
    jobs.par_iter()
        .map(|&(f, t, s)| realise(f, s, opts, t))
        .collect()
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
