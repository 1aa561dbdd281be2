//! Per-atom data as LAMMPS files hold it — three coordinates whatever the dimension — and its
//! one conversion to a `D`-dimensional [`Packing`], shared by data files and dumps.
//!
//! A LAMMPS 2d system is a 3d one with every `z = 0` and no z tilts (its z bounds straddle 0;
//! LAMMPS writes `−0.5 0.5`). [`detect_dimension`] is the one rule that tells 2d from 3d for
//! either format; [`into_packing`] checks what the chosen dimension requires and drops z.

use crate::cell::{Cell, LammpsBounds, Vector};
use crate::error::{Error, Result};
use crate::packing::Packing;

/// What a data file or a dump frame holds, before it is given a dimension.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Atoms3 {
    pub ids: Vec<u64>,
    pub types: Vec<u32>,
    pub diameters: Vec<f64>,
    pub densities: Vec<f64>,
    pub positions: Vec<[f64; 3]>,
    pub images: Option<Vec<[i32; 3]>>,
    pub velocities: Option<Vec<[f64; 3]>>,
    /// False when the file has no z coordinates at all (a dump without a z column).
    pub has_z: bool,
}

/// Why atoms do not make a packing: the message and, when one atom is at fault, its row (in
/// file order), so each format can name the line.
#[derive(Clone, Debug, PartialEq)]
pub struct AtomsError {
    pub row: Option<usize>,
    pub message: String,
}

impl AtomsError {
    fn at(row: usize, message: impl Into<String>) -> Self {
        AtomsError {
            row: Some(row),
            message: message.into(),
        }
    }
    fn whole(message: impl Into<String>) -> Self {
        AtomsError {
            row: None,
            message: message.into(),
        }
    }
}

/// The dimension a box and its atoms describe: 2 when the z extent is zero, or when there are
/// no z tilts and the atoms have no z coordinates or all sit at `z = 0` (no atoms: when the z
/// bounds are LAMMPS's 2d default `−0.5 0.5`); 3 otherwise.
pub fn detect_dimension(bounds: &LammpsBounds, atoms: &Atoms3) -> usize {
    let (lo, hi, tilt) = (bounds.lo[2], bounds.hi[2], bounds.tilt);
    if hi == lo {
        return 2;
    }
    if tilt[1] != 0.0 || tilt[2] != 0.0 {
        return 3;
    }
    let flat = if !atoms.has_z {
        true
    } else if atoms.positions.is_empty() {
        lo == -0.5 && hi == 0.5
    } else {
        atoms.positions.iter().all(|p| p[2] == 0.0)
    };
    if flat {
        2
    } else {
        3
    }
}

/// The dimension asked for (`--dim`), or the detected one.
pub fn choose_dimension(dim: Option<usize>, detect: impl FnOnce() -> usize) -> Result<usize> {
    match dim {
        None => Ok(detect()),
        Some(d @ (2 | 3)) => Ok(d),
        Some(d) => Err(Error::Param(format!(
            "--dim {d}: only 2 and 3 are supported"
        ))),
    }
}

/// The atoms in the cell of `bounds` as a `D`-dimensional packing: 2d refuses z tilts, then
/// atoms off `z = 0`; 3d refuses a box of zero z extent; then z is dropped, positions too far out
/// for image flags are refused ([`check_reach`]) and the packing is validated.
pub fn into_packing<const D: usize>(
    bounds: &LammpsBounds,
    atoms: Atoms3,
) -> std::result::Result<Packing<D>, AtomsError> {
    if D == 2 {
        if bounds.tilt[1] != 0.0 || bounds.tilt[2] != 0.0 {
            return Err(AtomsError::whole(format!(
                "a 2d box cannot have xz or yz tilts (xz = {}, yz = {})",
                bounds.tilt[1], bounds.tilt[2]
            )));
        }
        if let Some(i) = atoms.positions.iter().position(|p| p[2] != 0.0) {
            return Err(AtomsError::at(
                i,
                format!(
                    "atom id {} has z = {} in a 2d system; 2d atoms must have z = 0 (or read \
                     it with --dim 3)",
                    atoms.ids[i], atoms.positions[i][2]
                ),
            ));
        }
    } else if bounds.hi[2] == bounds.lo[2] {
        return Err(AtomsError::whole(
            "the box has zero z extent, so it is 2d; it cannot be read as 3d",
        ));
    }
    let cell =
        Cell::<D>::from_lammps(bounds).map_err(|e| AtomsError::whole(format!("box: {e}")))?;
    let positions: Vec<Vector<D>> = atoms.positions.iter().map(to_d).collect();
    let velocities = atoms.velocities.map(|v| v.iter().map(to_d).collect());
    let images: Option<Vec<[i32; D]>> = atoms
        .images
        .map(|v| v.iter().map(|im| std::array::from_fn(|a| im[a])).collect());
    check_reach(&cell, &positions, images.as_deref(), &atoms.ids)?;
    let p = Packing {
        cell,
        ids: atoms.ids,
        types: atoms.types,
        diameters: atoms.diameters,
        densities: atoms.densities,
        positions,
        velocities,
        images,
    };
    p.validate().map_err(|e| AtomsError::whole(e.to_string()))?;
    Ok(p)
}

/// The first `D` components of a LAMMPS 3-vector.
#[inline]
fn to_d<const D: usize>(p: &[f64; 3]) -> Vector<D> {
    Vector::<D>::from_fn(|a, _| p[a])
}

/// Refuses positions so far outside the cell (or image flags so large) that wrapping them
/// would overflow LAMMPS's integer image flags: such a file cannot be written back.
pub fn check_reach<const D: usize>(
    cell: &Cell<D>,
    positions: &[Vector<D>],
    images: Option<&[[i32; D]]>,
    ids: &[u64],
) -> std::result::Result<(), AtomsError> {
    const REACH: f64 = (1u64 << 30) as f64;
    for (i, r) in positions.iter().enumerate() {
        let s = cell.to_reduced(r);
        let im = images.map_or([0; D], |v| v[i]);
        for a in 0..D {
            if !(s[a].abs() < REACH) || im[a].unsigned_abs() >= 1 << 30 {
                return Err(AtomsError::at(
                    i,
                    format!(
                        "atom id {} lies {:e} box lengths from the cell along {} (image {}): \
                         more than 2^30, which image flags cannot hold",
                        ids[i],
                        s[a],
                        ["x", "y", "z"][a],
                        im[a]
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slab(z: &[f64], zb: (f64, f64), tilt: [f64; 3]) -> (LammpsBounds, Atoms3) {
        let n = z.len();
        let b = LammpsBounds {
            lo: [0.0, 0.0, zb.0],
            hi: [10.0, 10.0, zb.1],
            tilt,
        };
        let a = Atoms3 {
            ids: (1..=n as u64).collect(),
            types: vec![1; n],
            diameters: vec![1.0; n],
            densities: vec![1.0; n],
            positions: z
                .iter()
                .enumerate()
                .map(|(i, &z)| [1.0 + i as f64, 2.0, z])
                .collect(),
            images: None,
            velocities: None,
            has_z: true,
        };
        (b, a)
    }

    #[test]
    fn one_rule_tells_2d_from_3d() {
        let (b, a) = slab(&[0.0, 0.0], (-0.5, 0.5), [0.0; 3]);
        assert_eq!(detect_dimension(&b, &a), 2);
        let (b, a) = slab(&[0.0, 0.1], (-0.5, 0.5), [0.0; 3]);
        assert_eq!(detect_dimension(&b, &a), 3);
        // z tilts make it 3d whatever the z
        let (b, a) = slab(&[0.0], (-0.5, 0.5), [0.0, 0.2, 0.0]);
        assert_eq!(detect_dimension(&b, &a), 3);
        // zero z extent is 2d, as is a frame without z coordinates
        let (b, a) = slab(&[0.0], (0.0, 0.0), [0.0; 3]);
        assert_eq!(detect_dimension(&b, &a), 2);
        let (b, mut a) = slab(&[0.0], (0.0, 4.0), [0.0; 3]);
        a.has_z = false;
        assert_eq!(detect_dimension(&b, &a), 2);
        // no atoms: the z bounds decide
        let (b, a) = slab(&[], (-0.5, 0.5), [0.0; 3]);
        assert_eq!(detect_dimension(&b, &a), 2);
        let (b, a) = slab(&[], (0.0, 3.0), [0.0; 3]);
        assert_eq!(detect_dimension(&b, &a), 3);
    }

    #[test]
    fn conversion_keeps_xy_and_refuses_what_the_dimension_forbids() {
        let (b, a) = slab(&[0.0, 0.0], (-0.5, 0.5), [0.5, 0.0, 0.0]);
        let p = into_packing::<2>(&b, a.clone()).unwrap();
        assert_eq!(p.positions[1], Vector::<2>::new(2.0, 2.0));
        assert_eq!(p.cell.tilt(0, 1), 0.5);
        let q = into_packing::<3>(&b, a).unwrap();
        assert_eq!(q.cell.lengths()[2], 1.0);
        let (b, a) = slab(&[0.0, 0.25], (-0.5, 0.5), [0.0; 3]);
        let e = into_packing::<2>(&b, a).unwrap_err();
        assert_eq!(e.row, Some(1));
        assert!(e.message.starts_with("atom id 2 has z = 0.25"), "{e:?}");
        let (b, a) = slab(&[0.0], (-0.5, 0.5), [0.0, 0.3, 0.0]);
        let e = into_packing::<2>(&b, a).unwrap_err();
        assert!(e.message.starts_with("a 2d box cannot have"), "{e:?}");
        let (b, a) = slab(&[0.0], (0.0, 0.0), [0.0; 3]);
        let e = into_packing::<3>(&b, a).unwrap_err();
        assert!(e.message.contains("zero z extent"), "{e:?}");
        let (b, mut a) = slab(&[0.0], (-0.5, 0.5), [0.0; 3]);
        a.positions[0][0] = 1e12;
        let e = into_packing::<2>(&b, a).unwrap_err();
        assert!(e.message.contains("2^30"), "{e:?}");
    }
}
