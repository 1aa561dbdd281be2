//! The halt test of the decks (`fix halt K v_done == 1`), evaluated every `K` steps after the
//! box change of that step, as LAMMPS evaluates it:
//!
//! * every diagonal pressure component within `tol_p·p_a` of `p_a`, tested as
//!   `|P_αα/p_a − 1| < tol_p`, and every off-diagonal one as `|P_αβ/p_a| < tol_p`, with
//!   `P = W/V` the virial of the step over the volume of the *new* box (the halt's variable
//!   re-invokes `compute pressure` after `fix deform` has changed the box);
//! * the kinetic energy per particle `Σ ½ m v² / N < tol_ke` ([`HaltKe::All`]), or, for
//!   [`HaltKe::Backbone`], the kinetic energy of the non-rattlers over `max(N − N_R, 1)` with at
//!   least one non-rattler, rattlers being re-identified at each test (the `*_bb` decks).

use crate::protocol::{HaltKe, JamParams};

/// The pressure part of the halt test.
pub fn pressure_ok<const D: usize>(p: &[f64; 6], pa: f64, tol: f64) -> bool {
    let diag_ok = (0..D).all(|a| (p[a] / pa - 1.0).abs() < tol);
    let off: &[usize] = if D == 3 { &[3, 4, 5] } else { &[3] };
    diag_ok && off.iter().all(|&k| (p[k] / pa).abs() < tol)
}

/// Largest relative pressure error `max(|P_αα/p_a − 1|, |P_αβ/p_a|)` (progress display).
pub fn pressure_error<const D: usize>(p: &[f64; 6], pa: f64) -> f64 {
    let off: &[usize] = if D == 3 { &[3, 4, 5] } else { &[3] };
    (0..D)
        .map(|a| (p[a] / pa - 1.0).abs())
        .chain(off.iter().map(|&k| (p[k] / pa).abs()))
        .fold(0.0, f64::max)
}

/// Kinetic energies the test needs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KineticEnergy {
    /// `Σ ½ m v² / N`.
    pub per_particle: f64,
    /// Backbone kinetic energy per non-rattler (0 when not computed).
    pub backbone: f64,
    /// Number of rattlers (0 when not computed).
    pub rattlers: usize,
}

/// The whole test.
pub fn done<const D: usize>(
    params: &JamParams,
    p: &[f64; 6],
    ke: &KineticEnergy,
    n: usize,
) -> bool {
    let okp = pressure_ok::<D>(p, params.pressure, params.tol_p);
    okp && match params.halt_ke {
        HaltKe::All => ke.per_particle < params.tol_ke,
        HaltKe::Backbone => ke.backbone < params.tol_ke && ke.rattlers < n,
    }
}
