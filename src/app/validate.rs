//! `powerjam validate`: engines against each other, and jammed states against each other.
//!
//! * `validate FILE [--engines A,B]` — both engines run the same steps from FILE; the report
//!   (`validate.json`, `validate.csv`, `validate.png`) says which quantity parts, by how much and
//!   since when.
//! * `validate --compare A B` — two jammed states or ensembles (each a file, a comma-separated
//!   list or a glob); `index.md`, `report.json` and charts; non-zero exit when a quantity
//!   differs or a state is not jammed.
//! * `validate FILE --jam --seeds K --engines rust,lammps-2021` — K perturbed copies of FILE
//!   jammed by each engine, the ensembles compared as above.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::app::deck::ProtocolArgs;
use crate::app::input::InputArgs;
use crate::dem::BarostatKind;
use crate::packing::{AnyPacking, Packing};
use crate::validate::compare::{compare, CompareOptions, Comparison};
use crate::validate::engines::EngineSpec;
use crate::validate::ensemble::{jam_ensemble, slug, EnsembleOptions, JamRecord, Protocol};
use crate::validate::report::{g, index_md, write_comparison, write_trajectory};
use crate::validate::state::{measure, State, StateOptions};
use crate::validate::trajectory::{target_for, validate};
use crate::validate::EngineKind;

/// Arguments of `powerjam validate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// LAMMPS data file or dump to run (trajectory and --jam modes).
    pub input: Option<PathBuf>,
    /// Compare two jammed states or ensembles: each side a file, a comma-separated list or a
    /// glob (quote it), e.g. `--compare 'a/*.data' b.dump`.
    #[arg(long, num_args = 2, value_names = ["A", "B"])]
    pub compare: Option<Vec<String>>,
    /// Jam --seeds perturbed copies of INPUT with every engine and compare the ensembles.
    #[arg(long)]
    pub jam: bool,
    /// Copies per engine (--jam).
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
    /// Displacement amplitude of the copies, σ units (--jam).
    #[arg(long, default_value_t = 1e-3)]
    pub perturbation: f64,
    /// How the copies are jammed (--jam): paper, or masses (paper with M ∝ D²).
    #[arg(long, value_enum, default_value_t = Protocol::Paper)]
    pub protocol: Protocol,
    /// Engines, comma-separated: rust, lammps-2021, lammps-2024, each with optional
    /// `:key=value` overrides (gamma-n, kn, pressure, tilt-cap=fixed|wheel2025, protocol).
    /// Trajectory mode: exactly two (default: rust and the LAMMPS build of --barostat, with the
    /// build's tilt cap);
    /// --jam: two or more (default: rust,lammps-2021), the first compared with each other.
    #[arg(long)]
    pub engines: Option<String>,
    /// Dump frame (0-based; default the last) of every dump read.
    #[arg(long)]
    pub frame: Option<i64>,
    /// Dimension, overriding detection.
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: Option<u8>,
    /// Box control of both engines in trajectory mode (deform-variable: LAMMPS 29Sep2021 deck;
    /// deform-pressure: LAMMPS ≥ 2024 deck; none: a fixed box).
    #[arg(long, value_enum, default_value_t = BarostatKind::DeformVariable)]
    pub barostat: BarostatKind,
    /// Steps of the compared trajectory.
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    /// Compare every this many steps.
    #[arg(long, default_value_t = 50)]
    pub every: u64,
    /// Trajectory deviation above which a quantity is reported as differing.
    #[arg(long, default_value_t = 1e-8)]
    pub tolerance: f64,
    /// States: relative tolerance of every static pressure component against p_a.
    #[arg(long, default_value_t = 1e-2)]
    pub pressure_tolerance: f64,
    /// States: largest force residual max |F_i|/(p_a D_i^(d−1)) of a jammed state.
    #[arg(long, default_value_t = 0.5)]
    pub max_residual: f64,
    /// States: largest KE per particle of a jammed state (default 100 × --tol-ke).
    #[arg(long)]
    pub max_ke: Option<f64>,
    /// States: blocks per axis of the jackknife spread.
    #[arg(long, default_value_t = 3)]
    pub blocks: usize,
    /// States: logarithmic diameter classes of the contacts-per-size-class comparison.
    #[arg(long, default_value_t = 4)]
    pub size_classes: usize,
    /// States: largest q of S(q).
    #[arg(long, default_value_t = 10.0)]
    pub q_max: f64,
    /// States: log bins of S(q) per decade.
    #[arg(long, default_value_t = 10.0)]
    pub bins_per_decade: f64,
    /// States: d_f fit window (default 2π/λ ≤ q ≤ 1).
    #[arg(long)]
    pub fit_qmin: Option<f64>,
    #[arg(long)]
    pub fit_qmax: Option<f64>,
    /// States: differences beyond this many expected spreads differ.
    #[arg(long, default_value_t = 3.0)]
    pub sigmas: f64,
    /// Native engine threads (--jam).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    #[command(flatten)]
    pub protocol_args: ProtocolArgs,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print the result as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    if let Some(sides) = &args.compare {
        anyhow::ensure!(
            args.input.is_none() && !args.jam,
            "--compare takes its two sides as its own arguments; drop the positional file and --jam"
        );
        return run_compare(&args, sides);
    }
    let input = args
        .input
        .clone()
        .context("name a data file or dump to run (or use --compare A B)")?;
    let loaded = InputArgs {
        input,
        frame: args.frame,
        dim: args.dim,
    }
    .load()?;
    if args.jam {
        return match loaded.packing {
            AnyPacking::Two(p) => run_jam::<2>(&args, &p),
            AnyPacking::Three(p) => run_jam::<3>(&args, &p),
        };
    }
    run_trajectory(&args, &loaded.packing)
}

fn command_line() -> String {
    let mut v: Vec<String> = std::env::args().collect();
    if let Some(first) = v.first_mut() {
        *first = "powerjam".into();
    }
    v.join(" ")
}

fn run_trajectory(args: &Args, packing: &AnyPacking) -> anyhow::Result<()> {
    let dim = packing.dim();
    let params = args.protocol_args.params(dim);
    let engines = match &args.engines {
        Some(t) => EngineSpec::parse_list(t)?,
        None => {
            let target = target_for(args.barostat);
            let mut rust = EngineSpec::plain(EngineKind::Rust);
            if target == crate::lammps::runner::Target::Lammps2024 {
                // compare like with like: builds released up to 2025 cap tilt velocities
                let lmp = crate::lammps::runner::Lammps::find(target)?;
                let year = crate::lammps::runner::version_year(&lmp.version).unwrap_or(0);
                if year <= 2025 {
                    rust = EngineSpec::parse("rust:tilt-cap=wheel2025")?;
                }
            }
            vec![
                rust,
                EngineSpec::plain(match target {
                    crate::lammps::runner::Target::Lammps2021 => EngineKind::Lammps2021,
                    crate::lammps::runner::Target::Lammps2024 => EngineKind::Lammps2024,
                }),
            ]
        }
    };
    anyhow::ensure!(
        engines.len() == 2,
        "--engines names {} engine(s); the trajectory mode compares exactly two",
        engines.len()
    );
    let v = crate::with_packing!(packing, p => validate(
        p,
        &params,
        &engines[0],
        &engines[1],
        args.barostat,
        args.steps,
        args.every,
        args.tolerance,
    )?);
    write_trajectory(&args.output, &v)?;
    eprint!("{}", v.table());
    if args.json {
        crate::app::print_json(&v)?;
    }
    let bad: Vec<String> = v
        .comparisons
        .iter()
        .filter_map(|c| {
            c.exceeds_since
                .map(|k| format!("{} since step {k}", c.quantity))
        })
        .collect();
    anyhow::ensure!(
        bad.is_empty(),
        "the engines differ beyond --tolerance {}: {}; see {}",
        args.tolerance,
        bad.join(", "),
        args.output.join("validate.png").display()
    );
    Ok(())
}

/// Files of one side: comma-separated names and globs.
fn expand(side: &str) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for part in side.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if part.contains(['*', '?', '[']) && !Path::new(part).exists() {
            let mut found: Vec<PathBuf> = glob::glob(part)
                .with_context(|| format!("bad pattern {part:?}"))?
                .collect::<Result<_, _>>()?;
            anyhow::ensure!(!found.is_empty(), "{part:?} matches no file");
            found.sort();
            out.extend(found);
        } else {
            anyhow::ensure!(Path::new(part).exists(), "{part}: no such file");
            out.push(PathBuf::from(part));
        }
    }
    anyhow::ensure!(!out.is_empty(), "--compare side {side:?} names no file");
    Ok(out)
}

fn state_options<const D: usize>(args: &Args, all: &[&Packing<D>]) -> StateOptions {
    let params = args.protocol_args.params(D);
    let dmin = all
        .iter()
        .flat_map(|p| p.diameters.iter().copied())
        .fold(f64::INFINITY, f64::min);
    let dmax = all
        .iter()
        .flat_map(|p| p.diameters.iter().copied())
        .fold(0.0, f64::max);
    let k = args.size_classes.max(1);
    let span = (dmax / dmin).ln();
    let mut class_edges: Vec<f64> = (0..=k)
        .map(|i| dmin * (span * i as f64 / k as f64).exp())
        .collect();
    class_edges[k] = dmax;
    // S(q) from the wave vector every cell has
    let q_min = all
        .iter()
        .map(|p| 2.0 * std::f64::consts::PI / p.cell.perpendicular_widths().min())
        .fold(0.0, f64::max);
    let lambda = dmax / dmin;
    StateOptions {
        pressure: params.pressure,
        kn: params.kn,
        pressure_tolerance: args.pressure_tolerance,
        max_residual: args.max_residual,
        max_ke: args.max_ke.unwrap_or(100.0 * params.tol_ke),
        blocks: args.blocks,
        class_edges,
        q_min,
        q_max: args.q_max,
        per_decade: args.bins_per_decade,
        fit_q: (
            args.fit_qmin.unwrap_or(2.0 * std::f64::consts::PI / lambda),
            args.fit_qmax.unwrap_or(1.0),
        ),
    }
}

fn measure_sides<const D: usize>(
    args: &Args,
    sides: &[Vec<(String, Packing<D>)>],
) -> anyhow::Result<(CompareOptions, Vec<Vec<State>>)> {
    let all: Vec<&Packing<D>> = sides.iter().flatten().map(|(_, p)| p).collect();
    let so = state_options(args, &all);
    let mut out = Vec::new();
    for side in sides {
        let mut states = Vec::new();
        for (name, p) in side {
            states.push(measure(p, name, &so).with_context(|| format!("measuring {name}"))?);
        }
        out.push(states);
    }
    Ok((
        CompareOptions {
            state: so,
            sigmas: args.sigmas,
        },
        out,
    ))
}

fn finish(args: &Args, cmps: &[&Comparison]) -> anyhow::Result<()> {
    for c in cmps {
        eprintln!("{} vs {}:", c.a.label, c.b.label);
        for r in &c.rows {
            eprintln!(
                "  {:<18} A {:>12}  B {:>12}  score {:>8}  {}",
                r.quantity,
                g(r.a),
                g(r.b),
                g(r.score),
                r.verdict.text()
            );
        }
    }
    if args.json {
        crate::app::print_json(&cmps)?;
    }
    let bad: Vec<String> = cmps
        .iter()
        .flat_map(|c| {
            c.failures().into_iter().map(move |r| {
                format!(
                    "{} ({} vs {}: {})",
                    r.quantity,
                    c.a.label,
                    c.b.label,
                    r.verdict.text()
                )
            })
        })
        .collect();
    anyhow::ensure!(
        bad.is_empty(),
        "{} quantit{} differ or show a state that is not jammed: {}; see {}",
        bad.len(),
        if bad.len() == 1 { "y" } else { "ies" },
        bad.join(", "),
        args.output.join("index.md").display()
    );
    Ok(())
}

fn run_compare(args: &Args, sides: &[String]) -> anyhow::Result<()> {
    let mut loaded: Vec<Vec<(String, AnyPacking)>> = Vec::new();
    for side in sides {
        let mut v = Vec::new();
        for f in expand(side)? {
            let l = InputArgs {
                input: f.clone(),
                frame: args.frame,
                dim: args.dim,
            }
            .load()?;
            v.push((f.display().to_string(), l.packing));
        }
        loaded.push(v);
    }
    let dim = loaded[0][0].1.dim();
    for (name, p) in loaded.iter().flatten() {
        anyhow::ensure!(
            p.dim() == dim,
            "{name} is {}d but {} is {dim}d; compare packings of one dimension",
            p.dim(),
            loaded[0][0].0
        );
    }
    let label = |s: &str| s.to_string();
    fn split<const D: usize>(l: Vec<Vec<(String, AnyPacking)>>) -> Vec<Vec<(String, Packing<D>)>> {
        l.into_iter()
            .map(|side| {
                side.into_iter()
                    .filter_map(|(n, p)| take::<D>(p).map(|p| (n, p)))
                    .collect()
            })
            .collect()
    }
    let cmd = command_line();
    let cmp = if dim == 2 {
        compare_dim::<2>(
            args,
            split::<2>(loaded),
            &label(&sides[0]),
            &label(&sides[1]),
        )?
    } else {
        compare_dim::<3>(
            args,
            split::<3>(loaded),
            &label(&sides[0]),
            &label(&sides[1]),
        )?
    };
    write_comparison(&args.output, &cmp, &cmd)?;
    finish(args, &[&cmp])
}

/// The packing as `Packing<D>` when it has dimension `D`.
fn take<const D: usize>(p: AnyPacking) -> Option<Packing<D>> {
    let b: Box<dyn std::any::Any> = match p {
        AnyPacking::Two(p) => Box::new(p),
        AnyPacking::Three(p) => Box::new(p),
    };
    b.downcast::<Packing<D>>().ok().map(|b| *b)
}

fn compare_dim<const D: usize>(
    args: &Args,
    sides: Vec<Vec<(String, Packing<D>)>>,
    la: &str,
    lb: &str,
) -> anyhow::Result<Comparison> {
    let (o, mut states) = measure_sides(args, &sides)?;
    let b = states.pop().unwrap();
    let a = states.pop().unwrap();
    Ok(compare(la, a, lb, b, &o))
}

fn run_jam<const D: usize>(args: &Args, p: &Packing<D>) -> anyhow::Result<()> {
    let engines = EngineSpec::parse_list(args.engines.as_deref().unwrap_or("rust,lammps-2021"))?;
    anyhow::ensure!(
        engines.len() >= 2,
        "--jam compares ensembles of two or more engines; --engines names {}",
        engines.len()
    );
    let params = args.protocol_args.params(D);
    let opts = EnsembleOptions {
        seeds: args.seeds,
        perturbation: args.perturbation,
        protocol: args.protocol,
        threads: args.threads,
    };
    let ens = jam_ensemble(
        p,
        &params,
        &engines,
        &opts,
        &args.output,
        &mut |r: &JamRecord| {
            eprintln!(
                "jammed {} seed {} ({}): {} in {:.1} s{}",
                r.engine,
                r.seed,
                r.protocol,
                r.steps.map(|s| format!("{s} steps")).unwrap_or_default(),
                r.wall_seconds,
                if r.halted { "" } else { ", NOT halted" }
            );
        },
    )?;
    let records: Vec<JamRecord> = ens.iter().flatten().map(|(_, r)| r.clone()).collect();
    crate::output::write_json(&args.output.join("ensemble.json"), &records)?;
    let sides: Vec<Vec<(String, Packing<D>)>> = ens
        .into_iter()
        .map(|side| side.into_iter().map(|(p, r)| (r.file, p)).collect())
        .collect();
    let (o, states) = measure_sides(args, &sides)?;
    let cmd = command_line();
    let mut cmps = Vec::new();
    for k in 1..engines.len() {
        cmps.push(compare(
            &engines[0].label,
            states[0].clone(),
            &engines[k].label,
            states[k].clone(),
            &o,
        ));
    }
    let mut table = String::from(
        "\n## Jams\n\n| engine | protocol | seed | halted | steps | wall (s) | state |\n|---|---|---|---|---|---|---|\n",
    );
    for r in &records {
        table += &format!(
            "| {} | {} | {} | {} | {} | {:.1} | {} |\n",
            r.engine,
            r.protocol,
            r.seed,
            r.halted,
            r.steps.map(|s| s.to_string()).unwrap_or_default(),
            r.wall_seconds,
            r.file
        );
    }
    if cmps.len() == 1 {
        write_comparison(&args.output, &cmps[0], &cmd)?;
        let text = index_md(&cmps[0], &cmd) + &table;
        crate::output::write_atomic(&args.output.join("index.md"), |w| {
            std::io::Write::write_all(w, text.as_bytes())
        })?;
    } else {
        let mut index = format!(
            "# Ensemble comparison ({D}d)\n\n`{cmd}`\n\n| A | B | verdict |\n|---|---|---|\n"
        );
        for c in &cmps {
            let sub = format!("{}-vs-{}", slug(&c.a.label), slug(&c.b.label));
            let dir = args.output.join(&sub);
            std::fs::create_dir_all(&dir)?;
            write_comparison(&dir, c, &cmd)?;
            let f = c.failures();
            index += &format!(
                "| {} | {} | [{}]({sub}/index.md) |\n",
                c.a.label,
                c.b.label,
                if f.is_empty() {
                    "agree".to_string()
                } else {
                    f.iter()
                        .map(|r| r.quantity.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                }
            );
        }
        index += &table;
        crate::output::write_atomic(&args.output.join("index.md"), |w| {
            std::io::Write::write_all(w, index.as_bytes())
        })?;
    }
    finish(args, &cmps.iter().collect::<Vec<_>>())
}
