//! `powerjam demo --quick` as the README's first command runs it: with no LAMMPS (nor any other
//! program) reachable, it must jam both scenes, analyse them and write the report; a second
//! invocation resumes from the checkpoints and reports the same state.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn demo(dir: &Path, extra: &[&str]) -> Value {
    let empty = dir.join("empty-path");
    std::fs::create_dir_all(&empty).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .args(["demo", "--quick", "-o"])
        .arg(dir.join("demo"))
        .args(extra)
        .current_dir(dir)
        // nothing to run: no lmp, no mpirun, no python
        .env("PATH", &empty)
        .env("POWERJAM_VENV", dir.join("no-venv"))
        .env("POWERJAM_NO_PROGRESS", "1")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "demo failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.join("demo/report.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("{k} missing or not a number in {v}"))
}

#[test]
fn quick_demo_jams_both_scenes_reports_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let first = demo(dir, &[]);
    let scenes = first["scenes"].as_array().unwrap();
    assert_eq!(scenes.len(), 2);
    for (sc, dim) in scenes.iter().zip([2usize, 3]) {
        let name = sc["scene"]["name"].as_str().unwrap();
        assert_eq!(sc["scene"]["dim"].as_u64().unwrap() as usize, dim);
        assert!(sc["halted"].as_bool().unwrap(), "{name} did not halt: {sc}");
        assert!(sc["steps"].as_u64().unwrap() < sc["scene"]["max_steps"].as_u64().unwrap());
        // a jammed packing: dense, with a rigid backbone at (within a few contacts of) the
        // isostatic count 2d per non-rattler
        let (rho, rho_nr, phi_r, z_nr) =
            (f(sc, "rho"), f(sc, "rho_nr"), f(sc, "phi_r"), f(sc, "z_nr"));
        let dense = if dim == 2 { 0.80..0.95 } else { 0.60..0.75 };
        assert!(dense.contains(&rho), "{name}: ρ = {rho}");
        assert!(
            rho_nr < rho && rho_nr > 0.8 * rho,
            "{name}: ρ_NR = {rho_nr}"
        );
        assert!(phi_r > 0.0 && phi_r < 0.5, "{name}: φ_R = {phi_r}");
        assert!(
            (z_nr / (2.0 * dim as f64) - 1.0).abs() < 0.02,
            "{name}: Z_NR = {z_nr}"
        );
        assert!(
            f(sc, "max_overlap") < 0.01,
            "{name}: overlaps at p_a = 1e-4 are ~1e-3"
        );
        // the files the report names exist, and the charts are PNGs
        let folder = dir.join(sc["folder"].as_str().unwrap());
        for file in sc["files"].as_array().unwrap() {
            let p = folder.join(file.as_str().unwrap());
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            if p.extension().is_some_and(|e| e == "png") {
                assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", p.display());
            }
        }
        // the 3d scene is too small for a fractal regime, and the automatic search says so
        if dim == 3 {
            let refusal = sc["auto_fit"]["Err"].as_str().unwrap();
            assert!(refusal.contains("no fractal regime"), "{refusal}");
        }
        // the non-rattler S(q) leaves the rattlers out
        let nr = std::fs::read_to_string(folder.join("sq_nr.csv")).unwrap();
        assert!(nr.lines().count() > 10);
    }
    let md = std::fs::read_to_string(dir.join("demo/report.md")).unwrap();
    assert!(
        md.contains("**halted**") && md.contains("powerjam jam "),
        "{md}"
    );

    // the checkpoints make a second run a resumption that ends in the same state
    let second = demo(dir, &[]);
    for (a, b) in scenes.iter().zip(second["scenes"].as_array().unwrap()) {
        assert_eq!(b["resumed_from_step"].as_u64(), a["steps"].as_u64());
        for k in ["rho", "phi_r", "z_nr"] {
            assert_eq!(a[k], b[k], "{k} changed on resumption");
        }
        let cmds: Vec<&str> = b["commands"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_str().unwrap())
            .collect();
        assert!(cmds
            .iter()
            .any(|c| c.starts_with("powerjam jam ") && c.ends_with("--resume")));
    }
}
