//! `powerjam validate`: the report finds agreement where the engines agree and names the
//! quantity and the step where they part when the tolerance is below round-off.

#[path = "common/dem.rs"]
mod dem_common;

use std::process::Command;

fn validate(data: &std::path::Path, out: &std::path::Path, tol: &str) -> serde_json::Value {
    let st = Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .arg("validate")
        .arg(data)
        .args(["--steps", "400", "--every", "100", "--tolerance", tol, "-o"])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    for f in ["validate.json", "validate.csv", "validate.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    serde_json::from_slice(&std::fs::read(out.join("validate.json")).unwrap()).unwrap()
}

#[test]
fn validate_reports_agreement_and_where_engines_part() {
    let _ = dem_common::lmp2021();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("in.data");
    let pk = dem_common::squeezed::<2>(51, 300, 5.0, 0.86, 0.05);
    powerjam::lammps::data::write_data(&data, &pk, "validate test").unwrap();
    let ok = validate(&data, &dir.path().join("a"), "1e-8");
    for c in ok["comparisons"].as_array().unwrap() {
        assert!(c["exceeds_since"].is_null(), "{c}");
    }
    // below round-off every quantity must be reported as differing, with the first step
    let strict = validate(&data, &dir.path().join("b"), "1e-30");
    let p = &strict["comparisons"][0];
    assert_eq!(p["quantity"], "pressure");
    assert!(p["exceeds_since"].as_u64().unwrap() <= 100, "{p}");
    assert!(p["max_deviation"].as_f64().unwrap() > 0.0);
}
