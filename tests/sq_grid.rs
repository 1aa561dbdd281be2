//! The grid estimators (CIC, TSC) at the edge where they break: near the grid's Nyquist mode
//! aliasing biases S by O(1). The bias must be reported (per-bin `alias_bias`, a warning), and
//! the reported value must describe the actual error; NUFFT on the same vectors has neither.

#[path = "common/sq_points.rs"]
mod points;

use powerjam::sq::{direct, Method, StructureFactor};

#[test]
fn grid_estimators_fail_near_nyquist_and_say_so() {
    let cell = points::cube::<3>(30.0);
    let s = points::uniform::<3>(20_000, 71);
    let base = StructureFactor {
        q_max: 4.0,
        modes: Some(64),
        keep_vectors: true,
        ..StructureFactor::default()
    };
    for method in [Method::Cic, Method::Tsc] {
        let res = StructureFactor {
            method,
            ..base.clone()
        }
        .compute_reduced(&cell, &s, None)
        .unwrap();
        assert_eq!(res.levels.len(), 1);
        assert!(
            res.warnings
                .iter()
                .any(|w| w.contains("alias") && w.contains("nufft")),
            "{method}: no aliasing warning in {:?}",
            res.warnings
        );
        // exact values of the same vectors, binned the same way
        let vecs = res.vectors.as_ref().unwrap();
        let ns: Vec<[i64; 3]> = vecs.iter().map(|v| v.n).collect();
        let rho = direct::rho(&s, None, &ns, None);
        let exact: Vec<f64> = rho.iter().map(|r| r.norm_sqr() / s.len() as f64).collect();
        let worst = vecs
            .iter()
            .zip(&exact)
            .map(|(v, e)| (v.s - e).abs() / e.max(1.0))
            .fold(0.0f64, f64::max);
        assert!(
            worst > 0.3,
            "{method}: largest per-vector error only {worst}"
        );
        let mut low_checked = 0;
        let mut top = None;
        for b in &res.bins {
            let (mut sum_grid, mut sum_exact) = (0.0, 0.0);
            for (v, e) in vecs.iter().zip(&exact) {
                if v.q >= b.q_lo && (v.q < b.q_hi || b.q_hi == res.q_max) {
                    sum_grid += v.s;
                    sum_exact += e;
                }
            }
            let measured = sum_grid / sum_exact - 1.0;
            let predicted = b.alias_bias.expect("grid methods report their bias");
            if b.count >= 100 {
                // the reported bias describes the error actually made
                // (statistical spread: the aliased images add noise of relative size ~1/√count)
                let spread = 3.0 * (1.0 + predicted) / (b.count as f64).sqrt();
                assert!(
                    (measured - predicted).abs() <= 0.3 * predicted + spread + 0.01,
                    "{method} q = {}: measured {measured} vs reported {predicted}",
                    b.q
                );
            }
            if predicted < 0.01 && b.count >= 100 {
                assert!(measured.abs() < 0.02, "{method} q = {}: {measured}", b.q);
                low_checked += 1;
            }
            top = Some((measured, predicted));
        }
        let (measured, predicted) = top.unwrap();
        // at the top of the box, next to the grid's Nyquist mode, the estimate breaks
        assert!(
            predicted > 0.15 && measured > 0.15,
            "{method}: top bin {measured} / {predicted}"
        );
        assert!(low_checked >= 2, "{method}: {low_checked} low bins");
    }
    // the NUFFT on the same vectors: no bias column, no warning, error at the tolerance
    let nu = base.compute_reduced(&cell, &s, None).unwrap();
    assert!(nu.warnings.is_empty());
    assert!(nu.bins.iter().all(|b| b.alias_bias.is_none()));
    let vecs = nu.vectors.as_ref().unwrap();
    let ns: Vec<[i64; 3]> = vecs.iter().map(|v| v.n).collect();
    let rho = direct::rho(&s, None, &ns, None);
    for (v, r) in vecs.iter().zip(&rho) {
        let e = r.norm_sqr() / s.len() as f64;
        assert!((v.s - e).abs() <= 1e-5 * e.max(1.0));
    }
}
