//! Folding: high wavenumbers from bounded grids.
//!
//! For an integer `f`, `e^{−2πi (f n')·s} = e^{−2πi n'·frac(f s)}` exactly, because `f n'·⌊f s⌋`
//! is an integer. So a transform of the folded coordinates `s' = frac(f s)` onto the modes
//! `|n'_a| ≤ k_a` yields `ρ(f n')`: every f-th vector of a box `f` times larger, at the cost of
//! one more spreading pass and the same grid. Levels `f = 1, K, K², …` each cover a sphere
//! `|q| < f · q_cover` (see [`Level::q_cover`]); level 1 holds every vector at low q, and a
//! higher level holds a `1/fᵈ` sample of the lattice at high q, where shells are large and a
//! uniform sample of them averages to the same S(q). A radial bin is taken from the level that
//! covers it entirely with the most vectors (normally the lowest such level), and the level is
//! recorded with the bin.

use crate::cell::Vector;
use crate::error::{Error, Result};

use super::lattice::QLattice;

const TAU: f64 = 2.0 * std::f64::consts::PI;

/// One folding level.
#[derive(Clone, Debug, PartialEq)]
pub struct Level<const D: usize> {
    /// The folding factor `f`: this level computes `ρ(f n')`.
    pub fold: u64,
    /// Half-widths `k_a` of the box of `n'`.
    pub k: [usize; D],
    /// Every vector with `|q| < q_cover` is `f n'` for some `n'` in the box:
    /// `q_cover = f · 2π min_a (k_a + 1) / |L_a|`.
    pub q_cover: f64,
}

/// `frac(f s)` per component, in `[0, 1)`.
pub fn fold_reduced<const D: usize>(s: &Vector<D>, f: u64) -> Vector<D> {
    Vector::<D>::from_fn(|a, _| {
        let v = s[a] * f as f64;
        let fr = v - v.floor();
        if fr >= 1.0 {
            0.0
        } else {
            fr
        }
    })
}

/// Box half-widths whose spheres of coverage are as round as the cell allows: `modes` along
/// the longest cell vector, proportionally fewer along shorter ones; or just enough for
/// `q_max` when that needs fewer.
pub fn level_box<const D: usize>(lat: &QLattice<D>, modes: usize) -> [usize; D] {
    let len = lat.cell_vector_lengths();
    let lmax = len.iter().cloned().fold(0.0, f64::max);
    let need = lat.axis_bound(lat.q_max());
    std::array::from_fn(|a| {
        let prop = (modes as f64 * len[a] / lmax * (1.0 + 1e-12)).floor() as usize;
        prop.min(need[a].max(0) as usize)
    })
}

/// Coverage radius of a box at level 1: `2π min_a (k_a + 1) / |L_a|`.
pub fn q_cover<const D: usize>(lat: &QLattice<D>, k: &[usize; D]) -> f64 {
    let len = lat.cell_vector_lengths();
    (0..D)
        .map(|a| TAU * (k[a] + 1) as f64 / len[a])
        .fold(f64::INFINITY, f64::min)
}

/// The levels `f = 1, K, K², …` needed to reach `q_max` with boxes of `modes` (see
/// [`level_box`]).
pub fn plan_levels<const D: usize>(
    lat: &QLattice<D>,
    modes: usize,
    factor: u64,
) -> Result<Vec<Level<D>>> {
    if modes == 0 {
        return Err(Error::Param(
            "--modes 0: each level needs at least one mode".into(),
        ));
    }
    if factor < 2 {
        return Err(Error::Param(format!(
            "--fold {factor}: the folding factor must be an integer ≥ 2 (4 is a good default)"
        )));
    }
    let k = level_box(lat, modes);
    let cover1 = q_cover(lat, &k);
    let mut levels = Vec::new();
    let mut f = 1u64;
    loop {
        levels.push(Level {
            fold: f,
            k,
            q_cover: f as f64 * cover1,
        });
        if f as f64 * cover1 > lat.q_max() {
            break;
        }
        f = f
            .checked_mul(factor)
            .filter(|_| levels.len() < 40)
            .ok_or_else(|| {
                Error::Param(format!(
                "--qmax {} needs more than 40 folding levels with --modes {modes}; raise --modes",
                lat.q_max()
            ))
            })?;
    }
    Ok(levels)
}

#[cfg(test)]
mod tests {
    use super::super::direct;
    use super::*;
    use crate::cell::Cell;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};

    #[test]
    fn folded_coordinates_give_the_multiplied_vector_exactly() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let s: Vec<Vector3<f64>> = (0..300)
            .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        for f in [2u64, 4, 16, 64] {
            let folded: Vec<_> = s.iter().map(|p| fold_reduced(p, f)).collect();
            assert!(folded
                .iter()
                .all(|p| p.iter().all(|v| (0.0..1.0).contains(v))));
            let n1 = [[1i64, -2, 3], [0, 0, 5], [7, 1, -1]];
            let nf: Vec<[i64; 3]> = n1.iter().map(|n| n.map(|v| v * f as i64)).collect();
            let a = direct::rho(&folded, None, &n1, None);
            let b = direct::rho(&s, None, &nf, None);
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).norm() < 1e-9, "f = {f}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn levels_cover_qmax_and_their_spheres_lie_in_their_boxes() {
        let cell = Cell::<3>::new(
            Vector3::zeros(),
            Vector3::new(30.0, 20.0, 25.0),
            &[9.0, -4.0, 6.0],
        )
        .unwrap();
        let lat = QLattice::new(&cell, 0.0, 10.0).unwrap();
        let levels = plan_levels(&lat, 8, 4).unwrap();
        assert!(levels.len() >= 3);
        assert!(levels.last().unwrap().q_cover > 10.0);
        assert!(levels[levels.len() - 2].q_cover <= 10.0);
        // every vector with |q| < q_cover of level 1 is inside the box
        let l1 = &levels[0];
        let inner = QLattice::new(&cell, 0.0, l1.q_cover * (1.0 - 1e-9)).unwrap();
        inner.for_each(|n, _| {
            assert!(
                (0..3).all(|a| n[a].unsigned_abs() as usize <= l1.k[a]),
                "{n:?}"
            );
        });
        // and the cover is tight: some vector just beyond it is outside the box
        let outer = QLattice::new(&cell, l1.q_cover, l1.q_cover * 1.05).unwrap();
        let mut outside = false;
        outer.for_each(|n, _| {
            outside |= (0..3).any(|a| n[a].unsigned_abs() as usize > l1.k[a]);
        });
        assert!(outside);
        assert!(plan_levels(&lat, 8, 1).is_err());
        assert!(plan_levels(&lat, 0, 4).is_err());
    }

    #[test]
    fn a_small_qmax_needs_one_level_with_a_smaller_box() {
        let cell = Cell::<3>::cube(20.0).unwrap();
        let lat = QLattice::new(&cell, 0.0, 2.0).unwrap();
        let levels = plan_levels(&lat, 64, 4).unwrap();
        assert_eq!(levels.len(), 1);
        assert_eq!(levels[0].k, [6, 6, 6]);
        assert!(levels[0].q_cover > 2.0);
    }
}
