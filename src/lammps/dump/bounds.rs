//! The box of a dump frame, in each way LAMMPS writes it, turned into the restricted cell.
//!
//! * Orthogonal (`ITEM: BOX BOUNDS pp pp pp`, or pre-2009 `ITEM: BOX BOUNDS` with no flags):
//!   three lines `lo hi`.
//! * Restricted triclinic (`ITEM: BOX BOUNDS xy xz yz pp pp pp`): three lines `lo_b hi_b tilt`
//!   whose bounds are the *bounding box* of the tilted cell, not the cell's own `lo hi`:
//!   `xlo = xlo_b − min(0, xy, xz, xy+xz)`, `xhi = xhi_b − max(0, xy, xz, xy+xz)`,
//!   `ylo = ylo_b − min(0, yz)`, `yhi = yhi_b − max(0, yz)`. Taking the bounding box for the
//!   cell (as some readers do) inflates the volume and shears every image.
//! * General triclinic (`ITEM: BOX BOUNDS abc origin pp pp pp`, LAMMPS ≥ 2024 with
//!   `dump_modify triclinic/general yes`): three lines `ax ay az ox` … the edge vectors
//!   `a, b, c` and the origin, rotated onto the restricted cell as
//!   [`crate::lammps::general`] describes.
//!
//! The restricted box converts to and from [`Cell`] through [`LammpsBounds`], as a data
//! file's box does.

use nalgebra::Matrix3;
use serde::Serialize;

use crate::cell::{Cell, LammpsBounds};
use crate::error::{Error, Result};
pub use crate::lammps::general::GeneralBox;

/// How the box header was written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BoxStyle {
    /// `lo hi` on each line.
    Orthogonal,
    /// Restricted triclinic: bounding box and tilts `xy xz yz`.
    Triclinic,
    /// General triclinic: edge vectors `a b c` and origin (LAMMPS ≥ 2024).
    General,
}

/// The box of one frame: the restricted LAMMPS cell plus how the file described it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DumpBox {
    pub style: BoxStyle,
    /// Boundary flags as written (`pp`, `fs`, `mm` …); empty for pre-2009 dumps.
    pub boundary: Vec<String>,
    /// Origin of the cell (`xlo ylo zlo`), not of the bounding box.
    pub lo: [f64; 3],
    /// `lo + (lx, ly, lz)`.
    pub hi: [f64; 3],
    /// `xy xz yz`.
    pub tilt: [f64; 3],
    /// The general-triclinic description, when the file used one.
    pub general: Option<GeneralBox>,
}

impl DumpBox {
    /// An orthogonal box.
    pub fn orthogonal(lo: [f64; 3], hi: [f64; 3], boundary: Vec<String>) -> Result<Self> {
        let b = DumpBox {
            style: BoxStyle::Orthogonal,
            boundary,
            lo,
            hi,
            tilt: [0.0; 3],
            general: None,
        };
        b.check()?;
        Ok(b)
    }

    /// A restricted triclinic box from the bounding-box lines `lo_b hi_b tilt` of a dump.
    pub fn from_bounding(
        lo_b: [f64; 3],
        hi_b: [f64; 3],
        tilt: [f64; 3],
        boundary: Vec<String>,
    ) -> Result<Self> {
        let [xy, xz, yz] = tilt;
        let lo = [
            lo_b[0] - 0f64.min(xy).min(xz).min(xy + xz),
            lo_b[1] - 0f64.min(yz),
            lo_b[2],
        ];
        let hi = [
            hi_b[0] - 0f64.max(xy).max(xz).max(xy + xz),
            hi_b[1] - 0f64.max(yz),
            hi_b[2],
        ];
        if hi_b[0] > lo_b[0] && hi[0] <= lo[0] {
            return Err(Error::Geometry(format!(
                "tilt larger than the box allows: xy = {xy}, xz = {xz} span {} in x but the \
                 bounding box [{}, {}] is only {} wide (expected xhi_b − xlo_b > the tilt span)",
                0f64.max(xy).max(xz).max(xy + xz) - 0f64.min(xy).min(xz).min(xy + xz),
                lo_b[0],
                hi_b[0],
                hi_b[0] - lo_b[0]
            )));
        }
        if hi_b[1] > lo_b[1] && hi[1] <= lo[1] {
            return Err(Error::Geometry(format!(
                "tilt larger than the box allows: yz = {yz} but the y bounding box [{}, {}] is \
                 only {} wide (expected yhi_b − ylo_b > |yz|)",
                lo_b[1],
                hi_b[1],
                hi_b[1] - lo_b[1]
            )));
        }
        let b = DumpBox {
            style: BoxStyle::Triclinic,
            boundary,
            lo,
            hi,
            tilt,
            general: None,
        };
        b.check()?;
        Ok(b)
    }

    /// A general triclinic box from edge vectors and origin, rotated onto LAMMPS's restricted
    /// cell (see the module docs).
    pub fn from_general(
        a: [f64; 3],
        b: [f64; 3],
        c: [f64; 3],
        origin: [f64; 3],
        boundary: Vec<String>,
    ) -> Result<Self> {
        let (g, bounds) = GeneralBox::new(a, b, c, origin)?;
        let bx = DumpBox {
            style: BoxStyle::General,
            boundary,
            lo: bounds.lo,
            hi: bounds.hi,
            tilt: bounds.tilt,
            general: Some(g),
        };
        bx.check()?;
        Ok(bx)
    }

    fn check(&self) -> Result<()> {
        let vals = self.lo.iter().chain(&self.hi).chain(&self.tilt);
        if let Some(v) = vals.clone().find(|v| !v.is_finite()) {
            return Err(Error::Geometry(format!(
                "box bound or tilt {v} is not a finite number"
            )));
        }
        for (a, name) in ["x", "y", "z"].iter().enumerate() {
            // a zero z extent marks a 2d frame; anything else must be a real interval
            let ok = if a == 2 {
                self.hi[a] >= self.lo[a]
            } else {
                self.hi[a] > self.lo[a]
            };
            if !ok {
                return Err(Error::Geometry(format!(
                    "{name}hi = {} is not above {name}lo = {}: not a box",
                    self.hi[a], self.lo[a]
                )));
            }
        }
        Ok(())
    }

    /// Cell lengths `lx ly lz`.
    pub fn lengths(&self) -> [f64; 3] {
        [
            self.hi[0] - self.lo[0],
            self.hi[1] - self.lo[1],
            self.hi[2] - self.lo[2],
        ]
    }

    /// The 3×3 cell matrix `H` (columns `a`, `b`, `c` of the restricted cell).
    pub fn h(&self) -> Matrix3<f64> {
        let [lx, ly, lz] = self.lengths();
        let [xy, xz, yz] = self.tilt;
        Matrix3::new(lx, xy, xz, 0.0, ly, yz, 0.0, 0.0, lz)
    }

    /// Bounding box `lo_b hi_b` as a restricted-triclinic dump writes it.
    pub fn bounding(&self) -> ([f64; 3], [f64; 3]) {
        let [xy, xz, yz] = self.tilt;
        (
            [
                self.lo[0] + 0f64.min(xy).min(xz).min(xy + xz),
                self.lo[1] + 0f64.min(yz),
                self.lo[2],
            ],
            [
                self.hi[0] + 0f64.max(xy).max(xz).max(xy + xz),
                self.hi[1] + 0f64.max(yz),
                self.hi[2],
            ],
        )
    }

    /// Scaled (reduced) coordinates → Cartesian, with tilt: `x = lo + H s`.
    #[inline]
    pub fn scaled_to_cartesian(&self, s: [f64; 3]) -> [f64; 3] {
        let [lx, ly, lz] = self.lengths();
        let [xy, xz, yz] = self.tilt;
        [
            self.lo[0] + s[0] * lx + s[1] * xy + s[2] * xz,
            self.lo[1] + s[1] * ly + s[2] * yz,
            self.lo[2] + s[2] * lz,
        ]
    }

    /// `H · n`: the displacement of image `n`.
    #[inline]
    pub fn image_shift(&self, n: [i64; 3]) -> [f64; 3] {
        let [lx, ly, lz] = self.lengths();
        let [xy, xz, yz] = self.tilt;
        let n = [n[0] as f64, n[1] as f64, n[2] as f64];
        [
            n[0] * lx + n[1] * xy + n[2] * xz,
            n[1] * ly + n[2] * yz,
            n[2] * lz,
        ]
    }

    /// The restricted box as LAMMPS bounds.
    pub fn bounds(&self) -> LammpsBounds {
        LammpsBounds {
            lo: self.lo,
            hi: self.hi,
            tilt: self.tilt,
        }
    }

    /// The cell as a `Cell<D>` (2d takes `x, y` and the tilt `xy`; its z tilts must be zero).
    pub fn cell<const D: usize>(&self) -> Result<Cell<D>> {
        Cell::from_lammps(&self.bounds())
    }

    /// A box for `cell` (2d: z from −0.5 to 0.5, as LAMMPS writes 2d boxes).
    pub fn from_cell<const D: usize>(cell: &Cell<D>) -> DumpBox {
        let b = cell.to_lammps();
        DumpBox {
            style: if b.tilt == [0.0; 3] {
                BoxStyle::Orthogonal
            } else {
                BoxStyle::Triclinic
            },
            boundary: vec!["pp".into(), "pp".into(), "pp".into()],
            lo: b.lo,
            hi: b.hi,
            tilt: b.tilt,
            general: None,
        }
    }

    /// Maps a general-frame point onto the restricted cell (identity for other styles).
    #[inline]
    pub fn rotate_point(&self, r: [f64; 3]) -> [f64; 3] {
        match &self.general {
            None => r,
            Some(g) => g.rotate_point(r),
        }
    }

    /// Maps a general-frame vector (velocity, force …) onto the restricted cell.
    #[inline]
    pub fn rotate_vector(&self, v: [f64; 3]) -> [f64; 3] {
        match &self.general {
            None => v,
            Some(g) => g.rotate_vector(v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounding_box_round_trips() {
        for tilt in [[0.3, -0.2, 0.1], [-1.0, 0.5, -0.7], [2.5, 2.5, 3.0]] {
            let b = DumpBox {
                style: BoxStyle::Triclinic,
                boundary: vec![],
                lo: [-1.0, 2.0, 0.5],
                hi: [3.0, 5.0, 4.0],
                tilt,
                general: None,
            };
            let (lo_b, hi_b) = b.bounding();
            let c = DumpBox::from_bounding(lo_b, hi_b, tilt, vec![]).unwrap();
            for a in 0..3 {
                assert!((c.lo[a] - b.lo[a]).abs() < 1e-14);
                assert!((c.hi[a] - b.hi[a]).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn tilt_beyond_the_bounding_box_is_refused() {
        let e = DumpBox::from_bounding([0.0; 3], [1.0, 1.0, 1.0], [1.5, 0.0, 0.0], vec![])
            .unwrap_err()
            .to_string();
        assert!(e.contains("tilt larger than the box allows"), "{e}");
        let e = DumpBox::from_bounding([0.0; 3], [3.0, 1.0, 1.0], [0.0, 0.0, -1.0], vec![])
            .unwrap_err()
            .to_string();
        assert!(e.contains("yz"), "{e}");
    }

    #[test]
    fn general_box_rotates_onto_the_restricted_cell() {
        let (a, b, c) = ([2.0, 0.4, 0.2], [0.6, 2.3, 0.4], [0.2, 0.5, 1.9]);
        let o = [1.0, -2.0, 0.5];
        let g = DumpBox::from_general(a, b, c, o, vec![]).unwrap();
        let h = g.h();
        for (k, v) in [a, b, c].iter().enumerate() {
            let r = g.rotate_vector(*v);
            for i in 0..3 {
                assert!((r[i] - h[(i, k)]).abs() < 1e-14, "{k} {i}");
            }
        }
        // the volume is the triple product
        let v3 = nalgebra::Vector3::<f64>::from;
        let vol = v3(a).dot(&v3(b).cross(&v3(c)));
        assert!((h.determinant() - vol).abs() < 1e-12);
        // left-handed is refused
        assert!(DumpBox::from_general(b, a, c, o, vec![]).is_err());
    }
}
