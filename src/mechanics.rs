//! Static mechanics of a packing: the contact forces of the positions alone, the virial pressure
//! tensor they carry, and how far each particle is from force balance.
//!
//! A jammed state is a mechanical equilibrium, so judging one needs no dynamics: with every
//! velocity zero the damping term of the paper's force law vanishes and each overlapping pair
//! (`δᵢⱼ = (Dᵢ + Dⱼ)/2 − |rᵢⱼ| > 0`, strictly) pushes with the Hookean force
//! `Fᵢⱼ = k_n δᵢⱼ nᵢⱼ`, `nᵢⱼ = rᵢⱼ/|rᵢⱼ|`, `rᵢⱼ = rᵢ − rⱼ` (minimum image). The virial
//! `W_αβ = Σ_pairs rᵢⱼ,α Fᵢⱼ,β` over the cell volume is the pressure tensor
//! `P = W/V` that LAMMPS reports as `compute pressure NULL virial` after `run 0` with the
//! velocities zeroed (component order xx, yy, zz, xy, xz, yz; a 2d cell fills xx, yy, xy).
//!
//! **Force residual.** A particle of diameter `D` in a packing at pressure `p` carries contact
//! forces of order `p D^(d−1)` (the pressure times its cross-section), so the net force
//! `|Fᵢ| / (p D_i^(d−1))` measures its imbalance on the scale of the forces it carries. The
//! residual of a packing is the largest such ratio over all particles. A rattler with no
//! contact has zero force; one that still overlaps a neighbour is pushed away and counts, as it
//! should: a static state has no such particle. The same definition is the halt test of a
//! force-balance minimiser, so both use [`residuals`].
//!
//! Candidate pairs come from the size-aware lists of [`crate::neighbor`] (skin 0: exactly the
//! overlapping pairs of these positions), or from a caller's list that still covers them
//! ([`static_forces_with`]).

use serde::Serialize;

use crate::cell::Vector;
use crate::error::{Error, Result};
use crate::neighbor::{NeighborList, NeighborSettings};
use crate::packing::Packing;

/// The static forces of a packing.
#[derive(Clone, Debug)]
pub struct StaticForces<const D: usize> {
    /// Net contact force on each particle (packing order).
    pub forces: Vec<Vector<D>>,
    /// Pair virial `Σ rᵢⱼ,α Fᵢⱼ,β`, LAMMPS order xx, yy, zz, xy, xz, yz.
    pub virial: [f64; 6],
    /// `virial / V`.
    pub pressure: [f64; 6],
    /// Overlapping pairs `(i, j)`, `i < j`.
    pub pairs: Vec<[u32; 2]>,
    /// Magnitude `k_n δ` of each pair's force.
    pub pair_forces: Vec<f64>,
    /// Overlap `δ` of each pair.
    pub overlaps: Vec<f64>,
}

/// The worst-balanced particle of a packing.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Residual {
    /// `max_i |F_i| / (p D_i^(d−1))`.
    pub max: f64,
    /// Mean of the ratio over all particles.
    pub mean: f64,
    /// Packing index and atom id of the worst particle.
    pub index: usize,
    pub id: u64,
    /// The pressure `p` the forces were scaled by.
    pub pressure: f64,
}

/// Static forces of `packing` under Hookean contacts of stiffness `kn`, with velocities taken as
/// zero. Fails on a non-finite position or a non-positive diameter.
pub fn static_forces<const D: usize>(packing: &Packing<D>, kn: f64) -> Result<StaticForces<D>> {
    if let Some(i) = packing
        .diameters
        .iter()
        .position(|d| !(d.is_finite() && *d > 0.0))
    {
        return Err(Error::Geometry(format!(
            "particle id {} has diameter {}; diameters must be positive and finite",
            packing.ids[i], packing.diameters[i]
        )));
    }
    if let Some(i) = packing
        .positions
        .iter()
        .position(|r| r.iter().any(|v| !v.is_finite()))
    {
        return Err(Error::Geometry(format!(
            "particle id {} has a non-finite position",
            packing.ids[i]
        )));
    }
    let nl = NeighborList::build(
        &packing.cell,
        &packing.positions,
        &packing.diameters,
        NeighborSettings {
            skin: 0.0,
            collection_ratio: 2.0,
        },
    )?;
    Ok(static_forces_with(packing, &nl, kn))
}

/// [`static_forces`] over the pairs of an existing list, which must hold every overlapping pair
/// of these positions (a Verlet list not yet due for a rebuild, or a skin-0 list built for them).
pub fn static_forces_with<const D: usize>(
    packing: &Packing<D>,
    nl: &NeighborList<D>,
    kn: f64,
) -> StaticForces<D> {
    let n = packing.len();
    let (pos, dia, cell) = (&packing.positions, &packing.diameters, &packing.cell);
    let mut forces = vec![Vector::<D>::zeros(); n];
    let mut w = [0.0f64; 6];
    let mut pairs = Vec::new();
    let mut pair_forces = Vec::new();
    let mut overlaps = Vec::new();
    // LAMMPS slot of each (α, β) product the virial keeps
    let slots: &[(usize, usize, usize)] = if D == 3 {
        &[
            (0, 0, 0),
            (1, 1, 1),
            (2, 2, 2),
            (0, 1, 3),
            (0, 2, 4),
            (1, 2, 5),
        ]
    } else {
        &[(0, 0, 0), (1, 1, 1), (0, 1, 3)]
    };
    for (i, j) in nl.pairs() {
        let reach = 0.5 * (dia[i] + dia[j]);
        let r = cell.minimum_image(&(pos[i] - pos[j]));
        let r2 = r.norm_squared();
        if !(r2 < reach * reach) || r2 == 0.0 {
            continue;
        }
        let dist = r2.sqrt();
        let delta = reach - dist;
        let f = r * (kn * delta / dist);
        forces[i] += f;
        forces[j] -= f;
        for &(a, b, k) in slots {
            w[k] += r[a] * f[b];
        }
        pairs.push([i.min(j) as u32, i.max(j) as u32]);
        pair_forces.push(kn * delta);
        overlaps.push(delta);
    }
    let v = cell.volume();
    let mut pressure = [0.0; 6];
    for k in 0..6 {
        pressure[k] = w[k] / v;
    }
    StaticForces {
        forces,
        virial: w,
        pressure,
        pairs,
        pair_forces,
        overlaps,
    }
}

/// `|F_i| / (p D_i^(d−1))` of every particle.
pub fn residuals<const D: usize>(forces: &[Vector<D>], diameters: &[f64], p: f64) -> Vec<f64> {
    forces
        .iter()
        .zip(diameters)
        .map(|(f, &d)| f.norm() / (p * d.powi(D as i32 - 1)))
        .collect()
}

/// The largest and mean residual at pressure `p` (see [`residuals`]). Fails for `p ≤ 0` or an
/// empty packing.
pub fn residual<const D: usize>(
    packing: &Packing<D>,
    forces: &[Vector<D>],
    p: f64,
) -> Result<Residual> {
    if !(p.is_finite() && p > 0.0) {
        return Err(Error::Param(format!(
            "the force residual is scaled by the pressure; {p} must be positive"
        )));
    }
    if packing.is_empty() {
        return Err(Error::Param(
            "an empty packing has no force residual".into(),
        ));
    }
    let r = residuals(forces, &packing.diameters, p);
    let (index, max) = r
        .iter()
        .copied()
        .enumerate()
        .fold(
            (0, f64::NEG_INFINITY),
            |a, (i, x)| if x > a.1 { (i, x) } else { a },
        );
    Ok(Residual {
        max,
        mean: r.iter().sum::<f64>() / r.len() as f64,
        index,
        id: packing.ids[index],
        pressure: p,
    })
}

/// Kinetic energy per particle `Σ ½ m v² / N` (0 when the packing has no velocities).
pub fn kinetic_energy_per_particle<const D: usize>(packing: &Packing<D>) -> f64 {
    match &packing.velocities {
        None => 0.0,
        Some(v) if v.is_empty() => 0.0,
        Some(v) => {
            v.iter()
                .enumerate()
                .map(|(i, v)| 0.5 * packing.mass(i) * v.norm_squared())
                .sum::<f64>()
                / v.len() as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::Cell;

    /// Two disks overlapping by δ along x in a periodic square: equal and opposite forces
    /// `k_n δ`, virial `r F` on xx only.
    #[test]
    fn two_disks_push_apart_with_the_hookean_force() {
        let cell = Cell::<2>::cube(10.0).unwrap();
        let p = Packing::new(
            cell,
            vec![Vector::<2>::new(1.0, 5.0), Vector::<2>::new(1.9, 5.0)],
            vec![1.0, 1.0],
        );
        let s = static_forces(&p, 2.0).unwrap();
        assert_eq!(s.pairs.len(), 1);
        assert!((s.forces[0][0] + 0.2).abs() < 1e-14, "{:?}", s.forces);
        assert!((s.forces[1][0] - 0.2).abs() < 1e-14);
        assert!((s.virial[0] - 0.9 * 0.2).abs() < 1e-14);
        assert_eq!(s.virial[1], 0.0);
        assert!((s.pressure[0] - 0.18 / 100.0).abs() < 1e-16);
        let r = residual(&p, &s.forces, 0.1).unwrap();
        assert!((r.max - 2.0).abs() < 1e-12);
    }

    /// Across the periodic boundary, through a tilted cell: the minimum image carries the force.
    #[test]
    fn forces_cross_the_boundary_of_a_tilted_cell() {
        let cell = Cell::<3>::new(
            Vector::<3>::zeros(),
            Vector::<3>::new(5.0, 5.0, 5.0),
            &[1.0, 0.5, -0.5],
        )
        .unwrap();
        let a = Vector::<3>::new(0.2, 2.0, 2.0);
        let b = a + Vector::<3>::new(-0.95, 0.0, 0.0);
        let b = cell.wrap(&b).0;
        let p = Packing::new(cell, vec![a, b], vec![1.0, 1.0]);
        let s = static_forces(&p, 1.0).unwrap();
        assert_eq!(s.pairs.len(), 1);
        assert!((s.forces[0][0] - 0.05).abs() < 1e-12, "{:?}", s.forces);
        assert!(s.forces[0][1].abs() < 1e-12 && s.forces[0][2].abs() < 1e-12);
        assert!((s.overlaps[0] - 0.05).abs() < 1e-12);
    }

    /// A square lattice of unit disks at spacing a < 1: every bond overlaps by 1 − a, forces
    /// balance exactly, and the virial is two bonds per particle of length a and force 1 − a.
    #[test]
    fn a_compressed_lattice_is_balanced_and_isotropic() {
        let n = 6;
        let a = 0.98;
        let cell = Cell::<2>::cube(n as f64 * a).unwrap();
        let mut pos = Vec::new();
        for i in 0..n {
            for j in 0..n {
                pos.push(Vector::<2>::new(i as f64 * a, j as f64 * a));
            }
        }
        let p = Packing::new(cell, pos, vec![1.0; n * n]);
        let s = static_forces(&p, 1.0).unwrap();
        assert_eq!(s.pairs.len(), 2 * n * n);
        let r = residual(&p, &s.forces, 1e-2).unwrap();
        assert!(r.max < 1e-12, "{r:?}");
        // per particle two bonds of length a with force 0.02: W_xx = N a · 0.02
        let wxx = (n * n) as f64 * a * 0.02;
        assert!((s.virial[0] - wxx).abs() < 1e-12);
        assert!((s.pressure[0] - s.pressure[1]).abs() < 1e-15);
        assert!(s.pressure[3].abs() < 1e-15);
    }
}
