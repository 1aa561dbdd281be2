//! `powerjam validate --jam` and `--compare`: jammed end states of the same system from both
//! engines agree; a state jammed at 100× the pressure, a state with a large kinetic energy and an
//! unjammed (dilute) state are each caught on the right quantity, with a non-zero exit.
//!
//! A fast protocol keeps each jam to seconds (p_a = 1e-3, r_max = 4e-3, Δt = 0.05, γ_n = 3).

#[path = "common/dem.rs"]
mod dem_common;

use std::path::Path;
use std::process::Command;

use powerjam::cell::Vector;
use powerjam::dem::{self, EngineOptions, Silent};
use powerjam::protocol::JamParams;
use rand::{Rng, SeedableRng};

const PROTOCOL: &[&str] = &[
    "--pressure",
    "1e-3",
    "--rate-max",
    "4e-3",
    "--dt",
    "0.05",
    "--gamma-n",
    "3",
    "--tol-ke",
    "1e-10",
];

fn params(pressure: f64) -> JamParams {
    let mut p = JamParams::paper(2, pressure);
    p.rate_max = 4e-3;
    p.dt = 0.05;
    p.gamma_n = 3.0;
    p.tau = powerjam::protocol::stable_tau(2, pressure, p.dt, 1.0);
    p
}

fn powerjam(args: &[&str], files: &[&Path]) -> (bool, String) {
    let st = Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .args(args)
        .args(files)
        .env("POWERJAM_NO_PROGRESS", "1")
        .output()
        .unwrap();
    (
        st.status.success(),
        String::from_utf8_lossy(&st.stderr).into_owned(),
    )
}

fn report(dir: &Path) -> serde_json::Value {
    let text = std::fs::read(dir.join("report.json")).unwrap();
    serde_json::from_slice(&text).unwrap()
}

fn verdict(r: &serde_json::Value, q: &str) -> String {
    r["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["quantity"] == q)
        .unwrap_or_else(|| panic!("no row {q}"))["verdict"]
        .as_str()
        .unwrap()
        .to_string()
}

#[test]
fn end_states_agree_and_wrong_states_are_caught() {
    let _ = dem_common::lmp2024();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dilute = dem_common::dilute::<2>(7, 150, 2.8, 3.0, 0.3);
    let start = d.join("dilute.data");
    powerjam::lammps::data::write_data(&start, &dilute, "validate states").unwrap();

    // two seeds per engine, jammed through the library by `validate --jam`
    let out = d.join("ens");
    let mut args = vec![
        "validate",
        "--jam",
        "--seeds",
        "2",
        "--engines",
        "rust,lammps-2024",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(PROTOCOL);
    let (ok, err) = powerjam(&args, &[&start]);
    assert!(ok, "jammed ensembles of the two engines must agree: {err}");
    let r = report(&out);
    for q in [
        "rho",
        "phi_R",
        "Z_NR",
        "S(q)",
        "force residual",
        "P_xx",
        "isostatic excess",
    ] {
        assert_eq!(verdict(&r, q), "agree", "{q}: {err}");
    }
    assert_eq!(r["a"]["states"].as_array().unwrap().len(), 2);
    for f in [
        "index.md",
        "sq.png",
        "sq_nr.png",
        "overlaps.png",
        "forces.png",
        "ensemble.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let good = out.join("states/rust-seed1.data");
    let lammps_good = out.join("states/lammps-2024-seed1.data");

    // the same system jammed at 100× the pressure
    let high = dem::jam(
        &dilute,
        &params(0.1),
        &EngineOptions::default(),
        &mut Silent,
    )
    .unwrap();
    assert!(high.summary.halted);
    let high_file = d.join("high.data");
    powerjam::lammps::data::write_data(&high_file, &high.packing, "100x").unwrap();
    let cmp = d.join("high");
    let (ok, err) = powerjam(
        &[
            "validate",
            "--pressure",
            "1e-3",
            "-o",
            cmp.to_str().unwrap(),
            "--compare",
        ],
        &[&lammps_good, &high_file],
    );
    assert!(!ok, "a state at 100× the pressure must fail");
    let r = report(&cmp);
    for q in ["P_xx", "P_yy"] {
        assert_eq!(verdict(&r, q), "differs", "{q}: {err}");
    }
    assert_eq!(verdict(&r, "mean overlap"), "differs", "{err}");

    // a good state given a large kinetic energy
    let mut hot = powerjam::lammps::data::read_data_dim::<2>(&good).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    hot.velocities = Some(
        (0..hot.len())
            .map(|_| Vector::<2>::from_fn(|_, _| 1e-2 * (rng.random::<f64>() - 0.5)))
            .collect(),
    );
    let hot_file = d.join("hot.data");
    powerjam::lammps::data::write_data(&hot_file, &hot, "hot").unwrap();
    let cmp = d.join("hot");
    let (ok, err) = powerjam(
        &[
            "validate",
            "--pressure",
            "1e-3",
            "-o",
            cmp.to_str().unwrap(),
            "--compare",
        ],
        &[&lammps_good, &hot_file],
    );
    assert!(!ok, "a state with large KE must fail");
    let r = report(&cmp);
    assert_eq!(verdict(&r, "KE/N"), "not-jammed", "{err}");
    // its positions are the good ones: the statics still agree
    assert_eq!(verdict(&r, "P_xx"), "agree", "{err}");
    assert_eq!(verdict(&r, "force residual"), "agree", "{err}");

    // the dilute start is no jammed state at all
    let cmp = d.join("dilute");
    let (ok, err) = powerjam(
        &[
            "validate",
            "--pressure",
            "1e-3",
            "-o",
            cmp.to_str().unwrap(),
            "--compare",
        ],
        &[&good, &start],
    );
    assert!(!ok);
    let r = report(&cmp);
    assert_eq!(verdict(&r, "isostatic excess"), "not-jammed", "{err}");
    assert_eq!(verdict(&r, "rho"), "differs", "{err}");
}
