//! Side-by-side validation of the two engines on one data file (DESIGN §8).
//!
//! The native engine and LAMMPS run the same steps from the same state with the same barostat
//! (`deform-variable` against LAMMPS 29Sep2021, `deform-pressure` against LAMMPS ≥ 2024, or a
//! fixed box); LAMMPS prints the pressure tensor and the box every `every` steps with 17 digits
//! and writes its final state. [`Validation`] compares, step by step, the pressure tensor
//! (relative to its largest component), the box (lengths and tilts) and, at the end, every
//! position (minimum image, over the smallest diameter), and says for each quantity how far
//! apart the engines are and from which step on they differ by more than the tolerance. Both
//! engines sum pair forces in different orders, so they agree to round-off at first and then
//! separate as fast as the dynamics amplifies differences (chaotically, once contacts
//! rearrange): the step where a quantity leaves the tolerance is a property of the trajectory,
//! not necessarily a disagreement of the models.

use serde::Serialize;

use crate::dem::{BarostatKind, Engine, EngineOptions};
use crate::error::{Error, Result};
use crate::lammps::deck::collection_bounds;
use crate::lammps::runner::{Lammps, Target};
use crate::output::fmt_f64;
use crate::packing::Packing;
use crate::protocol::JamParams;

/// A LAMMPS deck that runs `steps` steps (`run 0` for 0) of the engine's force law and
/// integrator on `data.in`, with the box control of `barostat`, printing `Step`, the virial
/// pressure tensor `c_P[1..6]` and the box every `every` steps with %.17g, dumping positions,
/// velocities and forces to `out.dump` at the same steps, and writing the final state to
/// `out.data`. Target: 2021 for `None` and `DeformVariable`, ≥ 2024 for `DeformPressure`.
pub fn trajectory_deck(
    dim: usize,
    params: &JamParams,
    d_min: f64,
    d_max: f64,
    barostat: BarostatKind,
    steps: u64,
    every: u64,
) -> String {
    let f = fmt_f64;
    let bounds: Vec<String> = collection_bounds(d_min, d_max)
        .iter()
        .map(|&x| f(x))
        .collect();
    let mut s = format!(
        "units lj\natom_style sphere\ndimension {dim}\nboundary p p p\nread_data data.in\n\
         neighbor {} multi\nneigh_modify delay 0 every 1 check yes collection/interval {} {}\n\
         comm_modify mode multi vel yes reduce/multi\n\
         pair_style gran/hooke {} 0.0 {} 0.0 0.0 0{}\npair_coeff * *\ntimestep {}\n\
         compute P all pressure NULL virial\nfix pv all ave/time 1 1 1 c_P[*]\n",
        f(params.skin),
        bounds.len(),
        bounds.join(" "),
        f(params.kn),
        f(params.gamma_n),
        if params.limit_damping {
            " limit_damping"
        } else {
            ""
        },
        f(params.dt)
    );
    s += if dim == 2 {
        "fix 1 all nve/sphere disc\nfix 2 all enforce2d\n"
    } else {
        "fix 1 all nve/sphere\n"
    };
    let lengths: Vec<(&str, &str, usize)> = [("x", "lx", 1), ("y", "ly", 2), ("z", "lz", 3)]
        .into_iter()
        .take(dim)
        .collect();
    let tilts: Vec<(&str, &str, usize)> = if dim == 3 {
        vec![("xy", "ly", 4), ("xz", "lz", 5), ("yz", "lz", 6)]
    } else {
        vec![("xy", "ly", 4)]
    };
    match barostat {
        BarostatKind::None => {}
        BarostatKind::DeformVariable => {
            s += &format!(
                "variable pa equal {}\nvariable g equal 1.0/({}*{})\nvariable rmax equal {}\n",
                f(params.pressure),
                f(params.tau),
                f(params.pressure),
                f(params.rate_max)
            );
            let mut args = String::new();
            let all = lengths.iter().map(|&(n, l, k)| (n, l, k, false));
            for (name, l, k, tilt) in all.chain(tilts.iter().map(|&(n, l, k)| (n, l, k, true))) {
                let err = if tilt {
                    format!("c_P[{k}]*v_g")
                } else {
                    format!("(c_P[{k}]-v_pa)*v_g")
                };
                let cur = if tilt {
                    name.to_string()
                } else {
                    l.to_string()
                };
                s += &format!(
                    "variable e{name} equal 0.5*(abs({err}+v_rmax)-abs({err}-v_rmax))\n\
                     variable r{name} equal {l}*v_e{name}\nvariable {name}0 equal $({cur})\n\
                     variable d{name} equal {cur}-v_{name}0+dt*v_r{name}\n"
                );
                args += &format!(" {name} variable v_d{name} v_r{name}");
            }
            s += &format!("fix 3 all deform 1{args} remap x flip no\n");
        }
        BarostatKind::DeformPressure => {
            let mut args = String::new();
            for (a, _, _) in &lengths {
                args += &format!(" {a} pressure ${{pa}} ${{gain}}");
            }
            for (t, _, _) in &tilts {
                args += &format!(" {t} pressure 0.0 ${{gain}}");
            }
            s += &format!(
                "variable pa index {}\nvariable tau index {}\nvariable gain equal 1.0/(${{tau}}*${{pa}})\n\
                 fix 3 all deform/pressure 1{args} max/rate {} normalize/pressure no remap x flip no units box\n\
                 fix_modify 3 press P\n",
                f(params.pressure),
                f(params.tau),
                f(params.rate_max)
            );
        }
    }
    s += "thermo_style custom step c_P[1] c_P[2] c_P[3] c_P[4] c_P[5] c_P[6] lx ly lz xy xz yz\n\
          thermo_modify norm no format float %.17g\n";
    s += &format!(
        "thermo {every}\ndump d all custom {every} out.dump id x y z vx vy vz fx fy fz\n\
         dump_modify d format float %.17g sort id\nrun {steps}\nwrite_data out.data nocoeff\n"
    );
    s
}

/// The LAMMPS build that runs `barostat`.
pub fn target_for(barostat: BarostatKind) -> Target {
    match barostat {
        BarostatKind::DeformPressure => Target::Lammps2024,
        _ => Target::Lammps2021,
    }
}

/// How far one quantity is apart between the engines.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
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

/// One compared step.
#[derive(Clone, Debug, Serialize)]
pub struct StepDeviation {
    pub step: u64,
    pub pressure: f64,
    pub box_: f64,
}

/// The whole comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Validation {
    pub dim: usize,
    pub particles: usize,
    pub steps: u64,
    pub every: u64,
    pub barostat: String,
    pub lammps: String,
    pub comparisons: Vec<Comparison>,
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
            "{}d, N = {}, {} steps with {} against LAMMPS {}\n{:<12} {:>12} {:>12} {:>10}  {}\n",
            self.dim,
            self.particles,
            self.steps,
            self.barostat,
            self.lammps,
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

fn comparison(name: &str, series: &[(u64, f64)], tol: f64, measure: &str) -> Comparison {
    Comparison {
        quantity: name.into(),
        max_deviation: series.iter().map(|s| s.1).fold(0.0, f64::max),
        final_deviation: series.last().map(|s| s.1).unwrap_or(0.0),
        tolerance: tol,
        exceeds_since: series.iter().find(|s| !(s.1 <= tol)).map(|s| s.0),
        measure: measure.into(),
    }
}

/// Runs both engines `steps` steps from `packing` and compares them every `every` steps.
pub fn validate<const D: usize>(
    packing: &Packing<D>,
    params: &JamParams,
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
    let lmp = Lammps::find(target_for(barostat))?;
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
    let opts = EngineOptions {
        barostat,
        ..Default::default()
    };
    let mut e = Engine::new(packing, params, &opts)?;
    let pslots = crate::dem::ThermoRow::pressure_slots(D);
    let mut dp = Vec::new();
    let mut db = Vec::new();
    let mut series = Vec::new();
    for row in &thermo.rows {
        let step = row[0] as u64;
        if step > e.step() {
            e.advance(step - e.step())?;
        }
        let p = e.pressure();
        let scale = pslots
            .iter()
            .map(|&k| p[k].abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let pd = pslots
            .iter()
            .map(|&k| (p[k] - row[1 + k]).abs() / scale)
            .fold(0.0, f64::max);
        let d = e.domain();
        let mut bd = 0.0f64;
        for a in 0..D {
            bd = bd.max((d.prd(a) - row[7 + a]).abs());
        }
        let tilt_cols: &[(usize, usize)] = if D == 3 {
            &[(0, 10), (1, 11), (2, 12)]
        } else {
            &[(0, 10)]
        };
        for &(k, c) in tilt_cols {
            bd = bd.max((d.tilt[k] - row[c]).abs());
        }
        dp.push((step, pd));
        db.push((step, bd));
        series.push(StepDeviation {
            step,
            pressure: pd,
            box_: bd,
        });
    }
    let theirs = crate::lammps::data::read_data_dim::<D>(&dir.path().join("out.data"))?;
    let ours = e.packing()?;
    let mut by_id = std::collections::HashMap::new();
    for (i, id) in theirs.ids.iter().enumerate() {
        by_id.insert(*id, i);
    }
    let mut xd = 0.0f64;
    for i in 0..ours.len() {
        let j = *by_id
            .get(&ours.ids[i])
            .ok_or_else(|| Error::External(format!("LAMMPS lost atom id {}", ours.ids[i])))?;
        let dr = ours
            .cell
            .minimum_image(&(ours.positions[i] - theirs.positions[j]));
        xd = xd.max(dr.norm() / d_min);
    }
    Ok(Validation {
        dim: D,
        particles: packing.len(),
        steps,
        every,
        barostat: barostat.name().into(),
        lammps: lmp.version.clone(),
        comparisons: vec![
            comparison("pressure", &dp, tolerance, "max |ΔP_αβ| / max |P_αβ|"),
            comparison("box", &db, tolerance, "max |Δl|, |Δtilt|"),
            comparison(
                "positions",
                &[(steps, xd)],
                tolerance,
                "max |Δr| / D_min at the end",
            ),
        ],
        series,
    })
}
