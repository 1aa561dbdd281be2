//! The whole life of a jam, in one call: [`run`] starts from a particle file (or resumes from the
//! checkpoint in the output folder), takes the chosen route to its halt, and leaves the same
//! files whichever route it took.
//!
//! Routes ([`Route`]):
//! - **paper**: the paper's protocol in the native engine — damped dynamics of the elastic and
//!   dissipative contact force under the Berendsen-style barostat, halted when every stress
//!   component is within `tol_p` of its target and the kinetic energy per particle is below
//!   `tol_ke` ([`crate::dem`]);
//! - **minimize**: enthalpy minimisation `U + p_a V` with the cell as degrees of freedom,
//!   halted on the stresses and on max_i |F_i| / (p_a D_i^(d−1)) ([`crate::dem::minimize`]);
//! - **hybrid**: the paper's dynamics (native or LAMMPS) to a loose kinetic-energy halt, then
//!   the minimiser from there ([`hybrid`]): the paper's states, without the dynamics' last decades;
//! - **LAMMPS**: the paper's protocol in either LAMMPS build, through the decks of
//!   [`crate::lammps::deck`].
//!
//! The output folder holds `thermo.csv`, `final.data` and `final.dump` (the jammed state),
//! `traj.dump` (paper route, every `dump_every` steps) and `summary.json` ([`Summary`]). The
//! native routes also keep `checkpoint.bin`, rewritten atomically every `checkpoint_every`
//! seconds; a run with `resume` continues from it and ends in the same state, bit for bit, as a
//! run that was never interrupted (with the same thread count). The final state is a checkpoint
//! too, so resuming a finished run changes nothing.
//!
//! Masses do not enter the static force balance, only the speed of the damped dynamics:
//! [`JamRun::masses`] replaces the file's per-atom densities before a dynamics run (the
//! surface masses of [`Masses::Surface`] are the fast choice at broad size ratios).

pub mod hybrid;
mod lammps;
mod minimize;
pub use minimize::LEAN_CHECKPOINT;
mod native;
mod tables;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::dem::minimize::{FreeParticles, MinimizeParams, MinimizeTiming};
use crate::dem::{EngineOptions, Timing};
use crate::error::{Error, Result};
use crate::lammps::deck::NeighborStyle;
use crate::lammps::particles::ReadOptions;
use crate::packing::Masses;
use crate::protocol::JamParams;

pub use tables::{write_minimize_csv, write_thermo_csv};

/// Which engine runs the protocol.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
pub enum EngineChoice {
    /// The native engine (this program).
    #[value(name = "rust")]
    Rust,
    /// Debian's LAMMPS 29Sep2021 with the fix-deform-variable deck.
    #[value(name = "lammps-2021")]
    Lammps2021,
    /// LAMMPS ≥ 2024 with the fix-deform/pressure deck.
    #[value(name = "lammps-2024")]
    Lammps2024,
}

/// How the native engine reaches the jammed state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The paper's protocol: damped dynamics under the barostat, halted on pressure and KE.
    Paper,
    /// Enthalpy minimisation with the cell as degrees of freedom (preconditioned L-BFGS),
    /// halted on the stresses and the force balance of every particle.
    Minimize,
    /// The paper's dynamics to KE/N < --handover-ke, then the minimiser (the paper's states,
    /// faster).
    Hybrid,
}

/// The protocol in each dimension: the particle file (or the checkpoint) decides which applies,
/// and the defaults that depend on the dimension (the barostat's τ) differ.
#[derive(Clone, Debug)]
pub struct Protocols {
    pub two: JamParams,
    pub three: JamParams,
}

impl Protocols {
    /// The paper's protocol at pressure `p_a` in both dimensions.
    pub fn paper(pressure: f64) -> Self {
        Protocols {
            two: JamParams::paper(2, pressure),
            three: JamParams::paper(3, pressure),
        }
    }

    /// The parameters for a `dim`-dimensional packing.
    pub fn get(&self, dim: usize) -> &JamParams {
        if dim == 2 {
            &self.two
        } else {
            &self.three
        }
    }
}

/// Everything a jam needs: where to read, where to write, which route and its settings.
#[derive(Clone, Debug)]
pub struct JamRun {
    /// LAMMPS data file or dump to start from (unused when resuming from a checkpoint).
    pub input: PathBuf,
    /// How to read it (frame, dimension override).
    pub read: ReadOptions,
    /// Output folder (created when missing).
    pub output: PathBuf,
    pub engine: EngineChoice,
    /// Route of the native engine.
    pub method: Method,
    /// The damped-dynamics protocol (paper and LAMMPS routes; its pressure, tolerances and skin
    /// are also those of a minimisation's summary).
    pub protocol: Protocols,
    /// The minimiser's settings (minimize route).
    pub minimize: MinimizeParams,
    /// Native engine options (barostat, threads, blow-up threshold, tilt cap).
    pub options: EngineOptions,
    /// Replace the file's per-atom densities before a dynamics run.
    pub masses: Option<Masses>,
    /// Kinetic energy per particle at which the hybrid route's dynamics hands over to the
    /// minimiser.
    pub handover_ke: f64,
    /// Seconds between checkpoints of the native routes.
    pub checkpoint_every: f64,
    /// Continue from `output/checkpoint.bin` when it exists (its stored settings win, but for
    /// the `resume_*` ones below: the budgets, the free-particle choice and the force tolerance).
    pub resume: bool,
    /// On resume, a step budget that replaces the checkpoint's (the dynamics routes), so that a
    /// run stopped at its `--max-steps` goes on; the path is the same, only where it stops moves.
    pub resume_max_steps: Option<u64>,
    /// On resume, an evaluation budget that replaces the checkpoint's (the minimiser).
    pub resume_max_evaluations: Option<u64>,
    /// On resume, the minimiser's treatment of particles without contacts, replacing the
    /// checkpoint's (the checkpoints the resumed run writes keep the new choice).
    pub resume_free_particles: Option<FreeParticles>,
    /// On resume, the minimiser's force tolerance, replacing the checkpoint's; a halted state is
    /// tested again against it (a tighter one goes on, a looser one halts where it passes).
    pub resume_tol_f: Option<f64>,
    /// LAMMPS neighbor style (LAMMPS routes).
    pub neighbor: NeighborStyle,
    /// MPI ranks (LAMMPS routes).
    pub ranks: usize,
}

impl JamRun {
    /// The paper's protocol at pressure `p_a` in the native engine, one thread, from `input`
    /// into `output`: the defaults of `powerjam jam`.
    pub fn new(input: impl Into<PathBuf>, output: impl Into<PathBuf>, pressure: f64) -> Self {
        JamRun {
            input: input.into(),
            read: ReadOptions::default(),
            output: output.into(),
            engine: EngineChoice::Rust,
            method: Method::Paper,
            protocol: Protocols::paper(pressure),
            minimize: MinimizeParams::for_jam(&JamParams::paper(3, pressure)),
            options: EngineOptions::default(),
            masses: None,
            handover_ke: DEFAULT_HANDOVER_KE,
            checkpoint_every: 60.0,
            resume: false,
            resume_max_steps: None,
            resume_max_evaluations: None,
            resume_free_particles: None,
            resume_tol_f: None,
            neighbor: NeighborStyle::Multi,
            ranks: 1,
        }
    }

    fn checkpoint_path(&self) -> PathBuf {
        self.output.join("checkpoint.bin")
    }
}

/// The hybrid route's default hand-over: at 10⁻⁸ the minimiser ends in the paper's states
/// (2d β = 2.5, λ = 32: paired ρ −0.00003 ± 0.00002), at 10⁻⁶ 0.0008 below them.
pub const DEFAULT_HANDOVER_KE: f64 = 1e-8;

/// The first stage of the hybrid route, as its `dynamics/summary.json` records it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Stage {
    pub barostat: String,
    pub dim: usize,
    pub particles: usize,
    pub halted: bool,
    pub steps: u64,
    pub rho: f64,
    pub ke_per_particle: f64,
    pub pressure: Vec<f64>,
    pub wall_seconds: f64,
    /// The stage's wall time across resumes (absent where it is not known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_seconds_total: Option<f64>,
}

impl Stage {
    fn of(s: &Summary) -> Stage {
        Stage {
            barostat: s.barostat.clone(),
            dim: s.dim,
            particles: s.particles,
            halted: s.halted,
            steps: s.steps,
            rho: s.rho,
            ke_per_particle: s.ke_per_particle,
            pressure: s.pressure.clone(),
            wall_seconds: s.wall_seconds,
            wall_seconds_total: s.wall_seconds_total,
        }
    }
}

/// The wall time of a run across the processes that resumed it. Each checkpoint records the
/// time so far in its metadata (`wall_seconds`); a run resumed from a checkpoint without it
/// (written before the count existed) does not know its earlier share, and says so by
/// reporting no total rather than a short one.
///
/// A finished run stops its clock before it writes its last checkpoint, so that the checkpoint
/// and the summary carry the same total: a resumption of the finished run then reports at
/// least that total, never the total less the time the last checkpoint took to write.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RunClock {
    start: std::time::Instant,
    before: Option<f64>,
    /// When the clock was stopped (the total counts up to then).
    stopped_at: Option<std::time::Instant>,
}

impl RunClock {
    /// A run that starts now.
    pub(crate) fn fresh() -> Self {
        RunClock {
            start: std::time::Instant::now(),
            before: Some(0.0),
            stopped_at: None,
        }
    }

    /// A run resumed from a checkpoint with metadata `meta`.
    pub(crate) fn resumed(meta: &serde_json::Value) -> Self {
        RunClock {
            start: std::time::Instant::now(),
            before: meta.get("wall_seconds").and_then(|v| v.as_f64()),
            stopped_at: None,
        }
    }

    /// Stops the clock: from now on the total is the time up to this call.
    pub(crate) fn stop(&mut self) {
        self.stopped_at = Some(std::time::Instant::now());
    }

    /// Wall time of the whole run so far.
    pub(crate) fn total(&self) -> Option<f64> {
        let end = self.stopped_at.unwrap_or_else(std::time::Instant::now);
        self.before
            .map(|b| b + end.duration_since(self.start).as_secs_f64())
    }

    /// `meta` with the time so far added (left out where it is not known).
    pub(crate) fn stamp(&self, mut meta: serde_json::Value) -> serde_json::Value {
        if let (Some(t), Some(m)) = (self.total(), meta.as_object_mut()) {
            m.insert("wall_seconds".into(), t.into());
        }
        meta
    }
}

/// What `summary.json` holds.
#[derive(Debug, Serialize)]
pub struct Summary {
    pub engine: EngineChoice,
    pub protocol: Method,
    pub barostat: String,
    pub dim: usize,
    pub particles: usize,
    pub halted: bool,
    /// Steps of the dynamics, iterations of the minimiser (hybrid: of the minimiser; the
    /// dynamics' steps are in `dynamics`).
    pub steps: u64,
    /// Packing fraction ρ of the final state.
    pub rho: f64,
    pub ke_per_particle: f64,
    /// The stress components the halt tests (xx, yy, xy in 2d; xx, yy, zz, xy, xz, yz in 3d).
    pub pressure: Vec<f64>,
    /// Wall time of this process.
    pub wall_seconds: f64,
    /// Wall time of the whole run, the processes it was resumed from included (absent when a
    /// checkpoint it resumed from predates this count).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_seconds_total: Option<f64>,
    pub params: JamParams,
    pub files: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub neighbor_builds: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resumed_from_step: Option<u64>,
    /// Force evaluations (minimize).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub evaluations: Option<u64>,
    /// Final max_i |F_i| / (p_a D_i^(d-1)) (minimize).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residual: Option<f64>,
    /// The minimiser's settings (minimize).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub minimize: Option<MinimizeParams>,
    /// Where the minimiser's wall time went: forces, neighbor lists, L-BFGS vectors (minimize).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub minimize_timing: Option<MinimizeTiming>,
    /// The neighbor list's skin at the end, where it adapted from `minimize.skin` (minimize).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_skin: Option<f64>,
    /// Iterations whose step a cap shortened, and rejected line-search trials (minimize).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capped_steps: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backtracks: Option<u64>,
    /// The hybrid route's first stage; `wall_seconds` includes it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dynamics: Option<Stage>,
}

impl Summary {
    /// A summary with the fields every route fills; the route-specific ones empty.
    #[allow(clippy::too_many_arguments)]
    fn base(
        run: &JamRun,
        method: Method,
        barostat: String,
        dim: usize,
        particles: usize,
        params: JamParams,
        files: &[&str],
    ) -> Summary {
        Summary {
            engine: run.engine,
            protocol: method,
            barostat,
            dim,
            particles,
            halted: false,
            steps: 0,
            rho: f64::NAN,
            ke_per_particle: f64::NAN,
            pressure: Vec::new(),
            wall_seconds: 0.0,
            wall_seconds_total: None,
            params,
            files: files.iter().map(|s| s.to_string()).collect(),
            timing: None,
            neighbor_builds: None,
            resumed_from_step: None,
            evaluations: None,
            residual: None,
            minimize: None,
            minimize_timing: None,
            final_skin: None,
            capped_steps: None,
            backtracks: None,
            dynamics: None,
        }
    }

    /// One line for the terminal.
    pub fn line(&self, output: &std::path::Path) -> String {
        let stopped_in_dynamics = self.dynamics.as_ref().is_some_and(|d| !d.halted);
        let what = match (self.halted, self.protocol) {
            (true, _) => "jammed (halt criteria met)",
            (false, Method::Paper) => "stopped at --max-steps",
            (false, Method::Hybrid) if stopped_in_dynamics => {
                "stopped at --max-steps before the hand-over"
            }
            (false, _) => "stopped at --max-evaluations",
        };
        let after = match (&self.dynamics, self.protocol) {
            (Some(d), _) if stopped_in_dynamics => format!("{} steps", d.steps),
            (Some(d), _) => format!("{} steps and {} iterations", d.steps, self.steps),
            (None, Method::Paper) => format!("{} steps", self.steps),
            (None, _) => format!("{} iterations", self.steps),
        };
        format!(
            "{what} after {after}: ρ = {:.6}, KE/N = {:.3e}, P = [{}]; results in {}",
            self.rho,
            self.ke_per_particle,
            self.pressure
                .iter()
                .map(|p| format!("{p:.4e}"))
                .collect::<Vec<_>>()
                .join(", "),
            output.display()
        )
    }
}

/// The jammed state as `final.data` (LAMMPS data file, titled `title`) and `final.dump` (at
/// `step`), the two files every native route leaves.
fn write_final<const D: usize>(
    job: &JamRun,
    packing: &crate::packing::Packing<D>,
    step: u64,
    title: &str,
) -> Result<()> {
    crate::lammps::data::write_data(&job.output.join("final.data"), packing, title)?;
    crate::lammps::dump::write_dump(&job.output.join("final.dump"), packing, step, &[])
}

/// Runs `job` to its end, writes the output folder and `summary.json`, and returns the summary.
pub fn run(job: &JamRun) -> Result<Summary> {
    std::fs::create_dir_all(&job.output).map_err(|e| Error::io(&job.output, e))?;
    let summary = match (job.engine, job.method) {
        (EngineChoice::Rust, Method::Paper) => native::run(job)?,
        (EngineChoice::Rust, Method::Minimize) => minimize::run(job)?,
        (_, Method::Hybrid) => hybrid::run(job)?,
        (_, Method::Minimize) => {
            return Err(Error::Param(
                "--protocol minimize runs in the native engine (--engine rust): LAMMPS has no \
                 energy for gran/hooke and refuses damped-dynamics minimisers with box/relax"
                    .into(),
            ))
        }
        (EngineChoice::Lammps2021, Method::Paper) => {
            lammps::run(job, crate::lammps::runner::Target::Lammps2021)?
        }
        (EngineChoice::Lammps2024, Method::Paper) => {
            lammps::run(job, crate::lammps::runner::Target::Lammps2024)?
        }
    };
    crate::output::write_json(&job.output.join("summary.json"), &summary)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::RunClock;

    /// A finished run's last checkpoint and its summary carry one total, so a resumption of the
    /// finished run reports no less than the run did (the clock kept running while the
    /// checkpoint was written, and a fast resumption reported less).
    #[test]
    fn a_stopped_clock_hands_its_total_to_the_resumption() {
        let mut clock = RunClock::fresh();
        std::thread::sleep(std::time::Duration::from_millis(5));
        clock.stop();
        let meta = clock.stamp(serde_json::json!({}));
        std::thread::sleep(std::time::Duration::from_millis(5));
        let reported = clock.total().unwrap();
        assert!(reported >= 0.005);
        assert_eq!(meta["wall_seconds"].as_f64(), Some(reported));
        let resumed = RunClock::resumed(&meta);
        assert!(resumed.total().unwrap() >= reported);
        // a checkpoint written before the count existed gives no total, not a short one
        assert_eq!(RunClock::resumed(&serde_json::json!({})).total(), None);
    }
}
