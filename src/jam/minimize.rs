//! The minimisation route: start or resume the enthalpy minimiser, run it to the halt, write.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::{JamRun, Method, RunClock, Summary};
use crate::dem::minimize::{MinimizeObserver, MinimizeRow, Minimizer};
use crate::dem::{checkpoint, ThermoRow};
use crate::error::{Error, Result};
use crate::lammps::particles::read_particles;
use crate::packing::AnyPacking;

pub(super) fn run(job: &JamRun) -> Result<Summary> {
    if job.protocol.three.dump_every > 0 || job.protocol.two.dump_every > 0 {
        return Err(Error::Param(
            "--dump-every applies to --protocol paper (a minimisation has no trajectory)".into(),
        ));
    }
    let threads = job.options.threads;
    let full = job.checkpoint_path();
    // the whole state where it is here; else the lean one, which a run on another machine
    // finds beside the results it was kept with
    let lean = !full.is_file();
    let ckpt = if lean { lean_path(job) } else { full };
    if job.resume && ckpt.is_file() {
        if !checkpoint::is_minimizer(&ckpt) {
            return Err(Error::Param(format!(
                "{} holds a --protocol paper run; resume it without --protocol minimize",
                ckpt.display()
            )));
        }
        let (dim, mut state, meta) = checkpoint::load_minimizer(&ckpt)?;
        if let Some(n) = job.resume_max_evaluations {
            state.params.max_evaluations = n;
        }
        if let Some(f) = job.resume_free_particles {
            if f != state.params.free_particles {
                eprintln!(
                    "  free particles: {:?} from here on (the checkpoint's run: {:?})",
                    f, state.params.free_particles
                );
            }
            state.params.free_particles = f;
        }
        if let Some(t) = job.resume_tol_f {
            if t != state.params.tol_f {
                eprintln!(
                    "  --tol-f {t:e} from here on (the checkpoint's run: {:e})",
                    state.params.tol_f
                );
                state.retarget_tol_f(t)?;
            }
        }
        let from = state.iterations();
        eprintln!("resuming {} at iteration {from}", ckpt.display());
        if lean {
            eprintln!(
                "  (the lean checkpoint: the neighbor list is rebuilt and the L-BFGS history \
                 restarts, so the run goes on along another path in round-off)"
            );
        }
        let clock = RunClock::resumed(&meta);
        return match dim {
            2 => finish(
                job,
                Minimizer::<2>::from_state(state, threads)?,
                Some(from),
                clock,
            ),
            3 => finish(
                job,
                Minimizer::<3>::from_state(state, threads)?,
                Some(from),
                clock,
            ),
            d => Err(Error::Param(format!(
                "{}: a {d}d checkpoint",
                ckpt.display()
            ))),
        };
    }
    let params = &job.minimize;
    let clock = RunClock::fresh();
    match read_particles(&job.input, &job.read)?.packing {
        AnyPacking::Two(p) => finish(job, Minimizer::new(&p, params, threads)?, None, clock),
        AnyPacking::Three(p) => finish(job, Minimizer::new(&p, params, threads)?, None, clock),
    }
}

/// The minimiser's state without its history, written beside `checkpoint.bin` at each
/// checkpoint: 8.3 MB at 231,227 spheres, where the whole state is 133 MB,
/// so that a jam longer than a machine's lease can be kept with the results and resumed
/// elsewhere.
pub const LEAN_CHECKPOINT: &str = "checkpoint-lean.bin";

fn lean_path(job: &JamRun) -> PathBuf {
    job.output.join(LEAN_CHECKPOINT)
}

/// Both checkpoints of `m` in `dir`, stamped with the run's time so far.
fn save_checkpoints<const D: usize>(m: &Minimizer<D>, clock: &RunClock, dir: &Path) -> Result<()> {
    let meta = clock.stamp(serde_json::json!({}));
    checkpoint::save_minimizer(m, meta.clone(), &dir.join("checkpoint.bin"))?;
    checkpoint::save_minimizer_lean(m, meta, &dir.join(LEAN_CHECKPOINT))
}

/// The minimiser's outputs while it runs: progress bar and periodic checkpoints.
struct Watcher {
    pressure: f64,
    dir: PathBuf,
    every: Duration,
    last: Instant,
    bar: indicatif::ProgressBar,
    clock: RunClock,
}

impl<const D: usize> MinimizeObserver<D> for Watcher {
    fn thermo(&mut self, row: &MinimizeRow) -> Result<()> {
        self.bar.set_position(row.evaluations);
        self.bar.set_message(format!(
            "it {} |F|/pD {:.2e} |ΔP|/p_a {:.2e} ρ {:.5}",
            row.iteration,
            row.residual,
            crate::dem::halt::pressure_error::<D>(&row.pressure, self.pressure),
            row.rho
        ));
        Ok(())
    }

    fn checkpoint(&mut self, m: &Minimizer<D>) -> Result<()> {
        if self.last.elapsed() < self.every {
            return Ok(());
        }
        super::write_minimize_csv(&self.dir.join("thermo.csv"), D, m.thermo_rows())?;
        save_checkpoints(m, &self.clock, &self.dir)?;
        self.last = Instant::now();
        Ok(())
    }
}

fn finish<const D: usize>(
    job: &JamRun,
    mut m: Minimizer<D>,
    resumed: Option<u64>,
    clock: RunClock,
) -> Result<Summary> {
    let params = m.params().clone();
    let bar = crate::progress::bar(params.max_evaluations, "minimize");
    bar.set_position(m.evaluations());
    let mut w = Watcher {
        pressure: params.pressure,
        dir: job.output.clone(),
        every: Duration::from_secs_f64(job.checkpoint_every.max(0.0)),
        last: Instant::now(),
        bar,
        clock,
    };
    let out = m.run(&mut w)?;
    w.bar.finish_and_clear();
    let dir = &job.output;
    super::write_minimize_csv(&dir.join("thermo.csv"), D, m.thermo_rows())?;
    super::write_final(
        job,
        &m.packing()?,
        out.iterations,
        "powerjam jam --protocol minimize",
    )?;
    w.clock.stop();
    save_checkpoints(&m, &w.clock, dir)?;
    let row = &out.final_row;
    let mut s = Summary::base(
        job,
        Method::Minimize,
        "enthalpy".into(),
        D,
        m.len(),
        job.protocol.get(D).clone(),
        &[
            "thermo.csv",
            "final.data",
            "final.dump",
            "checkpoint.bin",
            LEAN_CHECKPOINT,
        ],
    );
    s.halted = out.halted;
    s.steps = out.iterations;
    s.rho = row.rho;
    s.ke_per_particle = 0.0;
    s.pressure = ThermoRow::reported_pressure(D, &row.pressure);
    s.wall_seconds = out.wall;
    s.wall_seconds_total = w.clock.total();
    s.neighbor_builds = Some(out.neighbor_builds);
    s.resumed_from_step = resumed;
    s.evaluations = Some(out.evaluations);
    s.residual = Some(row.residual);
    s.minimize = Some(params);
    s.minimize_timing = Some(out.timing);
    s.final_skin = Some(out.final_skin);
    s.capped_steps = Some(out.capped_steps);
    s.backtracks = Some(out.backtracks);
    Ok(s)
}
