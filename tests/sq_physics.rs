//! Structure factors with known answers: a perfect lattice in a triclinic cell (Bragg peaks),
//! Poisson points (S = 1), ideal random-walk chains (S ∝ q⁻²), and the exact sphere of vectors
//! in a sheared cell.

#[path = "common/sq_points.rs"]
mod points;

use nalgebra::{SVector, Vector2, Vector3};
use powerjam::cell::{Cell, Vector};
use powerjam::sq::{Binning, Method, QLattice, StructureFactor, Weights};
use rand::Rng;

/// Points of an `m`-per-axis Bravais lattice in reduced coordinates (any cell).
fn lattice<const D: usize>(m: usize) -> Vec<Vector<D>> {
    let total = m.pow(D as u32);
    let offset = [0.25, 0.5, 0.1];
    (0..total)
        .map(|k| {
            let mut r = k;
            SVector::<f64, D>::from_fn(|a, _| {
                let i = r % m;
                r /= m;
                (i as f64 + offset[a]) / m as f64
            })
        })
        .collect()
}

fn triclinic3() -> Cell<3> {
    Cell::new(
        Vector3::new(-1.0, 0.5, 2.0),
        Vector3::new(6.0, 6.5, 7.0),
        &[1.37, -0.91, 2.13],
    )
    .unwrap()
}

fn bragg_check<const D: usize>(cell: &Cell<D>, m: usize, sf: &StructureFactor) {
    let s = lattice::<D>(m);
    let n = s.len() as f64;
    let res = sf.compute_reduced(cell, &s, None).unwrap();
    let tol = if sf.method == Method::Direct {
        1e-10
    } else {
        10.0 * sf.tol
    };
    let lat = QLattice::new(cell, 0.0, sf.q_max).unwrap();
    let mut peaks = 0;
    for v in res.vectors.as_ref().unwrap() {
        let bragg = v.n[..D].iter().all(|x| x % m as i64 == 0);
        if bragg {
            peaks += 1;
            assert!(
                (v.s - n).abs() <= tol * n,
                "{:?}: S = {} ≠ N = {n}",
                v.n,
                v.s
            );
            let nn: [i64; D] = std::array::from_fn(|a| v.n[a]);
            assert!((v.q - lat.q(&nn)).abs() <= 1e-12 * v.q);
        } else {
            assert!(
                v.s.abs() <= tol,
                "{:?}: S = {} off the reciprocal lattice",
                v.n,
                v.s
            );
        }
    }
    assert!(peaks >= 3, "only {peaks} Bragg vectors below q_max");
    // shells: a peak shell sits exactly at a reciprocal-lattice |q| and has S = N
    let bragg_q: Vec<f64> = lat
        .vectors()
        .into_iter()
        .filter(|(nv, _)| nv.iter().all(|x| x % m as i64 == 0))
        .map(|(_, q)| q)
        .collect();
    let mut peak_shells = 0;
    for b in &res.bins {
        if b.s > 0.5 * n {
            peak_shells += 1;
            assert!(
                (b.s - n).abs() <= tol * n,
                "shell at q = {}: S = {}",
                b.q,
                b.s
            );
            assert!(
                bragg_q.iter().any(|q| (q - b.q).abs() <= 1e-12 * q),
                "peak at q = {} is not a reciprocal-lattice length",
                b.q
            );
        } else {
            assert!(
                b.s <= tol,
                "shell at q = {}: S = {} between peaks",
                b.q,
                b.s
            );
        }
    }
    assert!(peak_shells >= 3);
}

#[test]
fn perfect_lattice_in_a_triclinic_cell_has_bragg_peaks_with_s_equal_n() {
    let cell = triclinic3();
    for method in [Method::Nufft, Method::Direct] {
        let sf = StructureFactor {
            method,
            tol: 1e-9,
            q_max: 12.0,
            modes: Some(4),
            fold: 2,
            binning: Binning::Shells,
            keep_vectors: true,
            ..StructureFactor::default()
        };
        if method == Method::Nufft {
            let plan = sf.plan(&cell, 216).unwrap();
            assert_eq!(plan.levels.len(), 3, "exercise folding levels");
        }
        bragg_check(&cell, 6, &sf);
    }
    let cell2 = Cell::<2>::new(Vector2::zeros(), Vector2::new(9.0, 8.0), &[3.3]).unwrap();
    let sf2 = StructureFactor {
        tol: 1e-9,
        q_max: 15.0,
        modes: Some(12),
        fold: 3,
        binning: Binning::Shells,
        keep_vectors: true,
        ..StructureFactor::default()
    };
    bragg_check(&cell2, 10, &sf2);
}

fn poisson_check<const D: usize>(cell: &Cell<D>, n: usize, seed: u64) {
    let s = points::uniform::<D>(n, seed);
    let res = StructureFactor {
        modes: Some(if D == 3 { 24 } else { 64 }),
        ..StructureFactor::default()
    }
    .compute_reduced(cell, &s, None)
    .unwrap();
    let mut total = 0.0;
    let mut count = 0u64;
    let mut checked = 0;
    for b in &res.bins {
        total += b.s * b.count as f64;
        count += b.count;
        if b.count >= 10 {
            // |ρ|²/N of independent uniform points is exponential with mean 1
            let z = (b.s - 1.0) * (b.count as f64).sqrt();
            assert!(
                z.abs() < 5.0,
                "bin q = {}: S = {} over {} vectors",
                b.q,
                b.s,
                b.count
            );
            checked += 1;
        }
    }
    assert!(checked > 10);
    let mean = total / count as f64;
    assert!(
        (mean - 1.0).abs() < 4.0 / (count as f64).sqrt(),
        "mean S = {mean} over {count}"
    );
    assert!(
        res.bins.iter().any(|b| b.level > 1),
        "folding levels were used"
    );
}

#[test]
fn poisson_points_have_s_equal_one() {
    poisson_check(&points::sheared::<3>(30.0), 20_000, 21);
    poisson_check(&points::sheared::<2>(150.0), 40_000, 22);
}

/// Ideal chains of Gaussian steps (⟨|Δr|²⟩ = 1) wrapped into a periodic cube of side `l`.
fn chains<const D: usize>(chains: usize, beads: usize, l: f64, seed: u64) -> Vec<Vector<D>> {
    let mut r = points::rng(seed);
    let step = (1.0 / D as f64).sqrt();
    let mut out = Vec::with_capacity(chains * beads);
    for _ in 0..chains {
        let mut x = SVector::<f64, D>::from_fn(|_, _| r.random::<f64>() * l);
        for _ in 0..beads {
            out.push(x.map(|v| (v / l).rem_euclid(1.0)));
            x += SVector::<f64, D>::from_fn(|_, _| step * points::gauss(&mut r));
        }
    }
    out
}

fn fitted_exponent(res: &powerjam::sq::SqResult, lo: f64, hi: f64) -> (f64, usize) {
    let pts: Vec<(f64, f64)> = res
        .bins
        .iter()
        .filter(|b| b.q >= lo && b.q <= hi)
        .map(|b| (b.q.ln(), b.s.ln()))
        .collect();
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    (-sxy / sxx, pts.len())
}

/// 100 chains of 10⁴ beads in a cube of side `l`: the exponent fitted over 0.3 ≤ q ≤ 1.
fn chain_exponent<const D: usize>(l: f64, seed: u64) -> (f64, usize) {
    let s = chains::<D>(100, 10_000, l, seed);
    let cell = Cell::<D>::cube(l).unwrap();
    let res = StructureFactor {
        q_max: 1.2,
        ..StructureFactor::default()
    }
    .compute_reduced(&cell, &s, None)
    .unwrap();
    fitted_exponent(&res, 0.3, 1.0)
}

#[test]
fn random_walk_chains_recover_fractal_dimension_two() {
    // S(q) = coth(q²/(4d)·…) ≈ 4d/q² for 2π/R_g ≪ q ≪ 1: d_f = 2 in any dimension.
    // R_g = √(10⁴/6) ≈ 41, so the window 0.3 ≤ q ≤ 1 lies inside the fractal regime.
    for d in [2usize, 3] {
        let (df, bins) = if d == 2 {
            chain_exponent::<2>(1000.0, 31)
        } else {
            chain_exponent::<3>(250.0, 32)
        };
        eprintln!("{d}d chains: d_f = {df:.4} from {bins} bins");
        assert!(bins >= 5);
        assert!((df - 2.0).abs() < 0.05, "{d}d: fitted d_f = {df}");
    }
}

#[test]
fn nufft_uses_the_whole_sphere_of_a_sheared_cell_like_direct() {
    // one level: the NUFFT box must hold every vector the exact enumeration finds
    let cell = points::sheared::<3>(12.0);
    let s = points::uniform::<3>(500, 41);
    let q_max = 3.0;
    let base = StructureFactor {
        q_max,
        modes: Some(64),
        keep_vectors: true,
        ..StructureFactor::default()
    };
    let nu = base.compute_reduced(&cell, &s, None).unwrap();
    assert_eq!(nu.levels.len(), 1);
    let di = StructureFactor {
        method: Method::Direct,
        ..base.clone()
    }
    .compute_reduced(&cell, &s, None)
    .unwrap();
    let mut a: Vec<[i64; 3]> = nu.vectors.unwrap().iter().map(|v| v.n).collect();
    let mut b: Vec<[i64; 3]> = di.vectors.unwrap().iter().map(|v| v.n).collect();
    a.sort();
    b.sort();
    assert_eq!(a, b);
    let lat = QLattice::new(&cell, 0.0, q_max).unwrap();
    assert_eq!(a.len() as u64, lat.count());
    // the sphere reaches beyond |n_a| ≤ q_max/|b_a|, the reciprocal-length box
    let recip = lat.reciprocal();
    assert!(a
        .iter()
        .any(|n| (0..3).any(|k| n[k].abs() as f64 > q_max / recip.column(k).norm())));
    for (x, y) in nu.bins.iter().zip(&di.bins) {
        assert_eq!(x.count, y.count);
        assert!((x.s - y.s).abs() < 1e-5 * y.s.max(1.0));
    }
}

#[test]
fn direct_subsampling_is_seeded_and_bounded() {
    let cell = points::cube::<3>(25.0);
    let s = points::uniform::<3>(3000, 51);
    let sf = StructureFactor {
        method: Method::Direct,
        q_max: 6.0,
        max_per_bin: Some(40),
        seed: 7,
        keep_vectors: true,
        ..StructureFactor::default()
    };
    let a = sf.compute_reduced(&cell, &s, None).unwrap();
    let b = sf.compute_reduced(&cell, &s, None).unwrap();
    assert_eq!(a.bins, b.bins);
    assert!(a.bins.iter().all(|x| x.count <= 40));
    assert!(a.bins.iter().filter(|x| x.count == 40).count() > 5);
    assert!(!a.warnings.is_empty());
    let c = StructureFactor {
        seed: 8,
        ..sf.clone()
    }
    .compute_reduced(&cell, &s, None)
    .unwrap();
    assert_ne!(a.vectors, c.vectors);
    // small bins are kept whole: the same as the exact sum
    let full = StructureFactor {
        max_per_bin: None,
        ..sf
    }
    .compute_reduced(&cell, &s, None)
    .unwrap();
    for (x, y) in a.bins.iter().zip(&full.bins) {
        if y.count <= 40 {
            assert_eq!(x.count, y.count);
            assert!((x.s - y.s).abs() < 1e-12 * y.s.max(1.0));
        }
    }
}

#[test]
fn volume_weights_are_normalised_by_the_sum_of_squares() {
    // equal diameters: volume weights are a constant factor and change nothing
    let cell = points::cube::<3>(20.0);
    let s = points::clustered::<3>(2000, 5, 0.03, 61);
    let pos: Vec<Vector3<f64>> = s.iter().map(|x| cell.to_cartesian(x)).collect();
    let p = powerjam::packing::Packing::new(cell.clone(), pos, vec![1.7; 2000]);
    let sf = StructureFactor {
        q_max: 4.0,
        ..StructureFactor::default()
    };
    let unit = sf.compute(&p, &Weights::Unit).unwrap();
    let vol = sf.compute(&p, &Weights::Volume).unwrap();
    for (a, b) in unit.bins.iter().zip(&vol.bins) {
        assert!((a.s - b.s).abs() < 1e-9 * a.s.max(1.0));
    }
    assert!((vol.norm - 2000.0 * 1.7f64.powi(6)).abs() < 1e-6 * vol.norm);
}

#[test]
fn bad_settings_are_refused_with_the_option_named() {
    let cell = points::cube::<3>(10.0);
    let s = points::uniform::<3>(10, 1);
    let cases: Vec<(StructureFactor, &str)> = vec![
        (
            StructureFactor {
                tol: 0.5,
                ..Default::default()
            },
            "--tol",
        ),
        (
            StructureFactor {
                q_max: -1.0,
                ..Default::default()
            },
            "--qmax",
        ),
        (
            StructureFactor {
                q_min: 20.0,
                ..Default::default()
            },
            "--qmin",
        ),
        (
            StructureFactor {
                fold: 1,
                ..Default::default()
            },
            "--fold",
        ),
        (
            StructureFactor {
                modes: Some(0),
                ..Default::default()
            },
            "--modes",
        ),
        (
            StructureFactor {
                sigma: Some(1.0),
                ..Default::default()
            },
            "--sigma",
        ),
        (
            StructureFactor {
                binning: Binning::Log { per_decade: 0.0 },
                ..Default::default()
            },
            "--bins-per-decade",
        ),
    ];
    for (sf, opt) in cases {
        let e = sf.compute_reduced(&cell, &s, None).unwrap_err().to_string();
        assert!(e.contains(opt), "expected {opt} in: {e}");
    }
    let bad = vec![Vector3::new(f64::NAN, 0.0, 0.0)];
    assert!(StructureFactor::default()
        .compute_reduced(&cell, &bad, None)
        .is_err());
    assert!(StructureFactor::default()
        .compute_reduced::<3>(&cell, &[], None)
        .is_err());
}
