//! `powerjam generate` and `powerjam deck` as a user runs them: outputs, summaries, and refusals
//! that leave no file behind.

use std::process::Command;

fn powerjam() -> Command {
    Command::new(env!("CARGO_BIN_EXE_powerjam"))
}

#[test]
fn generate_writes_a_reproducible_data_file_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.data");
    let b = dir.path().join("b.data");
    for p in [&a, &b] {
        let out = powerjam()
            .args([
                "generate", "--dim", "3", "--beta", "3.3", "--lambda", "8", "--seed", "9", "--rho",
                "0.8", "--json", "-o",
            ])
            .arg(p)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let law = powerjam::psd::PowerLaw::new(3.3, 8.0).unwrap();
        assert_eq!(
            v["n"].as_u64().unwrap() as usize,
            law.particle_count(10, 1.0).unwrap()
        );
        assert!(v["n_big"].as_u64().unwrap() >= 10);
        assert!(v["predicted_l_over_lambda"].as_f64().unwrap() > 0.0);
        assert!((v["mean_volume_expected"].as_f64().unwrap() - law.mean_volume(3)).abs() < 1e-12);
    }
    assert_eq!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        "same seed, different file"
    );
    let p = powerjam::lammps::data::read_data(&a, None).unwrap();
    assert_eq!(p.dim(), 3);
}

#[test]
fn generate_2d_is_a_true_2d_file() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("d.data");
    let out = powerjam()
        .args([
            "generate", "--dim", "2", "--beta", "2.5", "--lambda", "6", "--phi0", "0.2", "-o",
        ])
        .arg(&f)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(text.contains("-0.5 0.5 zlo zhi"));
    assert!(text.contains("0 0 0 xy xz yz"));
    let powerjam::AnyPacking::Two(p) = powerjam::lammps::data::read_data(&f, None).unwrap() else {
        panic!("not read as 2d")
    };
    assert!(p.diameters.iter().filter(|&&d| d > 0.95 * 6.0).count() >= 50);
    assert!((p.rho() - 0.2).abs() < 1e-12);
}

#[test]
fn bad_parameters_fail_clearly_and_write_nothing() {
    let cases: &[(&[&str], &str)] = &[
        (&["--beta", "nan", "--lambda", "10"], "--beta"),
        (&["--beta", "3", "--lambda", "0.5"], "--lambda"),
        (
            &["--beta", "3", "--lambda", "10", "--phi0", "0.5"],
            "--phi0",
        ),
        (
            &[
                "--beta", "3", "--lambda", "10", "--n", "20", "--n-big", "30",
            ],
            "--n-big",
        ),
        (
            &["--beta", "3", "--lambda", "10", "--multiplier", "0.5"],
            "--multiplier",
        ),
        (
            &["--beta", "3", "--lambda", "10", "--n", "3", "--n-big", "1"],
            "half the box",
        ),
    ];
    for (args, want) in cases {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("x.data");
        let out = powerjam()
            .args(["generate", "--dim", "3"])
            .args(*args)
            .arg("-o")
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(err.contains(want), "{args:?}: {err}");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "{args:?} left a file"
        );
    }
}

#[test]
fn deck_reads_the_data_file_and_refuses_unstable_tau() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("s.data");
    assert!(powerjam()
        .args(["generate", "--dim", "2", "--beta", "2.5", "--lambda", "5", "--n", "300", "-o"])
        .arg(&data)
        .status()
        .unwrap()
        .success());
    let deck = dir.path().join("in.jam");
    let out = powerjam()
        .arg("deck")
        .arg("--data")
        .arg(&data)
        .args(["--json", "-o"])
        .arg(&deck)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["spec"]["params"]["dim"], 2);
    assert_eq!(v["spec"]["params"]["tau"], 1000.0);
    let text = std::fs::read_to_string(&deck).unwrap();
    assert!(text.contains("dimension       2"));
    let bad = dir.path().join("bad.jam");
    let out = powerjam()
        .arg("deck")
        .arg("--data")
        .arg(&data)
        .args(["--tau", "10", "-o"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--tau 1000"));
    assert!(!bad.exists());
}
