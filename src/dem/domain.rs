//! The simulation box as LAMMPS holds it: `boxlo`, `boxhi` and the tilts, with the shape matrix
//! and its inverse computed by LAMMPS's own formulas (`Domain::set_global_box`), and the
//! box ↔ lamda maps (`x2lamda`, `lamda2x`) in LAMMPS's order of operations.
//!
//! Lengths are always `hi − lo`, as LAMMPS's `xprd`; the barostats move `lo` and `hi` about the
//! centre of the box at the start of the run, so reproducing them step for step needs these
//! exact quantities, not a matrix that merely describes the same cell. In 2d only `xy` exists
//! and the z axis is absent (LAMMPS's `zlo zhi = −0.5 0.5` contributes exact zeros).

use serde::{Deserialize, Serialize};

use crate::cell::{Cell, Matrix, Vector};
use crate::error::Result;

/// A LAMMPS box in `D` dimensions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Domain<const D: usize> {
    #[serde(with = "crate::dem::serde_arrays::array")]
    pub lo: [f64; D],
    #[serde(with = "crate::dem::serde_arrays::array")]
    pub hi: [f64; D],
    /// `xy`, `xz`, `yz` (only `xy` is used in 2d; the others stay 0).
    pub tilt: [f64; 3],
}

/// Index of each tilt in [`Domain::tilt`].
pub const XY: usize = 0;
pub const XZ: usize = 1;
pub const YZ: usize = 2;

impl<const D: usize> Domain<D> {
    /// The box of a cell (`hi = lo + lengths`).
    pub fn from_cell(cell: &Cell<D>) -> Self {
        let lo = cell.lo();
        let hi = cell.hi();
        let mut tilt = [0.0; 3];
        if D >= 2 {
            tilt[XY] = cell.tilt(0, 1);
        }
        if D == 3 {
            tilt[XZ] = cell.tilt(0, 2);
            tilt[YZ] = cell.tilt(1, 2);
        }
        Domain {
            lo: std::array::from_fn(|a| lo[a]),
            hi: std::array::from_fn(|a| hi[a]),
            tilt,
        }
    }

    /// The cell this box describes.
    pub fn to_cell(&self) -> Result<Cell<D>> {
        let lo = Vector::<D>::from_fn(|a, _| self.lo[a]);
        let len = Vector::<D>::from_fn(|a, _| self.prd(a));
        let tilts: Vec<f64> = match D {
            2 => vec![self.tilt[XY]],
            _ => vec![self.tilt[XY], self.tilt[XZ], self.tilt[YZ]],
        };
        Cell::new(lo, len, &tilts)
    }

    /// Length along axis `a` (LAMMPS `xprd`, `yprd`, `zprd`).
    #[inline]
    pub fn prd(&self, a: usize) -> f64 {
        self.hi[a] - self.lo[a]
    }

    /// Volume (area in 2d) as `compute pressure` forms it: `xprd·yprd·zprd`.
    pub fn volume(&self) -> f64 {
        let mut v = self.prd(0) * self.prd(1);
        if D == 3 {
            v *= self.prd(2);
        }
        v
    }

    /// The shape matrix `H` (columns are the cell vectors).
    pub fn h(&self) -> Matrix<D> {
        let mut h = Matrix::<D>::zeros();
        for a in 0..D {
            h[(a, a)] = self.prd(a);
        }
        h[(0, 1)] = self.tilt[XY];
        if D == 3 {
            h[(0, 2)] = self.tilt[XZ];
            h[(1, 2)] = self.tilt[YZ];
        }
        h
    }

    /// LAMMPS's `h_inv` as a matrix, by its closed-form expressions.
    pub fn h_inv(&self) -> Matrix<D> {
        let mut m = Matrix::<D>::zeros();
        let (h0, h1) = (self.prd(0), self.prd(1));
        m[(0, 0)] = 1.0 / h0;
        m[(1, 1)] = 1.0 / h1;
        m[(0, 1)] = -self.tilt[XY] / (h0 * h1);
        if D == 3 {
            let h2 = self.prd(2);
            m[(2, 2)] = 1.0 / h2;
            m[(1, 2)] = -self.tilt[YZ] / (h1 * h2);
            m[(0, 2)] = (self.tilt[YZ] * self.tilt[XY] - h1 * self.tilt[XZ]) / (h0 * h1 * h2);
        }
        m
    }

    /// Box → lamda coordinates, `Domain::x2lamda` (`hinv` from [`Domain::h_inv`]).
    #[inline]
    pub fn x2lamda(&self, hinv: &Matrix<D>, x: &Vector<D>) -> Vector<D> {
        let mut d = [0.0; 3];
        for a in 0..D {
            d[a] = x[a] - self.lo[a];
        }
        let mut l = Vector::<D>::zeros();
        if D == 3 {
            l[0] = hinv[(0, 0)] * d[0] + hinv[(0, 1)] * d[1] + hinv[(0, 2)] * d[2];
            l[1] = hinv[(1, 1)] * d[1] + hinv[(1, 2)] * d[2];
            l[2] = hinv[(2, 2)] * d[2];
        } else {
            l[0] = hinv[(0, 0)] * d[0] + hinv[(0, 1)] * d[1];
            l[1] = hinv[(1, 1)] * d[1];
        }
        l
    }

    /// Lamda → box coordinates, `Domain::lamda2x`.
    #[inline]
    pub fn lamda2x(&self, l: &Vector<D>) -> Vector<D> {
        let mut x = Vector::<D>::zeros();
        if D == 3 {
            x[0] = self.prd(0) * l[0] + self.tilt[XY] * l[1] + self.tilt[XZ] * l[2] + self.lo[0];
            x[1] = self.prd(1) * l[1] + self.tilt[YZ] * l[2] + self.lo[1];
            x[2] = self.prd(2) * l[2] + self.lo[2];
        } else {
            x[0] = self.prd(0) * l[0] + self.tilt[XY] * l[1] + self.lo[0];
            x[1] = self.prd(1) * l[1] + self.lo[1];
        }
        x
    }

    /// The lattice shift `H n` of integer image `n`, as LAMMPS shifts ghost atoms
    /// (`pbc·prd + pbc·tilt`, component by component).
    #[inline]
    pub fn shift(&self, n: &[i32; D]) -> Vector<D> {
        let f = |k: usize| n[k] as f64;
        let mut s = Vector::<D>::zeros();
        if D == 3 {
            s[0] = f(0) * self.prd(0) + f(1) * self.tilt[XY] + f(2) * self.tilt[XZ];
            s[1] = f(1) * self.prd(1) + f(2) * self.tilt[YZ];
            s[2] = f(2) * self.prd(2);
        } else {
            s[0] = f(0) * self.prd(0) + f(1) * self.tilt[XY];
            s[1] = f(1) * self.prd(1);
        }
        s
    }

    /// Centre of the box along each axis.
    pub fn centre(&self, a: usize) -> f64 {
        0.5 * (self.lo[a] + self.hi[a])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lamda_round_trip_and_inverse() {
        let d = Domain::<3> {
            lo: [-1.0, 0.5, 2.0],
            hi: [9.0, 8.5, 8.0],
            tilt: [1.5, -0.7, 0.9],
        };
        let h = d.h();
        let hi = d.h_inv();
        assert!((h * hi - Matrix::<3>::identity()).norm() < 1e-15);
        let x = Vector::<3>::new(3.0, 4.0, 5.0);
        let l = d.x2lamda(&hi, &x);
        assert!((d.lamda2x(&l) - x).norm() < 1e-14);
        let c = d.to_cell().unwrap();
        assert!((c.to_reduced(&x) - l).norm() < 1e-14);
        assert_eq!(Domain::from_cell(&c).prd(1), d.prd(1));
        let s = d.shift(&[1, -1, 2]);
        let want = h * Vector::<3>::new(1.0, -1.0, 2.0);
        assert!((s - want).norm() < 1e-14);
        assert!((d.volume() - 10.0 * 8.0 * 6.0).abs() < 1e-12);
    }

    #[test]
    fn two_d_has_one_tilt() {
        let d = Domain::<2> {
            lo: [0.0, 0.0],
            hi: [4.0, 2.0],
            tilt: [1.0, 0.0, 0.0],
        };
        let x = Vector::<2>::new(1.0, 1.0);
        let l = d.x2lamda(&d.h_inv(), &x);
        assert!((l - Vector::<2>::new(0.125, 0.5)).norm() < 1e-15);
        assert_eq!(d.volume(), 8.0);
    }
}
