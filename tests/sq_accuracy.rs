//! NUFFT (every folding level) against the exact direct sum, per wave vector.
//!
//! Error measure: `max over vectors |S̃(n) − S(n)| / max(S(n), 1)`, with `S(n)` from the direct
//! sum. Relative where `S ≥ 1` (clusters, Bragg peaks), absolute below, where `|ρ|²/N` has an
//! error floor of order ε·√S that no relative measure can meet.

#[path = "common/sq_points.rs"]
mod points;

use powerjam::cell::{Cell, Vector};
use powerjam::sq::{direct, Method, StructureFactor};

fn max_error<const D: usize>(
    cell: &Cell<D>,
    s: &[Vector<D>],
    sf: &StructureFactor,
) -> (f64, Vec<u64>) {
    let res = sf.compute_reduced(cell, s, None).unwrap();
    let vecs = res.vectors.as_ref().unwrap();
    assert_eq!(vecs.len() as u64, res.vectors_used);
    let ns: Vec<[i64; D]> = vecs
        .iter()
        .map(|v| std::array::from_fn(|a| v.n[a]))
        .collect();
    let exact = direct::rho(s, None, &ns, None);
    let n = s.len() as f64;
    let mut worst = 0.0f64;
    for (v, r) in vecs.iter().zip(&exact) {
        let se = r.norm_sqr() / n;
        worst = worst.max((v.s - se).abs() / se.max(1.0));
    }
    let mut levels: Vec<u64> = res.bins.iter().map(|b| b.level).collect();
    levels.dedup();
    (worst, levels)
}

fn settings(tol: f64, modes: usize, sigma: Option<f64>) -> StructureFactor {
    StructureFactor {
        method: Method::Nufft,
        tol,
        q_max: 10.0,
        modes: Some(modes),
        fold: 3,
        sigma,
        keep_vectors: true,
        ..StructureFactor::default()
    }
}

fn run_case<const D: usize>(name: &str, cell: &Cell<D>, s: &[Vector<D>], modes: usize) {
    for tol in [1e-3, 1e-6, 1e-9] {
        for sigma in [None, Some(1.25), Some(1.5), Some(2.0)] {
            let sf = settings(tol, modes, sigma);
            if sigma == Some(1.25) && tol < 1e-8 {
                // beyond the widest kernel at this upsampling: refused, not approximated
                let e = sf.compute_reduced(cell, s, None).unwrap_err().to_string();
                assert!(e.contains("--sigma"), "{e}");
                continue;
            }
            let (err, levels) = max_error(cell, s, &sf);
            eprintln!("{name} tol {tol:e} σ {sigma:?}: max error {err:.2e} ({:.2} tol), levels {levels:?}", err / tol);
            assert!(
                levels.len() >= 3,
                "{name}: expected three folding levels, got {levels:?}"
            );
            assert!(
                err <= 10.0 * tol,
                "{name}, tol {tol:e}, σ {sigma:?}: max error {err:e} exceeds 10 × tol"
            );
        }
    }
}

#[test]
fn nufft_matches_direct_3d_random_and_clustered_cubic_and_sheared() {
    let uni = points::uniform::<3>(2000, 1);
    let clu = points::clustered::<3>(2000, 12, 0.01, 2);
    run_case("3d uniform cubic", &points::cube::<3>(20.0), &uni, 8);
    run_case("3d clustered cubic", &points::cube::<3>(20.0), &clu, 8);
    run_case("3d uniform sheared", &points::sheared::<3>(20.0), &uni, 8);
    run_case("3d clustered sheared", &points::sheared::<3>(20.0), &clu, 8);
}

#[test]
fn nufft_matches_direct_2d_random_and_clustered_cubic_and_sheared() {
    let uni = points::uniform::<2>(3000, 3);
    let clu = points::clustered::<2>(3000, 15, 0.004, 4);
    run_case("2d uniform square", &points::cube::<2>(60.0), &uni, 24);
    run_case("2d clustered square", &points::cube::<2>(60.0), &clu, 24);
    run_case("2d uniform sheared", &points::sheared::<2>(60.0), &uni, 24);
    run_case(
        "2d clustered sheared",
        &points::sheared::<2>(60.0),
        &clu,
        24,
    );
}

#[test]
fn weighted_sums_match_direct_too() {
    let s = points::clustered::<3>(1500, 8, 0.02, 5);
    let b: Vec<f64> = (0..s.len()).map(|i| 1.0 + (i % 7) as f64).collect();
    let cell = points::sheared::<3>(15.0);
    let sf = settings(1e-8, 6, None);
    let res = sf.compute_reduced(&cell, &s, Some(&b)).unwrap();
    let vecs = res.vectors.unwrap();
    let ns: Vec<[i64; 3]> = vecs.iter().map(|v| v.n).collect();
    let exact = direct::rho(&s, Some(&b), &ns, None);
    let norm: f64 = b.iter().map(|x| x * x).sum();
    assert!((res.norm - norm).abs() < 1e-9 * norm);
    for (v, r) in vecs.iter().zip(&exact) {
        let se = r.norm_sqr() / norm;
        assert!((v.s - se).abs() <= 1e-7 * se.max(1.0), "{:?}", v.n);
    }
}
