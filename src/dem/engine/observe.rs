//! What a run reports to whoever drives it: the thermo table with the columns and names of the
//! decks' LAMMPS thermo output (step, kinetic energy per particle, the virial pressure tensor,
//! the packing fraction, the box), a progress report every halt-test interval, trajectory and
//! checkpoint opportunities through [`Observer`], and how the run ended ([`RunSummary`]).

use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::Engine;
use crate::error::Result;

/// Wall time spent per part of the step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub pair: f64,
    pub neighbor: f64,
    pub integrate: f64,
    pub barostat: f64,
    pub other: f64,
}

impl Timing {
    pub fn total(&self) -> f64 {
        self.pair + self.neighbor + self.integrate + self.barostat + self.other
    }
}

/// One row of the thermo table, with the decks' columns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermoRow {
    pub step: u64,
    /// `Σ ½ m v² / N`.
    pub ke: f64,
    /// Virial pressure tensor, LAMMPS order (xx, yy, zz, xy, xz, yz).
    pub pressure: [f64; 6],
    /// Packing fraction.
    pub rho: f64,
    pub lengths: Vec<f64>,
    /// xy (2d) or xy, xz, yz (3d).
    pub tilts: Vec<f64>,
    /// Pressure part of the halt test.
    pub okp: bool,
    /// Backbone KE per non-rattler and rattler count (backbone halt only).
    pub backbone: Option<(f64, usize)>,
}

impl ThermoRow {
    /// Column names, as LAMMPS heads the thermo output of our decks (`lammps_inputs/`).
    pub fn columns(dim: usize, backbone: bool) -> Vec<String> {
        let mut c = vec!["Step".to_string(), "v_keatom".into()];
        if backbone {
            c.push("v_kebbN".into());
            c.push("c_rh".into());
        }
        c.extend(Self::state_columns(dim, "v_phi"));
        c.push("v_okp".into());
        c
    }

    /// The pressure components, the packing-fraction column `density` and the box, as the decks
    /// name them (shared with the minimiser's table).
    pub fn state_columns(dim: usize, density: &str) -> Vec<String> {
        let mut c: Vec<String> = Self::pressure_slots(dim)
            .iter()
            .map(|k| format!("c_P[{}]", k + 1))
            .collect();
        c.push(density.into());
        c.extend(["Lx", "Ly", "Lz"].iter().take(dim).map(|s| s.to_string()));
        c.extend(
            ["Xy", "Xz", "Yz"]
                .iter()
                .take(if dim == 3 { 3 } else { 1 })
                .map(|s| s.to_string()),
        );
        c
    }

    /// Values in the order of [`ThermoRow::state_columns`].
    pub fn state_values(
        dim: usize,
        pressure: &[f64; 6],
        rho: f64,
        lengths: &[f64],
        tilts: &[f64],
    ) -> Vec<f64> {
        let mut v = Self::reported_pressure(dim, pressure);
        v.push(rho);
        v.extend_from_slice(lengths);
        v.extend_from_slice(tilts);
        v
    }

    /// The components of `pressure` (LAMMPS order) a `dim`-dimensional deck reports.
    pub fn reported_pressure(dim: usize, pressure: &[f64; 6]) -> Vec<f64> {
        Self::pressure_slots(dim)
            .iter()
            .map(|&k| pressure[k])
            .collect()
    }

    /// Pressure components a `dim`-dimensional deck reports (LAMMPS indices − 1).
    pub fn pressure_slots(dim: usize) -> Vec<usize> {
        if dim == 3 {
            vec![0, 1, 2, 3, 4, 5]
        } else {
            vec![0, 1, 3]
        }
    }

    /// Values in the order of [`ThermoRow::columns`].
    pub fn values(&self, dim: usize) -> Vec<f64> {
        let mut v = vec![self.step as f64, self.ke];
        if let Some((k, n)) = self.backbone {
            v.push(k);
            v.push(n as f64);
        }
        v.extend(Self::state_values(
            dim,
            &self.pressure,
            self.rho,
            &self.lengths,
            &self.tilts,
        ));
        v.push(if self.okp { 1.0 } else { 0.0 });
        v
    }
}

/// A progress report (every halt-test interval).
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    pub step: u64,
    pub max_steps: u64,
    pub ke: f64,
    pub pressure_error: f64,
    pub rho: f64,
    pub wall: Duration,
}

/// What the engine tells whoever drives it (`Send`: a multi-threaded run calls it from a worker
/// of the engine's thread pool).
pub trait Observer<const D: usize>: Send {
    /// Every halt-test interval.
    fn progress(&mut self, _p: &Progress) {}
    /// Every `thermo_every` steps, at step 0 and at the last step.
    fn thermo(&mut self, _row: &ThermoRow) -> Result<()> {
        Ok(())
    }
    /// Every `dump_every` steps (when > 0).
    fn dump(&mut self, _engine: &Engine<D>) -> Result<()> {
        Ok(())
    }
    /// Every halt-test interval, with the state consistent and checked; may save a checkpoint.
    fn checkpoint(&mut self, _engine: &Engine<D>) -> Result<()> {
        Ok(())
    }
}

/// An observer that does nothing.
pub struct Silent;
impl<const D: usize> Observer<D> for Silent {}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The halt criteria were met (otherwise the step limit was reached).
    pub halted: bool,
    pub steps: u64,
    pub final_row: ThermoRow,
    pub neighbor_builds: u64,
    pub timing: Timing,
    /// Wall time of this process's part of the run, in seconds.
    pub wall: f64,
    pub dt_limit: f64,
}
