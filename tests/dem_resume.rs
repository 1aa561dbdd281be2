//! `powerjam jam` killed with SIGKILL and resumed ends in the same state, bit for bit, as a run
//! that was never interrupted; the command-line engine refuses an unstable Δt.

#[path = "common/dem.rs"]
mod dem_common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// `powerjam jam DATA -o OUT`, quiet.
fn jam_command(data: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_powerjam"));
    c.arg("jam")
        .arg(data)
        .arg("-o")
        .arg(out)
        .env("POWERJAM_NO_PROGRESS", "1");
    c
}

fn jam(data: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = jam_command(data, out);
    c.args([
        "--max-steps",
        "40000",
        "--thermo-every",
        "2000",
        "--dump-every",
        "5000",
        "--checkpoint-every",
        "0.2",
    ])
    .args(extra);
    c
}

#[test]
fn killed_and_resumed_equals_uninterrupted() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("in.data");
    let pk = dem_common::dilute::<3>(31, 1200, 3.0, 5.0, 0.25);
    powerjam::lammps::data::write_data(&data, &pk, "resume test").unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let st = jam(&data, &a, &[]).status().unwrap();
    assert!(st.success());

    let mut child = jam(&data, &b, &[]).spawn().unwrap();
    let t0 = Instant::now();
    let ckpt = b.join("checkpoint.bin");
    let mut killed = false;
    while t0.elapsed() < Duration::from_secs(60) {
        if ckpt.is_file() {
            std::thread::sleep(Duration::from_millis(250));
            if child.try_wait().unwrap().is_none() {
                child.kill().unwrap(); // SIGKILL
                killed = true;
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait().unwrap();
    assert!(
        killed,
        "the run finished before it could be killed; make it longer"
    );
    assert!(
        !b.join("final.data").exists(),
        "a killed run leaves no final state"
    );
    let st = jam(&data, &b, &["--resume"]).status().unwrap();
    assert!(st.success());
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.join("summary.json")).unwrap()).unwrap();
    assert!(summary["resumed_from_step"].as_u64().unwrap() > 0);
    // the killed process ran at least one checkpoint interval (0.2 s) before its checkpoint,
    // and that share is counted in the whole run's wall time
    let (wall, total) = (
        summary["wall_seconds"].as_f64().unwrap(),
        summary["wall_seconds_total"].as_f64().unwrap(),
    );
    assert!(
        total >= wall + 0.2,
        "total {total} s, this process {wall} s"
    );
    let whole: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    assert!(
        whole["wall_seconds_total"].as_f64().unwrap() >= whole["wall_seconds"].as_f64().unwrap()
    );
    for f in ["final.data", "final.dump", "thermo.csv", "traj.dump"] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between the uninterrupted and the resumed run"
        );
    }
}

/// A run stopped at --max-steps goes on when resumed with a larger --max-steps (the
/// checkpoint's own budget would stop it at once) and ends where a run that was never stopped
/// ends, bit for bit.
#[test]
fn a_run_stopped_at_its_step_budget_goes_on_with_a_larger_one() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("in.data");
    let pk = dem_common::dilute::<2>(7, 400, 3.0, 5.0, 0.3);
    powerjam::lammps::data::write_data(&data, &pk, "budget test").unwrap();
    let run = |out: &Path, steps: &str, resume: bool| {
        let mut c = jam_command(&data, out);
        c.args(["--thermo-every", "1000", "--dump-every", "2000"]);
        if !steps.is_empty() {
            c.args(["--max-steps", steps]);
        }
        if resume {
            c.arg("--resume");
        }
        let st = c.status().unwrap();
        assert!(st.success());
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        s
    };
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let whole = run(&a, "12000", false);
    assert_eq!(whole["steps"], 12000, "{whole}");
    let stopped = run(&b, "6000", false);
    assert_eq!(stopped["steps"], 6000, "{stopped}");
    assert_eq!(run(&b, "", true)["steps"], 6000);
    let more = run(&b, "12000", true);
    assert_eq!(more["steps"], 12000, "{more}");
    for f in ["final.data", "traj.dump"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs between the run that went on and the one never stopped"
        );
    }
}

#[test]
fn the_command_line_refuses_an_unstable_time_step() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("in.data");
    let pk = dem_common::dilute::<2>(32, 200, 2.5, 3.0, 0.2);
    powerjam::lammps::data::write_data(&data, &pk, "dt test").unwrap();
    let out = jam(
        &data,
        &dir.path().join("o"),
        &["--dt", "0.6", "--tau", "1e6"],
    )
    .output()
    .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--dt 0.6") && err.contains("critical"),
        "{err}"
    );
}
