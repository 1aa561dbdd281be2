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

/// One bin of an S(q) table.
struct SqRow {
    q: f64,
    s: f64,
    count: u64,
}

fn sq_table(path: &Path) -> Vec<SqRow> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (q, s, n) = (col("q"), col("S"), col("count"));
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            SqRow {
                q: rec[q].parse().unwrap(),
                s: rec[s].parse().unwrap(),
                count: rec[n].parse().unwrap(),
            }
        })
        .collect()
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
        // S(q) of all particles and of the non-rattlers: the same wave vectors of the same
        // cell, finite positive values, and the rattlers left out of the second
        let all = sq_table(&folder.join("sq_all.csv"));
        let nr = sq_table(&folder.join("sq_nr.csv"));
        assert!(nr.len() > 10, "{name}: {} bins", nr.len());
        assert_eq!(
            all.len(),
            nr.len(),
            "{name}: the bins depend on the cell only"
        );
        for (a, b) in all.iter().zip(&nr) {
            assert_eq!((a.q, a.count), (b.q, b.count), "{name}: bins differ");
            for s in [a.s, b.s] {
                assert!(s.is_finite() && s > 0.0, "{name}: S = {s} at q = {}", a.q);
            }
        }
        assert!(
            all.iter()
                .zip(&nr)
                .any(|(a, b)| (a.s - b.s).abs() > 1e-3 * a.s),
            "{name}: leaving out a fraction φ_R = {phi_r} of the particles changed no S(q)"
        );
        // normalised by Σ b_j² = N: beyond the first peak of the smallest particles (q ≥ 6 for
        // σ = 1) positions decorrelate and S → 1, with or without the rattlers
        let tail = |t: &[SqRow]| {
            let v: Vec<f64> = t.iter().filter(|b| b.q >= 6.0).map(|b| b.s).collect();
            assert!(v.len() >= 2, "{name}: no bins above q = 6");
            v.iter().sum::<f64>() / v.len() as f64
        };
        let (t_all, t_nr) = (tail(&all), tail(&nr));
        assert!(
            (t_all - 1.0).abs() < 0.15,
            "{name}: ⟨S⟩ above q = 6 is {t_all}"
        );
        assert!(
            (t_nr - 1.0).abs() < 0.15,
            "{name}: ⟨S_NR⟩ above q = 6 is {t_nr}"
        );
        assert!(
            (t_nr / t_all - 1.0).abs() < 0.1,
            "{name}: {t_nr} vs {t_all}"
        );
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
