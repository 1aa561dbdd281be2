//! `jam --protocol minimize`: the halt is judged from outside, by the library's independent
//! static-force evaluation of the written state (every stress component at its target, every
//! particle in force balance), and the minimiser's stability edges are refused with their reason.

use std::path::Path;
use std::process::Command;

use powerjam::lammps::data::read_data_dim;
use powerjam::mechanics::{residual, static_forces};

fn powerjam(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .args(args)
        .env("POWERJAM_NO_PROGRESS", "1")
        .output()
        .expect("powerjam runs")
}

fn generate(dir: &Path, dim: &str, n: &str, phi0: &str) -> String {
    let data = dir.join("in.data").display().to_string();
    let out = powerjam(&[
        "generate", "--dim", dim, "--beta", "2.5", "--lambda", "4", "--n", n, "--n-big", "2",
        "--phi0", phi0, "--seed", "7", "-o", &data,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    data
}

/// Checks the written state from outside: every stress component at its target, every particle
/// in force balance, ρ in `rho_range`, at rest. Returns ρ.
fn judge<const D: usize>(file: &Path, rho_range: (f64, f64)) -> f64 {
    let pk = read_data_dim::<D>(file).unwrap();
    let sf = static_forces(&pk, 1.0).unwrap();
    let pa = 1e-4;
    let slots: &[usize] = if D == 3 {
        &[0, 1, 2, 3, 4, 5]
    } else {
        &[0, 1, 3]
    };
    for &k in slots {
        let target = if k < D { pa } else { 0.0 };
        assert!(
            (sf.pressure[k] - target).abs() < 1e-3 * pa,
            "component {k}: {} against {target}",
            sf.pressure[k]
        );
    }
    let r = residual(&pk, &sf.forces, pa).unwrap();
    assert!(r.max < 1e-3, "worst particle {} carries {}", r.id, r.max);
    let rho = pk.rho();
    assert!(rho > rho_range.0 && rho < rho_range.1, "ρ = {rho}");
    // the written state is at rest: no kinetic energy to hide an imbalance
    assert!(pk
        .velocities
        .as_ref()
        .unwrap()
        .iter()
        .all(|v| v.norm() == 0.0));
    rho
}

fn jam_and_judge<const D: usize>(n: &str, phi0: &str, rho_range: (f64, f64)) {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), &D.to_string(), n, phi0);
    let out_dir = dir.path().join("jam").display().to_string();
    let out = powerjam(&[
        "jam",
        &data,
        "--protocol",
        "minimize",
        "-o",
        &out_dir,
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["halted"], true, "{summary}");
    assert!(summary["evaluations"].as_u64().unwrap() > 0);
    // the skin the run ended with lies where it may adapt, between --skin and --skin-max
    let skin = summary["final_skin"].as_f64().unwrap();
    let (lo, hi) = (
        summary["minimize"]["skin"].as_f64().unwrap(),
        summary["minimize"]["skin_max"].as_f64().unwrap(),
    );
    assert!(skin >= lo && skin <= hi.max(lo), "{summary}");
    judge::<D>(&dir.path().join("jam/final.data"), rho_range);
}

/// The hybrid route keeps the state its dynamics reached and only settles it: the minimiser
/// moves ρ by far less than the 0.004 between the minimiser's and the paper's states, and
/// the written state is in force balance. Resumed after its first stage, it does not run the
/// dynamics again and ends in the same state, bit for bit.
#[test]
fn hybrid_settles_the_dynamics_state_and_resumes_after_its_first_stage() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "300", "0.4");
    let out_dir = dir.path().join("jam");
    let out_s = out_dir.display().to_string();
    let args = [
        "jam",
        &data,
        "--protocol",
        "hybrid",
        "--dt",
        "0.1",
        "-o",
        &out_s,
        "--json",
    ];
    let out = powerjam(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["protocol"], "hybrid", "{summary}");
    assert_eq!(summary["halted"], true, "{summary}");
    let dynamics = &summary["dynamics"];
    assert_eq!(dynamics["halted"], true, "{summary}");
    let ke = dynamics["ke_per_particle"].as_f64().unwrap();
    assert!(ke < 1e-8 && ke > 1e-10, "handed over at KE/N = {ke}");
    assert!(dynamics["steps"].as_u64().unwrap() > 1000);
    let rho = judge::<2>(&out_dir.join("final.data"), (0.80, 0.90));
    let handed = dynamics["rho"].as_f64().unwrap();
    assert!(
        (rho - handed).abs() < 5e-4,
        "the minimiser moved ρ from {handed} to {rho}"
    );
    assert!(
        summary["wall_seconds"].as_f64().unwrap() >= dynamics["wall_seconds"].as_f64().unwrap()
    );
    // the first stage's own files are a paper-protocol jam
    let stage: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("dynamics/summary.json")).unwrap())
            .unwrap();
    assert_eq!(stage["protocol"], "paper");
    assert_eq!(stage["rho"], dynamics["rho"]);

    let before = std::fs::read(out_dir.join("final.data")).unwrap();
    for f in [
        "summary.json",
        "final.data",
        "final.dump",
        "checkpoint.bin",
        "thermo.csv",
    ] {
        std::fs::remove_file(out_dir.join(f)).unwrap();
    }
    let mut resumed = args.to_vec();
    resumed.push("--resume");
    let out = powerjam(&resumed);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("dynamics stage") && err.contains("is done"),
        "{err}"
    );
    assert_eq!(std::fs::read(out_dir.join("final.data")).unwrap(), before);
}

/// Past the first stage's --max-steps there is no hand-over: the run says so and writes no
/// final state; a hand-over below the paper's own halt, or at zero, is refused.
#[test]
fn hybrid_edges_are_stated() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "100", "0.3");
    let out_dir = dir.path().join("jam");
    let out_s = out_dir.display().to_string();
    let out = powerjam(&[
        "jam",
        &data,
        "--protocol",
        "hybrid",
        "--max-steps",
        "2000",
        "-o",
        &out_s,
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["halted"], false, "{summary}");
    assert_eq!(summary["dynamics"]["halted"], false, "{summary}");
    assert_eq!(summary["dynamics"]["steps"], 2000, "{summary}");
    assert!(!out_dir.join("final.data").exists());
    let out = powerjam(&[
        "jam",
        &data,
        "--protocol",
        "hybrid",
        "--max-steps",
        "2000",
        "-o",
        &out_s,
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("before the hand-over after 2000 steps"),
        "{err}"
    );
    for (ke, needle) in [("1e-12", "below --tol-ke"), ("0", "must be > 0")] {
        let out = powerjam(&[
            "jam",
            &data,
            "--protocol",
            "hybrid",
            "--handover-ke",
            ke,
            "-o",
            &out_s,
        ]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "--handover-ke {ke}: {err}");
    }
}

#[test]
fn minimize_jams_disks_into_force_balance() {
    jam_and_judge::<2>("300", "0.4", (0.80, 0.90));
}

#[test]
fn minimize_jams_spheres_into_force_balance() {
    jam_and_judge::<3>("250", "0.3", (0.62, 0.72));
}

#[test]
fn step_cap_beyond_its_limit_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "100", "0.3");
    let out_dir = dir.path().join("jam").display().to_string();
    let out = powerjam(&[
        "jam",
        &data,
        "--protocol",
        "minimize",
        "--max-displacement",
        "2",
        "-o",
        &out_dir,
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("step cap") && err.contains("pass through"),
        "{err}"
    );
    assert!(!dir.path().join("jam/final.data").exists());
}

#[test]
fn hugely_overlapping_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "100", "0.3");
    // put particle 2 almost on top of particle 1 (0.1 away)
    let text = std::fs::read_to_string(&data).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let start = lines.iter().position(|l| l.starts_with("Atoms")).unwrap() + 2;
    let first: Vec<String> = lines[start].split_whitespace().map(String::from).collect();
    let mut second: Vec<String> = lines[start + 1]
        .split_whitespace()
        .map(String::from)
        .collect();
    second[4] = (first[4].parse::<f64>().unwrap() + 0.1).to_string();
    second[5] = first[5].clone();
    lines[start + 1] = second.join(" ");
    std::fs::write(&data, lines.join("\n") + "\n").unwrap();
    let out_dir = dir.path().join("jam").display().to_string();
    let out = powerjam(&["jam", &data, "--protocol", "minimize", "-o", &out_dir]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("overlap") && err.contains("not a packing"),
        "{err}"
    );
}

#[test]
fn minimize_in_lammps_and_crossed_resumes_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "100", "0.3");
    let out_dir = dir.path().join("jam").display().to_string();
    // LAMMPS has no minimiser for this force law: refused before LAMMPS is looked for
    let out = powerjam(&[
        "jam",
        &data,
        "--protocol",
        "minimize",
        "--engine",
        "lammps-2021",
        "-o",
        &out_dir,
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--engine rust"), "{err}");
    assert!(!dir.path().join("jam/summary.json").exists());
    // a finished minimisation resumed as a paper run names the route that wrote it
    let out = powerjam(&["jam", &data, "--protocol", "minimize", "-o", &out_dir]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let before = std::fs::read(dir.path().join("jam/final.data")).unwrap();
    let first = summary_of(&dir.path().join("jam"));
    let out = powerjam(&["jam", &data, "--resume", "-o", &out_dir]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("resume it with --protocol minimize"), "{err}");
    // and resumed as what it is, it is already at its end: nothing changes
    let resume = [
        "jam",
        &data,
        "--protocol",
        "minimize",
        "--resume",
        "-o",
        &out_dir,
    ];
    let out = powerjam(&resume);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(dir.path().join("jam/final.data")).unwrap(),
        before
    );
    // the whole run's wall time carries the first process's over the resume
    let again = summary_of(&dir.path().join("jam"));
    let total = |s: &serde_json::Value| s["wall_seconds_total"].as_f64().unwrap();
    assert!(total(&again) >= total(&first), "{first} then {again}");
    assert!(
        again["wall_seconds"].as_f64().unwrap() < total(&first),
        "{again}"
    );
    // a checkpoint that does not carry the count (written before it existed) gives no total,
    // not a short one
    let ckpt = dir.path().join("jam/checkpoint.bin");
    let (_, state, _) = powerjam::dem::checkpoint::load_minimizer(&ckpt).unwrap();
    let m = powerjam::dem::minimize::Minimizer::<2>::from_state(state, 1).unwrap();
    powerjam::dem::checkpoint::save_minimizer(&m, serde_json::json!({}), &ckpt).unwrap();
    assert!(powerjam(&resume).status.success());
    let old = summary_of(&dir.path().join("jam"));
    assert!(old.get("wall_seconds_total").is_none(), "{old}");
}

fn summary_of(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_held_cell_that_cannot_reach_the_target_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // dilute disks in a held cell balance at P = 0: no move reaches p_a
    let data = generate(dir.path(), "2", "100", "0.3");
    let out_dir = dir.path().join("jam").display().to_string();
    let out = powerjam(&[
        "jam",
        &data,
        "--protocol",
        "minimize",
        "--barostat",
        "none",
        "-o",
        &out_dir,
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot reach the target") && err.contains("drop --barostat none"),
        "{err}"
    );
    assert!(!dir.path().join("jam/final.data").exists());
    // the jammed state of a free cell, held, is already at the target: accepted as it is
    let free = powerjam(&["jam", &data, "--protocol", "minimize", "-o", &out_dir]);
    assert!(
        free.status.success(),
        "{}",
        String::from_utf8_lossy(&free.stderr)
    );
    let jammed = dir.path().join("jam/final.data").display().to_string();
    let held_dir = dir.path().join("held").display().to_string();
    let held = powerjam(&[
        "jam",
        &jammed,
        "--protocol",
        "minimize",
        "--barostat",
        "none",
        "-o",
        &held_dir,
    ]);
    assert!(
        held.status.success(),
        "{}",
        String::from_utf8_lossy(&held.stderr)
    );
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("held/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(s["halted"], true);
    assert_eq!(s["steps"], 0, "{s}");
}

/// `bench minimize` times a jam where its checkpoint left it: every thread count continues the
/// saved state for the asked evaluations, the same count twice does the same work (the state is
/// continued bit for bit), the checkpoint is only read, and a halted jam is refused.
#[test]
fn bench_minimize_continues_a_checkpoint_and_leaves_it_alone() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "600", "0.3");
    let out_dir = dir.path().join("part").display().to_string();
    let out = powerjam(&[
        "jam",
        &data,
        "--protocol",
        "minimize",
        "--max-evaluations",
        "150",
        "-o",
        &out_dir,
    ]);
    let ckpt = dir.path().join("part/checkpoint.bin");
    assert!(ckpt.exists(), "{}", String::from_utf8_lossy(&out.stderr));
    let before = std::fs::read(&ckpt).unwrap();
    let ck = ckpt.display().to_string();
    let out = powerjam(&[
        "bench",
        "minimize",
        &ck,
        "--evaluations",
        "40",
        "--threads",
        "1,1,2",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for r in rows {
        let e = r["evaluations"].as_u64().unwrap();
        // the last iteration may need a few line-search trials past the asked count
        assert!((40..40 + 30).contains(&e), "{r}");
        assert_eq!(r["particles"], 600);
        for k in ["force_ms", "neighbor_ms", "lbfgs_ms", "other_ms"] {
            assert!(r[k].as_f64().unwrap() >= 0.0, "{r}");
        }
    }
    for k in ["evaluations", "iterations", "neighbor_builds"] {
        assert_eq!(rows[0][k], rows[1][k], "one thread twice: {k}");
    }
    assert_eq!(
        std::fs::read(&ckpt).unwrap(),
        before,
        "the checkpoint was written"
    );
    // a jam that has halted has nothing left to time
    let done = dir.path().join("done").display().to_string();
    let out = powerjam(&["jam", &data, "--protocol", "minimize", "-o", &done]);
    assert!(out.status.success());
    let out = powerjam(&[
        "bench",
        "minimize",
        &dir.path().join("done/checkpoint.bin").display().to_string(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("has halted"), "{err}");
}

/// A `--json` run that must succeed: its summary and its standard error.
fn json_of(args: &[&str]) -> (serde_json::Value, String) {
    let out = powerjam(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    (serde_json::from_slice(&out.stdout).unwrap(), err)
}

/// A minimisation stopped at --max-evaluations goes on when resumed with a larger budget (the
/// checkpoint's own budget stops it again at once), and ends bit for bit where a run that was
/// never stopped ends.
#[test]
fn a_run_stopped_at_its_budget_goes_on_with_a_larger_one() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "300", "0.3");
    let whole = dir.path().join("whole");
    let part = dir.path().join("part");
    let (w_s, p_s) = (whole.display().to_string(), part.display().to_string());
    let ok = |args: &[&str]| json_of(args).0;
    let base = ["jam", &data, "--protocol", "minimize", "--json"];
    let w = ok(&[&base[..], &["-o", &w_s]].concat());
    assert_eq!(w["halted"], true, "{w}");
    let half = (w["evaluations"].as_u64().unwrap() / 2).to_string();
    let s = ok(&[&base[..], &["--max-evaluations", &half, "-o", &p_s]].concat());
    assert_eq!(s["halted"], false, "{s}");
    let again = ok(&[&base[..], &["--resume", "-o", &p_s]].concat());
    assert_eq!(again["halted"], false, "{again}");
    assert_eq!(again["evaluations"], s["evaluations"]);
    let more = ok(&[
        &base[..],
        &["--resume", "--max-evaluations", "2000000", "-o", &p_s],
    ]
    .concat());
    assert_eq!(more["halted"], true, "{more}");
    assert_eq!(more["evaluations"], w["evaluations"]);
    assert_eq!(
        std::fs::read(whole.join("final.data")).unwrap(),
        std::fs::read(part.join("final.data")).unwrap()
    );
}

/// `--free-particles` given with `--resume` replaces the checkpoint's choice, and the run's
/// checkpoints keep the new one: a later resume without the flag goes on with it, to a state
/// in force balance (the halt), and the summary says which choice ran.
#[test]
fn a_resumed_run_keeps_the_free_particle_choice_it_was_given() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "300", "0.3");
    let part = dir.path().join("part");
    let p_s = part.display().to_string();
    let base = ["jam", &data, "--protocol", "minimize", "--json", "-o", &p_s];
    let (s, _) = json_of(&[&base[..], &["--max-evaluations", "2000"]].concat());
    assert_eq!(s["halted"], false, "{s}");
    assert_eq!(s["minimize"]["free_particles"], "move", "{s}");
    let (s, err) = json_of(
        &[
            &base[..],
            &[
                "--resume",
                "--free-particles",
                "hold",
                "--max-evaluations",
                "4000",
            ],
        ]
        .concat(),
    );
    assert!(err.contains("free particles: Hold from here on"), "{err}");
    assert_eq!(s["minimize"]["free_particles"], "hold", "{s}");
    let (s, err) = json_of(&[&base[..], &["--resume", "--max-evaluations", "2000000"]].concat());
    assert!(!err.contains("from here on"), "{err}");
    assert_eq!(s["minimize"]["free_particles"], "hold", "{s}");
    assert_eq!(s["halted"], true, "{s}");
    assert!(s["residual"].as_f64().unwrap() < 1e-3, "{s}");
}

/// `--tol-f` given with `--resume` replaces the checkpoint's: a run that halted at the default
/// goes on from its halted state to the tighter tolerance (more evaluations, a residual below
/// it), and a tolerance the minimiser refuses is refused on resume as at the start.
#[test]
fn a_resumed_run_takes_a_new_force_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "300", "0.3");
    let out = dir.path().join("out");
    let o_s = out.display().to_string();
    let base = ["jam", &data, "--protocol", "minimize", "--json", "-o", &o_s];
    let (s, _) = json_of(&base);
    assert_eq!(s["halted"], true, "{s}");
    let r0 = s["residual"].as_f64().unwrap();
    assert!(
        r0 < 1e-3 && r0 > 1e-5,
        "{s}: the halt does not leave room for a tighter one"
    );
    let (t, err) = json_of(&[&base[..], &["--resume", "--tol-f", "1e-5"]].concat());
    assert!(
        err.contains("--tol-f 1e-5 from here on (the checkpoint's run: 1e-3)"),
        "{err}"
    );
    assert_eq!(t["halted"], true, "{t}");
    assert!(t["residual"].as_f64().unwrap() < 1e-5, "{t}");
    assert!(
        t["evaluations"].as_u64().unwrap() > s["evaluations"].as_u64().unwrap(),
        "{t}"
    );
    assert_eq!(t["minimize"]["tol_f"], 1e-5, "{t}");
    let out = powerjam(&[&base[..], &["--resume", "--tol-f", "0"]].concat());
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--tol-f"), "{err}");
}

/// A minimisation whose whole checkpoint is lost (a run kept across machines with only its
/// lean checkpoint) goes on from the lean one: at the iteration and evaluation count it
/// reached, not from the start, and to a halted state that the outside judge accepts.
#[test]
fn a_run_goes_on_from_its_lean_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let data = generate(dir.path(), "2", "300", "0.3");
    let part = dir.path().join("part");
    let p_s = part.display().to_string();
    let base = ["jam", &data, "--protocol", "minimize", "--json"];
    let (s, _) = json_of(&[&base[..], &["--max-evaluations", "300", "-o", &p_s]].concat());
    assert_eq!(s["halted"], false, "{s}");
    let lean = part.join(powerjam::jam::LEAN_CHECKPOINT);
    let whole = std::fs::metadata(part.join("checkpoint.bin"))
        .unwrap()
        .len();
    // without the correction pairs (each two vectors as long as the variables)
    assert!(std::fs::metadata(&lean).unwrap().len() < whole);
    std::fs::remove_file(part.join("checkpoint.bin")).unwrap();
    let (more, err) = json_of(
        &[
            &base[..],
            &["--resume", "--max-evaluations", "2000000", "-o", &p_s],
        ]
        .concat(),
    );
    assert!(err.contains("checkpoint-lean.bin at iteration"), "{err}");
    assert_eq!(more["resumed_from_step"], s["steps"], "{more}");
    assert_eq!(more["halted"], true, "{more}");
    assert!(more["evaluations"].as_u64().unwrap() > s["evaluations"].as_u64().unwrap());
    judge::<2>(&part.join("final.data"), (0.8, 0.92));
    // the thermo table keeps the rows of the first process
    let rows = std::fs::read_to_string(part.join("thermo.csv")).unwrap();
    assert!(rows.lines().nth(1).unwrap().starts_with("0,"), "{rows}");
}

fn gunzip(path: &Path) -> Vec<u8> {
    use std::io::Read;
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(path).unwrap())
        .read_to_end(&mut out)
        .unwrap();
    out
}

/// Resumes the fixture checkpoint in `tests/data/<fixture>` (a 300-disk jam stopped at about
/// 1,400 iterations by an earlier powerjam) to the halt: long jams in flight survive a new
/// format. The run must go on from the iteration it stopped at, with the parameters it was
/// given, to a state the outside judge accepts. Bit for bit it cannot end where the earlier
/// binary's uninterrupted run did once the arithmetic of the minimiser changes (the L-BFGS
/// pairs are stored in single precision since 2026-12-24), and a jam's path is chaotic in
/// round-off; what must hold is the jammed state's packing fraction, within the scatter of
/// round-off paths (a few 10⁻³ at 300 disks) of the uninterrupted run's (`final.data.gz`).
fn resumes_to_a_judged_end(fixture: &str, iteration: u64) -> serde_json::Value {
    let data = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/minimize_format2/in.data.gz")
        .display()
        .to_string();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(fixture);
    let dir = tempfile::tempdir().unwrap();
    let part = dir.path().join("part");
    std::fs::create_dir(&part).unwrap();
    std::fs::copy(fixture.join("checkpoint.bin"), part.join("checkpoint.bin")).unwrap();
    let p_s = part.display().to_string();
    let (s, err) = json_of(&[
        "jam",
        &data,
        "--protocol",
        "minimize",
        "--json",
        "--resume",
        "--max-evaluations",
        "2000000",
        "-o",
        &p_s,
    ]);
    assert!(err.contains(&format!("at iteration {iteration}")), "{err}");
    assert_eq!(s["resumed_from_step"], iteration, "{s}");
    assert_eq!(s["halted"], true, "{s}");
    assert_eq!(s["minimize"]["free_particles"], "move", "{s}");
    let end = dir.path().join("uninterrupted.data");
    std::fs::write(&end, gunzip(&fixture.join("final.data.gz"))).unwrap();
    let uninterrupted = read_data_dim::<2>(&end).unwrap().rho();
    judge::<2>(
        &part.join("final.data"),
        (uninterrupted - 0.01, uninterrupted + 0.01),
    );
    s
}

/// Checkpoint format 2 (before the skin adapted: `tests/data/minimize_format2`, whose
/// `in.data.gz` is the input of both fixtures) resumes with the fixed skin it ran with.
#[test]
fn a_checkpoint_of_format_2_resumes_to_the_halt() {
    let s = resumes_to_a_judged_end("minimize_format2", 1387);
    assert_eq!(s["minimize"]["skin_max"], 0.0, "{s}");
}

/// Checkpoint format 3 (adaptive skin, free particles moved by the search direction:
/// `tests/data/minimize_format3`) resumes with its adaptive skin, moving them.
#[test]
fn a_checkpoint_of_format_3_resumes_to_the_halt() {
    let s = resumes_to_a_judged_end("minimize_format3", 1396);
    assert_eq!(s["minimize"]["skin_max"], 3.0, "{s}");
}

/// The skin grows while the lists live only an evaluation or two: in the compression of a
/// dilute 3d packing with large spheres (strain steps capped at δ_max D_min / D_max, each of
/// which spends the skin of the large spheres' pairs) the adaptive skin builds the list a
/// quarter as often as the fixed one over the first 300 evaluations (31 against 114 builds
/// when this was written), and `--skin-max` at the floor holds it fixed.
#[test]
fn the_skin_grows_while_the_lists_expire_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("in.data").display().to_string();
    let out = powerjam(&[
        "generate", "--dim", "3", "--beta", "2.5", "--lambda", "16", "--n-big", "4", "--phi0",
        "0.3", "--seed", "3", "-o", &data,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = |skin_max: &str| {
        let o = dir
            .path()
            .join(format!("max{skin_max}"))
            .display()
            .to_string();
        let (s, _) = json_of(&[
            "jam",
            &data,
            "--protocol",
            "minimize",
            "--json",
            "--max-evaluations",
            "300",
            "--skin-max",
            skin_max,
            "-o",
            &o,
        ]);
        assert_eq!(s["evaluations"], 300, "{s}");
        s["neighbor_builds"].as_u64().unwrap()
    };
    let fixed = run("0.3");
    let adaptive = run("3");
    assert!(
        fixed > 80,
        "the fixed skin expires in about every third evaluation: {fixed}"
    );
    assert!(
        2 * adaptive < fixed,
        "adaptive {adaptive} builds against fixed {fixed}"
    );
    let out = powerjam(&[
        "jam",
        &data,
        "--protocol",
        "minimize",
        "--skin-max=-1",
        "-o",
        &dir.path().join("bad").display().to_string(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--skin-max -1 must be"));
}
