//! The paper's Table 1 from the particle-count rule and the mean particle volume (DESIGN §2).
//!
//! For every row, N = ⌈m·n_big/P_big⌉ with the row's multiplier m = round(N·P_big/n_big)
//! reproduces the table's N within 1.5 %, and L/λσ = (N⟨v⟩/ρ)^{1/d}/λ reproduces its column
//! within 0.05 — except the 2d β = 2.5, λ = 200 row, whose N implies m = 2.84 (not an integer:
//! m = 3 gives +5.6 %) and whose L/λσ is off by 0.07 at the printed ρ = 0.950 (ρ ≈ 0.952 would
//! match). That row is checked to be the single, quantified exception, so a regression in the
//! formulas cannot hide behind it.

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
}

fn rows() -> Vec<Row> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/table1.csv");
    csv::Reader::from_path(path)
        .unwrap()
        .deserialize()
        .map(|r| r.unwrap())
        .collect()
}

fn is_known_outlier(r: &Row) -> bool {
    r.d == 2 && r.beta == 2.5 && r.lambda == 200.0
}

#[test]
fn particle_counts_reproduce_table_1() {
    let rows = rows();
    assert_eq!(rows.len(), 15);
    for r in &rows {
        let law = PowerLaw::new(r.beta, r.lambda).unwrap();
        let n_big = default_n_big(r.d);
        let m_exact = r.n as f64 * law.p_big() / n_big as f64;
        let m = m_exact.round().max(1.0);
        let n = law.particle_count(n_big, m).unwrap();
        let rel = (n as f64 - r.n as f64) / r.n as f64;
        if is_known_outlier(r) {
            assert!(
                (m_exact - 2.84).abs() < 0.01,
                "outlier multiplier {m_exact}"
            );
            assert!((rel - 0.0563).abs() < 0.001, "outlier deviation {rel}");
        } else {
            assert!(
                rel.abs() < 0.015,
                "{r:?}: m = {m}, N = {n} ({:+.2} %)",
                rel * 100.0
            );
            assert!(
                (m_exact / m - 1.0).abs() < 0.015,
                "{r:?}: multiplier {m_exact} is not near an integer"
            );
        }
    }
}

#[test]
fn cell_sizes_reproduce_table_1() {
    for r in rows() {
        let law = PowerLaw::new(r.beta, r.lambda).unwrap();
        let l = law.box_length(r.d, r.n, r.rho) / r.lambda;
        let dev = l - r.l_over_lambda;
        if is_known_outlier(&r) {
            assert!((dev - 0.071).abs() < 0.005, "outlier L/λσ deviation {dev}");
        } else {
            assert!(dev.abs() < 0.05, "{r:?}: L/λσ = {l:.3}");
        }
    }
}

#[test]
fn multipliers_are_the_design_list() {
    // DESIGN §2: m = 1, 2, 3, 5, 8, 14 across the table
    let mut ms: Vec<i64> = rows()
        .iter()
        .filter(|r| !is_known_outlier(r))
        .map(|r| {
            let law = PowerLaw::new(r.beta, r.lambda).unwrap();
            (r.n as f64 * law.p_big() / default_n_big(r.d) as f64).round() as i64
        })
        .collect();
    ms.sort();
    ms.dedup();
    assert_eq!(ms, vec![1, 2, 3, 5, 8, 14]);
}
