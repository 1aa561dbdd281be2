//! `powerjam validate`, trajectory mode: the report finds agreement where the engines agree, names
//! the quantity and the step where they part when the tolerance is below round-off, and catches a
//! damping coefficient given to one engine only — each disagreement with a non-zero exit.

#[path = "common/dem.rs"]
mod dem_common;

use std::path::Path;
use std::process::Command;

fn validate(
    data: &Path,
    out: &Path,
    tol: &str,
    extra: &[&str],
) -> (bool, serde_json::Value, String) {
    let st = Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .arg("validate")
        .arg(data)
        .args(["--steps", "400", "--every", "100", "--tolerance", tol, "-o"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr).into_owned();
    for f in ["validate.json", "validate.csv", "validate.png"] {
        assert!(out.join(f).is_file(), "{f} missing: {err}");
    }
    let v = serde_json::from_slice(&std::fs::read(out.join("validate.json")).unwrap()).unwrap();
    (st.status.success(), v, err)
}

fn row<'a>(v: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    v["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["quantity"] == name)
        .unwrap_or_else(|| panic!("no {name} row in {v}"))
}

#[test]
fn validate_reports_agreement_and_where_engines_part() {
    let _ = dem_common::lmp2021();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("in.data");
    let pk = dem_common::squeezed::<2>(51, 300, 5.0, 0.86, 0.05);
    powerjam::lammps::data::write_data(&data, &pk, "validate test").unwrap();
    let (ok, v, err) = validate(&data, &dir.path().join("a"), "1e-8", &[]);
    assert!(ok, "{err}");
    for q in ["pressure", "forces", "box", "positions"] {
        assert!(row(&v, q)["exceeds_since"].is_null(), "{q}: {v}");
    }
    // below round-off every quantity must be reported as differing, with the first step
    let (ok, strict, err) = validate(&data, &dir.path().join("b"), "1e-30", &[]);
    assert!(!ok, "a disagreement must fail the run");
    assert!(err.contains("pressure since step"), "{err}");
    let p = row(&strict, "pressure");
    assert!(p["exceeds_since"].as_u64().unwrap() <= 100, "{p}");
    assert!(p["max_deviation"].as_f64().unwrap() > 0.0);
}

/// γ_n = 0.6 given to the native engine only, against LAMMPS with the default 0.5: the damping
/// forces of the moving particles differ at step 0, before anything has moved.
#[test]
fn a_damping_given_to_one_engine_only_differs_from_step_zero() {
    let _ = dem_common::lmp2021();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("in.data");
    let pk = dem_common::squeezed::<2>(52, 200, 4.0, 0.86, 0.05);
    powerjam::lammps::data::write_data(&data, &pk, "validate gamma test").unwrap();
    let (ok, v, err) = validate(
        &data,
        &dir.path().join("g"),
        "1e-8",
        &[
            "--barostat",
            "none",
            "--engines",
            "lammps-2021,rust:gamma-n=0.6",
        ],
    );
    assert!(!ok, "γ_n on one engine only must fail: {err}");
    let f = row(&v, "forces");
    assert_eq!(f["exceeds_since"].as_u64(), Some(0), "{f}");
    // damping is 1/5 of the force law's second term: a large, not a round-off, difference
    assert!(f["max_deviation"].as_f64().unwrap() > 1e-4, "{f}");
    assert_eq!(row(&v, "pressure")["exceeds_since"].as_u64(), Some(0));
    // the same engines with the same γ_n agree
    let (ok, _, err) = validate(
        &data,
        &dir.path().join("same"),
        "1e-8",
        &[
            "--barostat",
            "none",
            "--engines",
            "lammps-2021,rust:gamma-n=0.5",
        ],
    );
    assert!(ok, "{err}");
}
