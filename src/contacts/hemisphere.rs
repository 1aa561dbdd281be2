//! The hemisphere diagnostic: non-rattlers whose contact normals fit one closed hemisphere
//! cannot balance repulsive forces.

use rayon::prelude::*;
use serde::Serialize;

use super::{ContactNetwork, Rattlers};
use crate::cell::Vector;
use crate::packing::Packing;

/// Hemisphere diagnostic of the non-rattlers.
#[derive(Clone, Debug, Serialize)]
pub struct Hemisphere {
    /// Non-rattlers checked.
    pub checked: usize,
    /// Non-rattlers whose contacts with other non-rattlers all lie in one closed hemisphere
    /// (they pass the count but cannot balance repulsive forces).
    pub failing: usize,
    /// Per-particle: true where the particle passes the count and fails the hemisphere test.
    #[serde(skip)]
    pub fails: Vec<bool>,
}

/// Angular slack under which contact normals on a hemisphere's boundary count as inside it.
const HEMISPHERE_EPS: f64 = 1e-12;

impl Hemisphere {
    /// Tests every non-rattler's contact normals towards other non-rattlers.
    pub fn compute<const D: usize>(
        packing: &Packing<D>,
        network: &ContactNetwork,
        rattlers: &Rattlers,
    ) -> Self {
        let n = packing.len();
        let cell = &packing.cell;
        let fails: Vec<bool> = (0..n)
            .into_par_iter()
            .map_init(Vec::new, |dirs: &mut Vec<Vector<D>>, i| {
                if rattlers.is_rattler(i) {
                    return false;
                }
                dirs.clear();
                for &j in network.neighbors(i) {
                    let j = j as usize;
                    if rattlers.is_rattler(j) {
                        continue;
                    }
                    let dr = cell.minimum_image(&(packing.positions[j] - packing.positions[i]));
                    let norm = dr.norm();
                    if norm > 0.0 {
                        dirs.push(dr / norm);
                    }
                }
                in_closed_hemisphere(dirs)
            })
            .collect();
        Hemisphere {
            checked: rattlers.backbone_count(),
            failing: fails.iter().filter(|&&f| f).count(),
            fails,
        }
    }
}

/// True when all unit vectors `dirs` lie in one closed hemisphere (a closed half-plane in 2d):
/// some `u ≠ 0` has `u · n ≥ 0` for every `n`. Fewer than `d + 1` directions always do.
pub fn in_closed_hemisphere<const D: usize>(dirs: &[Vector<D>]) -> bool {
    if dirs.len() <= D {
        return true;
    }
    match D {
        2 => {
            let mut angles: Vec<f64> = dirs.iter().map(|v| v[1].atan2(v[0])).collect();
            in_closed_half_plane(&mut angles)
        }
        3 => {
            let mut angles = Vec::with_capacity(dirs.len());
            for a in dirs {
                let na = [a[0], a[1], a[2]];
                let (e1, e2) = orthonormal_pair(na);
                angles.clear();
                for b in dirs {
                    let pb = [b[0], b[1], b[2]];
                    let (x, y) = (dot(pb, e1), dot(pb, e2));
                    // normals parallel to nₐ satisfy u·n = 0 for every u ⊥ nₐ
                    if x * x + y * y > 1e-24 {
                        angles.push(y.atan2(x));
                    }
                }
                if in_closed_half_plane(&mut angles) {
                    return true;
                }
            }
            false
        }
        _ => panic!("dimension {D} not supported"),
    }
}

/// True when directions at `angles` fit in a closed half-plane: the largest angular gap
/// between consecutive directions is at least π.
fn in_closed_half_plane(angles: &mut [f64]) -> bool {
    if angles.len() <= 1 {
        return true;
    }
    angles.sort_by(|a, b| a.total_cmp(b));
    let mut gap = 2.0 * std::f64::consts::PI - (angles[angles.len() - 1] - angles[0]);
    for w in angles.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    gap >= std::f64::consts::PI - HEMISPHERE_EPS
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Two unit vectors completing unit `n` to an orthonormal basis.
fn orthonormal_pair(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let t = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let d = dot(t, n);
    let mut e1 = [t[0] - d * n[0], t[1] - d * n[1], t[2] - d * n[2]];
    let l = dot(e1, e1).sqrt();
    e1 = [e1[0] / l, e1[1] / l, e1[2] / l];
    let e2 = [
        n[1] * e1[2] - n[2] * e1[1],
        n[2] * e1[0] - n[0] * e1[2],
        n[0] * e1[1] - n[1] * e1[0],
    ];
    (e1, e2)
}
