//! The paper's protocol in the native engine: start or resume, run to the halt, write.

use std::fs::OpenOptions;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::{JamRun, Method, RunClock, Summary};
use crate::dem::{self, checkpoint, Engine, Observer, Progress, ThermoRow};
use crate::error::{Error, Result};
use crate::lammps::particles::read_particles;
use crate::packing::{AnyPacking, Packing};
use crate::protocol::HaltKe;

pub(super) fn run(job: &JamRun) -> Result<Summary> {
    let ckpt = job.checkpoint_path();
    if job.resume && ckpt.is_file() {
        if checkpoint::is_minimizer(&ckpt) {
            return Err(Error::Param(format!(
                "{} holds a --protocol minimize run; resume it with --protocol minimize",
                ckpt.display()
            )));
        }
        return match checkpoint::dimension(&ckpt)? {
            2 => resume::<2>(job, &ckpt),
            3 => resume::<3>(job, &ckpt),
            d => Err(Error::Param(format!(
                "{}: a {d}d checkpoint",
                ckpt.display()
            ))),
        };
    }
    if job.resume {
        eprintln!(
            "no checkpoint in {}; starting from {}",
            job.output.display(),
            job.input.display()
        );
    }
    match read_particles(&job.input, &job.read)?.packing {
        AnyPacking::Two(p) => start::<2>(job, p),
        AnyPacking::Three(p) => start::<3>(job, p),
    }
}

fn start<const D: usize>(job: &JamRun, mut packing: Packing<D>) -> Result<Summary> {
    if let Some(m) = job.masses {
        m.apply(&mut packing);
    }
    let params = job.protocol.get(D);
    let mut engine = Engine::new(&packing, params, &job.options)?;
    let traj = job.output.join("traj.dump");
    if params.dump_every > 0 {
        std::fs::File::create(&traj).map_err(|e| Error::io(&traj, e))?;
    }
    finish(job, &mut engine, 0, None, RunClock::fresh())
}

fn resume<const D: usize>(job: &JamRun, ckpt: &Path) -> Result<Summary> {
    let (mut engine, meta) = checkpoint::load::<D>(ckpt, Some(job.options.threads))?;
    if let Some(n) = job.resume_max_steps {
        engine.set_max_steps(n);
    }
    let traj_bytes = meta.get("traj_bytes").and_then(|v| v.as_u64()).unwrap_or(0);
    let traj = job.output.join("traj.dump");
    if engine.params().dump_every > 0 {
        // frames written after the checkpoint are rewritten, identically, by the resumed run
        let f = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(&traj)
            .map_err(|e| Error::io(&traj, e))?;
        f.set_len(traj_bytes).map_err(|e| Error::io(&traj, e))?;
    }
    let from = engine.step();
    eprintln!("resuming {} at step {from}", ckpt.display());
    finish(
        job,
        &mut engine,
        traj_bytes,
        Some(from),
        RunClock::resumed(&meta),
    )
}

/// The engine's outputs while it runs: progress bar, trajectory frames, periodic checkpoints
/// (with the thermo table so far, so that an interrupted run leaves a readable table).
struct Watcher {
    dir: PathBuf,
    backbone: bool,
    every: Duration,
    last: Instant,
    traj_bytes: u64,
    bar: indicatif::ProgressBar,
    clock: RunClock,
}

impl Watcher {
    fn write_thermo<const D: usize>(&self, engine: &Engine<D>) -> Result<()> {
        super::write_thermo_csv(
            &self.dir.join("thermo.csv"),
            D,
            self.backbone,
            engine.thermo_rows(),
        )
    }

    fn save<const D: usize>(&self, engine: &Engine<D>) -> Result<()> {
        checkpoint::save(
            engine,
            self.clock
                .stamp(serde_json::json!({ "traj_bytes": self.traj_bytes })),
            &self.dir.join("checkpoint.bin"),
        )
    }
}

impl<const D: usize> Observer<D> for Watcher {
    fn progress(&mut self, p: &Progress) {
        self.bar.set_position(p.step);
        self.bar.set_message(format!(
            "step {} KE/N {:.2e} |ΔP|/p_a {:.2e} ρ {:.5}",
            p.step, p.ke, p.pressure_error, p.rho
        ));
    }

    fn dump(&mut self, engine: &Engine<D>) -> Result<()> {
        let path = self.dir.join("traj.dump");
        let pk = engine.packing()?;
        let mut f = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        let mut buf = Vec::new();
        crate::lammps::dump::write_frame(&mut buf, &pk, engine.step(), &[])
            .map_err(|e| Error::io(&path, e))?;
        f.write_all(&buf).map_err(|e| Error::io(&path, e))?;
        self.traj_bytes = f.stream_position().map_err(|e| Error::io(&path, e))?;
        Ok(())
    }

    fn checkpoint(&mut self, engine: &Engine<D>) -> Result<()> {
        if self.last.elapsed() < self.every {
            return Ok(());
        }
        // the checkpoint's trajectory length must be on disk before the checkpoint is
        if let Ok(f) = std::fs::File::open(self.dir.join("traj.dump")) {
            let _ = f.sync_all();
        }
        self.write_thermo(engine)?;
        self.save(engine)?;
        self.last = Instant::now();
        Ok(())
    }
}

fn finish<const D: usize>(
    job: &JamRun,
    engine: &mut Engine<D>,
    traj_bytes: u64,
    resumed: Option<u64>,
    clock: RunClock,
) -> Result<Summary> {
    let params = engine.params().clone();
    let bar = crate::progress::bar(params.max_steps, "jam");
    bar.set_position(engine.step());
    let mut w = Watcher {
        dir: job.output.clone(),
        backbone: params.halt_ke == HaltKe::Backbone,
        every: Duration::from_secs_f64(job.checkpoint_every.max(0.0)),
        last: Instant::now(),
        traj_bytes,
        bar,
        clock,
    };
    let out = dem::finish(engine, &mut w)?;
    w.bar.finish_and_clear();
    w.write_thermo(engine)?;
    super::write_final(
        job,
        &out.packing,
        out.summary.steps,
        "powerjam jam (native engine)",
    )?;
    // the final state is a checkpoint too: resuming a finished run is a no-op
    w.clock.stop();
    w.save(engine)?;
    let mut files = vec!["thermo.csv", "final.data", "final.dump", "checkpoint.bin"];
    if params.dump_every > 0 {
        files.push("traj.dump");
    }
    let row = &out.summary.final_row;
    let mut s = Summary::base(
        job,
        Method::Paper,
        engine.options().barostat.name().to_string(),
        D,
        engine.len(),
        params,
        &files,
    );
    s.halted = out.summary.halted;
    s.steps = out.summary.steps;
    s.rho = row.rho;
    s.ke_per_particle = row.ke;
    s.pressure = ThermoRow::reported_pressure(D, &row.pressure);
    s.wall_seconds = out.summary.wall;
    s.wall_seconds_total = w.clock.total();
    s.timing = Some(out.summary.timing);
    s.neighbor_builds = Some(out.summary.neighbor_builds);
    s.resumed_from_step = resumed;
    Ok(s)
}
