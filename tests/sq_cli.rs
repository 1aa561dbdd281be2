//! `powerjam sq` end to end: files written, formats, refusals, rattler exclusion.

use std::path::{Path, PathBuf};
use std::process::Command;

use clap::Parser;
use nalgebra::{Vector2, Vector3};
use powerjam::cell::Cell;
use powerjam::lammps::particles::Particles;
use powerjam::packing::{AnyPacking, Packing};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_powerjam"));
    c.env("POWERJAM_NO_PROGRESS", "1");
    c
}

/// A simple cubic lattice of `m³` spheres with spacing `a`.
fn cubic_lattice(m: usize, a: f64) -> Packing<3> {
    let cell = Cell::<3>::cube(m as f64 * a).unwrap();
    let mut pos = Vec::new();
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                pos.push(Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * a);
            }
        }
    }
    let n = pos.len();
    Packing::new(cell, pos, vec![0.9 * a; n])
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn writes_csv_json_plot_and_vectors_with_the_bragg_peak_of_a_lattice() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("lattice.data");
    // 4 per axis: the shell |n|² = 16 holds only the (400) vectors (25 = 5² = 3² + 4² would mix)
    powerjam::lammps::data::write_data(&data, &cubic_lattice(4, 2.0), "sc lattice").unwrap();
    let out = dir.path().join("sq.csv");
    let plot = dir.path().join("sq.svg");
    let vecs = dir.path().join("vectors.csv");
    let o = bin()
        .arg("sq")
        .arg(&data)
        .args(["--shells", "--qmax", "4", "--json", "-o"])
        .arg(&out)
        .arg("--plot")
        .arg(&plot)
        .arg("--vectors")
        .arg(&vecs)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("estimated peak memory"), "{stderr}");
    let (header, rows) = read_csv(&out);
    assert_eq!(
        header,
        [
            "q_lo",
            "q_hi",
            "q",
            "S",
            "S_err",
            "count",
            "level",
            "alias_bias"
        ]
    );
    // the (100) peak of a simple cubic lattice of spacing 2: q = π, S = N = 64
    let peak = rows
        .iter()
        .find(|r| (r[2].parse::<f64>().unwrap() - std::f64::consts::PI).abs() < 1e-12)
        .expect("a shell at q = π");
    assert!((peak[3].parse::<f64>().unwrap() - 64.0).abs() < 1e-3);
    assert_eq!(peak[5], "3");
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["particles"], 64);
    assert_eq!(json["result"]["bins"].as_array().unwrap().len(), rows.len());
    assert_eq!(json["result"]["method"], "nufft");
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
    let (vh, vrows) = read_csv(&vecs);
    assert_eq!(vh, ["n0", "n1", "n2", "q", "S", "level"]);
    let total: u64 = rows.iter().map(|r| r[5].parse::<u64>().unwrap()).sum();
    assert_eq!(vrows.len() as u64, total);
}

#[test]
fn two_dimensional_files_work_and_stdout_gets_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("square.data");
    let cell = Cell::<2>::new(Vector2::zeros(), Vector2::new(20.0, 20.0), &[5.0]).unwrap();
    let mut pos = Vec::new();
    let mut x = 0.37f64;
    for _ in 0..400 {
        x = (x * 9301.0 + 49297.0) % 233280.0;
        let u = x / 233280.0;
        x = (x * 9301.0 + 49297.0) % 233280.0;
        let v = x / 233280.0;
        pos.push(cell.to_cartesian(&Vector2::new(u, v)));
    }
    let p = Packing::new(cell, pos, vec![1.0; 400]);
    powerjam::lammps::data::write_data(&data, &p, "2d").unwrap();
    let o = bin()
        .arg("sq")
        .arg(&data)
        .args(["--method", "direct", "--qmax", "3", "--weights", "volume"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.starts_with("q_lo,q_hi,q,S,S_err,count,level,alias_bias\n"));
    assert!(text.lines().count() > 10);
    assert!(String::from_utf8_lossy(&o.stderr).contains("2d"));
}

#[test]
fn refusals_name_the_option_and_leave_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("lattice.data");
    powerjam::lammps::data::write_data(&data, &cubic_lattice(4, 1.0), "sc").unwrap();
    let out = dir.path().join("never.csv");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--max-memory", "1K"], "--max-memory"),
        (vec!["--max-memory", "1K"], "--modes"),
        (vec!["--tol", "2"], "--tol"),
        (vec!["--qmin", "20"], "--qmin"),
        (vec!["--frame", "2"], "--frame"),
    ];
    for (extra, needle) in cases {
        let o = bin()
            .arg("sq")
            .arg(&data)
            .args(&extra)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{extra:?} succeeded");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} left an output file");
    }
    let o = bin()
        .args(["sq", "/nonexistent/file.data"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/file.data"));
}

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    sq: powerjam::app::sq::Args,
}

#[test]
fn exclude_rattlers_drops_the_flagged_particles() {
    // a lattice plus "rattlers" scattered at random: without them S has the lattice's exact peak
    let lat = cubic_lattice(4, 1.5);
    let n_lat = lat.len();
    let mut pos = lat.positions.clone();
    let mut flags = vec![0.0; n_lat];
    for k in 0..100 {
        let u = ((k * 7919) % 1000) as f64 / 1000.0 * 6.0;
        let v = ((k * 104729) % 997) as f64 / 997.0 * 6.0;
        let w = ((k * 1299709) % 991) as f64 / 991.0 * 6.0;
        pos.push(Vector3::new(u, v, w));
        flags.push(1.0);
    }
    let n = pos.len();
    let p = Packing::new(lat.cell.clone(), pos, vec![1.0; n]);
    let dir = tempfile::tempdir().unwrap();
    let loaded = Particles {
        packing: AnyPacking::Three(p),
        extra: vec![("c_nc".into(), vec![6.0; n]), ("c_rattlers".into(), flags)],
        timestep: Some(1000),
        source: PathBuf::from("frame.dump"),
    };
    let flags = powerjam::app::sq::rattler_flags(&loaded).unwrap().unwrap();
    assert_eq!(flags.0, "c_rattlers");
    assert_eq!(flags.1.iter().filter(|f| **f).count(), 100);
    let peak = |extra: &[&str]| -> f64 {
        let out = dir.path().join("r.csv");
        let mut argv = vec!["sq", "frame.dump", "--shells", "--qmax", "4.5", "-o"];
        let o = out.to_str().unwrap().to_string();
        argv.push(&o);
        argv.extend_from_slice(extra);
        let cli = Cli::parse_from(argv);
        powerjam::app::sq::run_loaded(&cli.sq, &loaded).unwrap();
        let (_, rows) = read_csv(&out);
        let q100 = 2.0 * std::f64::consts::PI / 1.5;
        rows.iter()
            .find(|r| (r[2].parse::<f64>().unwrap() - q100).abs() < 1e-9)
            .map(|r| r[3].parse::<f64>().unwrap())
            .unwrap()
    };
    let nr = peak(&["--exclude-rattlers"]);
    assert!((nr - n_lat as f64).abs() < 1e-3 * n_lat as f64, "S = {nr}");
    let all = peak(&[]);
    assert!(
        (all - n_lat as f64).abs() > 1.0,
        "rattlers should change the peak: {all}"
    );
    // a non-finite flag is an error naming the column
    let mut bad = loaded;
    bad.extra[1].1[3] = f64::NAN;
    let e = powerjam::app::sq::rattler_flags(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("c_rattlers"), "{e}");
}

#[test]
fn exclude_rattlers_computes_them_when_the_file_has_no_flags() {
    // overlapping simple-cubic lattice (6 contacts each: the backbone) plus free small spheres
    // at the cube centres (no contact: rattlers); a data file carries no flags column
    let a = 1.5;
    let mut lat = cubic_lattice(4, a);
    let n_lat = lat.len();
    lat.diameters = vec![1.05 * a; n_lat];
    let mut pos = lat.positions.clone();
    let mut diam = lat.diameters.clone();
    for r in &lat.positions {
        pos.push(r + Vector3::new(0.5, 0.5, 0.5) * a);
        diam.push(0.2 * a);
    }
    let p = Packing::new(lat.cell.clone(), pos, diam);
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("mixed.data");
    powerjam::lammps::data::write_data(&data, &p, "lattice + rattlers").unwrap();
    let peak = |extra: &[&str]| -> f64 {
        let out = dir.path().join("s.csv");
        let o = bin()
            .arg("sq")
            .arg(&data)
            .args(["--shells", "--qmax", "4.5", "-o"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (_, rows) = read_csv(&out);
        let q100 = 2.0 * std::f64::consts::PI / a;
        rows.iter()
            .find(|r| (r[2].parse::<f64>().unwrap() - q100).abs() < 1e-9)
            .map(|r| r[3].parse::<f64>().unwrap())
            .unwrap()
    };
    // without the rattlers only the lattice scatters: S = N_lattice at its first Bragg peak
    let nr = peak(&["--exclude-rattlers"]);
    assert!((nr - n_lat as f64).abs() < 1e-6 * n_lat as f64, "S = {nr}");
    // the centred spheres sit on the same lattice shifted by half a cell: with them the
    // (100) peak cancels completely
    let all = peak(&[]);
    assert!(all < 1e-6 * n_lat as f64, "S = {all}");
}

#[test]
fn exclude_rattlers_reads_the_flags_column_of_a_dump() {
    let lat = cubic_lattice(4, 1.5);
    let n_lat = lat.len();
    let mut pos = lat.positions.clone();
    let mut flags = vec![0.0; n_lat];
    for k in 0..50 {
        let t = k as f64 / 50.0;
        pos.push(Vector3::new(
            6.0 * t,
            6.0 * (t * 7.3).fract(),
            6.0 * (t * 3.1).fract(),
        ));
        flags.push(1.0);
    }
    let n = pos.len();
    let p = Packing::new(lat.cell.clone(), pos, vec![1.0; n]);
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("frame.dump");
    powerjam::lammps::dump::write_dump(&dump, &p, 500, &[("c_rattlers", &flags[..])]).unwrap();
    let out = dir.path().join("nr.csv");
    let o = bin()
        .arg("sq")
        .arg(&dump)
        .args([
            "--exclude-rattlers",
            "--shells",
            "--qmax",
            "4.5",
            "--json",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["rattlers_excluded"], 50);
    assert_eq!(json["rattler_column"], "c_rattlers");
    assert_eq!(json["used"], n_lat);
    assert_eq!(json["timestep"], 500);
    let (_, rows) = read_csv(&out);
    let q100 = 2.0 * std::f64::consts::PI / 1.5;
    let s = rows
        .iter()
        .find(|r| (r[2].parse::<f64>().unwrap() - q100).abs() < 1e-9)
        .map(|r| r[3].parse::<f64>().unwrap())
        .unwrap();
    assert!((s - n_lat as f64).abs() < 1e-3 * n_lat as f64, "S = {s}");
}
