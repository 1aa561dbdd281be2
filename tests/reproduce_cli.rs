//! `powerjam reproduce --quick`: the Table 1 pipeline end to end on four reduced systems, its
//! table in the paper's columns, and its resumption.

use std::path::Path;
use std::process::Command;

fn powerjam(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .args(args)
        .env("POWERJAM_NO_PROGRESS", "1")
        .output()
        .expect("run powerjam")
}

fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let head = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (head, rows)
}

/// The folder of a table row's system (numbers as Rust prints them: 16, not 16.0).
fn folder(r: &[String]) -> String {
    let f = |k: usize| r[k].parse::<f64>().unwrap();
    format!("{}d-beta{}-lambda{}-n{}", r[0], f(1), f(2), r[3])
}

#[test]
fn quick_reproduction_writes_the_paper_columns_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    let o = out.display().to_string();
    let run = powerjam(&["reproduce", "--quick", "--cage-sweeps", "200", "--out", &o]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (head, rows) = table(&out.join("table1.csv"));
    assert_eq!(
        head,
        "d,beta,lambda,N,L_over_lambda_sigma,rho,rho_NR,phi_R,d_f,d_f_err,protocol,wall_s"
            .split(',')
            .collect::<Vec<_>>()
    );
    assert!(rows.len() >= 4);
    let dims: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert!(dims.contains(&"2") && dims.contains(&"3"), "{dims:?}");
    for r in &rows {
        let f = |k: usize| r[k].parse::<f64>().unwrap();
        let (d, lambda, n, l) = (f(0), f(2), f(3), f(4));
        let (rho, rho_nr, phi_r) = (f(5), f(6), f(7));
        // jammed frictionless disks and spheres of broad size ranges
        let band = if d == 2.0 { 0.82..0.93 } else { 0.63..0.74 };
        assert!(band.contains(&rho), "{r:?}");
        assert!(rho_nr < rho && rho_nr > rho - 0.1, "{r:?}");
        assert!((0.0..0.6).contains(&phi_r), "{r:?}");
        // L/λσ is the final cell's: its volume holds the particles' volume at ρ
        let data = out.join(folder(r)).join("jam/final.data");
        let p = powerjam::lammps::particles::read_particles(&data, &Default::default()).unwrap();
        let vol = powerjam::with_packing!(&p.packing, q => q.cell.volume());
        assert!((vol.powf(1.0 / d) / lambda - l).abs() < 1e-9 * l, "{r:?}");
        assert_eq!(powerjam::with_packing!(&p.packing, q => q.len()) as f64, n);
        // no quick system has a fractal window: d_f is left empty, as the paper leaves it
        assert!(r[8].is_empty() && r[9].is_empty(), "{r:?}");
        // the cage-sampled state stands for the row in both dimensions
        assert_eq!(r[10], "minimize + cages 200", "{r:?}");
        // jam and analysis of a run that was never interrupted
        assert!(f(11) > 0.0, "{r:?}");
    }
    let (shead, srows) = table(&out.join("systems.csv"));
    let refusal = shead.iter().position(|h| h == "auto_refusal").unwrap();
    let col = |name: &str| shead.iter().position(|h| h == name).unwrap();
    for s in &srows {
        assert!(s[refusal].contains("no fractal regime"), "{s:?}");
        assert_eq!(s[col("cage_sweeps")], "200", "{s:?}");
        // the rattlers moved, caged: by less than the smallest diameter at these λ
        let rms: f64 = s[col("cage_rms_displacement")].parse().unwrap();
        assert!(rms > 0.01 && rms < 1.0, "{s:?}");
    }
    for f in [
        "sq_2d_all.png",
        "sq_3d_nr.png",
        "collapse_3d.png",
        "collapse_3d.csv",
        "df_beta_2d.png",
        "df_beta_3d.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }

    // another sweep count gives the finished systems of the dimension asked for a new cage
    // stage from their jammed states, and changes nothing else in their rows
    let cages = powerjam(&[
        "reproduce",
        "--quick",
        "--cage-sweeps",
        "100",
        "--dim",
        "2",
        "--out",
        &o,
    ]);
    let err = String::from_utf8_lossy(&cages.stderr);
    assert!(cages.status.success(), "{err}");
    let twod = rows.iter().filter(|r| r[0] == "2").count();
    assert_eq!(
        err.matches("the cage stage (100 sweeps) is new").count(),
        twod,
        "{err}"
    );
    assert_eq!(
        err.matches("done earlier (").count(),
        rows.len() - twod,
        "{err}"
    );
    let (_, rows_c) = table(&out.join("table1.csv"));
    for (a, b) in rows.iter().zip(&rows_c) {
        assert_eq!(a[..10], b[..10]);
        let want = if a[0] == "2" {
            "minimize + cages 100"
        } else {
            "minimize + cages 200"
        };
        assert_eq!(b[10], want, "{b:?}");
    }
    let (_, srows_c) = table(&out.join("systems.csv"));
    for s in &srows_c {
        let want = if s[0] == "2" { "100" } else { "200" };
        assert_eq!(s[col("cage_sweeps")], want, "{s:?}");
    }
    let back = powerjam(&[
        "reproduce",
        "--quick",
        "--cage-sweeps",
        "200",
        "--dim",
        "2",
        "--out",
        &o,
    ]);
    assert!(
        back.status.success(),
        "{}",
        String::from_utf8_lossy(&back.stderr)
    );

    // a finished system is skipped; one whose analysis was lost is redone from its jam, which
    // resumes at its end: the same numbers
    let last = out.join(folder(&rows[3]));
    let jam_total = |dir: &Path| -> f64 {
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("jam/summary.json")).unwrap()).unwrap();
        s["wall_seconds_total"].as_f64().unwrap()
    };
    let first_jam = jam_total(&last);
    std::fs::remove_file(last.join("system.json")).unwrap();
    let again = powerjam(&["reproduce", "--quick", "--cage-sweeps", "200", "--out", &o]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let err = String::from_utf8_lossy(&again.stderr);
    assert_eq!(err.matches("done earlier").count(), 3, "{err}");
    let (_, rows2) = table(&out.join("table1.csv"));
    for (a, b) in rows.iter().zip(&rows2) {
        assert_eq!(a[..11], b[..11]);
    }
    // the redone row's wall time still holds its jam, which ran in the first process
    assert!(jam_total(&last) >= first_jam);
    assert!(
        rows2[3][11].parse::<f64>().unwrap() >= first_jam,
        "{:?}",
        rows2[3]
    );

    // --tables-only runs nothing: a system whose results are gone is listed as pending, and
    // the figures are drawn from the others
    std::fs::remove_dir_all(&last).unwrap();
    std::fs::remove_file(out.join("df_beta_3d.png")).unwrap();
    let tables = powerjam(&[
        "reproduce",
        "--quick",
        "--tables-only",
        "--cage-sweeps",
        "200",
        "--out",
        &o,
    ]);
    let err = String::from_utf8_lossy(&tables.stderr);
    assert!(tables.status.success(), "{err}");
    assert_eq!(
        err.matches("not finished (--tables-only runs nothing)")
            .count(),
        1,
        "{err}"
    );
    assert!(!last.exists(), "nothing ran");
    assert!(out.join("df_beta_3d.png").is_file());
    let (_, rows3) = table(&out.join("table1.csv"));
    assert_eq!(rows3[3][10], "pending", "{:?}", rows3[3]);
    for (a, b) in rows.iter().zip(&rows3).take(3) {
        assert_eq!(a[..11], b[..11]);
    }

    // a mode must be chosen
    let none = powerjam(&["reproduce", "--out", &o]);
    assert!(!none.status.success());
    assert!(String::from_utf8_lossy(&none.stderr).contains("--quick"));
}

/// A Table 1 row that even one large particle at the paper's λ puts beyond --max-particles
/// keeps its line, with the count it would need by the paper's rule (N = ⌈m n_big / P_big⌉ at
/// n_big = m = 1: the row's N by that rule over m·n_big; tests/table1.rs checks the rule's N
/// against the paper's) and its measured columns empty.
#[test]
fn full_reproduction_states_the_rows_out_of_reach() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    let o = out.display().to_string();
    let run = powerjam(&["reproduce", "--full", "--max-particles", "100", "--out", &o]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    let (_, rows) = table(&out.join("table1.csv"));
    let paper = powerjam::app::reproduce::TABLE1;
    assert_eq!(rows.len(), paper.len());
    for (r, p) in rows.iter().zip(&paper) {
        assert_eq!(r[10], "not run", "{r:?}");
        assert!(
            r[5].is_empty() && r[6].is_empty() && r[7].is_empty(),
            "{r:?}"
        );
        let n_min: f64 = r[3].parse().unwrap();
        let n_big = powerjam::psd::default_n_big(p.d);
        let share = p.multiplier * n_big as f64;
        let law = powerjam::psd::PowerLaw::new(p.beta, p.lambda).unwrap();
        let n_row = law.particle_count(n_big, p.multiplier).unwrap() as f64;
        assert!(
            (n_min * share - n_row).abs() <= share,
            "{r:?}: {n_min} × {share} against the rule's {n_row}"
        );
    }
    assert_eq!(err.matches("not run").count(), paper.len(), "{err}");
    let (head, srows) = table(&out.join("systems.csv"));
    let size = head.iter().position(|h| h == "size").unwrap();
    assert!(
        srows
            .iter()
            .all(|s| s[size].contains("> 100 (--max-particles, --max-one-large)")),
        "{srows:?}"
    );
}

/// A jam stopped at `--max-evaluations` without the halt: its system is analysed as it stands
/// and its row says so; a later run without the budget continues the same jam to the halt.
#[test]
fn a_jam_stopped_at_its_budget_is_analysed_unhalted_and_goes_on_later() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    let o = out.display().to_string();
    let common = ["reproduce", "--quick", "--dim", "3", "--cage-sweeps", "0"];
    // 300 evaluations from φ = 0.3 leave no backbone to analyse: refused, with the fix
    let early = powerjam(&[&common[..], &["--max-evaluations", "300", "--out", &o]].concat());
    let err = String::from_utf8_lossy(&early.stderr);
    assert!(!early.status.success(), "{err}");
    assert!(
        err.contains("is a rattler (300 evaluations") && err.contains("raise --max-evaluations"),
        "{err}"
    );
    let run = powerjam(&[&common[..], &["--max-evaluations", "10000", "--out", &o]].concat());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    let (shead, srows) = table(&out.join("systems.csv"));
    let col = |name: &str| shead.iter().position(|h| h == name).unwrap();
    let (_, rows) = table(&out.join("table1.csv"));
    let three: Vec<_> = rows.iter().filter(|r| r[0] == "3").collect();
    assert_eq!(three.len(), 2, "{rows:?}");
    for r in &three {
        // 10,000 evaluations are short of the halt: the row names what it holds
        assert!(
            r[10].starts_with("minimize unhalted at 10000 evaluations (residual "),
            "{r:?}"
        );
        let s = srows.iter().find(|s| s[..4] == r[..4]).unwrap();
        assert_eq!(s[col("halted")], "false", "{s:?}");
        assert_eq!(s[col("evaluations")], "10000", "{s:?}");
        let summary: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join(folder(r)).join("jam/summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["halted"], false);
        assert!(summary["residual"].as_f64().unwrap() > 1e-3);
    }
    // the 2d systems were not asked for
    assert!(rows
        .iter()
        .filter(|r| r[0] == "2")
        .all(|r| r[10] == "pending"));

    // the same budget again: nothing to do
    let same = powerjam(&[&common[..], &["--max-evaluations", "10000", "--out", &o]].concat());
    let err = String::from_utf8_lossy(&same.stderr);
    assert!(same.status.success(), "{err}");
    assert_eq!(err.matches("done earlier (").count(), 2, "{err}");

    // without the budget both jams go on from their checkpoints to the halt
    let on = powerjam(&[&common[..], &["--out", &o]].concat());
    let err = String::from_utf8_lossy(&on.stderr);
    assert!(on.status.success(), "{err}");
    assert_eq!(err.matches("its jam goes on").count(), 2, "{err}");
    assert_eq!(err.matches("resuming").count(), 2, "{err}");
    let (_, rows) = table(&out.join("table1.csv"));
    let (_, srows) = table(&out.join("systems.csv"));
    for r in rows.iter().filter(|r| r[0] == "3") {
        assert_eq!(r[10], "minimize", "{r:?}");
        let rho: f64 = r[5].parse().unwrap();
        assert!((0.63..0.74).contains(&rho), "{r:?}");
        let s = srows.iter().find(|s| s[..4] == r[..4]).unwrap();
        assert_eq!(s[col("halted")], "true", "{s:?}");
        assert!(
            s[col("evaluations")].parse::<u64>().unwrap() > 10000,
            "{s:?}"
        );
        assert!(s[col("residual")].parse::<f64>().unwrap() < 1e-3, "{s:?}");
    }

    // a jam that halted is finished whatever the budget
    let after = powerjam(&[&common[..], &["--max-evaluations", "300", "--out", &o]].concat());
    let err = String::from_utf8_lossy(&after.stderr);
    assert!(after.status.success(), "{err}");
    assert_eq!(err.matches("done earlier (").count(), 2, "{err}");
}
