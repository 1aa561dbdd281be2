//! The constant-pressure jamming protocol, shared by the LAMMPS decks and the native engine.
//!
//! The paper compresses a dilute periodic packing under an applied isotropic pressure tensor
//! (diagonal `p_a`, off-diagonal 0) until the internal (virial) pressure tensor matches it and the
//! kinetic energy is small. The cell is triclinic so that shear stresses relax. Both engines read
//! the same [`JamParams`], so a LAMMPS run and a native run of the same data file differ only by
//! the engine.
//!
//! Box control is a first-order (Berendsen-like) law on each component:
//! `dL_α/dt = L_α · clamp((P_αα − p_a)/(p_a τ), r_max)` and `d(tilt)/dt = l · clamp(P_αβ/(p_a τ), r_max)`.
//! Linearising around jamming with a bulk stiffness `B ≈ k_n/2` shows the discrete controller is
//! stable only for `τ ≳ 5 Δt B d / p_a`; a smaller τ gives a period-2 oscillation pinned at
//! `r_max`. [`JamParams::validate`] refuses such a τ with the number that would work.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Which kinetic energy the halt tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum HaltKe {
    /// KE per particle of all particles (never reaches 1e-14: rattlers keep theirs).
    All,
    /// KE per non-rattler of the rigid backbone only (rattlers re-identified at each check).
    Backbone,
}

/// Effective bulk stiffness per unit `k_n` used in the controller's stability rule.
pub const BULK_STIFFNESS_PER_KN: f64 = 0.5;
/// Safety factor of the stability rule `τ ≥ SAFETY · Δt · B · d / p_a`.
pub const TAU_SAFETY: f64 = 5.0;

/// Parameters of one constant-pressure jamming run (LJ units; σ = 1, `k_n` = 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JamParams {
    /// 2 or 3.
    pub dim: usize,
    /// Applied pressure `p_a` (paper: 1e-4 and 1e-6).
    pub pressure: f64,
    /// Time step Δt.
    pub dt: f64,
    /// Barostat time constant τ (gain 1/(τ p_a)).
    pub tau: f64,
    /// Cap `r_max` on the strain rate of lengths (1/time).
    pub rate_max: f64,
    /// Relative tolerance on every pressure-tensor component (|P_αα − p_a| < tol·p_a, |P_αβ| < tol·p_a).
    pub tol_p: f64,
    /// Threshold on kinetic energy per particle.
    pub tol_ke: f64,
    /// Which kinetic energy the halt tests.
    pub halt_ke: HaltKe,
    /// Halt test every this many steps.
    pub halt_every: u64,
    /// Upper bound on steps.
    pub max_steps: u64,
    /// Verlet skin.
    pub skin: f64,
    /// Normal spring stiffness `k_n`.
    pub kn: f64,
    /// Normal damping `γ_n` (force −M_eff γ_n v_n).
    pub gamma_n: f64,
    /// LAMMPS `limit_damping`: drop the damping force when it would make the contact attractive.
    /// The paper's force law has no such cut-off.
    pub limit_damping: bool,
    /// Thermo output every this many steps.
    pub thermo_every: u64,
    /// Trajectory dump every this many steps (0 = final state only).
    pub dump_every: u64,
}

impl JamParams {
    /// The paper's protocol in `dim` dimensions at pressure `p_a`, with τ from the stability rule.
    pub fn paper(dim: usize, pressure: f64) -> Self {
        let dt = 0.02;
        JamParams {
            dim,
            pressure,
            dt,
            tau: stable_tau(dim, pressure, dt, 1.0),
            rate_max: 1e-3,
            tol_p: 1e-3,
            tol_ke: 1e-10,
            halt_ke: HaltKe::All,
            halt_every: 100,
            max_steps: 2_000_000,
            skin: 0.3,
            kn: 1.0,
            gamma_n: 0.5,
            limit_damping: false,
            thermo_every: 10_000,
            dump_every: 0,
        }
    }

    /// `d + 1`: the minimum number of contacts of a non-rattler.
    pub fn zmin(&self) -> usize {
        self.dim + 1
    }

    /// Barostat gain `1/(τ p_a)` (LAMMPS `fix deform/pressure` gain with `normalize/pressure no`).
    pub fn gain(&self) -> f64 {
        1.0 / (self.tau * self.pressure)
    }

    /// Checks every parameter against the range where the protocol is defined and stable.
    pub fn validate(&self) -> Result<()> {
        let pos = require_positive;
        if self.dim != 2 && self.dim != 3 {
            return Err(Error::Param(format!(
                "--dim {}: only 2 and 3 are supported",
                self.dim
            )));
        }
        pos("--pressure", self.pressure)?;
        pos("--dt", self.dt)?;
        pos("--tau", self.tau)?;
        pos("--rate-max", self.rate_max)?;
        pos("--tol-p", self.tol_p)?;
        pos("--tol-ke", self.tol_ke)?;
        pos("--kn", self.kn)?;
        if !(self.gamma_n.is_finite() && self.gamma_n >= 0.0) {
            return Err(Error::Param(format!(
                "--gamma-n {} must be ≥ 0",
                self.gamma_n
            )));
        }
        if !(self.skin.is_finite() && self.skin >= 0.0) {
            return Err(Error::Param(format!("--skin {} must be ≥ 0", self.skin)));
        }
        if self.halt_every == 0 || self.thermo_every == 0 {
            return Err(Error::Param(
                "--halt-every and --thermo-every must be ≥ 1".into(),
            ));
        }
        let min_tau = stable_tau(self.dim, self.pressure, self.dt, self.kn);
        if self.tau < min_tau {
            return Err(Error::Param(format!(
                "--tau {} is below the barostat's stability limit τ ≥ {TAU_SAFETY}·Δt·B·d/p_a = {min_tau} \
                 (Δt = {}, B = {BULK_STIFFNESS_PER_KN}·k_n, d = {}, p_a = {}): the box would oscillate \
                 with period 2 steps pinned at --rate-max; use --tau {min_tau} or larger",
                self.tau, self.dt, self.dim, self.pressure
            )));
        }
        Ok(())
    }
}

/// Refuses a parameter that is not a positive finite number, naming it.
pub fn require_positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::Param(format!(
            "{name} {v} must be a positive finite number"
        )))
    }
}

/// The smallest stable τ: `5 Δt B d / p_a` with `B = k_n / 2` (1000 in 2d and 1500 in 3d at
/// `p_a = 1e-4`, `Δt = 0.02`, the values of the reference decks).
pub fn stable_tau(dim: usize, pressure: f64, dt: f64, kn: f64) -> f64 {
    TAU_SAFETY * dt * BULK_STIFFNESS_PER_KN * kn * dim as f64 / pressure
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_defaults_reproduce_reference_decks() {
        assert!((JamParams::paper(2, 1e-4).tau - 1000.0).abs() < 1e-9);
        assert!((JamParams::paper(3, 1e-4).tau - 1500.0).abs() < 1e-9);
        assert!((JamParams::paper(3, 1e-6).tau - 150_000.0).abs() < 1e-6);
        JamParams::paper(3, 1e-4).validate().unwrap();
    }

    #[test]
    fn unstable_tau_is_refused_with_the_fix() {
        let mut p = JamParams::paper(3, 1e-4);
        p.tau = 100.0;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("--tau 1500"), "{e}");
        p.tau = 1500.0;
        p.dt = f64::NAN;
        assert!(p.validate().is_err());
    }
}
