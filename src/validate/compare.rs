//! Two sides — each one jammed state or an ensemble of them — compared quantity by quantity.
//!
//! **Jamming** (each side on its own, see [`crate::validate::state`]): the static pressure
//! components against `p_a` (*differs* when any state is off by more than the tolerance), the
//! force residual, the kinetic energy and the isostatic count (*not jammed* when any state
//! fails).
//!
//! **Statistics**: for a scalar X (ρ, ρ_NR, φ_R, Z, Z_NR, mean overlap, d_f), side means
//! `X̄_A`, `X̄_B` with errors `σ_A`, `σ_B`; the sides *differ* when
//! `|X̄_A − X̄_B| > k √(σ_A² + σ_B²)` (`k = sigmas`, default 3). The error of a side of M ≥ 2
//! states is the ensemble's standard error `std/√M`, estimated with `M − 1` degrees of freedom,
//! so `k` becomes the Student-t quantile of the same confidence for the summed degrees of freedom
//! of both sides (two states a side: 3σ becomes about 15σ — few states prove little). A side of
//! one state has its own error from the data (the jackknife, or the fit uncertainty for d_f),
//! judged by `k` itself. Curves (S(q), S_NR(q), Z per size class) carry reliable bin errors of
//! their own, so a side's bin error is the larger of the ensemble's `std/√M` and the states'
//! `rms(σ_k)/√M`; the bins shared by both sides give
//! `χ² = Σ (ΔX_b / σ_b)²` over `n` bins, turned into a normal score by Wilson–Hilferty,
//! `z = ((χ²/n)^{1/3} − 1 + 2/(9n)) / √(2/(9n))`, judged by the same `k`.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::validate::state::{Estimate, SqPoint, State, StateOptions};

/// The verdict on one quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Agree,
    Differs,
    NotJammed,
    /// The quantity could not be measured (e.g. no velocities in the files, no fit window).
    NotAvailable,
}

impl Verdict {
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Agree => "agree",
            Verdict::Differs => "DIFFERS",
            Verdict::NotJammed => "NOT JAMMED",
            Verdict::NotAvailable => "n/a",
        }
    }
    /// True for a verdict that makes the run fail.
    pub fn fails(self) -> bool {
        matches!(self, Verdict::Differs | Verdict::NotJammed)
    }
}

/// One row of the comparison.
#[derive(Clone, Debug, Serialize)]
pub struct QuantityRow {
    pub quantity: String,
    pub a: f64,
    pub a_err: f64,
    pub b: f64,
    pub b_err: f64,
    /// `b − a` (scalars) or χ² (curves).
    pub difference: f64,
    /// Expected spread of the difference (scalars), the tolerance (pressure), the limit (jamming
    /// tests) or the number of bins (curves).
    pub spread: f64,
    /// `|difference| / spread`, or the Wilson–Hilferty score of a curve.
    pub score: f64,
    pub verdict: Verdict,
    pub note: String,
}

/// Settings of a comparison.
#[derive(Clone, Debug, Serialize)]
pub struct CompareOptions {
    pub state: StateOptions,
    /// Differences beyond this many expected spreads differ.
    pub sigmas: f64,
}

/// One side's ensemble curve.
#[derive(Clone, Debug, Serialize)]
pub struct Curve {
    pub q: Vec<f64>,
    pub s: Vec<f64>,
    pub err: Vec<f64>,
    #[serde(skip)]
    pub keys: Vec<i64>,
}

/// One side of the comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Side {
    pub label: String,
    pub states: Vec<State>,
    /// The jamming tests each state fails.
    pub failures: Vec<Vec<String>>,
    pub sq: Curve,
    pub sq_nr: Curve,
}

/// The comparison of two sides.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    pub dim: usize,
    pub options: CompareOptions,
    pub a: Side,
    pub b: Side,
    pub rows: Vec<QuantityRow>,
    /// How the expected spread was estimated, in words.
    pub spread_estimate: String,
}

impl Comparison {
    /// True when no quantity differs and both sides are jammed.
    pub fn agrees(&self) -> bool {
        !self.rows.iter().any(|r| r.verdict.fails())
    }

    /// The rows that fail.
    pub fn failures(&self) -> Vec<&QuantityRow> {
        self.rows.iter().filter(|r| r.verdict.fails()).collect()
    }

    /// The row of a quantity.
    pub fn row(&self, name: &str) -> Option<&QuantityRow> {
        self.rows.iter().find(|r| r.quantity == name)
    }
}

fn key(q_hi: f64, per_decade: f64) -> i64 {
    (q_hi.log10() * per_decade * 1000.0).round() as i64
}

fn side_error(values: &[f64], own: &[f64]) -> (f64, f64) {
    let m = values.len() as f64;
    let mean = values.iter().sum::<f64>() / m;
    let own_rms = (own.iter().map(|e| e * e).sum::<f64>() / m).sqrt();
    if values.len() < 2 {
        return (mean, own_rms);
    }
    let var = values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1.0);
    let ens = (var / m).sqrt();
    let own = own_rms / m.sqrt();
    (mean, if own.is_finite() { ens.max(own) } else { ens })
}

fn ensemble_curve(curves: &[&[SqPoint]], per_decade: f64) -> Curve {
    let mut bins: BTreeMap<i64, Vec<SqPoint>> = BTreeMap::new();
    for c in curves {
        for p in c.iter() {
            bins.entry(key(p.q_hi, per_decade)).or_default().push(*p);
        }
    }
    let mut out = Curve {
        q: vec![],
        s: vec![],
        err: vec![],
        keys: vec![],
    };
    for (k, pts) in bins {
        // only bins every state has: a mean over different subsets would mix levels
        if pts.len() != curves.len() {
            continue;
        }
        let s: Vec<f64> = pts.iter().map(|p| p.s).collect();
        let e: Vec<f64> = pts.iter().map(|p| p.err).collect();
        let (mean, err) = side_error(&s, &e);
        out.q
            .push(pts.iter().map(|p| p.q).sum::<f64>() / pts.len() as f64);
        out.s.push(mean);
        out.err.push(err);
        out.keys.push(k);
    }
    out
}

/// A side's mean, its standard error and the degrees of freedom of that error: the ensemble's
/// `std/√M` with `M − 1` (M ≥ 2), or the one state's own error, taken as known (`None`).
fn scalar_error(values: &[f64], own: &[f64]) -> (f64, f64, Option<usize>) {
    let m = values.len() as f64;
    let mean = values.iter().sum::<f64>() / m;
    if values.len() < 2 {
        return (mean, own.first().copied().unwrap_or(f64::NAN), None);
    }
    let var = values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1.0);
    (mean, (var / m).sqrt(), Some(values.len() - 1))
}

/// Student-t quantile matching the normal score `z` at `nu` degrees of freedom (Cornish–Fisher
/// expansion; within a few per cent of the exact quantile for ν ≥ 5, below it for fewer).
pub fn t_quantile(z: f64, nu: usize) -> f64 {
    let v = nu as f64;
    let (z3, z5, z7) = (z.powi(3), z.powi(5), z.powi(7));
    z + (z3 + z) / (4.0 * v)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * v * v)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * v * v * v)
}

fn scalar_row(name: &str, a: &[Estimate], b: &[Estimate], sigmas: f64, note: &str) -> QuantityRow {
    let split =
        |v: &[Estimate]| -> (Vec<f64>, Vec<f64>) { v.iter().map(|e| (e.value, e.err)).unzip() };
    let (av, ae) = split(a);
    let (bv, be) = split(b);
    let (ma, ea, na) = scalar_error(&av, &ae);
    let (mb, eb, nb) = scalar_error(&bv, &be);
    let d = mb - ma;
    let spread = (ea * ea + eb * eb).sqrt();
    // ensemble errors are estimated: judge by the t quantile of their degrees of freedom
    let dof = na.unwrap_or(0) + nb.unwrap_or(0);
    let limit = if dof > 0 {
        t_quantile(sigmas, dof)
    } else {
        sigmas
    };
    let note = if dof > 0 {
        format!("{note}; ensemble errors, limit t_{dof} = {limit:.2}")
    } else {
        note.to_string()
    };
    let (score, verdict) = if !(ma.is_finite() && mb.is_finite()) {
        (f64::NAN, Verdict::NotAvailable)
    } else if spread > 0.0 && spread.is_finite() {
        let z = d.abs() / spread;
        (
            z,
            if z > limit {
                Verdict::Differs
            } else {
                Verdict::Agree
            },
        )
    } else if d == 0.0 {
        (0.0, Verdict::Agree)
    } else {
        (f64::INFINITY, Verdict::Differs)
    };
    QuantityRow {
        quantity: name.into(),
        a: ma,
        a_err: ea,
        b: mb,
        b_err: eb,
        difference: d,
        spread,
        score,
        verdict,
        note,
    }
}

/// Wilson–Hilferty normal score of `chi2` with `n` degrees of freedom.
pub fn chi2_score(chi2: f64, n: usize) -> f64 {
    let k = n as f64;
    ((chi2 / k).powf(1.0 / 3.0) - (1.0 - 2.0 / (9.0 * k))) / (2.0 / (9.0 * k)).sqrt()
}

fn curve_row(name: &str, a: &Curve, b: &Curve, sigmas: f64, note: &str, at: &str) -> QuantityRow {
    let bmap: BTreeMap<i64, usize> = b.keys.iter().enumerate().map(|(i, &k)| (k, i)).collect();
    let mut chi2 = 0.0;
    let mut n = 0usize;
    let mut worst: (f64, f64) = (0.0, f64::NAN);
    for (i, k) in a.keys.iter().enumerate() {
        let Some(&j) = bmap.get(k) else { continue };
        let s2 = a.err[i].powi(2) + b.err[j].powi(2);
        if !(s2 > 0.0 && s2.is_finite()) {
            continue;
        }
        let t = (b.s[j] - a.s[i]).powi(2) / s2;
        if t > worst.0 {
            worst = (t, a.q[i]);
        }
        chi2 += t;
        n += 1;
    }
    let (score, verdict) = if n == 0 {
        (f64::NAN, Verdict::NotAvailable)
    } else {
        let z = chi2_score(chi2, n);
        (
            z,
            if z > sigmas {
                Verdict::Differs
            } else {
                Verdict::Agree
            },
        )
    };
    QuantityRow {
        quantity: name.into(),
        a: f64::NAN,
        a_err: f64::NAN,
        b: f64::NAN,
        b_err: f64::NAN,
        difference: chi2,
        spread: n as f64,
        score,
        verdict,
        note: if n > 0 {
            format!(
                "{note}χ² = {chi2:.1} over {n} bins; largest term {:.1} at {at} {:.3}",
                worst.0, worst.1
            )
        } else {
            format!("{note}no bins in common")
        },
    }
}

fn class_curve(states: &[State]) -> Curve {
    let k = states.first().map(|s| s.class_z.len()).unwrap_or(0);
    let mut c = Curve {
        q: vec![],
        s: vec![],
        err: vec![],
        keys: vec![],
    };
    for j in 0..k {
        let v: Vec<f64> = states.iter().map(|s| s.class_z[j].value).collect();
        let e: Vec<f64> = states.iter().map(|s| s.class_z[j].err).collect();
        if v.iter().any(|x| !x.is_finite()) || e.iter().any(|x| !x.is_finite()) {
            continue;
        }
        let (m, err) = side_error(&v, &e);
        c.q.push(j as f64);
        c.s.push(m);
        c.err.push(err);
        c.keys.push(j as i64);
    }
    c
}

fn side(label: &str, states: Vec<State>, o: &CompareOptions) -> Side {
    let failures = states
        .iter()
        .map(|s| s.jamming_failures(&o.state))
        .collect();
    let pd = o.state.per_decade;
    let sq = ensemble_curve(
        &states.iter().map(|s| s.sq.as_slice()).collect::<Vec<_>>(),
        pd,
    );
    let sq_nr = ensemble_curve(
        &states
            .iter()
            .map(|s| s.sq_nr.as_slice())
            .collect::<Vec<_>>(),
        pd,
    );
    Side {
        label: label.into(),
        states,
        failures,
        sq,
        sq_nr,
    }
}

/// Compares side `a` with side `b` (each at least one state).
pub fn compare(
    a_label: &str,
    a: Vec<State>,
    b_label: &str,
    b: Vec<State>,
    o: &CompareOptions,
) -> Comparison {
    assert!(!a.is_empty() && !b.is_empty(), "each side needs a state");
    let dim = a[0].dim;
    let a = side(a_label, a, o);
    let b = side(b_label, b, o);
    let so = &o.state;
    let k = o.sigmas;
    let mut rows = Vec::new();
    // the static pressure tensor against the target
    let names = ["P_xx", "P_yy", "P_zz", "P_xy", "P_xz", "P_yz"];
    for slot in crate::dem::ThermoRow::pressure_slots(dim) {
        let target = if slot < 3 { so.pressure } else { 0.0 };
        let dev = |s: &Side| {
            s.states
                .iter()
                .map(|x| (x.pressure[slot] - target).abs() / so.pressure)
                .fold(0.0, f64::max)
        };
        let mean = |s: &Side| {
            s.states.iter().map(|x| x.pressure[slot]).sum::<f64>()
                / s.states.len() as f64
                / so.pressure
        };
        let worst = dev(&a).max(dev(&b));
        rows.push(QuantityRow {
            quantity: names[slot].into(),
            a: mean(&a),
            a_err: dev(&a),
            b: mean(&b),
            b_err: dev(&b),
            difference: mean(&b) - mean(&a),
            spread: so.pressure_tolerance,
            score: worst / so.pressure_tolerance,
            verdict: if worst <= so.pressure_tolerance {
                Verdict::Agree
            } else {
                Verdict::Differs
            },
            note: format!(
                "static virial pressure / p_a (p_a = {:e}); errors: largest |P − target|/p_a",
                so.pressure
            ),
        });
    }
    let jam_row =
        |name: &str, f: &dyn Fn(&State) -> Option<f64>, limit: f64, note: &str, max: bool| {
            let pick = |s: &Side| -> Option<f64> {
                let v: Vec<f64> = s.states.iter().filter_map(f).collect();
                if v.is_empty() {
                    None
                } else if max {
                    Some(v.iter().cloned().fold(f64::NEG_INFINITY, f64::max))
                } else {
                    Some(v.iter().cloned().fold(f64::INFINITY, f64::min))
                }
            };
            let (va, vb) = (pick(&a), pick(&b));
            let ok = |v: Option<f64>| v.map(|x| if max { x <= limit } else { x >= limit });
            let verdict = match (ok(va), ok(vb)) {
                (None, None) => Verdict::NotAvailable,
                (x, y) if x == Some(false) || y == Some(false) => Verdict::NotJammed,
                _ => Verdict::Agree,
            };
            let a_ = va.unwrap_or(f64::NAN);
            let b_ = vb.unwrap_or(f64::NAN);
            QuantityRow {
                quantity: name.into(),
                a: a_,
                a_err: f64::NAN,
                b: b_,
                b_err: f64::NAN,
                difference: b_ - a_,
                spread: limit,
                score: if max { a_.max(b_) / limit } else { f64::NAN },
                verdict,
                note: note.into(),
            }
        };
    rows.push(jam_row(
        "force residual",
        &|s| Some(s.residual_nr),
        so.max_residual,
        "max over non-rattlers of |F_i|/(p_a D_i^(d−1)), worst state; limit in the spread column",
        true,
    ));
    let all = |s: &Side| s.states.iter().map(|x| x.residual.max).fold(0.0, f64::max);
    rows.push(QuantityRow {
        quantity: "force residual (all)".into(),
        a: all(&a),
        a_err: f64::NAN,
        b: all(&b),
        b_err: f64::NAN,
        difference: all(&b) - all(&a),
        spread: f64::NAN,
        score: f64::NAN,
        verdict: Verdict::NotAvailable,
        note: "the same over all particles, rattlers included (information: rattlers touching a \
               neighbour are unbalanced by definition)"
            .into(),
    });
    rows.push(jam_row(
        "KE/N",
        &|s| s.ke_per_particle,
        so.max_ke,
        "kinetic energy per particle of the file's velocities, worst state",
        true,
    ));
    rows.push(jam_row(
        "isostatic excess",
        &|s| {
            Some(if s.isostatic_contacts == 0 {
                -(s.particles as f64)
            } else {
                s.excess_contacts as f64
            })
        },
        0.0,
        "N_c,NR − (d(N_NR − 1) + 1), smallest over the states; must be ≥ 0 (no backbone: −N)",
        false,
    ));
    let est =
        |f: fn(&State) -> Estimate, s: &Side| -> Vec<Estimate> { s.states.iter().map(f).collect() };
    for (name, f, note) in [
        (
            "rho",
            (|s: &State| s.rho) as fn(&State) -> Estimate,
            "packing fraction ρ",
        ),
        (
            "rho_NR",
            |s: &State| s.rho_nr,
            "packing fraction of the non-rattlers",
        ),
        ("phi_R", |s: &State| s.phi_r, "rattler fraction"),
        ("Z", |s: &State| s.z, "mean contact number"),
        (
            "Z_NR",
            |s: &State| s.z_nr,
            "mean contact number of the backbone (isostatic: 2d)",
        ),
        (
            "mean overlap",
            |s: &State| s.mean_overlap,
            "mean δ of the contacts",
        ),
    ] {
        rows.push(scalar_row(name, &est(f, &a), &est(f, &b), k, note));
    }
    rows.push(curve_row(
        "Z per size class",
        &class_curve(&a.states),
        &class_curve(&b.states),
        k,
        "mean Z per log-diameter class; ",
        "class",
    ));
    rows.push(curve_row("S(q)", &a.sq, &b.sq, k, "all particles; ", "q ="));
    rows.push(curve_row(
        "S_NR(q)",
        &a.sq_nr,
        &b.sq_nr,
        k,
        "non-rattlers; ",
        "q =",
    ));
    for (name, nr) in [("d_f", false), ("d_f_NR", true)] {
        let fits = |s: &Side| -> Option<Vec<Estimate>> {
            s.states
                .iter()
                .map(|x| {
                    let f = if nr { &x.d_f_nr } else { &x.d_f };
                    f.as_ref().map(|f| Estimate {
                        value: f.d_f,
                        err: f.uncertainty,
                    })
                })
                .collect()
        };
        match (fits(&a), fits(&b)) {
            (Some(fa), Some(fb)) => rows.push(scalar_row(
                name,
                &fa,
                &fb,
                k,
                &format!("slope of S(q) over {} ≤ q ≤ {}", so.fit_q.0, so.fit_q.1),
            )),
            _ => {
                let why = a
                    .states
                    .iter()
                    .chain(&b.states)
                    .find_map(|s| s.d_f_note.clone())
                    .unwrap_or_default();
                rows.push(QuantityRow {
                    quantity: name.into(),
                    a: f64::NAN,
                    a_err: f64::NAN,
                    b: f64::NAN,
                    b_err: f64::NAN,
                    difference: f64::NAN,
                    spread: f64::NAN,
                    score: f64::NAN,
                    verdict: Verdict::NotAvailable,
                    note: format!("no fit: {why}"),
                })
            }
        }
    }
    let spread_estimate = format!(
        "side A: {} state(s), side B: {} state(s). Scalars: a side of M ≥ 2 states has the \
         ensemble standard error std/√M, judged by the Student-t quantile of the summed M − 1 \
         degrees of freedom; a side of one state has its own error. Curves: the larger of the \
         ensemble standard error and the states' own errors rms(σ)/√M. A state's own error is \
         the delete-one-block jackknife over {}^{} blocks of the cell for ρ, ρ_NR, φ_R, Z, Z_NR, \
         the mean overlap and Z per size class (the finite-size spread of a packing this size, \
         over-estimated where large particles straddle blocks), the standard error of each S(q) \
         bin, and the fit uncertainty of d_f. Differences beyond {k} expected spreads differ; \
         curves are judged by their χ² over shared bins (Wilson–Hilferty score > {k}).",
        a.states.len(),
        b.states.len(),
        so.blocks,
        dim
    );
    Comparison {
        dim,
        options: o.clone(),
        a,
        b,
        rows,
        spread_estimate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_hilferty_matches_chi2_quantiles() {
        // χ²₁₀ 0.99865 quantile (3σ one-sided) is 29.6
        assert!(
            (chi2_score(29.6, 10) - 3.0).abs() < 0.1,
            "{}",
            chi2_score(29.6, 10)
        );
        // the median of χ²_n is about n (1 − 2/(9n))³
        let n = 40;
        let med = n as f64 * (1.0 - 2.0 / (9.0 * n as f64)).powi(3);
        assert!(chi2_score(med, n).abs() < 1e-12);
    }

    #[test]
    fn t_quantiles_of_three_sigma() {
        // exact 0.99865 quantiles: ν = 10: 3.96, ν = 30: 3.27
        assert!(
            (t_quantile(3.0, 10) - 3.96).abs() < 0.05,
            "{}",
            t_quantile(3.0, 10)
        );
        assert!(
            (t_quantile(3.0, 30) - 3.27).abs() < 0.02,
            "{}",
            t_quantile(3.0, 30)
        );
        assert!(t_quantile(3.0, 100_000) - 3.0 < 1e-3);
    }

    #[test]
    fn side_error_takes_the_larger_of_ensemble_and_own() {
        let (m, e) = side_error(&[1.0, 1.0, 1.0, 1.0], &[0.2, 0.2, 0.2, 0.2]);
        assert_eq!(m, 1.0);
        assert!((e - 0.1).abs() < 1e-15);
        let (_, e) = side_error(&[0.0, 2.0], &[0.0, 0.0]);
        assert!((e - 1.0).abs() < 1e-15);
        let (_, e) = side_error(&[3.0], &[0.5]);
        assert_eq!(e, 0.5);
    }
}
