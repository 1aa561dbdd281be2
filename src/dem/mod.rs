//! The native DEM engine: constant-pressure jamming of frictionless spheres (3d) and disks (2d),
//! reproducing the project's LAMMPS decks step for step so that any difference between the two
//! engines is a finding, not noise.
//!
//! * [`force`] — the paper's force law, LAMMPS `pair_style gran/hooke` with `k_t = 0`, `μ = 0`
//!   (optionally `limit_damping`), and the virial.
//! * [`integrate`] — velocity Verlet in `fix nve/sphere`'s order. The particles are frictionless,
//!   so no contact exerts a torque: the engine has **no rotational state** (LAMMPS integrates
//!   spins that stay constant and never enter the forces).
//! * [`barostat`] — box control: `deform-variable` (the 2021 deck's `fix deform` variables),
//!   `deform-pressure` (`fix deform/pressure`, LAMMPS ≥ 2024), or a fixed box.
//! * [`halt`] — the decks' halt test: every pressure component within `tol_p·p_a`, kinetic energy
//!   per particle (all, or the non-rattler backbone) below `tol_ke`, checked every `K` steps.
//! * [`stability`] — the critical time step of the stiffest contact and blow-up detection.
//! * [`checkpoint`] — complete state on disk, for bitwise resumption.
//! * [`engine`] — the step loop over the shared size-aware Verlet lists of [`crate::neighbor`].
//!
//! Positions live on `D`-vectors: a 2d run never stores or computes a z.
//!
//! ```no_run
//! use powerjam::dem::{self, EngineOptions, Silent};
//! use powerjam::protocol::JamParams;
//! let packing = powerjam::lammps::data::read_data_dim::<3>("in.data".as_ref()).unwrap();
//! let out = dem::jam(&packing, &JamParams::paper(3, 1e-4), &EngineOptions::default(), &mut Silent)
//!     .unwrap();
//! println!("ρ = {} after {} steps", out.summary.final_row.rho, out.summary.steps);
//! ```

pub mod barostat;
pub mod checkpoint;
pub mod domain;
pub mod engine;
pub mod force;
pub mod halt;
pub mod integrate;
pub mod minimize;
mod serde_arrays;
pub mod stability;

pub use barostat::BarostatKind;
pub use domain::Domain;
pub use engine::{
    lammps_mass, Engine, EngineOptions, Observer, Progress, RunSummary, Silent, ThermoRow, Timing,
};

use crate::error::Result;
use crate::packing::Packing;
use crate::protocol::JamParams;

/// The result of a jamming run.
#[derive(Clone, Debug)]
pub struct JamOutcome<const D: usize> {
    /// Final state in input order (wrapped, with image flags and velocities).
    pub packing: Packing<D>,
    pub summary: RunSummary,
}

/// Jams `packing` at constant pressure with the native engine, reporting to `observer`.
pub fn jam<const D: usize>(
    packing: &Packing<D>,
    params: &JamParams,
    options: &EngineOptions,
    observer: &mut dyn Observer<D>,
) -> Result<JamOutcome<D>> {
    let mut engine = Engine::new(packing, params, options)?;
    finish(&mut engine, observer)
}

/// Continues the run saved in `checkpoint` (see [`checkpoint::save`]) to the end.
pub fn resume<const D: usize>(
    checkpoint: &std::path::Path,
    threads: Option<usize>,
    observer: &mut dyn Observer<D>,
) -> Result<JamOutcome<D>> {
    let (mut engine, _) = checkpoint::load::<D>(checkpoint, threads)?;
    finish(&mut engine, observer)
}

/// Runs an engine to its end and collects the outcome.
pub fn finish<const D: usize>(
    engine: &mut Engine<D>,
    observer: &mut dyn Observer<D>,
) -> Result<JamOutcome<D>> {
    let summary = engine.run(observer)?;
    Ok(JamOutcome {
        packing: engine.packing()?,
        summary,
    })
}
