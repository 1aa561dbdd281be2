//! The demo's steps as typed arguments, each with the command line the report lists for it:
//! what the listed options leave alone is the library's default (the protocol of
//! [`crate::protocol::JamParams::paper`], the minimiser's and the engine's defaults, the fit
//! and search settings of [`crate::fractal`]), and the tests parse every listed line and compare
//! it with the arguments the demo runs.

use std::path::{Path, PathBuf};

use super::{path_str, Scene};
use crate::app::deck::ProtocolArgs;
use crate::app::input::InputArgs;
use crate::app::jam::{self, EngineChoice, MinimizeArgs};
use crate::app::plot::{SeriesArgs, WindowArgs};
use crate::dem::minimize::MinimizeParams;
use crate::lammps::deck::NeighborStyle;
use crate::protocol::{HaltKe, JamParams};

/// `x` as the demo writes it on a command line (4 decimals), so that the typed value and the
/// listed line agree exactly.
pub(super) fn four_decimals(x: f64) -> f64 {
    format!("{x:.4}").parse().expect("a formatted number")
}

/// The `jam` step of `scene` in `dir`: its typed arguments and the equivalent command line.
pub(super) fn jam_step(scene: &Scene, dir: &Path, threads: usize) -> (jam::Args, Vec<String>) {
    let sc = scene;
    let jam_dir = dir.join("jam");
    let resuming = jam_dir.join("checkpoint.bin").is_file();
    let input = dir.join("initial.data");
    let thermo_every = (sc.max_steps / 200).max(100);
    let checkpoint_every = 10.0;
    let mut words = vec!["jam".to_string(), path_str(&input)];
    words.extend([
        "--dt".into(),
        sc.dt.to_string(),
        "--pressure".into(),
        format!("{:e}", sc.pressure),
        "--tol-p".into(),
        format!("{:e}", sc.tol_p),
        "--halt-ke".into(),
        "backbone".into(),
        "--tol-ke".into(),
        format!("{:e}", sc.tol_ke),
        "--max-steps".into(),
        sc.max_steps.to_string(),
        "--skin".into(),
        sc.skin.to_string(),
        "--thermo-every".into(),
        thermo_every.to_string(),
        "--threads".into(),
        threads.to_string(),
        "--checkpoint-every".into(),
        checkpoint_every.to_string(),
        "-o".into(),
        path_str(&jam_dir),
    ]);
    if resuming {
        words.push("--resume".into());
    }
    // what the listed options leave alone is the library's default protocol
    let paper = JamParams::paper(sc.dim, sc.pressure);
    let min = MinimizeParams::new(sc.pressure);
    let engine = crate::dem::EngineOptions::default();
    let args = jam::Args {
        input: InputArgs {
            input,
            frame: None,
            dim: None,
        },
        engine: EngineChoice::Rust,
        barostat: None,
        method: jam::Method::Paper,
        protocol: ProtocolArgs {
            pressure: sc.pressure,
            dt: sc.dt,
            tau: None,
            rate_max: paper.rate_max,
            tol_p: sc.tol_p,
            tol_ke: sc.tol_ke,
            halt_ke: HaltKe::Backbone,
            halt_every: paper.halt_every,
            max_steps: Some(sc.max_steps),
            skin: sc.skin,
            gamma_n: paper.gamma_n,
            limit_damping: paper.limit_damping,
            thermo_every,
            dump_every: paper.dump_every,
        },
        minimize: MinimizeArgs {
            tol_f: None,
            max_evaluations: None,
            memory: min.memory,
            max_displacement: min.max_displacement,
            max_strain: min.max_strain,
            skin_max: min.skin_max,
            free_particles: None,
        },
        masses: None,
        handover_ke: crate::jam::DEFAULT_HANDOVER_KE,
        deform_pressure_tilt_cap: engine.tilt_cap,
        threads,
        checkpoint_every,
        resume: resuming,
        unsafe_params: engine.unsafe_params,
        overlap_fraction: engine.overlap_fraction,
        neighbor: NeighborStyle::Multi,
        ranks: 1,
        output: jam_dir,
        json: false,
    };
    (args, words)
}

/// A `fit` of `sq_{which}.csv` over `window`, written to `fit_{name}.json`.
pub(super) fn fit_args(
    dir: &Path,
    which: &str,
    name: &str,
    window: WindowArgs,
) -> crate::app::fit::Args {
    crate::app::fit::Args {
        file: dir.join(format!("sq_{which}.csv")),
        window,
        json: false,
        output: Some(dir.join(format!("fit_{name}.json"))),
        plot: None,
        local_slopes: None,
        packing: None,
    }
}

pub(super) fn fit_words(args: &crate::app::fit::Args, window: &[String]) -> Vec<String> {
    let mut w = vec!["fit".to_string(), path_str(&args.file)];
    w.extend(window.iter().cloned());
    w.extend(["-o".into(), path_str(args.output.as_ref().expect("named"))]);
    w
}

/// The scene's explicit fit window, as typed arguments and options.
pub(super) fn scene_window(scene: &Scene) -> Option<(WindowArgs, Vec<String>)> {
    let (a, b) = scene.window?;
    let args = WindowArgs {
        qmin: Some(four_decimals(a)),
        qmax: Some(b),
        ..WindowArgs::default()
    };
    Some((
        args,
        vec![
            "--qmin".into(),
            format!("{a:.4}"),
            "--qmax".into(),
            format!("{b}"),
        ],
    ))
}

/// The explicit-window `fit` of set `which` (none when the scene has no window).
pub(super) fn fit_step(
    scene: &Scene,
    dir: &Path,
    which: &str,
) -> Option<(crate::app::fit::Args, Vec<String>)> {
    let (window, opts) = scene_window(scene)?;
    let args = fit_args(dir, which, which, window);
    let words = fit_words(&args, &opts);
    Some((args, words))
}

/// The automatic window search on set `which`, from 2π/λ.
pub(super) fn auto_fit_step(
    scene: &Scene,
    dir: &Path,
    which: &str,
) -> (crate::app::fit::Args, Vec<String>) {
    let window = WindowArgs {
        auto: true,
        lambda: Some(scene.lambda),
        ..WindowArgs::default()
    };
    let args = fit_args(dir, which, "auto", window);
    let opts = vec!["--auto".into(), "--lambda".into(), scene.lambda.to_string()];
    let words = fit_words(&args, &opts);
    (args, words)
}

/// The `plot sq` step: S(q) of all particles (and the non-rattlers with `backbone`).
pub(super) fn sq_plot_step(
    scene: &Scene,
    dir: &Path,
    backbone: bool,
    particles: u64,
) -> (crate::app::plot::SqArgs, Vec<String>) {
    let sets: &[&str] = if backbone { &["all", "nr"] } else { &["all"] };
    let mut label = vec!["all particles".to_string()];
    if backbone {
        label.push("non-rattlers".into());
    }
    let title = format!(
        "S(q), {}d, β = {}, λ = {}, {particles} particles",
        scene.dim, scene.beta, scene.lambda
    );
    let files: Vec<PathBuf> = sets
        .iter()
        .map(|w| dir.join(format!("sq_{w}.csv")))
        .collect();
    let window = scene_window(scene);
    let mut words = vec!["plot".to_string(), "sq".into()];
    words.extend(files.iter().map(|f| path_str(f)));
    for l in &label {
        words.extend(["--label".into(), l.clone()]);
    }
    words.extend(["--title".into(), title.clone()]);
    match &window {
        Some((_, opts)) => words.extend(opts.iter().cloned()),
        None => words.push("--no-fit".into()),
    }
    let output = dir.join("sq.png");
    words.extend(["-o".into(), path_str(&output)]);
    let args = crate::app::plot::SqArgs {
        files,
        label,
        no_fit: window.is_none(),
        window: window.map(|w| w.0).unwrap_or_default(),
        title,
        output,
    };
    (args, words)
}

/// The `plot series` steps: φ, and both kinetic energies (log scale), along the run.
pub(super) fn series_steps(dir: &Path) -> Vec<(SeriesArgs, Vec<String>)> {
    let thermo = dir.join("jam").join("thermo.csv");
    let step = |y: &[&str], log_y: bool, together: bool, out: &str| {
        let output = dir.join(out);
        let mut words = vec!["plot".to_string(), "series".into(), path_str(&thermo)];
        words.extend(["--x".into(), "Step".into()]);
        for c in y {
            words.extend(["--y".into(), c.to_string()]);
        }
        if together {
            words.push("--together".into());
        }
        if log_y {
            words.push("--log-y".into());
        }
        words.extend(["-o".into(), path_str(&output)]);
        let args = SeriesArgs {
            file: thermo.clone(),
            x: "Step".into(),
            y: y.iter().map(|c| c.to_string()).collect(),
            log_y,
            log_x: false,
            together,
            title: None,
            y_label: None,
            output,
        };
        (args, words)
    };
    vec![
        step(&["v_phi"], false, false, "packing_fraction.png"),
        step(&["v_keatom", "v_kebbN"], true, true, "kinetic_energy.png"),
    ]
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::super::{scenes, shell_line};
    use super::*;
    use crate::app::plot::What;
    use crate::app::{Cli, Command};

    fn parse(words: &[String]) -> Command {
        Cli::try_parse_from(std::iter::once("powerjam".to_string()).chain(words.iter().cloned()))
            .unwrap_or_else(|e| panic!("{}: {e}", shell_line(words)))
            .command
    }

    /// Every command line the report lists parses to exactly the arguments the demo ran the
    /// step with, so the listed line reproduces the step.
    #[test]
    fn listed_command_lines_parse_to_the_arguments_used() {
        let dir = tempfile::tempdir().unwrap();
        for scene in scenes(true).iter().chain(&scenes(false)) {
            let d = dir.path().join(scene.name);
            let mut checked = 0;
            for resuming in [false, true] {
                if resuming {
                    std::fs::create_dir_all(d.join("jam")).unwrap();
                    std::fs::write(d.join("jam/checkpoint.bin"), b"").unwrap();
                }
                let (args, words) = jam_step(scene, &d, 3);
                assert_eq!(args.resume, resuming);
                let Command::Jam(parsed) = parse(&words) else {
                    panic!("not a jam line")
                };
                assert_eq!(format!("{parsed:?}"), format!("{args:?}"));
                checked += 1;
            }
            let mut fits = vec![auto_fit_step(scene, &d, "nr")];
            fits.extend(["all", "nr"].iter().filter_map(|w| fit_step(scene, &d, w)));
            assert_eq!(fits.len(), 1 + 2 * scene.window.is_some() as usize);
            for (args, words) in fits {
                let Command::Fit(parsed) = parse(&words) else {
                    panic!("not a fit line")
                };
                assert_eq!(format!("{parsed:?}"), format!("{args:?}"));
                checked += 1;
            }
            for backbone in [false, true] {
                let (args, words) = sq_plot_step(scene, &d, backbone, 1234);
                let Command::Plot(crate::app::plot::Args {
                    what: What::Sq(parsed),
                }) = parse(&words)
                else {
                    panic!("not a plot sq line")
                };
                assert_eq!(format!("{parsed:?}"), format!("{args:?}"));
                checked += 1;
            }
            for (args, words) in series_steps(&d) {
                let Command::Plot(crate::app::plot::Args {
                    what: What::Series(parsed),
                }) = parse(&words)
                else {
                    panic!("not a plot series line")
                };
                assert_eq!(format!("{parsed:?}"), format!("{args:?}"));
                checked += 1;
            }
            assert!(checked >= 7);
        }
    }
}
