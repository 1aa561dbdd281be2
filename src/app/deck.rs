//! `powerjam deck`: a LAMMPS input deck for constant-pressure triclinic jamming.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use crate::lammps::deck::{collection_bounds, DeckSpec, NeighborStyle};
use crate::lammps::runner::Target;
use crate::protocol::{stable_tau, HaltKe, JamParams};

/// The protocol options shared by `deck` and `jam` (defaults: the paper's protocol).
#[derive(Debug, Clone, clap::Args)]
pub struct ProtocolArgs {
    /// Applied pressure p_a (paper: 1e-4 and 1e-6).
    #[arg(long, default_value_t = 1e-4)]
    pub pressure: f64,
    /// Time step.
    #[arg(long, default_value_t = 0.02)]
    pub dt: f64,
    /// Barostat time constant τ (default: the stability rule 5·Δt·(k_n/2)·d/p_a).
    #[arg(long)]
    pub tau: Option<f64>,
    /// Cap on the strain rate of the box (1/time).
    #[arg(long, default_value_t = 1e-3)]
    pub rate_max: f64,
    /// Relative tolerance on every pressure-tensor component.
    #[arg(long, default_value_t = 1e-3)]
    pub tol_p: f64,
    /// Kinetic-energy threshold per particle for the halt.
    #[arg(long, default_value_t = 1e-10)]
    pub tol_ke: f64,
    /// Which kinetic energy the halt tests.
    #[arg(long, value_enum, default_value_t = HaltKe::All)]
    pub halt_ke: HaltKe,
    /// Test the halt every this many steps.
    #[arg(long, default_value_t = 100)]
    pub halt_every: u64,
    /// Maximum number of steps (default 2000000; `jam --resume`: replaces the checkpoint's).
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Verlet skin.
    #[arg(long, default_value_t = 0.3)]
    pub skin: f64,
    /// Normal damping γ_n.
    #[arg(long, default_value_t = 0.5)]
    pub gamma_n: f64,
    /// Cut the damping force when it would make a contact attractive (LAMMPS limit_damping;
    /// the paper's force law has no such cut-off).
    #[arg(long)]
    pub limit_damping: bool,
    /// Thermo output every this many steps.
    #[arg(long, default_value_t = 10_000)]
    pub thermo_every: u64,
    /// Dump the trajectory every this many steps (0: final state only).
    #[arg(long, default_value_t = 0)]
    pub dump_every: u64,
}

impl ProtocolArgs {
    /// The protocol parameters in `dim` dimensions.
    pub fn params(&self, dim: usize) -> JamParams {
        let mut p = JamParams::paper(dim, self.pressure);
        p.dt = self.dt;
        p.tau = self
            .tau
            .unwrap_or_else(|| stable_tau(dim, self.pressure, self.dt, p.kn));
        p.rate_max = self.rate_max;
        p.tol_p = self.tol_p;
        p.tol_ke = self.tol_ke;
        p.halt_ke = self.halt_ke;
        p.halt_every = self.halt_every;
        if let Some(n) = self.max_steps {
            p.max_steps = n;
        }
        p.skin = self.skin;
        p.gamma_n = self.gamma_n;
        p.limit_damping = self.limit_damping;
        p.thermo_every = self.thermo_every;
        p.dump_every = self.dump_every;
        p
    }
}

/// Arguments of `powerjam deck`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Data file the deck will read: sets its dimension and size range, and the deck's default
    /// `data` variable.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Dimension (needed without --data).
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: Option<u8>,
    /// Size ratio λ (needed without --data, for the neighbor collections; σ = 1).
    #[arg(long)]
    pub lambda: Option<f64>,
    /// LAMMPS generation to write for.
    #[arg(long, value_enum, default_value_t = Target::Lammps2021)]
    pub target: Target,
    /// Neighbor-list style.
    #[arg(long, value_enum, default_value_t = NeighborStyle::Multi)]
    pub neighbor: NeighborStyle,
    /// Output prefix the deck writes (PREFIX.data, PREFIX.dump); `-var out` overrides it.
    #[arg(long, default_value = "jam")]
    pub out: String,
    /// Set every particle's density in the deck, after read_data, overriding the data file's
    /// (default: keep the data file's). Masses set the speed of the damped dynamics, not the
    /// jammed state; `surface` reaches the halt in fewer steps.
    #[arg(long, value_enum)]
    pub masses: Option<crate::packing::Masses>,
    #[command(flatten)]
    pub protocol: ProtocolArgs,
    /// Deck file to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Summary<'a> {
    deck: String,
    spec: &'a DeckSpec,
    collection_bounds: Vec<f64>,
    command: String,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let spec = spec(&args)?;
    let text = spec.render()?;
    crate::output::write_atomic(&args.output, |w| w.write_all(text.as_bytes()))?;
    let command = format!(
        "lmp -in {} -var data {} -var out {}",
        args.output.display(),
        spec.data,
        spec.out
    );
    if args.json {
        crate::app::print_json(&Summary {
            deck: args.output.display().to_string(),
            spec: &spec,
            collection_bounds: collection_bounds(spec.d_min, spec.d_max),
            command,
        })?;
    } else {
        eprintln!(
            "wrote {} for {}; run it with: {command}",
            args.output.display(),
            spec.target.name()
        );
    }
    Ok(())
}

/// The deck specification the arguments describe.
pub fn spec(args: &Args) -> anyhow::Result<DeckSpec> {
    let (dim, d_min, d_max, data) = match &args.data {
        Some(path) => {
            let p = crate::lammps::data::read_data(path, args.dim.map(|d| d as usize))
                .with_context(|| format!("reading {}", path.display()))?;
            let (dim, lo, hi) = crate::with_packing!(&p, q => (
                q.cell.lengths().len(),
                q.diameters.iter().cloned().fold(f64::INFINITY, f64::min),
                q.diameters.iter().cloned().fold(0.0, f64::max)
            ));
            (dim, lo, hi, path.display().to_string())
        }
        None => {
            let dim = args
                .dim
                .context("--dim is needed when no --data file is given")?
                as usize;
            let lambda = args
                .lambda
                .context("--lambda is needed when no --data file is given (it sizes the neighbor collections)")?;
            anyhow::ensure!(
                lambda.is_finite() && lambda >= 1.0,
                "--lambda {lambda} must be ≥ 1"
            );
            (dim, 1.0, lambda, "system.data".to_string())
        }
    };
    if let (Some(d), Some(_)) = (args.dim, &args.data) {
        anyhow::ensure!(d as usize == dim, "--dim {d} disagrees with the data file");
    }
    let spec = DeckSpec {
        target: args.target,
        params: args.protocol.params(dim),
        neighbor: args.neighbor,
        d_min,
        d_max,
        data,
        out: args.out.clone(),
        masses: args.masses,
    };
    spec.validate()?;
    Ok(spec)
}
