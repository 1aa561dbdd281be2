//! The paper's Table 1 from the particle-count rule and the mean particle volume (the N rule,
//! docs/ARCHITECTURE.md).
//!
//! The rule's inputs are the paper's (d, β, λ, ρ) and a representativity multiplier `m` per
//! row; its outputs are N = ⌈m·n_big/P_big⌉ (n_big = 10 in 3d, 50 in 2d, P_big = P(D > 0.95λ))
//! and L/λσ = (N⟨v⟩/ρ)^{1/d}/λ. The multipliers (those of `powerjam reproduce`'s table) are
//! fixed inputs, not derived from the table, so both outputs are checked against the paper's N and L/λσ columns independently:
//! N within 1.5 % and L/λσ, computed from the rule's own N, within 1 % (the column is printed
//! to three digits). The 2d β = 2.5, λ = 200 row is the one exception: its N implies m = 2.84,
//! and m = 3 gives N +5.6 % and L/λσ +2.9 %; it is checked to be exactly that, so a regression
//! in the formulas cannot hide behind it.

use powerjam::app::reproduce::TABLE1;
use powerjam::psd::{default_n_big, PowerLaw};

#[derive(Debug, serde::Deserialize)]
struct Row {
    d: usize,
    beta: f64,
    lambda: f64,
    #[serde(rename = "L_over_lambda_sigma")]
    l_over_lambda: f64,
    #[serde(rename = "N")]
    n: usize,
    rho: f64,
    #[serde(rename = "rho_NR")]
    rho_nr: f64,
    #[serde(rename = "phi_R")]
    phi_r: f64,
    d_f: Option<f64>,
    d_f_err: Option<f64>,
}

fn rows() -> Vec<Row> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/table1.csv");
    csv::Reader::from_path(path)
        .unwrap()
        .deserialize()
        .map(|r| r.unwrap())
        .collect()
}

/// The representativity multiplier of each row of Table 1, in the table's order: the one
/// `powerjam reproduce` generates with (its table is checked against the paper's below).
fn multipliers() -> Vec<f64> {
    TABLE1.iter().map(|r| r.multiplier).collect()
}

fn is_known_outlier(r: &Row) -> bool {
    r.d == 2 && r.beta == 2.5 && r.lambda == 200.0
}

/// N and L/λσ of row `r` by the rule, from its multiplier.
fn by_rule(r: &Row, m: f64) -> (usize, f64) {
    let law = PowerLaw::new(r.beta, r.lambda).unwrap();
    let n = law.particle_count(default_n_big(r.d), m).unwrap();
    (n, law.box_length(r.d, n, r.rho) / r.lambda)
}

#[test]
fn particle_counts_and_cell_sizes_follow_from_the_rule() {
    let rows = rows();
    let ms = multipliers();
    assert_eq!(rows.len(), ms.len());
    for (r, &m) in rows.iter().zip(&ms) {
        let (n, l) = by_rule(r, m);
        let dn = (n as f64 - r.n as f64) / r.n as f64;
        let dl = (l - r.l_over_lambda) / r.l_over_lambda;
        if is_known_outlier(r) {
            assert!((dn - 0.0563).abs() < 0.001, "outlier N deviation {dn}");
            assert!((dl - 0.029).abs() < 0.002, "outlier L/λσ deviation {dl}");
        } else {
            assert!(
                dn.abs() < 0.015,
                "{r:?}: m = {m}, N = {n} ({:+.2} %)",
                dn * 100.0
            );
            assert!(
                dl.abs() < 0.01,
                "{r:?}: L/λσ = {l:.3} ({:+.2} %)",
                dl * 100.0
            );
        }
    }
}

#[test]
fn the_outlier_row_sits_between_two_multipliers() {
    // the paper's N for 2d β = 2.5, λ = 200 lies between the counts of m = 2 and m = 3: no
    // multiplier reproduces it, which is why it is the single exception above
    let r = rows().into_iter().find(is_known_outlier).unwrap();
    let (n2, _) = by_rule(&r, 2.0);
    let (n3, _) = by_rule(&r, 3.0);
    assert!(n2 < r.n && r.n < n3, "{n2} < {} < {n3}", r.n);
}

#[test]
fn every_row_expects_at_least_n_big_large_particles() {
    // the rule's guarantee: N · P_big ≥ n_big, i.e. m ≥ 1, in every row of the paper
    for r in rows() {
        let law = PowerLaw::new(r.beta, r.lambda).unwrap();
        let expected_big = r.n as f64 * law.p_big();
        assert!(
            expected_big >= 0.98 * default_n_big(r.d) as f64,
            "{r:?}: expects {expected_big:.1} large particles"
        );
    }
}

#[test]
fn the_reproduction_runs_the_paper_table() {
    // `powerjam reproduce` carries Table 1 as data: every value equals the paper's file
    let rows = rows();
    assert_eq!(rows.len(), TABLE1.len());
    for (r, t) in rows.iter().zip(TABLE1.iter()) {
        assert_eq!(
            (
                r.d,
                r.beta,
                r.lambda,
                r.n,
                r.l_over_lambda,
                r.rho,
                r.rho_nr,
                r.phi_r
            ),
            (
                t.d,
                t.beta,
                t.lambda,
                t.n,
                t.l_over_lambda_sigma,
                t.rho,
                t.rho_nr,
                t.phi_r
            ),
            "{r:?} against {t:?}"
        );
        assert_eq!(
            (r.d_f, r.d_f_err),
            (t.d_f, t.d_f_err),
            "{r:?} against {t:?}"
        );
    }
}
