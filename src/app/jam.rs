//! `powerjam jam`: jam a packing at constant pressure with the native engine or LAMMPS.
//!
//! Both engines read the same [`JamParams`] and leave the same files in the output folder:
//! `thermo.csv` (the decks' thermo columns), `final.data` and `final.dump` (the jammed state),
//! `traj.dump` (every `--dump-every` steps) and `summary.json`. The native engine also keeps
//! `checkpoint.bin`, rewritten atomically every `--checkpoint-every` seconds; running the same
//! command with `--resume` continues from it and ends in the same state, bit for bit, as a run
//! that was never interrupted (with the same `--threads`).

use std::fs::OpenOptions;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use serde::Serialize;

use crate::app::deck::ProtocolArgs;
use crate::app::input::InputArgs;
use crate::dem::minimize::{MinimizeObserver, MinimizeParams, MinimizeRow, Minimizer};
use crate::dem::{
    self, checkpoint, BarostatKind, Engine, EngineOptions, Observer, Progress, ThermoRow,
};
use crate::lammps::deck::{DeckSpec, NeighborStyle};
use crate::lammps::runner::{Lammps, Target};
use crate::packing::{AnyPacking, Packing};
use crate::protocol::{HaltKe, JamParams};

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
}

/// Settings of `--protocol minimize`.
#[derive(Debug, Clone, clap::Args)]
pub struct MinimizeArgs {
    /// Halt when max_i |F_i| / (p_a D_i^(d-1)) falls below this (minimize).
    #[arg(long, default_value_t = 1e-3)]
    pub tol_f: f64,
    /// Upper bound on force evaluations (minimize).
    #[arg(long, default_value_t = 2_000_000)]
    pub max_evaluations: u64,
    /// L-BFGS corrections kept (minimize).
    #[arg(long, default_value_t = 10)]
    pub memory: usize,
    /// Largest particle move per iteration in smallest diameters (minimize; at most 1).
    #[arg(long, default_value_t = 0.5)]
    pub max_displacement: f64,
    /// Largest strain step of the cell per iteration (minimize; at most 0.1).
    #[arg(long, default_value_t = 0.05)]
    pub max_strain: f64,
}

/// Arguments of `powerjam jam`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Engine.
    #[arg(long, value_enum, default_value_t = EngineChoice::Rust)]
    pub engine: EngineChoice,
    /// Box control of the native engine (default: deform-pressure; `none` keeps the box).
    #[arg(long, value_enum)]
    pub barostat: Option<BarostatKind>,
    /// How the native engine jams: the paper's damped dynamics, or enthalpy minimisation.
    #[arg(long = "protocol", value_enum, default_value_t = Method::Paper)]
    pub method: Method,
    #[command(flatten)]
    pub protocol: ProtocolArgs,
    #[command(flatten)]
    pub minimize: MinimizeArgs,
    /// Replace the file's per-atom densities by this mass scaling before a --protocol paper run
    /// (masses set the speed of the damped dynamics, not the static state).
    #[arg(long, value_enum)]
    pub masses: Option<crate::packing::Masses>,
    /// How the native deform-pressure barostat caps tilt rates: `fixed` (r_max·l, as intended and
    /// as LAMMPS after PR #5191) or `wheel2025` (r_max, as LAMMPS 2024 … 2025.7.22).
    #[arg(long, value_enum, default_value_t = crate::dem::barostat::TiltCap::Fixed)]
    pub deform_pressure_tilt_cap: crate::dem::barostat::TiltCap,
    /// Threads of the native engine (results are bitwise reproducible for a given count).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Seconds between checkpoints of the native engine.
    #[arg(long, default_value_t = 60.0)]
    pub checkpoint_every: f64,
    /// Continue from OUT/checkpoint.bin (the protocol options stored there win).
    #[arg(long)]
    pub resume: bool,
    /// Accept a τ or Δt beyond the stability limits (to study the instability; the run stops
    /// with an error when it detects it).
    #[arg(long = "unsafe")]
    pub unsafe_params: bool,
    /// Blow-up threshold of the native engine: largest overlap as a fraction of the smaller
    /// diameter (transient overlaps of 20 % occur when large particles sweep small ones at
    /// λ = 50; at one half a contact has lost its meaning).
    #[arg(long, default_value_t = 0.5)]
    pub overlap_fraction: f64,
    /// LAMMPS neighbor style (LAMMPS engines).
    #[arg(long, value_enum, default_value_t = NeighborStyle::Multi)]
    pub neighbor: NeighborStyle,
    /// MPI ranks (LAMMPS engines).
    #[arg(long, default_value_t = 1)]
    pub ranks: usize,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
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
    pub steps: u64,
    pub phi: f64,
    pub ke_per_particle: f64,
    pub pressure: Vec<f64>,
    pub wall_seconds: f64,
    pub params: JamParams,
    pub files: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<dem::Timing>,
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
    pub minimize_timing: Option<crate::dem::minimize::MinimizeTiming>,
    /// Iterations whose step a cap shortened, and rejected line-search trials (minimize).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capped_steps: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backtracks: Option<u64>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    let summary = match args.engine {
        EngineChoice::Rust => run_native(&args)?,
        EngineChoice::Lammps2021 => run_lammps(&args, Target::Lammps2021)?,
        EngineChoice::Lammps2024 => run_lammps(&args, Target::Lammps2024)?,
    };
    crate::output::write_json(&args.output.join("summary.json"), &summary)?;
    if args.json {
        crate::app::print_json(&summary)?;
    } else {
        eprintln!(
            "{} after {} steps: φ = {:.6}, KE/N = {:.3e}, P = [{}]; results in {}",
            if summary.halted {
                "jammed (halt criteria met)"
            } else {
                "stopped at --max-steps"
            },
            summary.steps,
            summary.phi,
            summary.ke_per_particle,
            summary
                .pressure
                .iter()
                .map(|p| format!("{p:.4e}"))
                .collect::<Vec<_>>()
                .join(", "),
            args.output.display()
        );
    }
    Ok(())
}

fn barostat_name(kind: BarostatKind) -> String {
    kind.name().to_string()
}

fn run_native(args: &Args) -> anyhow::Result<Summary> {
    if args.method == Method::Minimize {
        return run_minimize(args);
    }
    let ckpt = args.output.join("checkpoint.bin");
    if args.resume && ckpt.is_file() {
        let dim = checkpoint::dimension(&ckpt)?;
        return match dim {
            2 => resume_native::<2>(args, &ckpt),
            3 => resume_native::<3>(args, &ckpt),
            d => anyhow::bail!("{}: a {d}d checkpoint", ckpt.display()),
        };
    }
    if args.resume {
        eprintln!(
            "no checkpoint in {}; starting from {}",
            args.output.display(),
            args.input.input.display()
        );
    }
    let loaded = args.input.load()?;
    match loaded.packing {
        AnyPacking::Two(p) => start_native::<2>(args, p),
        AnyPacking::Three(p) => start_native::<3>(args, p),
    }
}

fn options(args: &Args) -> EngineOptions {
    EngineOptions {
        barostat: args.barostat.unwrap_or(BarostatKind::DeformPressure),
        threads: args.threads,
        unsafe_params: args.unsafe_params,
        overlap_fraction: args.overlap_fraction,
        tilt_cap: args.deform_pressure_tilt_cap,
        ..Default::default()
    }
}

fn start_native<const D: usize>(args: &Args, mut packing: Packing<D>) -> anyhow::Result<Summary> {
    if let Some(m) = args.masses {
        m.apply(&mut packing);
    }
    let params = args.protocol.params(D);
    let mut engine = Engine::new(&packing, &params, &options(args))?;
    let traj = args.output.join("traj.dump");
    if params.dump_every > 0 {
        std::fs::File::create(&traj)
            .with_context(|| format!("cannot create {}", traj.display()))?;
    }
    finish_native(args, &mut engine, 0, None)
}

fn resume_native<const D: usize>(args: &Args, ckpt: &Path) -> anyhow::Result<Summary> {
    let (mut engine, meta) = checkpoint::load::<D>(ckpt, Some(args.threads))?;
    let traj_bytes = meta.get("traj_bytes").and_then(|v| v.as_u64()).unwrap_or(0);
    let traj = args.output.join("traj.dump");
    if engine.params().dump_every > 0 {
        // frames written after the checkpoint are rewritten, identically, by the resumed run
        let f = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(&traj)
            .with_context(|| format!("cannot open {}", traj.display()))?;
        f.set_len(traj_bytes)?;
    }
    let from = engine.step();
    eprintln!("resuming {} at step {from}", ckpt.display());
    finish_native(args, &mut engine, traj_bytes, Some(from))
}

struct Watcher {
    dir: PathBuf,
    dim: usize,
    backbone: bool,
    every: Duration,
    last: Instant,
    traj_bytes: u64,
    bar: indicatif::ProgressBar,
}

impl Watcher {
    fn write_thermo(&self, rows: &[ThermoRow]) -> crate::Result<()> {
        write_thermo_csv(&self.dir.join("thermo.csv"), self.dim, self.backbone, rows)
    }
}

/// Writes thermo rows as CSV with the decks' column names.
pub fn write_thermo_csv(
    path: &Path,
    dim: usize,
    backbone: bool,
    rows: &[ThermoRow],
) -> crate::Result<()> {
    write_table(
        path,
        &ThermoRow::columns(dim, backbone),
        rows.iter().map(|r| r.values(dim)),
    )
}

/// Writes a numeric table as CSV (shortest round-trip floats), atomically.
fn write_table(
    path: &Path,
    cols: &[String],
    rows: impl Iterator<Item = Vec<f64>>,
) -> crate::Result<()> {
    crate::output::write_atomic(path, |w| {
        writeln!(w, "{}", cols.join(","))?;
        for r in rows {
            let v: Vec<String> = r.iter().map(|&x| crate::output::fmt_f64(x)).collect();
            writeln!(w, "{}", v.join(","))?;
        }
        Ok(())
    })
}

impl<const D: usize> Observer<D> for Watcher {
    fn progress(&mut self, p: &Progress) {
        self.bar.set_position(p.step);
        self.bar.set_message(format!(
            "step {} KE/N {:.2e} |ΔP|/p_a {:.2e} φ {:.5}",
            p.step, p.ke, p.pressure_error, p.phi
        ));
    }

    fn dump(&mut self, engine: &Engine<D>) -> crate::Result<()> {
        let path = self.dir.join("traj.dump");
        let pk = engine.packing()?;
        let mut f = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| crate::Error::io(&path, e))?;
        let mut buf = Vec::new();
        crate::lammps::dump::write_frame(&mut buf, &pk, engine.step(), &[])
            .map_err(|e| crate::Error::io(&path, e))?;
        f.write_all(&buf).map_err(|e| crate::Error::io(&path, e))?;
        self.traj_bytes = f
            .stream_position()
            .map_err(|e| crate::Error::io(&path, e))?;
        Ok(())
    }

    fn checkpoint(&mut self, engine: &Engine<D>) -> crate::Result<()> {
        if self.last.elapsed() < self.every {
            return Ok(());
        }
        if let Ok(f) = std::fs::File::open(self.dir.join("traj.dump")) {
            let _ = f.sync_all();
        }
        self.write_thermo(engine.thermo_rows())?;
        checkpoint::save(
            engine,
            serde_json::json!({ "traj_bytes": self.traj_bytes }),
            &self.dir.join("checkpoint.bin"),
        )?;
        self.last = Instant::now();
        Ok(())
    }
}

fn finish_native<const D: usize>(
    args: &Args,
    engine: &mut Engine<D>,
    traj_bytes: u64,
    resumed: Option<u64>,
) -> anyhow::Result<Summary> {
    let params = engine.params().clone();
    let bar = crate::progress::bar(params.max_steps, "jam");
    bar.set_position(engine.step());
    let mut w = Watcher {
        dir: args.output.clone(),
        dim: D,
        backbone: params.halt_ke == HaltKe::Backbone,
        every: Duration::from_secs_f64(args.checkpoint_every.max(0.0)),
        last: Instant::now(),
        traj_bytes,
        bar,
    };
    let out = dem::finish(engine, &mut w)?;
    w.bar.finish_and_clear();
    w.write_thermo(engine.thermo_rows())?;
    let dir = &args.output;
    crate::lammps::data::write_data(
        &dir.join("final.data"),
        &out.packing,
        "powerjam jam (native engine)",
    )?;
    crate::lammps::dump::write_dump(
        &dir.join("final.dump"),
        &out.packing,
        out.summary.steps,
        &[],
    )?;
    let row = &out.summary.final_row;
    let mut files = vec!["thermo.csv", "final.data", "final.dump", "checkpoint.bin"];
    if params.dump_every > 0 {
        files.push("traj.dump");
    }
    // the final state is a checkpoint too: `--resume` of a finished run is a no-op
    checkpoint::save(
        engine,
        serde_json::json!({ "traj_bytes": w.traj_bytes }),
        &dir.join("checkpoint.bin"),
    )?;
    Ok(Summary {
        engine: EngineChoice::Rust,
        protocol: Method::Paper,
        barostat: barostat_name(engine.options().barostat),
        dim: D,
        particles: engine.len(),
        halted: out.summary.halted,
        steps: out.summary.steps,
        phi: row.phi,
        ke_per_particle: row.ke,
        pressure: ThermoRow::pressure_slots(D)
            .iter()
            .map(|&k| row.pressure[k])
            .collect(),
        wall_seconds: out.summary.wall,
        params,
        files: files.into_iter().map(String::from).collect(),
        timing: Some(out.summary.timing),
        neighbor_builds: Some(out.summary.neighbor_builds),
        resumed_from_step: resumed,
        evaluations: None,
        residual: None,
        minimize: None,
        minimize_timing: None,
        capped_steps: None,
        backtracks: None,
    })
}

impl Args {
    /// The minimiser's parameters from the command line.
    fn minimize_params(&self) -> MinimizeParams {
        // only the pressure, tolerance, skin and stiffness are read: none depends on the dimension
        let mut p = MinimizeParams::for_jam(&self.protocol.params(3));
        p.tol_f = self.minimize.tol_f;
        p.max_evaluations = self.minimize.max_evaluations;
        p.memory = self.minimize.memory;
        p.max_displacement = self.minimize.max_displacement;
        p.max_strain = self.minimize.max_strain;
        p.skin = self.protocol.skin;
        p.overlap_fraction = self.overlap_fraction;
        p.thermo_every = self.protocol.thermo_every.min(100);
        p.cell_free = self.barostat != Some(BarostatKind::None);
        p
    }
}

fn run_minimize(args: &Args) -> anyhow::Result<Summary> {
    anyhow::ensure!(
        args.protocol.dump_every == 0,
        "--dump-every applies to --protocol paper (a minimisation has no trajectory)"
    );
    let ckpt = args.output.join("checkpoint.bin");
    if args.resume && ckpt.is_file() {
        anyhow::ensure!(
            checkpoint::is_minimizer(&ckpt),
            "{} holds a --protocol paper run; resume it without --protocol minimize",
            ckpt.display()
        );
        let (dim, state, _) = checkpoint::load_minimizer(&ckpt)?;
        let from = state.iterations();
        eprintln!("resuming {} at iteration {from}", ckpt.display());
        return match dim {
            2 => finish_minimize(
                args,
                Minimizer::<2>::from_state(state, args.threads)?,
                Some(from),
            ),
            3 => finish_minimize(
                args,
                Minimizer::<3>::from_state(state, args.threads)?,
                Some(from),
            ),
            d => anyhow::bail!("{}: a {d}d checkpoint", ckpt.display()),
        };
    }
    let loaded = args.input.load()?;
    let params = args.minimize_params();
    match loaded.packing {
        AnyPacking::Two(p) => {
            finish_minimize(args, Minimizer::new(&p, &params, args.threads)?, None)
        }
        AnyPacking::Three(p) => {
            finish_minimize(args, Minimizer::new(&p, &params, args.threads)?, None)
        }
    }
}

struct MinWatcher {
    pressure: f64,
    dir: PathBuf,
    dim: usize,
    every: Duration,
    last: Instant,
    bar: indicatif::ProgressBar,
}

/// Writes the minimiser's thermo rows as CSV.
pub fn write_minimize_csv(path: &Path, dim: usize, rows: &[MinimizeRow]) -> crate::Result<()> {
    write_table(
        path,
        &MinimizeRow::columns(dim),
        rows.iter().map(|r| r.values(dim)),
    )
}

impl<const D: usize> MinimizeObserver<D> for MinWatcher {
    fn thermo(&mut self, row: &MinimizeRow) -> crate::Result<()> {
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

    fn checkpoint(&mut self, m: &Minimizer<D>) -> crate::Result<()> {
        if self.last.elapsed() < self.every {
            return Ok(());
        }
        write_minimize_csv(&self.dir.join("thermo.csv"), self.dim, m.thermo_rows())?;
        checkpoint::save_minimizer(m, serde_json::json!({}), &self.dir.join("checkpoint.bin"))?;
        self.last = Instant::now();
        Ok(())
    }
}

fn finish_minimize<const D: usize>(
    args: &Args,
    mut m: Minimizer<D>,
    resumed: Option<u64>,
) -> anyhow::Result<Summary> {
    let params = m.params().clone();
    let bar = crate::progress::bar(params.max_evaluations, "minimize");
    bar.set_position(m.evaluations());
    let mut w = MinWatcher {
        pressure: params.pressure,
        dir: args.output.clone(),
        dim: D,
        every: Duration::from_secs_f64(args.checkpoint_every.max(0.0)),
        last: Instant::now(),
        bar,
    };
    let summary = m.run(&mut w)?;
    w.bar.finish_and_clear();
    let dir = &args.output;
    write_minimize_csv(&dir.join("thermo.csv"), D, m.thermo_rows())?;
    let packing = m.packing()?;
    crate::lammps::data::write_data(
        &dir.join("final.data"),
        &packing,
        "powerjam jam --protocol minimize",
    )?;
    crate::lammps::dump::write_dump(&dir.join("final.dump"), &packing, summary.iterations, &[])?;
    checkpoint::save_minimizer(&m, serde_json::json!({}), &dir.join("checkpoint.bin"))?;
    let row = &summary.final_row;
    Ok(Summary {
        engine: EngineChoice::Rust,
        protocol: Method::Minimize,
        barostat: "enthalpy".into(),
        dim: D,
        particles: m.len(),
        halted: summary.halted,
        steps: summary.iterations,
        phi: row.rho,
        ke_per_particle: 0.0,
        pressure: ThermoRow::pressure_slots(D)
            .iter()
            .map(|&k| row.pressure[k])
            .collect(),
        wall_seconds: summary.wall,
        params: args.protocol.params(D),
        files: ["thermo.csv", "final.data", "final.dump", "checkpoint.bin"]
            .into_iter()
            .map(String::from)
            .collect(),
        timing: None,
        neighbor_builds: Some(summary.neighbor_builds),
        resumed_from_step: resumed,
        evaluations: Some(summary.evaluations),
        residual: Some(row.residual),
        minimize: Some(params),
        minimize_timing: Some(summary.timing),
        capped_steps: Some(summary.capped_steps),
        backtracks: Some(summary.backtracks),
    })
}

fn run_lammps(args: &Args, target: Target) -> anyhow::Result<Summary> {
    anyhow::ensure!(
        !args.resume,
        "--resume applies to the native engine (--engine rust)"
    );
    let mut loaded = args.input.load()?;
    if let Some(m) = args.masses {
        crate::with_packing!(&mut loaded.packing, p => m.apply(p));
    }
    let dim = loaded.packing.dim();
    let params = args.protocol.params(dim);
    let (spec, n) = crate::with_packing!(&loaded.packing, p => (
        DeckSpec::for_packing(target, params.clone(), args.neighbor, p),
        p.len()
    ));
    let deck = spec.render()?;
    let lmp = Lammps::find(target)?;
    let work = args.output.join("lammps");
    std::fs::create_dir_all(&work)?;
    crate::with_packing!(&loaded.packing, p => crate::lammps::data::write_data(&work.join("in.data"), p, "powerjam jam input"))?;
    let spinner = crate::progress::spinner(&format!("LAMMPS {} running", lmp.version));
    spinner.enable_steady_tick(Duration::from_millis(200));
    let t0 = Instant::now();
    let out = lmp.run(&deck, &work, &[], args.ranks.max(1))?;
    spinner.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let thermo = out
        .thermo
        .first()
        .context("LAMMPS printed no thermo output")?;
    // thermo table with the log's own column names
    crate::output::write_atomic(&args.output.join("thermo.csv"), |w| {
        writeln!(w, "{}", thermo.columns.join(","))?;
        for r in &thermo.rows {
            let v: Vec<String> = r.iter().map(|&x| crate::output::fmt_f64(x)).collect();
            writeln!(w, "{}", v.join(","))?;
        }
        Ok(())
    })?;
    let mut files = vec!["thermo.csv".to_string()];
    for (from, to) in [
        ("jam.data", "final.data"),
        ("jam.dump", "final.dump"),
        ("jam.traj.dump", "traj.dump"),
    ] {
        let src = work.join(from);
        if src.is_file() {
            std::fs::copy(&src, args.output.join(to))
                .with_context(|| format!("cannot copy {}", src.display()))?;
            files.push(to.to_string());
        }
    }
    let last = |name: &str| thermo.last(name).unwrap_or(f64::NAN);
    let pressure: Vec<f64> = ThermoRow::pressure_slots(dim)
        .iter()
        .map(|&k| last(&format!("c_P[{}]", k + 1)))
        .collect();
    let steps = last("Step") as u64;
    let halted = out.log.contains("Fix halt condition");
    Ok(Summary {
        engine: args.engine,
        protocol: Method::Paper,
        barostat: match target {
            Target::Lammps2021 => barostat_name(BarostatKind::DeformVariable),
            Target::Lammps2024 => barostat_name(BarostatKind::DeformPressure),
        },
        dim,
        particles: n,
        halted,
        steps,
        phi: last("v_phi"),
        ke_per_particle: last("v_keatom"),
        pressure,
        wall_seconds: wall,
        params,
        files,
        timing: None,
        neighbor_builds: None,
        resumed_from_step: None,
        evaluations: None,
        residual: None,
        minimize: None,
        minimize_timing: None,
        capped_steps: None,
        backtracks: None,
    })
}
