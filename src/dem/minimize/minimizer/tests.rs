//! Tests of the minimiser: gradients, cell moves, the halt and its refusals.

use super::*;
use rand::{Rng, SeedableRng};

/// A dense packing (a jittered lattice with overlaps everywhere) in a sheared cell.
fn dense<const D: usize>(per_side: usize, seed: u64) -> Packing<D> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let a = 1.25;
    let l = a * per_side as f64;
    let lo = Vector::<D>::from_fn(|k, _| -0.3 * k as f64);
    let tilts: Vec<f64> = if D == 3 {
        vec![0.4, -0.3, 0.2]
    } else {
        vec![0.5]
    };
    let cell = Cell::new(lo, Vector::<D>::repeat(l), &tilts).unwrap();
    let n = per_side.pow(D as u32);
    let pos = (0..n)
        .map(|i| {
            let s = Vector::<D>::from_fn(|k, _| {
                let c = (i / per_side.pow(k as u32)) % per_side;
                (c as f64 + 0.5 + 0.15 * (rng.random::<f64>() - 0.5)) / per_side as f64
            });
            cell.to_cartesian(&s)
        })
        .collect();
    let diam = (0..n).map(|_| 1.2 + 0.4 * rng.random::<f64>()).collect();
    Packing::new(cell, pos, diam)
}

fn params() -> MinimizeParams {
    let mut p = MinimizeParams::new(1e-2);
    p.overlap_fraction = 1.0;
    p
}

/// The gradient is the derivative of the enthalpy, for particle and cell variables alike.
fn gradient_matches_finite_differences<const D: usize>() {
    let pk = dense::<D>(if D == 3 { 5 } else { 7 }, 3);
    let mut m = Minimizer::<D>::new(&pk, &params(), 1).unwrap();
    // move off the reference so that A ≠ I
    let mut z = m.st.z.clone();
    let nv = z.len();
    for k in 0..Minimizer::<D>::ncell() {
        z[nv - 1 - k] = 0.003 * (k as f64 + 1.0) * if k % 2 == 0 { 1.0 } else { -1.0 };
    }
    m.evaluate(&z, true).unwrap();
    let g = m.g.clone();
    let h = 1e-6;
    let picks: Vec<usize> = (0..D)
        .chain([5 * D + 1, 17 * D])
        .chain(nv - Minimizer::<D>::ncell()..nv)
        .collect();
    for &k in &picks {
        let mut zp = z.clone();
        zp[k] += h;
        m.evaluate(&zp, true).unwrap();
        let hp = m.eval.enthalpy;
        let mut zm = z.clone();
        zm[k] -= h;
        m.evaluate(&zm, true).unwrap();
        let hm = m.eval.enthalpy;
        let fd = (hp - hm) / (2.0 * h);
        assert!(
            (fd - g[k]).abs() <= 1e-6 * (1.0 + g[k].abs()),
            "variable {k}: finite difference {fd} against gradient {}",
            g[k]
        );
    }
}

#[test]
fn gradient_is_exact_2d() {
    gradient_matches_finite_differences::<2>();
}

#[test]
fn gradient_is_exact_3d() {
    gradient_matches_finite_differences::<3>();
}

/// A minimiser at a held cell on the jittered lattice of [`dense`] with diameters drawn from
/// `[lo, lo + span)` instead: loose enough that overlapping pairs push apart and lose contacts.
fn loose_held_cell<const D: usize>(lo: f64, span: f64, free: FreeParticles) -> Minimizer<D> {
    let mut pk = dense::<D>(if D == 3 { 5 } else { 8 }, 11);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for d in pk.diameters.iter_mut() {
        *d = lo + span * rng.random::<f64>();
    }
    let mut p = params();
    p.cell_free = false;
    p.free_particles = free;
    Minimizer::<D>::new(&pk, &p, 1).unwrap()
}

/// Iterations at a held cell from a loose jittered lattice (diameters 0.8–1.4 at spacing 1.25,
/// so that overlapping pairs push apart and lose their contacts), counting how often a particle
/// with no contact before an iteration moved during it.
fn moves_of_free_particles<const D: usize>(free: FreeParticles) -> (usize, usize) {
    let mut m = loose_held_cell::<D>(0.8, 0.6, free);
    let n = m.len();
    let (mut free_seen, mut moved) = (0, 0);
    for _ in 0..60 {
        let idle: Vec<usize> = (0..n)
            .filter(|&i| m.g[i * D..(i + 1) * D].iter().all(|&g| g == 0.0))
            .collect();
        let before = m.st.z.clone();
        if !m.iterate().unwrap() {
            break;
        }
        free_seen += idle.len();
        moved += idle
            .iter()
            .filter(|&&i| before[i * D..(i + 1) * D] != m.st.z[i * D..(i + 1) * D])
            .count();
    }
    (free_seen, moved)
}

/// A particle that touches nothing stays where it is under [`FreeParticles::Hold`], while the
/// L-BFGS history moves such particles under [`FreeParticles::Move`] (the test's own check that
/// it can fail).
fn free_particles_are_held<const D: usize>() {
    for mode in [FreeParticles::Hold, FreeParticles::Release] {
        let (seen, moved) = moves_of_free_particles::<D>(mode);
        assert!(
            seen > 50,
            "only {seen} free particle-iterations: the scene does not test it"
        );
        assert_eq!(
            moved, 0,
            "{mode:?}: {moved} of {seen} free particle-iterations moved"
        );
    }
    let (seen, moved) = moves_of_free_particles::<D>(FreeParticles::Move);
    assert!(moved > seen / 10, "history moved {moved} of {seen}");
}

#[test]
fn free_particles_are_held_2d() {
    free_particles_are_held::<2>();
}

#[test]
fn free_particles_are_held_3d() {
    free_particles_are_held::<3>();
}

/// Under [`FreeParticles::Release`] a particle with 1 to d contacts steps off them: its
/// direction is twice its force over k_n (a lone contact of overlap δ opens to a gap of δ
/// against a neighbor that stays), every other particle with contacts keeps the L-BFGS
/// direction.
fn released_particles_step_off_their_contacts<const D: usize>() {
    let mut m = loose_held_cell::<D>(0.9, 0.8, FreeParticles::Release);
    for _ in 0..2 {
        assert!(m.iterate().unwrap());
    }
    let z = m.contact_counts();
    let mut plain = Vec::new();
    m.st.lbfgs
        .direction(&m.g, &Diagonal(&m.st.precond), &mut plain);
    let mut d = plain.clone();
    m.treat_free_particles(&mut d, Some(&z));
    let (mut released, mut kept) = (0, 0);
    for (i, &zi) in z.iter().enumerate() {
        let (di, gi, pi) = (
            &d[i * D..(i + 1) * D],
            &m.g[i * D..(i + 1) * D],
            &plain[i * D..(i + 1) * D],
        );
        if zi == 0 {
            assert!(
                di.iter().all(|&x| x == 0.0),
                "particle {i} without contacts moves"
            );
        } else if zi as usize <= D {
            released += 1;
            for c in 0..D {
                assert_eq!(
                    di[c],
                    -RELEASE_STEP * gi[c] / m.law.kn,
                    "particle {i}, z = {zi}"
                );
            }
        } else {
            kept += 1;
            assert_eq!(di, pi, "particle {i}, z = {zi}");
        }
    }
    assert!(
        released > 5 && kept > 5,
        "{released} released, {kept} kept: the scene does not test it"
    );
}

#[test]
fn released_particles_step_off_their_contacts_2d() {
    released_particles_step_off_their_contacts::<2>();
}

#[test]
fn released_particles_step_off_their_contacts_3d() {
    released_particles_step_off_their_contacts::<3>();
}
