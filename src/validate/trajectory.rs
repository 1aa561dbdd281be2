//! Two engines, one data file, the same steps: forces, pressure tensor, box and positions
//! compared every `every` steps.
//!
//! The native engine is driven step by step; a LAMMPS engine runs
//! [`crate::lammps::deck::trajectory_deck`], which prints the virial pressure tensor and the box
//! with 17 digits and dumps diameters, positions, velocities and forces at the same steps. For
//! each quantity the report gives the largest and the final deviation and the first step at which
//! it exceeded the tolerance:
//! forces `max_i |ΔF_i| / (p D_i^(d−1))` with `p = max |P_αα|` (the force scale each particle
//! carries), pressure `max |ΔP_αβ| / max |P_αβ|`, box
//! `max(|Δl|, |Δtilt|)`, positions `max_i |Δr_i| / D_min` (minimum image).

use std::collections::HashMap;

use serde::Serialize;

use crate::cell::Vector;
use crate::dem::{BarostatKind, Engine, EngineOptions};
use crate::error::{Error, Result};
use crate::lammps::deck::trajectory_deck;
use crate::lammps::runner::{Lammps, Target};
use crate::packing::Packing;
use crate::protocol::JamParams;
use crate::validate::engines::{EngineKind, EngineSpec};

/// How far one quantity is apart between the engines.
#[derive(Clone, Debug, Serialize)]
pub struct Deviation {
    pub quantity: String,
    /// Largest deviation over the run (its meaning is in `measure`).
    pub max_deviation: f64,
    /// Deviation at the last compared step.
    pub final_deviation: f64,
    pub tolerance: f64,
    /// First step at which the deviation exceeded the tolerance.
    pub exceeds_since: Option<u64>,
    pub measure: String,
}

/// One compared step: the deviation of each quantity.
#[derive(Clone, Debug, Serialize)]
pub struct StepDeviation {
    pub step: u64,
    pub forces: f64,
    pub pressure: f64,
    pub box_: f64,
    pub positions: f64,
}

/// The whole comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Validation {
    pub dim: usize,
    pub particles: usize,
    pub steps: u64,
    pub every: u64,
    pub barostat: String,
    /// The two engines, with the LAMMPS version where one ran.
    pub engines: [String; 2],
    /// LAMMPS version of the first LAMMPS engine ("" when both are native).
    pub lammps: String,
    pub comparisons: Vec<Deviation>,
    pub series: Vec<StepDeviation>,
}

impl Validation {
    /// True when every quantity stayed within its tolerance.
    pub fn agrees(&self) -> bool {
        self.comparisons.iter().all(|c| c.exceeds_since.is_none())
    }

    /// A plain-text table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{}d, N = {}, {} steps with {}: {} against {}\n{:<12} {:>12} {:>12} {:>10}  {}\n",
            self.dim,
            self.particles,
            self.steps,
            self.barostat,
            self.engines[0],
            self.engines[1],
            "quantity",
            "max dev",
            "final dev",
            "tolerance",
            "verdict"
        );
        for c in &self.comparisons {
            let verdict = match c.exceeds_since {
                None => "agree".to_string(),
                Some(k) => format!("DIFFER since step {k}"),
            };
            s += &format!(
                "{:<12} {:>12.3e} {:>12.3e} {:>10.1e}  {verdict}  ({})\n",
                c.quantity, c.max_deviation, c.final_deviation, c.tolerance, c.measure
            );
        }
        s
    }
}

/// What an engine reports at one compared step (positions and forces in packing order).
struct Sample<const D: usize> {
    step: u64,
    pressure: [f64; 6],
    /// Lengths, then tilts (xy; or xy, xz, yz).
    box_: Vec<f64>,
    positions: Vec<Vector<D>>,
    forces: Vec<Vector<D>>,
}

/// The LAMMPS build that runs `barostat` when the engines are not named.
pub fn target_for(barostat: BarostatKind) -> Target {
    match barostat {
        BarostatKind::DeformPressure => Target::Lammps2024,
        _ => Target::Lammps2021,
    }
}

fn run_native<const D: usize>(
    packing: &Packing<D>,
    params: &JamParams,
    spec: &EngineSpec,
    barostat: BarostatKind,
    steps: u64,
    every: u64,
) -> Result<Vec<Sample<D>>> {
    let opts = EngineOptions {
        barostat,
        tilt_cap: spec.tilt_cap(),
        ..Default::default()
    };
    let mut e = Engine::new(packing, params, &opts)?;
    let mut out = Vec::new();
    loop {
        let d = e.domain();
        let mut box_: Vec<f64> = (0..D).map(|a| d.prd(a)).collect();
        let tilts: &[usize] = if D == 3 { &[0, 1, 2] } else { &[0] };
        box_.extend(tilts.iter().map(|&k| d.tilt[k]));
        out.push(Sample {
            step: e.step(),
            pressure: e.pressure(),
            box_,
            positions: e.packing()?.positions,
            forces: e.forces(),
        });
        if e.step() >= steps {
            return Ok(out);
        }
        e.advance(every)?;
    }
}

fn run_lammps<const D: usize>(
    packing: &Packing<D>,
    params: &JamParams,
    target: Target,
    barostat: BarostatKind,
    steps: u64,
    every: u64,
) -> Result<(Vec<Sample<D>>, String)> {
    if barostat == BarostatKind::DeformPressure && target == Target::Lammps2021 {
        return Err(Error::Param(
            "the deform-pressure barostat is LAMMPS ≥ 2024's fix deform/pressure; compare it \
             with lammps-2024, or use --barostat deform-variable for lammps-2021"
                .into(),
        ));
    }
    let lmp = Lammps::find(target)?;
    let dir = tempfile::tempdir().map_err(|e| Error::io(std::env::temp_dir(), e))?;
    crate::lammps::data::write_data(&dir.path().join("data.in"), packing, "powerjam validate")?;
    let d_min = packing
        .diameters
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let d_max = packing.diameters.iter().cloned().fold(0.0, f64::max);
    let deck = trajectory_deck(D, params, d_min, d_max, barostat, steps, every);
    let out = lmp.run(&deck, dir.path(), &[], 1)?;
    let thermo = out
        .thermo
        .first()
        .ok_or_else(|| Error::External("LAMMPS printed no thermo output".into()))?;
    let index: HashMap<u64, usize> = packing
        .ids
        .iter()
        .enumerate()
        .map(|(i, &id)| (id, i))
        .collect();
    let dump = dir.path().join("out.dump");
    let mut frames = crate::lammps::dump::DumpReader::open(&dump)?;
    let tilt_cols: &[usize] = if D == 3 { &[10, 11, 12] } else { &[10] };
    let mut samples = Vec::new();
    for row in &thermo.rows {
        let frame = frames.next_frame()?.ok_or_else(|| {
            Error::External(format!(
                "LAMMPS dumped fewer frames than thermo rows in {}",
                dump.display()
            ))
        })?;
        let (pk, extra) = frame.packing_dim::<D>()?;
        let col = |name: &str| -> Result<&Vec<f64>> {
            extra
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, v)| v)
                .ok_or_else(|| Error::External(format!("the dump lacks column {name}")))
        };
        let fcols: Vec<&Vec<f64>> = ["fx", "fy", "fz"][..D]
            .iter()
            .map(|c| col(c))
            .collect::<Result<_>>()?;
        let mut positions = vec![Vector::<D>::zeros(); packing.len()];
        let mut forces = vec![Vector::<D>::zeros(); packing.len()];
        for (k, id) in pk.ids.iter().enumerate() {
            let i = *index.get(id).ok_or_else(|| {
                Error::External(format!("LAMMPS reports an unknown atom id {id}"))
            })?;
            positions[i] = pk.positions[k];
            forces[i] = Vector::<D>::from_fn(|a, _| fcols[a][k]);
        }
        let mut pressure = [0.0; 6];
        pressure.copy_from_slice(&row[1..7]);
        let mut box_: Vec<f64> = (0..D).map(|a| row[7 + a]).collect();
        box_.extend(tilt_cols.iter().map(|&c| row[c]));
        samples.push(Sample {
            step: row[0] as u64,
            pressure,
            box_,
            positions,
            forces,
        });
    }
    Ok((samples, lmp.version.clone()))
}

fn run_engine<const D: usize>(
    packing: &Packing<D>,
    base: &JamParams,
    spec: &EngineSpec,
    barostat: BarostatKind,
    steps: u64,
    every: u64,
) -> Result<(Vec<Sample<D>>, String)> {
    let params = spec.params(base);
    match spec.kind.target() {
        None => Ok((
            run_native(packing, &params, spec, barostat, steps, every)?,
            format!("{} (tilt cap {})", spec.label, spec.tilt_cap().name()),
        )),
        Some(t) => {
            let (s, v) = run_lammps(packing, &params, t, barostat, steps, every)?;
            Ok((s, format!("{} (LAMMPS {v})", spec.label)))
        }
    }
}

fn deviation(name: &str, series: &[(u64, f64)], tol: f64, measure: &str) -> Deviation {
    Deviation {
        quantity: name.into(),
        max_deviation: series.iter().map(|s| s.1).fold(0.0, f64::max),
        final_deviation: series.last().map(|s| s.1).unwrap_or(0.0),
        tolerance: tol,
        exceeds_since: series.iter().find(|s| !(s.1 <= tol)).map(|s| s.0),
        measure: measure.into(),
    }
}

/// Runs engines `a` and `b` for `steps` steps from `packing` and compares them every `every`
/// steps.
#[allow(clippy::too_many_arguments)]
pub fn validate<const D: usize>(
    packing: &Packing<D>,
    params: &JamParams,
    a: &EngineSpec,
    b: &EngineSpec,
    barostat: BarostatKind,
    steps: u64,
    every: u64,
    tolerance: f64,
) -> Result<Validation> {
    if every == 0 || steps % every != 0 {
        return Err(Error::Param(format!(
            "--every {every} must divide --steps {steps}"
        )));
    }
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(Error::Param(format!(
            "--tolerance {tolerance} must be a non-negative number"
        )));
    }
    let (sa, la) = run_engine(packing, params, a, barostat, steps, every)?;
    let (sb, lb) = run_engine(packing, params, b, barostat, steps, every)?;
    if sa.len() != sb.len() || sa.iter().zip(&sb).any(|(x, y)| x.step != y.step) {
        return Err(Error::External(format!(
            "the engines reported different steps ({} and {} samples)",
            sa.len(),
            sb.len()
        )));
    }
    let d_min = packing
        .diameters
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let slots = crate::dem::ThermoRow::pressure_slots(D);
    let mut series = Vec::new();
    for (x, y) in sa.iter().zip(&sb) {
        let pscale = slots
            .iter()
            .map(|&k| x.pressure[k].abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let pd = slots
            .iter()
            .map(|&k| (x.pressure[k] - y.pressure[k]).abs() / pscale)
            .fold(0.0, f64::max);
        let bd = x
            .box_
            .iter()
            .zip(&y.box_)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max);
        // each particle's force on the scale it carries, p D^(d−1): a jammed state's net forces
        // are cancellations of much larger contact forces
        let pscale_diag = (0..D)
            .map(|k| x.pressure[k].abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let fd = x
            .forces
            .iter()
            .zip(&y.forces)
            .zip(&packing.diameters)
            .map(|((u, v), &dia)| (u - v).norm() / (pscale_diag * dia.powi(D as i32 - 1)))
            .fold(0.0, f64::max);
        // wrapped positions of the two engines may sit a lattice vector apart: of the current
        // cell, which has moved away from the start cell
        let cell = crate::cell::Cell::<D>::new(
            Vector::<D>::zeros(),
            Vector::<D>::from_fn(|a, _| x.box_[a]),
            &x.box_[D..],
        )?;
        let xd = x
            .positions
            .iter()
            .zip(&y.positions)
            .map(|(u, v)| cell.minimum_image(&(u - v)).norm() / d_min)
            .fold(0.0, f64::max);
        series.push(StepDeviation {
            step: x.step,
            forces: fd,
            pressure: pd,
            box_: bd,
            positions: xd,
        });
    }
    let pick = |f: fn(&StepDeviation) -> f64| -> Vec<(u64, f64)> {
        series.iter().map(|s| (s.step, f(s))).collect()
    };
    let lammps = if a.kind != EngineKind::Rust {
        la.clone()
    } else if b.kind != EngineKind::Rust {
        lb.clone()
    } else {
        String::new()
    };
    Ok(Validation {
        dim: D,
        particles: packing.len(),
        steps,
        every,
        barostat: barostat.name().into(),
        engines: [la, lb],
        lammps,
        comparisons: vec![
            deviation(
                "pressure",
                &pick(|s| s.pressure),
                tolerance,
                "max |ΔP_αβ| / max |P_αβ|",
            ),
            deviation(
                "forces",
                &pick(|s| s.forces),
                tolerance,
                "max_i |ΔF_i| / (p D_i^(d−1)), p = max |P_αα|",
            ),
            deviation("box", &pick(|s| s.box_), tolerance, "max |Δl|, |Δtilt|"),
            deviation(
                "positions",
                &pick(|s| s.positions),
                tolerance,
                "max |Δr_i| / D_min",
            ),
        ],
        series,
    })
}
