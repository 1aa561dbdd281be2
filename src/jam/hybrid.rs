//! The two-stage route: the paper's damped dynamics under the barostat until the kinetic energy
//! per particle falls below a loose threshold (`handover_ke`), then the enthalpy minimiser from
//! that state to force balance at the applied stress.
//!
//! Why two stages. The minimiser started from a dilute file finds a jammed state of the same
//! landscape, but not the one the paper's dynamics reaches: in 2d (β = 2.5, λ = 32) its ρ is
//! 0.0037 lower, seed by seed, because the paper's compression carries the particles' inertia
//! into the final rearrangements and a minimiser has none. The dynamics decides *which* state is
//! reached long before it is at rest; what it spends its last kinetic-energy decades on is
//! settling into that state, which the minimiser does in a few thousand evaluations. Measured
//! (docs/BENCHMARKS.md, "Where the 2d bias comes from"): handing over at KE/N = 10⁻⁸ gives the
//! paper's states to −0.00003 ± 0.00002 in ρ, at 10⁻⁶ −0.0008.
//!
//! The first stage runs in `output/dynamics/` with the chosen engine (native or LAMMPS) and
//! leaves there the files of a paper-protocol jam; the second writes the output folder as
//! `--protocol minimize` does. Resuming continues whichever stage was in flight: a finished first
//! stage (its `summary.json`) is not run again.

use std::path::Path;

use super::{EngineChoice, JamRun, Method, Stage, Summary};
use crate::error::{Error, Result};
use crate::lammps::particles::ReadOptions;

/// The folder of the first stage.
pub const DYNAMICS_DIR: &str = "dynamics";

pub(super) fn run(job: &JamRun) -> Result<Summary> {
    let h = job.handover_ke;
    if !(h.is_finite() && h > 0.0) {
        return Err(Error::Param(format!(
            "--handover-ke {h}: the kinetic energy per particle at which the dynamics hands over \
             must be > 0 (1e-8 reproduces the paper's states)"
        )));
    }
    let stage_dir = job.output.join(DYNAMICS_DIR);
    let mut first = job.clone();
    first.output = stage_dir.clone();
    first.method = Method::Paper;
    for p in [&mut first.protocol.two, &mut first.protocol.three] {
        if h < p.tol_ke {
            return Err(Error::Param(format!(
                "--handover-ke {h} is below --tol-ke {}: the dynamics would run past the paper's \
                 own halt; use --protocol paper",
                p.tol_ke
            )));
        }
        p.tol_ke = h;
    }
    let dynamics = if job.resume && stage_dir.join("summary.json").is_file() {
        eprintln!("the dynamics stage in {} is done", stage_dir.display());
        read_stage(&stage_dir.join("summary.json"))?
    } else {
        std::fs::create_dir_all(&stage_dir).map_err(|e| Error::io(&stage_dir, e))?;
        let s = match job.engine {
            EngineChoice::Rust => super::native::run(&first)?,
            EngineChoice::Lammps2021 => {
                super::lammps::run(&first, crate::lammps::runner::Target::Lammps2021)?
            }
            EngineChoice::Lammps2024 => {
                super::lammps::run(&first, crate::lammps::runner::Target::Lammps2024)?
            }
        };
        crate::output::write_json(&stage_dir.join("summary.json"), &s)?;
        Stage::of(&s)
    };
    if !dynamics.halted {
        // no hand-over from a state the dynamics did not bring near rest: say where it stopped
        let mut s = stopped_in_dynamics(job, &dynamics);
        s.dynamics = Some(dynamics);
        return Ok(s);
    }
    let mut second = job.clone();
    second.engine = EngineChoice::Rust;
    second.method = Method::Minimize;
    second.input = stage_dir.join("final.data");
    second.read = ReadOptions::default();
    second.masses = None;
    second.protocol.two.dump_every = 0;
    second.protocol.three.dump_every = 0;
    let mut s = super::minimize::run(&second)?;
    s.protocol = Method::Hybrid;
    s.engine = job.engine;
    s.wall_seconds += dynamics.wall_seconds;
    s.wall_seconds_total = s
        .wall_seconds_total
        .zip(dynamics.wall_seconds_total)
        .map(|(a, b)| a + b);
    s.files.push(format!("{DYNAMICS_DIR}/"));
    s.dynamics = Some(dynamics);
    Ok(s)
}

/// The first stage's record from its `summary.json`.
fn read_stage(path: &Path) -> Result<Stage> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| {
        Error::Param(format!(
            "{}: not the summary of a dynamics stage ({e}); remove the folder to run the stage \
             again",
            path.display()
        ))
    })
}

/// The summary of a route that stopped in its first stage (the stage's --max-steps).
fn stopped_in_dynamics(job: &JamRun, d: &Stage) -> Summary {
    let mut s = Summary::base(
        job,
        Method::Hybrid,
        d.barostat.clone(),
        d.dim,
        d.particles,
        job.protocol.get(d.dim).clone(),
        &[DYNAMICS_DIR],
    );
    s.halted = false;
    s.steps = 0;
    s.rho = d.rho;
    s.ke_per_particle = d.ke_per_particle;
    s.pressure = d.pressure.clone();
    s.wall_seconds = d.wall_seconds;
    s.wall_seconds_total = d.wall_seconds_total;
    s
}
