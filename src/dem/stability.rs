//! Where the integrator breaks, and how a run notices that it has.
//!
//! **Time step.** Velocity Verlet with the damped spring of one contact (relative coordinate,
//! reduced mass `M_eff`, `ω² = k_n/M_eff`, damping rate `γ_n`, the force evaluated with the
//! half-step velocity as LAMMPS does) is the linear map
//! `v' = (1 − Δtγ) v − Δtω² x`, `x' = x + Δt v'`, whose eigenvalues stay on the unit disc while
//! `ω²Δt² + 2γΔt ≤ 4`, i.e. `Δt ≤ Δt_c = (√(γ² + 4ω²) − γ)/ω²` (`2/ω` without damping). The
//! stiffest contact is the one between the two lightest particles. A particle held by `z`
//! contacts vibrates up to `√z` times faster than one contact (Gershgorin bound on the
//! stiffness matrix), and `z` is at most the kissing number (12 in 3d, 6 in 2d), so the engine
//! refuses `Δt > Δt_c/√z_max` unless told it is unsafe to care.
//!
//! **Blow-up.** Every halt-test interval the engine checks that the energy, virial and box are
//! finite, that no overlap exceeds a fraction of the smaller diameter, and that the kinetic
//! energy per particle stays below the energy that would drive such an overlap; it stops with
//! [`crate::Error::Unstable`] naming the step and the quantity, before any bad state is
//! checkpointed.

use crate::error::{Error, Result};
use crate::packing::Packing;

/// Kissing number: the most contacts one particle can have with others of at least its size.
pub fn kissing_number(dim: usize) -> usize {
    if dim == 2 {
        6
    } else {
        12
    }
}

/// The critical time step of one damped contact (`k_n`, `M_eff`, `γ_n`).
pub fn critical_dt(kn: f64, meff: f64, gamma_n: f64) -> f64 {
    let w2 = kn / meff;
    ((gamma_n * gamma_n + 4.0 * w2).sqrt() - gamma_n) / w2
}

/// Stability figures of a packing for a contact law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeStepLimit {
    /// Smallest effective mass of any possible contact (the two lightest particles).
    pub meff_min: f64,
    /// `ω = √(k_n/M_eff,min)`.
    pub omega: f64,
    /// Critical Δt of that contact (with damping).
    pub critical: f64,
    /// The largest Δt the engine accepts: `critical/√z_max`.
    pub safe: f64,
}

/// Computes the limit for `masses` (at least one particle).
pub fn time_step_limit(masses: &[f64], kn: f64, gamma_n: f64, dim: usize) -> TimeStepLimit {
    let (mut m1, mut m2) = (f64::INFINITY, f64::INFINITY);
    for &m in masses {
        if m < m1 {
            m2 = m1;
            m1 = m;
        } else if m < m2 {
            m2 = m;
        }
    }
    if !m2.is_finite() {
        m2 = m1;
    }
    let meff = m1 * m2 / (m1 + m2);
    let critical = critical_dt(kn, meff, gamma_n);
    TimeStepLimit {
        meff_min: meff,
        omega: (kn / meff).sqrt(),
        critical,
        safe: critical / (kissing_number(dim) as f64).sqrt(),
    }
}

/// Refuses `dt` above the safe limit of `packing`, naming both.
pub fn check_time_step<const D: usize>(
    packing: &Packing<D>,
    masses: &[f64],
    dt: f64,
    kn: f64,
    gamma_n: f64,
) -> Result<TimeStepLimit> {
    let lim = time_step_limit(masses, kn, gamma_n, D);
    if dt > lim.safe {
        let dmin = packing
            .diameters
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        return Err(Error::Param(format!(
            "--dt {dt} exceeds the stable time step of this packing: the stiffest contact \
             (two lightest particles, D = {dmin}, M_eff = {:.6}) has ω = √(k_n/M_eff) = {:.6} and \
             critical Δt = (√(γ_n² + 4ω²) − γ_n)/ω² = {:.6}; with up to {} contacts per particle \
             the engine accepts Δt ≤ {:.6}. Use --dt {:.4} or smaller (or --unsafe to try anyway)",
            lim.meff_min,
            lim.omega,
            lim.critical,
            kissing_number(D),
            lim.safe,
            lim.safe
        )));
    }
    Ok(lim)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Iterates the one-contact map and reports whether it grew without bound (below the edge
    /// the orbit is a bounded, possibly very elongated, ellipse).
    fn grows(dt: f64, w2: f64, g: f64) -> bool {
        let (mut x, mut v) = (1.0f64, 0.0f64);
        for _ in 0..20_000 {
            v = (1.0 - dt * g) * v - dt * w2 * x;
            x += dt * v;
        }
        !(x.abs() < 1e6)
    }

    #[test]
    fn critical_step_is_the_edge_of_the_map() {
        for (w2, g) in [(1.0, 0.0), (3.82, 0.5), (100.0, 0.5)] {
            let c = critical_dt(1.0, 1.0 / w2, g);
            assert!(!grows(0.999 * c, w2, g), "w2 {w2} g {g} below");
            assert!(grows(1.001 * c, w2, g), "w2 {w2} g {g} above");
        }
        assert!((critical_dt(1.0, 1.0, 0.0) - 2.0).abs() < 1e-12);
    }

    /// Unit spheres of unit density under the decks' contact law (`k_n = 1`, `γ_n = 0.5`):
    /// `M_eff = m/2`, `Δt_c = (√(γ² + 4ω²) − γ)/ω² ≈ 0.90`, and the safe bound `Δt_c/√12`
    /// still admits the decks' `Δt = 0.02` with a wide margin.
    #[test]
    fn unit_spheres_admit_the_decks_time_step() {
        let m = std::f64::consts::PI / 6.0;
        let lim = time_step_limit(&[m, m, 2.0], 1.0, 0.5, 3);
        assert!((lim.meff_min - m / 2.0).abs() < 1e-15);
        assert!(lim.critical > 0.85 && lim.critical < 0.95, "{lim:?}");
        assert!(0.02 < lim.safe);
    }
}
