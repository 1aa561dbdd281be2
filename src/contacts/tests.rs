//! Tests of contacts, rattlers, the hemisphere diagnostic and the statistics against brute
//! force and known packings.

use super::*;
use crate::cell::Cell;
use crate::cell::Vector;
use crate::neighbor::{NeighborList, NeighborSettings};
use crate::packing::Packing;
use rand::{Rng, SeedableRng};

/// Brute-force contacts over explicit images.
fn brute_contacts<const D: usize>(p: &Packing<D>, tol: f64) -> Vec<[u32; 2]> {
    let mut out = Vec::new();
    let shifts: Vec<[i32; D]> = (0..5usize.pow(D as u32))
        .map(|k| {
            let mut s = [0i32; D];
            let mut m = k;
            for v in s.iter_mut() {
                *v = (m % 5) as i32 - 2;
                m /= 5;
            }
            s
        })
        .collect();
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let r = 0.5 * (p.diameters[i] + p.diameters[j]);
            let best = shifts
                .iter()
                .map(|s| (p.cell.unwrap(&p.positions[j], s) - p.positions[i]).norm())
                .fold(f64::INFINITY, f64::min);
            if r - best > tol {
                out.push([i as u32, j as u32]);
            }
        }
    }
    out
}

/// Reference Jacobi iteration as LAMMPS performs it: returns flags after `tries` sweeps.
fn jacobi(net: &ContactNetwork, zmin: usize, tries: usize) -> (Vec<bool>, usize) {
    let n = net.len();
    let mut r = vec![false; n];
    for t in 0..tries {
        let mut c = vec![0usize; n];
        for p in net.pairs() {
            let (a, b) = (p[0] as usize, p[1] as usize);
            if !r[a] && !r[b] {
                c[a] += 1;
                c[b] += 1;
            }
        }
        let mut changed = false;
        for i in 0..n {
            if !r[i] && c[i] < zmin {
                r[i] = true;
                changed = true;
            }
        }
        if !changed {
            return (r, t);
        }
    }
    (r, tries)
}

fn random_packing<const D: usize>(seed: u64, n: usize, tilts: &[f64]) -> Packing<D> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let law = crate::psd::PowerLaw::new(3.0, 4.0).unwrap();
    let d = law.sample(n, &mut rng);
    let side = if D == 2 { 26.0 } else { 11.0 };
    let cell = Cell::<D>::new(Vector::<D>::repeat(-1.0), Vector::<D>::repeat(side), tilts).unwrap();
    let pos = (0..n)
        .map(|_| cell.to_cartesian(&Vector::<D>::from_fn(|_, _| rng.random_range(-0.3..1.3))))
        .collect();
    Packing::new(cell, pos, d)
}

#[test]
fn contacts_match_brute_force_over_images() {
    let p2 = random_packing::<2>(1, 500, &[9.0]);
    let p3 = random_packing::<3>(2, 500, &[3.0, -4.0, 2.5]);
    for tol in [0.0, 0.05, -0.05] {
        let n2 = ContactNetwork::compute(&p2, tol).unwrap();
        let mut got: Vec<_> = n2.pairs().to_vec();
        got.sort();
        assert_eq!(got, brute_contacts(&p2, tol), "2d tol {tol}");
        let n3 = ContactNetwork::compute(&p3, tol).unwrap();
        let mut got: Vec<_> = n3.pairs().to_vec();
        got.sort();
        assert_eq!(got, brute_contacts(&p3, tol), "3d tol {tol}");
        assert!(
            got.len() > 50,
            "too few contacts ({}) to test much",
            got.len()
        );
    }
}

#[test]
fn peel_equals_lammps_jacobi_and_is_order_independent() {
    let p = random_packing::<3>(3, 1500, &[1.0, 0.5, -0.5]);
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    let r = Rattlers::compute(&net, 4);
    let (reference, sweeps) = jacobi(&net, 4, 10_000);
    assert_eq!(r.flags(), &reference[..]);
    assert_eq!(r.sweeps() as usize, sweeps);
    assert!(r.count() > 0 && r.backbone_count() > 0);
    // after k sweeps LAMMPS has flagged exactly the particles of sweep ≤ k
    for k in 1..=r.sweeps() as usize {
        let (partial, _) = jacobi(&net, 4, k);
        let ours: Vec<bool> = r
            .sweep_of()
            .iter()
            .map(|&s| s >= 1 && s as usize <= k)
            .collect();
        assert_eq!(partial, ours, "after {k} sweeps");
    }
    // backbone members keep ≥ zmin backbone contacts
    for i in 0..p.len() {
        if !r.is_rattler(i) {
            assert!(r.backbone_degrees()[i] >= 4);
        }
    }
    // a permutation of the particles permutes the flags
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let mut order: Vec<usize> = (0..p.len()).collect();
    for k in (1..order.len()).rev() {
        order.swap(k, rng.random_range(0..=k));
    }
    let mut q = p.clone();
    q.permute(&order);
    let fq = rattler_flags(&q, None).unwrap();
    for (k, &old) in order.iter().enumerate() {
        assert_eq!(fq[k], r.is_rattler(old));
    }
}

/// A two-row triangular strip of disks: every interior disk has 4 contacts, the ends 2 or
/// 3, so the peel eats it from both ends one disk per sweep.
#[test]
fn strip_needs_a_long_cascade() {
    let m = 60;
    let cell = Cell::<2>::new(Vector::<2>::zeros(), Vector::<2>::new(200.0, 50.0), &[0.0]).unwrap();
    let mut pos = Vec::new();
    for k in 0..m {
        pos.push(Vector::<2>::new(10.0 + k as f64, 20.0));
        pos.push(Vector::<2>::new(10.5 + k as f64, 20.0 + 0.75f64.sqrt()));
    }
    let p = Packing::new(cell, pos, vec![1.01; 2 * m]);
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    assert_eq!(net.contact_count(), 4 * m - 3);
    let r = Rattlers::compute(&net, 3);
    assert_eq!(r.count(), 2 * m, "the whole strip rattles");
    let (reference, sweeps) = jacobi(&net, 3, 10_000);
    assert_eq!(r.flags(), &reference[..]);
    assert_eq!(r.sweeps() as usize, sweeps);
    assert!(
        r.sweeps() as usize >= m - 1,
        "cascade of {} sweeps",
        r.sweeps()
    );
    // the same graph handed over as a pair list (as an engine with its own contact loop
    // would) peels the same way
    let again = ContactNetwork::from_pairs(
        net.len(),
        0.0,
        net.pairs().iter().map(|p| [p[1], p[0]]).collect(),
        net.overlaps().to_vec(),
    )
    .unwrap();
    assert_eq!(Rattlers::compute(&again, 3).flags(), r.flags());
    assert!(ContactNetwork::from_pairs(3, 0.0, vec![[1, 1]], vec![0.1]).is_err());
    assert!(ContactNetwork::from_pairs(3, 0.0, vec![[0, 3]], vec![0.1]).is_err());
    assert!(ContactNetwork::from_pairs(3, 0.0, vec![[0, 1]], vec![]).is_err());
    // with zmin = 2 (the paper's "at least d stable neighbours") the strip is rigid
    assert_eq!(Rattlers::compute(&net, 2).count(), 0);
}

#[test]
fn exactly_touching_is_no_contact() {
    // power-of-two box and binary-exact positions: the distance is exactly 1 = (D+D)/2
    let cell = Cell::<2>::new(Vector::<2>::zeros(), Vector::<2>::new(16.0, 16.0), &[0.0]).unwrap();
    let pos = vec![
        Vector::<2>::new(4.0, 4.0),
        Vector::<2>::new(5.0, 4.0),  // touches 0 exactly
        Vector::<2>::new(0.5, 10.0), // touches 3 exactly across the x boundary
        Vector::<2>::new(15.5, 10.0),
        Vector::<2>::new(8.0, 0.25), // overlaps 5 across the y boundary by 0.5
        Vector::<2>::new(8.0, 15.75),
    ];
    let p = Packing::new(cell, pos, vec![1.0; 6]);
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    assert_eq!(net.pairs(), &[[4, 5]]);
    assert_eq!(net.overlaps(), &[0.5]);
    // a negative tolerance admits gaps up to |tol|: now the touching pairs count
    let near = ContactNetwork::compute(&p, -1e-9).unwrap();
    let mut got = near.pairs().to_vec();
    got.sort();
    assert_eq!(got, vec![[0, 1], [2, 3], [4, 5]]);
    // a tolerance above the overlap removes the last one
    assert_eq!(net.with_tolerance(0.5).unwrap().contact_count(), 0);
    assert!(net.with_tolerance(-1.0).is_err());
}

#[test]
fn contacts_across_tilted_boundaries() {
    // 2d cell with a large tilt: the images across the y faces are shifted by xy
    let cell = Cell::<2>::new(Vector::<2>::zeros(), Vector::<2>::new(20.0, 10.0), &[7.3]).unwrap();
    let a = cell.to_cartesian(&Vector::<2>::new(0.3, 0.02));
    // b sits 0.9 from a, straight "down" through the lower y face
    let b_img = a + Vector::<2>::new(0.1, -0.85);
    let (b, image) = cell.wrap(&b_img);
    assert_ne!(image, [0, 0], "b must lie across a boundary");
    let p = Packing::new(cell.clone(), vec![a, b], vec![1.0, 1.0]);
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    assert_eq!(net.contact_count(), 1);
    let want = 1.0 - (b_img - a).norm();
    assert!((net.overlaps()[0] - want).abs() < 1e-12);
    // 3d with all three tilts: a pair across the corner of the cell
    let c3 = Cell::<3>::new(
        Vector::<3>::repeat(-2.0),
        Vector::<3>::new(9.0, 8.0, 7.0),
        &[3.9, -3.1, 2.7],
    )
    .unwrap();
    let a = c3.to_cartesian(&Vector::<3>::new(0.01, 0.99, 0.01));
    let b_img = a + Vector::<3>::new(-0.5, 0.4, -0.6);
    let (b, image) = c3.wrap(&b_img);
    assert!(image.iter().filter(|&&v| v != 0).count() >= 2);
    let p = Packing::new(c3, vec![a, b], vec![2.0, 1.0]);
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    assert_eq!(net.contact_count(), 1);
    assert!((net.overlaps()[0] - (1.5 - (b_img - a).norm())).abs() < 1e-12);
}

#[test]
fn hemisphere_test_on_known_direction_sets() {
    let v2 = |deg: f64| {
        let t = deg.to_radians();
        Vector::<2>::new(t.cos(), t.sin())
    };
    assert!(in_closed_hemisphere(&[v2(0.0), v2(60.0), v2(120.0)]));
    assert!(!in_closed_hemisphere(&[v2(0.0), v2(120.0), v2(240.0)]));
    // a gap of exactly π (two opposite contacts plus one side) is in a closed half-plane
    assert!(in_closed_hemisphere(&[v2(0.0), v2(90.0), v2(180.0)]));
    assert!(!in_closed_hemisphere(&[
        v2(0.0),
        v2(90.0),
        v2(181.0),
        v2(270.0)
    ]));
    let v3 = |x: f64, y: f64, z: f64| Vector::<3>::new(x, y, z).normalize();
    let tetra = [
        v3(1.0, 1.0, 1.0),
        v3(1.0, -1.0, -1.0),
        v3(-1.0, 1.0, -1.0),
        v3(-1.0, -1.0, 1.0),
    ];
    assert!(!in_closed_hemisphere(&tetra));
    let upper = [
        v3(1.0, 0.0, 1.0),
        v3(-1.0, 0.0, 1.0),
        v3(0.0, 1.0, 1.0),
        v3(0.0, -1.0, 1.0),
    ];
    assert!(in_closed_hemisphere(&upper));
    // equator plus one pole: boundary case, inside a closed hemisphere
    let eq = [
        v3(1.0, 0.0, 0.0),
        v3(-0.5, 0.8, 0.0),
        v3(-0.5, -0.8, 0.0),
        v3(0.0, 0.0, 1.0),
    ];
    assert!(in_closed_hemisphere(&eq));
    let octa = [
        v3(1.0, 0.0, 0.0),
        v3(-1.0, 0.0, 0.0),
        v3(0.0, 1.0, 0.0),
        v3(0.0, -1.0, 0.0),
        v3(0.0, 0.0, 1.0),
        v3(0.0, 0.0, -1.0),
    ];
    assert!(!in_closed_hemisphere(&octa));
    // random sets: agree with a dense search over directions u
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut checked = [0usize; 2];
    for _ in 0..300 {
        let m = rng.random_range(4..9);
        let dirs: Vec<Vector<3>> = (0..m)
            .map(|_| {
                v3(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
            })
            .collect();
        let exact = in_closed_hemisphere(&dirs);
        // margin of the best u from a fine grid: positive => clearly inside
        let mut best = f64::NEG_INFINITY;
        for a in 0..120 {
            for b in 0..60 {
                let (th, ph) = (
                    std::f64::consts::PI * (b as f64 + 0.5) / 60.0,
                    std::f64::consts::TAU * a as f64 / 120.0,
                );
                let u = Vector::<3>::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
                let margin = dirs.iter().map(|n| n.dot(&u)).fold(f64::INFINITY, f64::min);
                best = best.max(margin);
            }
        }
        if best > 0.03 {
            assert!(exact, "grid found a hemisphere the exact test missed");
            checked[0] += 1;
        } else if best < -0.03 {
            assert!(!exact, "exact test found a hemisphere the grid rules out");
            checked[1] += 1;
        }
    }
    assert!(checked[0] > 20 && checked[1] > 20, "{checked:?}");
}

/// Crystals where one particle keeps d + 1 contacts, all on one side.
#[test]
fn one_sided_particle_passes_the_count_but_fails_the_hemisphere() {
    // 2d triangular crystal, 12 × 12, spacing 1, D = 1.02
    let (nx, ny) = (12usize, 12usize);
    let h = 0.75f64.sqrt();
    let cell = Cell::<2>::new(
        Vector::<2>::zeros(),
        Vector::<2>::new(nx as f64, ny as f64 * h),
        &[0.0],
    )
    .unwrap();
    let mut pos = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            pos.push(Vector::<2>::new(
                i as f64 + 0.5 * (j % 2) as f64,
                j as f64 * h,
            ));
        }
    }
    let centre = 6 * nx + 6;
    // delete the three lower neighbours of the centre: it keeps 3 contacts above y = 0
    let c = pos[centre];
    let keep: Vec<bool> = pos
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let d = cell.minimum_image(&(r - c));
            !(k != centre && d.norm() < 1.01 && d[1] < -0.1)
        })
        .collect();
    let n0 = pos.len();
    let p = Packing::new(cell, pos, vec![1.02; n0]).subset(&keep);
    let centre = keep[..centre].iter().filter(|&&k| k).count();
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    assert_eq!(net.degree(centre), 4, "two in-row neighbours and two above");
    let r = Rattlers::compute(&net, 3);
    assert_eq!(r.count(), 0);
    let hemi = Hemisphere::compute(&p, &net, &r);
    // the disk below the hole lost both upper neighbours: it is one-sided too
    let mirror = p
        .positions
        .iter()
        .position(|r| {
            (p.cell.minimum_image(&(r - c)) - Vector::<2>::new(0.0, -2.0 * h)).norm() < 1e-9
        })
        .unwrap();
    let failing: Vec<usize> = (0..p.len()).filter(|&i| hemi.fails[i]).collect();
    assert_eq!(failing, {
        let mut v = vec![centre, mirror];
        v.sort();
        v
    });
    assert_eq!(hemi.failing, 2);

    // 3d fcc crystal: the centre keeps its four upper neighbours (z > 0) only
    let m = 5usize;
    let a = 2f64.sqrt(); // cubic lattice constant for nearest distance 1
    let cell = Cell::<3>::cube(m as f64 * a).unwrap();
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut pos = Vec::new();
    for x in 0..m {
        for y in 0..m {
            for z in 0..m {
                for b in basis {
                    pos.push(
                        Vector::<3>::new(x as f64 + b[0], y as f64 + b[1], z as f64 + b[2]) * a,
                    );
                }
            }
        }
    }
    let centre = 4 * (2 * m * m + 2 * m + 2);
    let c = pos[centre];
    let keep: Vec<bool> = pos
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let d = cell.minimum_image(&(r - c));
            !(k != centre && d.norm() < 1.01 && d[2] < 0.1)
        })
        .collect();
    let n0 = pos.len();
    let p = Packing::new(cell, pos, vec![1.02; n0]).subset(&keep);
    let centre = keep[..centre].iter().filter(|&&k| k).count();
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    assert_eq!(net.degree(centre), 4);
    let r = Rattlers::compute(&net, 4);
    assert!(!r.is_rattler(centre));
    let hemi = Hemisphere::compute(&p, &net, &r);
    // the sphere one lattice constant below lost its four upper neighbours: one-sided too
    let mirror = p
        .positions
        .iter()
        .position(|r| {
            (p.cell.minimum_image(&(r - c)) - Vector::<3>::new(0.0, 0.0, -a)).norm() < 1e-9
        })
        .unwrap();
    let failing: Vec<usize> = (0..p.len()).filter(|&i| hemi.fails[i]).collect();
    assert_eq!(failing, {
        let mut v = vec![centre, mirror];
        v.sort();
        v
    });
}

#[test]
fn statistics_of_a_known_network() {
    let p = random_packing::<2>(6, 800, &[2.0]);
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    let r = Rattlers::compute(&net, 3);
    let s = PackingStats::compute(&p, &net, &r, 4, &DEFAULT_TOLERANCE_SCAN).unwrap();
    assert_eq!(s.n, 800);
    assert_eq!(s.rattlers + s.non_rattlers, 800);
    assert!((s.rho - p.rho()).abs() < 1e-12);
    assert!(s.rho_nr <= s.rho);
    assert!((s.z - 2.0 * net.contact_count() as f64 / 800.0).abs() < 1e-12);
    assert_eq!(s.size_bins.iter().map(|b| b.particles).sum::<usize>(), 800);
    assert_eq!(
        s.size_bins.iter().map(|b| b.rattlers).sum::<usize>(),
        s.rattlers
    );
    // a larger tolerance can only remove contacts and add rattlers
    for w in s.tolerance_scan.windows(2) {
        assert!(w[1].contacts <= w[0].contacts && w[1].rattlers >= w[0].rattlers);
    }
    assert_eq!(s.tolerance_scan[0].rattlers, s.rattlers);
    let text = s.to_text();
    assert!(text.contains("φ_R") && text.contains("isostatic"));
}

#[test]
fn contacts_from_a_verlet_list_equal_a_fresh_search() {
    let p = random_packing::<3>(8, 600, &[1.0, -2.0, 0.5]);
    let nl = NeighborList::build(
        &p.cell,
        &p.positions,
        &p.diameters,
        NeighborSettings::default(),
    )
    .unwrap();
    let a = ContactNetwork::compute(&p, 0.0).unwrap();
    let b = ContactNetwork::from_neighbor_list(&p, &nl, 0.0).unwrap();
    let sorted = |n: &ContactNetwork| {
        let mut v = n.pairs().to_vec();
        v.sort();
        v
    };
    assert_eq!(sorted(&a), sorted(&b));
    // a list without skin cannot serve a negative tolerance; a stale list is refused
    let tight = NeighborList::build(
        &p.cell,
        &p.positions,
        &p.diameters,
        NeighborSettings {
            skin: 0.0,
            collection_ratio: 2.0,
        },
    )
    .unwrap();
    assert!(ContactNetwork::from_neighbor_list(&p, &tight, -0.1).is_err());
    let mut moved = p.clone();
    moved.positions[0][0] += 1.0;
    let e = ContactNetwork::from_neighbor_list(&moved, &nl, 0.0).unwrap_err();
    assert!(e.to_string().contains("rebuild"), "{e}");
}

#[test]
fn bad_input_is_refused() {
    let mut p = random_packing::<2>(7, 10, &[0.0]);
    assert!(ContactNetwork::compute(&p, f64::NAN).is_err());
    p.diameters[3] = -1.0;
    let e = ContactNetwork::compute(&p, 0.0).unwrap_err().to_string();
    assert!(e.contains("id 4"), "{e}");
    let mut p = random_packing::<2>(7, 10, &[0.0]);
    p.positions[2][0] = f64::NAN;
    assert!(ContactNetwork::compute(&p, 0.0).is_err());
    // an empty packing has no contacts and no rattlers
    let e = Packing::<3>::new(Cell::cube(5.0).unwrap(), vec![], vec![]);
    assert!(rattler_flags(&e, None).unwrap().is_empty());
}

#[test]
fn rattler_columns_are_found_by_name_and_refuse_non_finite_flags() {
    let extra = vec![
        ("c_nc".to_string(), vec![4.0, 0.0, 6.0]),
        ("c_Rattlers".to_string(), vec![0.0, 1.0, 0.0]),
    ];
    let (name, flags) = rattler_column(&extra).unwrap().unwrap();
    assert_eq!(name, "c_Rattlers");
    assert_eq!(flags, vec![false, true, false]);
    assert!(rattler_column(&extra[..1]).unwrap().is_none());
    let bad = vec![("c_ratt".to_string(), vec![0.0, f64::NAN])];
    let e = rattler_column(&bad).unwrap_err().to_string();
    assert!(e.contains("c_ratt") && e.contains("atom 2"), "{e}");
}
