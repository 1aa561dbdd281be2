//! `powerjam bench place`: sampling and dilute placement of many particles, as `generate` does
//! them (the data file is written too, unless `--no-write`).

use std::time::Instant;

use rand::SeedableRng;
use serde::Serialize;

use crate::packing::place_dilute;
use crate::psd::{default_n_big, PowerLaw};

/// Arguments of `powerjam bench place`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: u8,
    #[arg(long, default_value_t = 3.3)]
    pub beta: f64,
    #[arg(long, default_value_t = 50.0)]
    pub lambda: f64,
    /// Number of particles.
    #[arg(long, default_value_t = 1_000_000)]
    pub n: usize,
    #[arg(long, default_value_t = 0.1)]
    pub phi0: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the data file here (timed separately).
    #[arg(short, long)]
    pub output: Option<std::path::PathBuf>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    dim: usize,
    n: usize,
    beta: f64,
    lambda: f64,
    phi0: f64,
    sample_s: f64,
    place_s: f64,
    write_s: Option<f64>,
    attempts_per_particle: f64,
    particles_per_s: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dim = args.dim as usize;
    let law = PowerLaw::new(args.beta, args.lambda)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let t0 = Instant::now();
    let d = law.sample_guaranteed(args.n, default_n_big(dim), &mut rng)?;
    let sample_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (attempts, write_s) = match dim {
        2 => {
            let (p, pl) = place_dilute::<2, _>(&d, args.phi0, &mut rng)?;
            let place = t1.elapsed();
            let w = write(&args, &p)?;
            ((pl.attempts, place), w)
        }
        _ => {
            let (p, pl) = place_dilute::<3, _>(&d, args.phi0, &mut rng)?;
            let place = t1.elapsed();
            let w = write(&args, &p)?;
            ((pl.attempts, place), w)
        }
    };
    let place_s = attempts.1.as_secs_f64();
    let r = Report {
        dim,
        n: args.n,
        beta: args.beta,
        lambda: args.lambda,
        phi0: args.phi0,
        sample_s,
        place_s,
        write_s,
        attempts_per_particle: attempts.0 as f64 / args.n as f64,
        particles_per_s: args.n as f64 / place_s,
    };
    if args.json {
        crate::app::print_json(&r)?;
    } else {
        println!(
            "place {}d N = {} β = {} λ = {} φ0 = {}: sample {:.3} s, place {:.3} s ({:.3e} particles/s, {:.2} trials each){}",
            r.dim,
            r.n,
            r.beta,
            r.lambda,
            r.phi0,
            r.sample_s,
            r.place_s,
            r.particles_per_s,
            r.attempts_per_particle,
            r.write_s.map(|w| format!(", write {w:.3} s")).unwrap_or_default()
        );
    }
    Ok(())
}

fn write<const D: usize>(
    args: &Args,
    p: &crate::packing::Packing<D>,
) -> anyhow::Result<Option<f64>> {
    let Some(path) = &args.output else {
        return Ok(None);
    };
    let t = Instant::now();
    crate::lammps::data::write_data(path, p, "powerjam bench place")?;
    Ok(Some(t.elapsed().as_secs_f64()))
}
