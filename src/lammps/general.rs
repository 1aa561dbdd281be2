//! LAMMPS's general triclinic boxes (≥ 2024: `write_data … triclinic/general`, `dump_modify
//! triclinic/general yes`), given as edge vectors `a, b, c` and an origin, and their rotation
//! onto the restricted cell that every other part of powerjam uses.
//!
//! LAMMPS's restricted cell is the rotation `R` that takes `a` to `+x` and puts `b` in the upper
//! xy half-plane: `a' = (|a|, 0, 0)`, `b' = (b·â, |â×b|, 0)`, `c' = (c·â, c·b̂⊥, c·n̂)` with
//! `n̂ = â × b̂⊥`. Points map as `r' = o + R (r − o)` and vectors as `v' = R v`, so the
//! restricted cell keeps the origin. LAMMPS requires `(a, b, c)` right-handed; a left-handed
//! triple is refused here too. Data files and dumps share this one conversion.

use serde::Serialize;

use crate::cell::LammpsBounds;
use crate::error::{Error, Result};

/// General-triclinic edge vectors as written, and the rotation onto the restricted cell.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GeneralBox {
    pub a: [f64; 3],
    pub b: [f64; 3],
    pub c: [f64; 3],
    pub origin: [f64; 3],
    /// Rows of `R`: `r_restricted = origin + R (r_general − origin)`.
    pub rotation: [[f64; 3]; 3],
}

impl GeneralBox {
    /// The box of edge vectors `a, b, c` at `origin`, and the restricted cell it rotates onto
    /// (see the module docs).
    pub fn new(
        a: [f64; 3],
        b: [f64; 3],
        c: [f64; 3],
        origin: [f64; 3],
    ) -> Result<(GeneralBox, LammpsBounds)> {
        let (va, vb, vc) = (
            nalgebra::Vector3::from(a),
            nalgebra::Vector3::from(b),
            nalgebra::Vector3::from(c),
        );
        let la = va.norm();
        if !(la.is_finite() && la > 0.0) {
            return Err(Error::Geometry(format!(
                "general triclinic edge vector a = {a:?} has no length"
            )));
        }
        let ahat = va / la;
        let bx = vb.dot(&ahat);
        let bperp = vb - ahat * bx;
        let by = bperp.norm();
        if !(by.is_finite() && by > 1e-300 && by > 1e-14 * vb.norm()) {
            return Err(Error::Geometry(format!(
                "general triclinic edge vectors a = {a:?} and b = {b:?} are parallel: not a box"
            )));
        }
        let bhat = bperp / by;
        let nhat = ahat.cross(&bhat);
        let (cx, cy, cz) = (vc.dot(&ahat), vc.dot(&bhat), vc.dot(&nhat));
        if !(cz.is_finite() && cz > 0.0) {
            return Err(Error::Geometry(format!(
                "general triclinic edge vectors a = {a:?}, b = {b:?}, c = {c:?} are {}; LAMMPS \
                 requires a right-handed (a, b, c) with positive volume",
                if cz < 0.0 { "left-handed" } else { "coplanar" }
            )));
        }
        let rotation = [
            [ahat.x, ahat.y, ahat.z],
            [bhat.x, bhat.y, bhat.z],
            [nhat.x, nhat.y, nhat.z],
        ];
        let bounds = LammpsBounds {
            lo: origin,
            hi: [origin[0] + la, origin[1] + by, origin[2] + cz],
            tilt: [bx, cx, cy],
        };
        Ok((
            GeneralBox {
                a,
                b,
                c,
                origin,
                rotation,
            },
            bounds,
        ))
    }

    /// Maps a general-frame point onto the restricted cell.
    #[inline]
    pub fn rotate_point(&self, r: [f64; 3]) -> [f64; 3] {
        let o = self.origin;
        let v = self.rotate_vector([r[0] - o[0], r[1] - o[1], r[2] - o[2]]);
        [o[0] + v[0], o[1] + v[1], o[2] + v[2]]
    }

    /// Maps a general-frame vector (velocity, force …) onto the restricted cell.
    #[inline]
    pub fn rotate_vector(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }
}
