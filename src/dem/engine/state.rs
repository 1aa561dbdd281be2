//! What the engine is told and what it carries. [`EngineOptions`] are the settings outside the
//! protocol (box control, threads, blow-up threshold, memory order); [`EngineState`] is every
//! quantity a step reads from the one before — particles, forces, the box and the box at the
//! last neighbor build, the barostat's memory, counters and the thermo table — so that a run
//! restored from it continues bit for bit.

use serde::{Deserialize, Serialize};

use super::ThermoRow;
use crate::cell::Vector;
use crate::dem::barostat::{Barostat, BarostatKind};
use crate::dem::domain::Domain;
use crate::dem::force::Particle;
use crate::error::{Error, Result};
use crate::protocol::JamParams;

/// Engine settings that are not part of the protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EngineOptions {
    /// Box control.
    pub barostat: BarostatKind,
    /// Worker threads (0: all cores). Results are bitwise reproducible for a given count.
    pub threads: usize,
    /// Skip the refusal of an unstable τ or Δt (to study the instability itself).
    pub unsafe_params: bool,
    /// Blow-up threshold: largest overlap, as a fraction of the smaller diameter.
    pub overlap_fraction: f64,
    /// Re-sort particles along a Morton curve every this many neighbor builds (0: never).
    pub sort_every: u64,
    /// Ratio of the diameter collections of the neighbor bins.
    pub collection_ratio: f64,
    /// How the deform-pressure barostat caps tilt rates (see [`crate::dem::barostat::TiltCap`]).
    #[serde(default)]
    pub tilt_cap: crate::dem::barostat::TiltCap,
}

impl Default for EngineOptions {
    fn default() -> Self {
        EngineOptions {
            barostat: BarostatKind::DeformPressure,
            threads: 1,
            unsafe_params: false,
            overlap_fraction: 0.5,
            sort_every: 10,
            collection_ratio: 2.0,
            tilt_cap: Default::default(),
        }
    }
}

/// Everything a run carries from one step to the next: the state a checkpoint saves whole and
/// [`Engine::from_state`] continues from, bit for bit. What the engine derives from it (the
/// neighbor list, image shifts, half-kick factors, the thread pool) is rebuilt on restore; the
/// neighbor list from the positions and box held at its last build, which reproduces it exactly,
/// pair order included.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct EngineState<const D: usize> {
    pub(super) params: JamParams,
    pub(super) opts: EngineOptions,
    pub(super) p: Vec<Particle<D>>,
    pub(super) f: Vec<Vector<D>>,
    pub(super) ids: Vec<u64>,
    pub(super) types: Vec<u32>,
    pub(super) diam: Vec<f64>,
    pub(super) dens: Vec<f64>,
    /// Original index of each internal slot.
    pub(super) orig: Vec<u32>,
    /// Image flags (user basis) of the internal positions.
    #[serde(with = "crate::dem::serde_arrays::vec")]
    pub(super) image: Vec<[i32; D]>,
    /// Positions and box at the last neighbor build.
    pub(super) held: Vec<Vector<D>>,
    pub(super) held_domain: Domain<D>,
    pub(super) domain: Domain<D>,
    pub(super) barostat: Barostat<D>,
    pub(super) step: u64,
    pub(super) virial: [f64; 6],
    /// `Σ m v²` after the last final half-kick.
    pub(super) mv2: f64,
    pub(super) builds: u64,
    pub(super) thermo: Vec<ThermoRow>,
    pub(super) halted: bool,
    /// Blow-up limits: overlap fraction and KE per particle (never below what the input had).
    pub(super) limits: (f64, f64),
}

impl<const D: usize> EngineState<D> {
    /// The protocol parameters of the run.
    pub fn params(&self) -> &JamParams {
        &self.params
    }
    /// Engine options of the run.
    pub fn options(&self) -> &EngineOptions {
        &self.opts
    }
    /// Steps done.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Refuses a state whose per-particle arrays disagree in length (a file that decodes but
    /// was not written by [`Engine::state`]).
    pub(super) fn check(&self) -> Result<()> {
        let n = self.p.len();
        let lens = [
            self.f.len(),
            self.ids.len(),
            self.types.len(),
            self.diam.len(),
            self.dens.len(),
            self.orig.len(),
            self.image.len(),
            self.held.len(),
        ];
        if n == 0 || lens.iter().any(|&l| l != n) || self.orig.iter().any(|&o| o as usize >= n) {
            return Err(Error::Param(format!(
                "inconsistent engine state: {n} particles but per-particle arrays of lengths \
                 {lens:?}"
            )));
        }
        if self.params.dim != D {
            return Err(Error::Param(format!(
                "the state's parameters are for {}d but it holds a {D}d run",
                self.params.dim
            )));
        }
        Ok(())
    }
}
