//! `powerjam fit`, `collapse` and `plot` end to end on S(q) tables with a known answer: the
//! structure factor of a Gaussian chain (a mass fractal with d_f = 2 between 1/R_g and the bond
//! length), binned with the noise of a finite number of wave vectors per bin.

use std::path::{Path, PathBuf};
use std::process::Command;

use rand::{Rng, SeedableRng};

fn powerjam() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_powerjam"));
    c.env("POWERJAM_NO_PROGRESS", "1");
    c
}

/// `1 + (2/n) Σ_k (n − k) exp(−k q²/6)` (bond length 1).
fn chain(q: f64, n: usize) -> f64 {
    let e = (-q * q / 6.0).exp();
    let (mut s, mut ek) = (1.0, 1.0);
    for k in 1..n {
        ek *= e;
        if ek < 1e-300 {
            break;
        }
        s += 2.0 * (n - k) as f64 / n as f64 * ek;
    }
    s
}

/// Writes a binned S(q) table as `powerjam sq` does: level, q, S, sem, count.
fn write_sq(path: &Path, n: usize, alpha: f64, seed: u64) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut s = String::from("level,q,S,sem,count\n");
    for k in 0..90 {
        let q = 0.002 * 10f64.powf(k as f64 * 3.2 / 89.0);
        let count = (40.0 + 4e4 * q * q).min(4000.0).round() as usize;
        let mean = chain(alpha * q, n);
        let sm = mean
            * (0..count)
                .map(|_| -(1.0 - rng.random::<f64>()).ln())
                .sum::<f64>()
            / count as f64;
        s.push_str(&format!(
            "1,{q},{sm},{},{count}\n",
            sm / (count as f64).sqrt()
        ));
    }
    std::fs::write(path, s).unwrap();
}

fn p(dir: &Path, name: &str) -> PathBuf {
    dir.join(name)
}

fn ok(args: &[&str]) -> String {
    let out = powerjam().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "powerjam {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn fit_finds_d_f_2_and_refuses_a_short_regime() {
    let dir = tempfile::tempdir().unwrap();
    let long = p(dir.path(), "long.csv");
    let short = p(dir.path(), "short.csv");
    write_sq(&long, 20_000, 1.0, 1);
    write_sq(&short, 150, 1.0, 2);
    let fig = p(dir.path(), "fit.svg");
    let slopes = p(dir.path(), "slopes.csv");
    let json = ok(&[
        "fit",
        long.to_str().unwrap(),
        "--auto",
        "--lambda",
        "600",
        "--json",
        "--plot",
        fig.to_str().unwrap(),
        "--local-slopes",
        slopes.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let d_f = v["d_f"].as_f64().unwrap();
    assert!((d_f - 2.0).abs() < 0.05, "d_f = {d_f}");
    assert!(v["uncertainty"].as_f64().unwrap() < 0.05);
    assert!(v["decades"].as_f64().unwrap() >= 0.8);
    assert_eq!(v["window_source"], "auto");
    assert_eq!(v["weighting"], "log_bins");
    // the uncertainty and its parts
    let parts = [
        "stderr",
        "bootstrap_bins",
        "bootstrap_vectors",
        "window_err",
    ];
    for k in parts {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}");
    }
    // the regression error and the window variation make it; the bootstraps are checks
    let se = v["stderr"].as_f64().unwrap();
    let w = v["window_err"].as_f64().unwrap();
    assert!((v["uncertainty"].as_f64().unwrap() - se.hypot(w)).abs() < 1e-12);
    let svg = std::fs::read_to_string(&fig).unwrap();
    assert!(svg.contains("fit window") && svg.contains("d_f = "));
    assert!(std::fs::read_to_string(&slopes)
        .unwrap()
        .starts_with("q,local_slope\n"));

    // an explicit window and the paper's default both work
    let v: serde_json::Value = serde_json::from_str(&ok(&[
        "fit",
        long.to_str().unwrap(),
        "--qmin",
        "0.1",
        "--qmax",
        "0.5",
        "--json",
    ]))
    .unwrap();
    // (from q = 0.1 on: q R_g > 5, past the Debye crossover, which equal weights per bin see)
    assert!(
        (v["d_f"].as_f64().unwrap() - 2.0).abs() < 0.05,
        "{}",
        v["d_f"]
    );
    assert_eq!(v["window_source"], "explicit");
    let text = ok(&["fit", long.to_str().unwrap()]);
    assert!(text.contains("paper-default"), "{text}");
    // λ known: the window runs from 1.5 · 2π/λ to 1
    let v: serde_json::Value = serde_json::from_str(&ok(&[
        "fit",
        long.to_str().unwrap(),
        "--lambda",
        "200",
        "--json",
    ]))
    .unwrap();
    assert_eq!(v["window_source"], "lambda-default");
    assert!(v["q_min"].as_f64().unwrap() >= 1.5 * std::f64::consts::TAU / 200.0);
    assert!(v["q_max"].as_f64().unwrap() <= 1.0 && v["q_max"].as_f64().unwrap() > 0.85);
    // every weighting is accepted and named in the result
    for (arg, name) in [
        ("points", "points"),
        ("stderr", "standard_error"),
        ("counts", "vector_count"),
    ] {
        let v: serde_json::Value = serde_json::from_str(&ok(&[
            "fit",
            long.to_str().unwrap(),
            "--weighting",
            arg,
            "--json",
        ]))
        .unwrap();
        assert_eq!(v["weighting"], name);
    }

    // the λ = 32-like curve: refused, non-zero exit, the message the issue asks for
    let out = powerjam()
        .args(["fit", short.to_str().unwrap(), "--auto", "--lambda", "32"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no fractal regime: the search range")
            && err.contains("less than the 0.80 required"),
        "{err}"
    );
    // bad tables name the file and line
    let bad = p(dir.path(), "bad.csv");
    std::fs::write(&bad, "q,S\n0.1,2\n0.2,nan\n").unwrap();
    let out = powerjam()
        .args(["fit", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.csv:3"));
}

#[test]
fn collapse_recovers_scale_factors_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    let alphas = [1.0, 1.46, 2.21];
    for (k, a) in alphas.iter().enumerate() {
        let f = p(dir.path(), &format!("c{k}.csv"));
        write_sq(&f, 20_000, *a, 10 + k as u64);
        files.push(f);
    }
    let fig = p(dir.path(), "collapse.png");
    let table = p(dir.path(), "alpha.csv");
    let mut args: Vec<String> = vec!["collapse".into()];
    args.extend(files.iter().map(|f| f.display().to_string()));
    args.extend([
        "--reference".into(),
        files[0].display().to_string(),
        "-o".into(),
        fig.display().to_string(),
        "--csv".into(),
        table.display().to_string(),
        "--json".into(),
    ]);
    let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let v: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
    for (k, a) in alphas.iter().enumerate() {
        let got = v[k]["alpha"].as_f64().unwrap();
        let err = v[k]["alpha_err"].as_f64().unwrap();
        assert!((got / a - 1.0).abs() < 0.02, "α = {a}: {got} ± {err}");
    }
    assert_eq!(v[0]["alpha"], 1.0);
    assert_eq!(&std::fs::read(&fig).unwrap()[..4], b"\x89PNG");
    assert!(std::fs::read_to_string(&table)
        .unwrap()
        .starts_with("label,alpha,alpha_err"));
}

#[test]
fn plots_of_sq_with_and_without_rattlers_and_of_thermo_series() {
    let dir = tempfile::tempdir().unwrap();
    let all = p(dir.path(), "all.csv");
    let nr = p(dir.path(), "nr.csv");
    write_sq(&all, 20_000, 1.0, 20);
    write_sq(&nr, 20_000, 1.0, 21);
    let fig = p(dir.path(), "sq_nr.svg");
    let text = ok(&[
        "plot",
        "sq",
        all.to_str().unwrap(),
        nr.to_str().unwrap(),
        "--label",
        "all particles",
        "--label",
        "rattlers removed (NR)",
        "--qmin",
        "0.08",
        "--qmax",
        "0.8",
        "-o",
        fig.to_str().unwrap(),
    ]);
    assert_eq!(text.matches("d_f = ").count(), 2, "{text}");
    let svg = std::fs::read_to_string(&fig).unwrap();
    assert!(svg.contains("rattlers removed (NR)") && svg.contains("fit window"));

    // a thermo table as `powerjam jam` writes it: step, phi, P, ... → one chart per column
    let thermo = p(dir.path(), "thermo.csv");
    let mut s = String::from("step,phi,P,label\n");
    for k in 0..50 {
        s.push_str(&format!(
            "{},{},{},run\n",
            k * 1000,
            0.5 + 0.3 * (1.0 - (-(k as f64) / 10.0).exp()),
            1e-4 * (1.0 + (-(k as f64) / 5.0).exp())
        ));
    }
    std::fs::write(&thermo, s).unwrap();
    let out = p(dir.path(), "thermo.png");
    ok(&[
        "plot",
        "series",
        thermo.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    for name in ["thermo_phi.png", "thermo_P.png"] {
        assert!(p(dir.path(), name).is_file(), "{name} missing");
    }
    assert!(
        !p(dir.path(), "thermo_label.png").exists(),
        "text column plotted"
    );
    ok(&[
        "plot",
        "series",
        thermo.to_str().unwrap(),
        "--y",
        "P",
        "--log-y",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(out.is_file());
    let e = powerjam()
        .args([
            "plot",
            "series",
            thermo.to_str().unwrap(),
            "--y",
            "volume",
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!e.status.success());
    assert!(String::from_utf8_lossy(&e.stderr).contains("no column \"volume\""));
}
