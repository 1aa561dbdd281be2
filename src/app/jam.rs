//! `powerjam jam`: jam a packing at constant pressure with the native engine or LAMMPS.
//!
//! The command line becomes a [`JamRun`] and the library's [`crate::jam::run`] does the rest:
//! start or resume, run to the halt, and write `thermo.csv`, `final.data`, `final.dump`,
//! `traj.dump` (every `--dump-every` steps), `checkpoint.bin` (native engine, every
//! `--checkpoint-every` seconds; `--resume` continues from it, bit for bit), for a minimisation
//! also `checkpoint-lean.bin` (the state without its L-BFGS history, gzipped: 8.3 MB where the
//! whole is 133 MB at 231,227 spheres, to keep with results: `--resume` falls back on it where
//! `checkpoint.bin` is missing), and `summary.json`.

use std::path::PathBuf;

use crate::app::deck::ProtocolArgs;
use crate::app::input::InputArgs;
use crate::dem::minimize::{FreeParticles, MinimizeParams};
use crate::dem::{BarostatKind, EngineOptions};
use crate::jam::{JamRun, Protocols};
use crate::lammps::deck::NeighborStyle;

pub use crate::jam::{EngineChoice, Method, Summary};

/// Settings of `--protocol minimize`.
#[derive(Debug, Clone, clap::Args)]
pub struct MinimizeArgs {
    /// Halt when max_i |F_i| / (p_a D_i^(d-1)) falls below this (minimize; default 1e-3). With
    /// --resume it replaces the checkpoint's, and a run that had halted is tested again against
    /// it, so that a tighter tolerance goes on from the halted state.
    #[arg(long)]
    pub tol_f: Option<f64>,
    /// Upper bound on force evaluations (minimize; default 2000000). With --resume it replaces
    /// the checkpoint's, so that a run stopped at its budget goes on.
    #[arg(long)]
    pub max_evaluations: Option<u64>,
    /// L-BFGS corrections kept (minimize).
    #[arg(long, default_value_t = 10)]
    pub memory: usize,
    /// Largest particle move per iteration in smallest diameters (minimize; at most 1).
    #[arg(long, default_value_t = 0.5)]
    pub max_displacement: f64,
    /// Largest strain step of the cell per iteration (minimize; at most 0.1).
    #[arg(long, default_value_t = 0.05)]
    pub max_strain: f64,
    /// Largest Verlet skin (minimize): the skin grows from --skin toward this while the
    /// neighbor lists live only a few evaluations, and shrinks back while they live long; at or
    /// below --skin it stays fixed.
    #[arg(long, default_value_t = crate::dem::minimize::SKIN_MAX)]
    pub skin_max: f64,
    /// What the search direction does with particles that touch nothing, or too little
    /// (minimize; default move; hold or release for packings of mostly rattlers). With --resume
    /// it replaces the checkpoint's choice, which the resumed run then keeps.
    #[arg(long, value_enum)]
    pub free_particles: Option<FreeParticles>,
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
    /// How to jam: the paper's damped dynamics, enthalpy minimisation (native), or the dynamics
    /// to a loose halt followed by the minimiser (hybrid).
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
    /// KE/N at which `--protocol hybrid` hands the dynamics over to the minimiser (at 1e-8 the
    /// minimiser ends in the paper's states; looser is faster and lower in ρ).
    #[arg(long, default_value_t = crate::jam::DEFAULT_HANDOVER_KE)]
    pub handover_ke: f64,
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
    /// Continue from OUT/checkpoint.bin (the protocol options stored there win, except
    /// --max-steps and --max-evaluations when given: a run stopped at its budget goes on);
    /// a minimisation without it continues from OUT/checkpoint-lean.bin.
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

impl Args {
    /// The minimiser's parameters from the command line.
    fn minimize_params(&self) -> MinimizeParams {
        // only the pressure, tolerance, skin and stiffness are read: none depends on the dimension
        let mut p = MinimizeParams::for_jam(&self.protocol.params(3));
        if let Some(t) = self.minimize.tol_f {
            p.tol_f = t;
        }
        if let Some(n) = self.minimize.max_evaluations {
            p.max_evaluations = n;
        }
        p.memory = self.minimize.memory;
        p.max_displacement = self.minimize.max_displacement;
        p.max_strain = self.minimize.max_strain;
        p.skin = self.protocol.skin;
        p.skin_max = self.minimize.skin_max;
        if let Some(f) = self.minimize.free_particles {
            p.free_particles = f;
        }
        p.overlap_fraction = self.overlap_fraction;
        p.thermo_every = self.protocol.thermo_every.min(100);
        p.cell_free = self.barostat != Some(BarostatKind::None);
        p
    }

    /// The library's description of the run the command line asks for.
    pub fn job(&self) -> JamRun {
        JamRun {
            input: self.input.input.clone(),
            read: self.input.options(),
            output: self.output.clone(),
            engine: self.engine,
            method: self.method,
            protocol: Protocols {
                two: self.protocol.params(2),
                three: self.protocol.params(3),
            },
            minimize: self.minimize_params(),
            options: EngineOptions {
                barostat: self.barostat.unwrap_or(BarostatKind::DeformPressure),
                threads: self.threads,
                unsafe_params: self.unsafe_params,
                overlap_fraction: self.overlap_fraction,
                tilt_cap: self.deform_pressure_tilt_cap,
                ..Default::default()
            },
            masses: self.masses,
            handover_ke: self.handover_ke,
            checkpoint_every: self.checkpoint_every,
            resume: self.resume,
            resume_max_steps: self.protocol.max_steps,
            resume_max_evaluations: self.minimize.max_evaluations,
            resume_free_particles: self.minimize.free_particles,
            resume_tol_f: self.minimize.tol_f,
            neighbor: self.neighbor,
            ranks: self.ranks,
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let summary = crate::jam::run(&args.job())?;
    if args.json {
        crate::app::print_json(&summary)?;
    } else {
        eprintln!("{}", summary.line(&args.output));
    }
    Ok(())
}
