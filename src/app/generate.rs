//! `powerjam generate`: power-law diameters with the paper's particle-count rule, placed dilute
//! in a periodic cube (square), written as a LAMMPS data file.

use std::path::PathBuf;

use rand::SeedableRng;
use serde::Serialize;

use crate::lammps::data::write_data;
use crate::packing::{place_dilute, Packing};
use crate::psd::{default_n_big, PowerLaw, BIG_FRACTION};

/// Arguments of `powerjam generate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dimension: 2 (disks) or 3 (spheres).
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: u8,
    /// Power-law exponent β of N(D) ∝ D^-β.
    #[arg(long, allow_hyphen_values = true)]
    pub beta: f64,
    /// Size ratio λ = D_max/D_min (σ = 1).
    #[arg(long)]
    pub lambda: f64,
    /// Minimum number of particles with D > 0.95λ (default: 10 in 3d, 50 in 2d, as the paper).
    #[arg(long)]
    pub n_big: Option<usize>,
    /// Representativity multiplier m ≥ 1 in N = ⌈m·n_big/P_big⌉.
    #[arg(long, default_value_t = 1.0)]
    pub multiplier: f64,
    /// Particle count, overriding the paper's rule (n_big is still guaranteed).
    #[arg(long)]
    pub n: Option<usize>,
    /// Packing fraction of the dilute initial state (0 < φ0 < 0.5).
    #[arg(long, default_value_t = 0.1)]
    pub phi0: f64,
    /// Random seed (the same seed gives the same file).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Packing fraction ρ at which to predict the jammed cell size L/λσ (e.g. Table 1's ρ).
    #[arg(long)]
    pub rho: Option<f64>,
    /// Mass scaling written as per-atom densities: paper (ρ_m = 1), surface (M ∝ D^(d-1),
    /// faster damped dynamics, same static states), equal.
    #[arg(long, value_enum, default_value_t = crate::packing::Masses::Paper)]
    pub masses: crate::packing::Masses,
    /// Output LAMMPS data file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What `generate` reports.
#[derive(Debug, Serialize)]
pub struct Summary {
    pub file: String,
    pub dim: usize,
    pub beta: f64,
    pub lambda: f64,
    pub seed: u64,
    pub n: usize,
    pub n_big_required: usize,
    pub n_big: usize,
    pub p_big: f64,
    pub mean_diameter: f64,
    pub mean_diameter_expected: f64,
    pub mean_volume: f64,
    pub mean_volume_expected: f64,
    pub d_min: f64,
    pub d_max: f64,
    pub phi0: f64,
    pub box_length: f64,
    /// Predicted L/λσ at `rho` (None when no ρ was given).
    pub rho: Option<f64>,
    pub predicted_l_over_lambda: Option<f64>,
    pub placement_attempts: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let summary = generate(&args)?;
    if args.json {
        crate::app::print_json(&summary)?;
    } else {
        eprintln!(
            "wrote {}: N = {} ({} with D > {:.4}), L = {:.6}, φ0 = {}{}",
            summary.file,
            summary.n,
            summary.n_big,
            BIG_FRACTION * summary.lambda,
            summary.box_length,
            summary.phi0,
            summary
                .predicted_l_over_lambda
                .map(|v| format!(", predicted L/λσ = {v:.3} at ρ = {}", summary.rho.unwrap()))
                .unwrap_or_default()
        );
    }
    Ok(())
}

/// Runs the generator (library entry point of the subcommand).
pub fn generate(args: &Args) -> anyhow::Result<Summary> {
    let dim = args.dim as usize;
    let law = PowerLaw::new(args.beta, args.lambda)?;
    let n_big = args.n_big.unwrap_or_else(|| default_n_big(dim));
    if let Some(rho) = args.rho {
        anyhow::ensure!(
            rho.is_finite() && rho > 0.0 && rho < 1.0,
            "--rho {rho}: a packing fraction lies between 0 and 1"
        );
    }
    let n = match args.n {
        Some(n) => n,
        None => law.particle_count(n_big, args.multiplier)?,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let diameters = law.sample_guaranteed(n, n_big, &mut rng)?;
    let summary = match dim {
        2 => place_and_write::<2>(args, &law, &diameters, n_big, &mut rng)?,
        _ => place_and_write::<3>(args, &law, &diameters, n_big, &mut rng)?,
    };
    Ok(summary)
}

fn place_and_write<const D: usize>(
    args: &Args,
    law: &PowerLaw,
    diameters: &[f64],
    n_big_required: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> anyhow::Result<Summary> {
    let (mut packing, placement): (Packing<D>, _) =
        place_dilute::<D, _>(diameters, args.phi0, rng)?;
    args.masses.apply(&mut packing);
    let title = format!(
        "powerjam generate: dim {D} beta {} lambda {} N {} seed {} phi0 {}",
        args.beta,
        args.lambda,
        diameters.len(),
        args.seed,
        args.phi0
    );
    write_data(&args.output, &packing, &title)?;
    let n = diameters.len();
    let big = diameters
        .iter()
        .filter(|&&d| d > BIG_FRACTION * args.lambda)
        .count();
    Ok(Summary {
        file: args.output.display().to_string(),
        dim: D,
        beta: args.beta,
        lambda: args.lambda,
        seed: args.seed,
        n,
        n_big_required,
        n_big: big,
        p_big: law.p_big(),
        mean_diameter: diameters.iter().sum::<f64>() / n as f64,
        mean_diameter_expected: law.moment(1.0),
        mean_volume: crate::packing::solid_volume(D, diameters.iter().copied()) / n as f64,
        mean_volume_expected: law.mean_volume(D),
        d_min: diameters.iter().cloned().fold(f64::INFINITY, f64::min),
        d_max: diameters.iter().cloned().fold(0.0, f64::max),
        phi0: args.phi0,
        box_length: packing.cell.lengths()[0],
        rho: args.rho,
        predicted_l_over_lambda: args.rho.map(|rho| law.box_length(D, n, rho) / args.lambda),
        placement_attempts: placement.attempts,
    })
}
