//! `powerjam demo`: the whole pipeline on two built-in scenes, with no LAMMPS needed.
//!
//! Each scene is generated, jammed at constant pressure by the native engine, analysed for
//! contacts and rattlers, its S(q) computed with and without rattlers, d_f fitted and everything
//! plotted. Every step calls with typed arguments what its subcommand calls after parsing
//! (the S(q) results go to the fits and charts in memory), and the report lists the command
//! line equivalent to every step, so every number in it can be reproduced (or scaled up) by
//! hand; the tests check that each listed line parses to the arguments the demo used.
//!
//! The scenes are sized for a 2-core machine and a few minutes, which the paper's protocol
//! (Δt = 0.02, p_a = 10⁻⁴, tolerance 10⁻³ on every stress component, KE/N < 10⁻¹⁰, millions of
//! particles) does not allow. The demo keeps the force law and the barostat and relaxes the
//! protocol where the figures it reports do not depend on it: a larger time step (still below
//! the stability limit, which the engine checks), a pressure tolerance of 1 %, the kinetic
//! energy of the non-rattler backbone as halt test (rattlers keep rattling long after the
//! backbone is still) and a step budget. Whether a scene met the halt or
//! spent its budget is stated in the report.
//!
//! A demo that is stopped (Ctrl-C, a killed shell) resumes where it was: the jamming runs keep
//! checkpoints in their folders, and running `powerjam demo` again continues them; the fast
//! analysis steps are simply redone.

mod report;
mod steps;

pub use report::{markdown, Report, SceneReport};

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;

use report::fit_text;
use steps::{auto_fit_step, fit_step, jam_step, series_steps, sq_plot_step};

use crate::app::fit::{fit_curve, FitReport};
use crate::contacts::Analysis;
use crate::fractal::{Curve, PowerLawFit};
use crate::lammps::particles::{read_particles, Particles, ReadOptions};
use crate::sq::{Binning, SqResult, StructureFactor, Weights};

/// Arguments of `powerjam demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output folder (one sub-folder per scene, plus report.md and report.json).
    #[arg(short, long, default_value = "powerjam-demo")]
    pub output: PathBuf,
    /// Tiny scenes and short runs (seconds): checks that the pipeline works, not the physics.
    #[arg(long)]
    pub quick: bool,
    /// Threads of the engine (each thread count gives its own, bitwise reproducible,
    /// trajectory).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Discard what an earlier demo left in the output folder instead of resuming it.
    #[arg(long)]
    pub fresh: bool,
}

/// One built-in scene: the system, the relaxed protocol and the fit window.
#[derive(Clone, Debug, Serialize)]
pub struct Scene {
    pub name: &'static str,
    pub dim: usize,
    pub beta: f64,
    pub lambda: f64,
    pub n_big: usize,
    pub phi0: f64,
    pub seed: u64,
    pub dt: f64,
    pub pressure: f64,
    pub tol_p: f64,
    pub tol_ke: f64,
    pub max_steps: u64,
    /// Verlet skin: a performance setting only (the list holds every pair within reach either
    /// way); the compressing 2d scene rebuilds a third as often with 1.0 as with 0.3.
    pub skin: f64,
    /// Explicit fit window (None: the scene is too small to have a fractal regime).
    pub window: Option<(f64, f64)>,
    /// What the paper reports for the nearest system, for the report.
    pub paper: &'static str,
}

/// The demo's scenes: the full ones (about 75 s on the two cores of the reference box) or the
/// quick ones (seconds).
///
/// Δt = 0.2 is about a fifth of the critical step of the lightest contact (Δt_c = 0.90 for two
/// D = 1 spheres of density 1) and below the engine's stability limit Δt_c/√z_max; τ follows from
/// Δt by the barostat's stability rule. The 2d scene is about the largest that jams in the time:
/// its backbone relaxes on the time scale of its heaviest disks (mass ∝ λ³), which is why the
/// paper's λ = 200 runs took millions of steps.
pub fn scenes(quick: bool) -> Vec<Scene> {
    let tau = std::f64::consts::TAU;
    let quick_note = "(quick scene: too small and too short to compare with the paper)";
    let scene = |name, dim, beta, lambda, n_big, phi0, max_steps, skin, window, paper| Scene {
        name,
        dim,
        beta,
        lambda,
        n_big,
        phi0,
        seed: 3,
        dt: 0.2,
        pressure: 1e-4,
        tol_p: 1e-2,
        tol_ke: 1e-9,
        max_steps,
        skin,
        window,
        paper,
    };
    if quick {
        return vec![
            scene(
                "2d-quick",
                2,
                2.5,
                8.0,
                2,
                0.45,
                100_000,
                1.0,
                Some((tau / 8.0, 1.5)),
                quick_note,
            ),
            scene(
                "3d-quick", 3, 3.3, 3.0, 4, 0.3, 150_000, 0.3, None, quick_note,
            ),
        ];
    }
    vec![
        scene(
            "2d-beta2.5-lambda32",
            2,
            2.5,
            32.0,
            3,
            0.45,
            600_000,
            1.0,
            // from 2π/λ, where the largest disks stop setting the structure, to below the
            // first peak of the smallest
            Some((tau / 32.0, 0.9)),
            "Table 1, d = 2, β = 2.5, λ = 200 (5,020,131 disks): ρ = 0.950, ρ_NR = 0.918, \
             φ_R = 0.420, d_f = 1.28 ± 0.01",
        ),
        scene(
            "3d-beta3.3-lambda5",
            3,
            3.3,
            5.0,
            10,
            0.3,
            200_000,
            0.3,
            // 2π/λ = 1.26 lies above the first peak: no fractal regime, as the paper finds
            // already at λ = 32
            None,
            "Table 1, d = 3, β = 3.3, λ = 32 (232,797 spheres): ρ = 0.818, ρ_NR = 0.738, \
             φ_R = 0.810, no d_f (\"the fractal range is insufficient\")",
        ),
    ]
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    anyhow::ensure!(args.threads >= 1, "--threads must be at least 1");
    if args.fresh && args.output.exists() {
        std::fs::remove_dir_all(&args.output)
            .with_context(|| format!("cannot remove {}", args.output.display()))?;
    }
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    let mut reports = Vec::new();
    for scene in scenes(args.quick) {
        eprintln!(
            "\n== scene {}: {}d, β = {}, λ = {} ==",
            scene.name, scene.dim, scene.beta, scene.lambda
        );
        let r = run_scene(&scene, &args.output.join(scene.name), args.threads)
            .with_context(|| format!("demo scene {}", scene.name))?;
        reports.push(r);
    }
    let report = Report {
        version: env!("CARGO_PKG_VERSION"),
        quick: args.quick,
        threads: args.threads,
        wall_seconds: t0.elapsed().as_secs_f64(),
        scenes: reports,
    };
    crate::output::write_json(&args.output.join("report.json"), &report)?;
    let md = markdown(&report);
    crate::output::write_atomic(&args.output.join("report.md"), |w| {
        std::io::Write::write_all(w, md.as_bytes())
    })?;
    eprintln!(
        "\ndemo finished in {:.0} s; report in {}",
        report.wall_seconds,
        args.output.join("report.md").display()
    );
    print!("{md}");
    Ok(())
}

/// `["a", "b"]` → owned words.
fn words<const N: usize>(w: [&str; N]) -> Vec<String> {
    w.iter().map(|s| s.to_string()).collect()
}

fn path_str(p: &Path) -> String {
    p.display().to_string()
}

/// A subcommand line (the words after `powerjam`) as the shell would show it.
fn shell_line(words: &[String]) -> String {
    let quoted =
        shlex::try_join(words.iter().map(String::as_str)).unwrap_or_else(|_| words.join(" "));
    format!("powerjam {quoted}")
}

/// One scene's run: its folder, the engine threads, and the commands that reproduce its files
/// (recorded for the report whether a step ran through the library or a subcommand).
struct SceneRun<'a> {
    scene: &'a Scene,
    dir: PathBuf,
    threads: usize,
    commands: Vec<String>,
}

impl SceneRun<'_> {
    fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    fn f(&self, name: &str) -> String {
        path_str(&self.file(name))
    }

    /// Echoes and records the command line equivalent to a step.
    fn record(&mut self, words: &[String]) {
        let line = shell_line(words);
        eprintln!("$ {line}");
        self.commands.push(line);
    }

    /// Step 1, sizes and the dilute start (deterministic in the seed, so redoing it is harmless).
    fn generate(&mut self) -> anyhow::Result<crate::app::generate::Summary> {
        let sc = self.scene;
        let args = crate::app::generate::Args {
            dim: sc.dim as u8,
            beta: sc.beta,
            lambda: sc.lambda,
            n_big: Some(sc.n_big),
            multiplier: 1.0,
            n: None,
            phi0: sc.phi0,
            seed: sc.seed,
            rho: None,
            masses: crate::packing::Masses::Paper,
            output: self.file("initial.data"),
            json: false,
        };
        let mut w = words(["generate", "--dim"]);
        w.extend([
            sc.dim.to_string(),
            "--beta".into(),
            sc.beta.to_string(),
            "--lambda".into(),
            sc.lambda.to_string(),
            "--n-big".into(),
            sc.n_big.to_string(),
            "--phi0".into(),
            sc.phi0.to_string(),
            "--seed".into(),
            sc.seed.to_string(),
            "-o".into(),
            path_str(&args.output),
        ]);
        self.record(&w);
        let summary = crate::app::generate::generate(&args)?;
        crate::output::write_json(&self.file("generate.json"), &summary)?;
        Ok(summary)
    }

    /// Step 2, jamming at constant pressure with the native engine (resumes an interrupted run).
    fn jam(&mut self) -> anyhow::Result<crate::jam::Summary> {
        let (args, words) = jam_step(self.scene, &self.dir, self.threads);
        self.record(&words);
        Ok(crate::jam::run(&args.job())?)
    }

    /// Step 3, contacts and rattlers of the final state (the library's analysis, written as
    /// `powerjam rattlers` writes it).
    fn rattlers(&mut self) -> anyhow::Result<(Particles, Analysis)> {
        let final_dump = self.file("jam").join("final.dump");
        let mut w = vec!["rattlers".to_string(), path_str(&final_dump)];
        w.extend([
            "-o".into(),
            self.f("rattlers.dump"),
            "--stats".into(),
            self.f("rattlers.json"),
            "--bins-csv".into(),
            self.f("rattlers_by_size.csv"),
        ]);
        self.record(&w);
        let particles = read_particles(&final_dump, &ReadOptions::default())?;
        let timestep = particles.timestep.unwrap_or(0);
        let analysis = crate::with_packing!(&particles.packing, p => {
            let a = Analysis::compute(p, 0.0, None, 10, false)?;
            a.write_dump(&self.file("rattlers.dump"), p, timestep)?;
            anyhow::Ok(a)
        })?;
        crate::output::write_json(&self.file("rattlers.json"), &analysis.stats)?;
        crate::output::write_csv(
            &self.file("rattlers_by_size.csv"),
            &analysis.stats.size_bins,
        )?;
        Ok((particles, analysis))
    }

    /// Step 4, S(q) of all particles and of the non-rattlers, at twice the default resolution (more
    /// points in a fit window of well under a decade).
    fn structure_factors(
        &mut self,
        particles: &Particles,
        analysis: &Analysis,
        sets: &[&str],
    ) -> anyhow::Result<Vec<SqResult>> {
        let sf = StructureFactor {
            binning: Binning::Log { per_decade: 20.0 },
            max_memory: Some(4 << 30),
            ..StructureFactor::default()
        };
        let mut results = Vec::new();
        for which in sets {
            let out = self.file(&format!("sq_{which}.csv"));
            let mut w = vec!["sq".to_string(), self.f("rattlers.dump"), "-o".into()];
            w.extend([path_str(&out), "--bins-per-decade".into(), "20".into()]);
            let backbone_only = *which == "nr";
            if backbone_only {
                w.push("--exclude-rattlers".into());
            }
            self.record(&w);
            let keep: Vec<bool> = analysis.rattlers.flags().iter().map(|&r| !r).collect();
            let res = crate::with_packing!(&particles.packing, p => {
                if backbone_only {
                    sf.compute(&p.subset(&keep), &Weights::Unit)
                } else {
                    sf.compute(p, &Weights::Unit)
                }
            })?;
            for w in &res.warnings {
                eprintln!("sq: warning: {w}");
            }
            res.write_csv(&out)?;
            results.push(res);
        }
        Ok(results)
    }

    /// Step 5, d_f of the S(q) curves in memory: the scene's window, and the automatic search,
    /// which may refuse.
    fn fits(&mut self, sets: &[&str], curves: &[Curve]) -> anyhow::Result<Fits> {
        let mut fits = [None, None];
        for (k, which) in sets.iter().enumerate() {
            if let Some((args, words)) = fit_step(self.scene, &self.dir, which) {
                self.record(&words);
                let (report, _) = fit_curve(&curves[k], &args.file, &args.window)?;
                print_fit(&report);
                write_fit(&args, &report)?;
                fits[k] = Some(report);
            }
        }
        let last = sets.len() - 1;
        let (args, words) = auto_fit_step(self.scene, &self.dir, sets[last]);
        self.record(&words);
        let _ = std::fs::remove_file(args.output.as_ref().expect("the demo names it"));
        let auto_fit = match fit_curve(&curves[last], &args.file, &args.window) {
            Ok((report, _)) => {
                print_fit(&report);
                write_fit(&args, &report)?;
                Ok(report)
            }
            Err(e) => {
                // the refusal is a result: the scene has no fractal regime this search accepts
                let msg = format!("{e:#}");
                eprintln!("  (refused: {msg})");
                Err(msg)
            }
        };
        Ok((fits, auto_fit))
    }

    /// Step 6, charts: S(q) with the scene's fits and window, φ and the kinetic energies along
    /// the run.
    fn charts(
        &mut self,
        curves: &[Curve],
        fits: &[Option<FitReport>],
        particles: u64,
    ) -> anyhow::Result<()> {
        let (sq, words) = sq_plot_step(self.scene, &self.dir, curves.len() > 1, particles);
        self.record(&words);
        let labelled: Vec<Curve> = curves
            .iter()
            .zip(&sq.label)
            .map(|(c, l)| c.clone().with_label(l.clone()))
            .collect();
        // `plot sq` fits over the window the fit step used (the tests check both lines): the
        // same fits
        let fits: Vec<Option<PowerLawFit>> = (0..curves.len())
            .map(|k| fits.get(k).cloned().flatten().map(|r| r.fit))
            .collect();
        crate::plot::tables::sq_chart(&sq.title, &labelled, &fits).save(&sq.output)?;
        for (args, words) in series_steps(&self.dir) {
            self.record(&words);
            crate::app::plot::run_series(args)?;
        }
        Ok(())
    }
}

fn print_fit(r: &FitReport) {
    eprintln!("  d_f = {}", fit_text(Some(&r.fit)));
}

fn write_fit(args: &crate::app::fit::Args, report: &FitReport) -> anyhow::Result<()> {
    if let Some(path) = &args.output {
        crate::output::write_json(path, report)?;
    }
    Ok(())
}

/// The explicit-window fits (all particles, non-rattlers) and the automatic search's fit or
/// its refusal.
type Fits = ([Option<FitReport>; 2], Result<FitReport, String>);

/// The files a scene leaves, as the report lists them.
fn scene_files(backbone: bool, window: bool, auto_fit: bool) -> Vec<String> {
    let mut files = vec![
        "initial.data",
        "generate.json",
        "jam/thermo.csv",
        "jam/final.data",
        "jam/final.dump",
        "jam/summary.json",
        "rattlers.dump",
        "rattlers.json",
        "rattlers_by_size.csv",
        "sq_all.csv",
        "sq.png",
        "packing_fraction.png",
        "kinetic_energy.png",
    ];
    if backbone {
        files.push("sq_nr.csv");
    }
    if window {
        files.push("fit_all.json");
        if backbone {
            files.push("fit_nr.json");
        }
    }
    if auto_fit {
        files.push("fit_auto.json");
    }
    files.into_iter().map(String::from).collect()
}

fn run_scene(scene: &Scene, dir: &Path, threads: usize) -> anyhow::Result<SceneReport> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut run = SceneRun {
        scene,
        dir: dir.to_path_buf(),
        threads,
        commands: Vec::new(),
    };
    let generated = run.generate()?;
    let jam = run.jam()?;
    let (ke_backbone, rho_drift) = settling(&dir.join("jam").join("thermo.csv"))?;
    let (particles, analysis) = run.rattlers()?;
    let stats = &analysis.stats;
    // an unjammed state can have no backbone at all: then there is no non-rattler S(q)
    let backbone = stats.non_rattlers > 0;
    let sets: &[&str] = if backbone { &["all", "nr"] } else { &["all"] };
    let results = run.structure_factors(&particles, &analysis, sets)?;
    let curves: Vec<Curve> = results.iter().map(Curve::from).collect();
    let ([fit_all, fit_nr], auto_fit) = run.fits(sets, &curves)?;
    let particles = jam.particles as u64;
    run.charts(&curves, &[fit_all.clone(), fit_nr.clone()], particles)?;
    Ok(SceneReport {
        scene: scene.clone(),
        folder: path_str(dir),
        particles,
        n_big: generated.n_big as u64,
        halted: jam.halted,
        steps: jam.steps,
        jam_wall_seconds: jam.wall_seconds,
        resumed_from_step: jam.resumed_from_step,
        ke_backbone,
        rho_drift_last_fifth: rho_drift,
        rho: stats.rho,
        rho_nr: stats.rho_nr,
        phi_r: stats.phi_r,
        z: stats.z,
        z_nr: stats.z_nr,
        isostatic_contacts: stats.isostatic_contacts as u64,
        contacts_nr: stats.contacts_nr as u64,
        max_overlap: stats.max_overlap,
        files: scene_files(backbone, scene.window.is_some(), auto_fit.is_ok()),
        fit_all,
        fit_nr,
        auto_fit,
        commands: run.commands,
    })
}

/// The last backbone KE/N and the packing-fraction change over the last fifth of the steps.
fn settling(thermo: &Path) -> anyhow::Result<(f64, f64)> {
    let (names, cols) = crate::app::plot::read_numeric_csv(thermo)?;
    let col = |name: &str| -> anyhow::Result<&Vec<f64>> {
        names
            .iter()
            .position(|n| n == name)
            .and_then(|k| cols[k].as_ref())
            .with_context(|| format!("{}: no numeric column {name}", thermo.display()))
    };
    let (step, phi, ke) = (col("Step")?, col("v_phi")?, col("v_kebbN")?);
    let (Some(&last), Some(&rho)) = (step.last(), phi.last()) else {
        anyhow::bail!("{}: no thermo rows", thermo.display());
    };
    let from = last - last / 5.0;
    let k = step.iter().position(|&s| s >= from).unwrap_or(0);
    Ok((ke.last().copied().unwrap_or(f64::NAN), rho - phi[k]))
}
