//! `sq --frames`: S(q) averaged over the frames of real multi-frame dumps and dump series
//! (written with the library's dump writer), against the one-frame command on each frame.

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::Vector3;
use powerjam::cell::Cell;
use powerjam::fractal::Curve;
use powerjam::lammps::dump::{write_dump, DumpWriter};
use powerjam::packing::Packing;
use rand::{Rng, SeedableRng};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_powerjam"));
    c.env("POWERJAM_NO_PROGRESS", "1");
    c
}

/// `n` random spheres in a cube of side `l` (a different configuration per seed).
fn random_packing(n: usize, l: f64, seed: u64) -> Packing<3> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let cell = Cell::<3>::cube(l).unwrap();
    let pos = (0..n)
        .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()) * l)
        .collect();
    Packing::new(cell, pos, vec![1.0; n])
}

/// A table of `powerjam sq` as (header, rows of numbers; empty fields as NaN).
fn table(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|f| {
                    if f.is_empty() {
                        f64::NAN
                    } else {
                        f.parse().unwrap()
                    }
                })
                .collect()
        })
        .collect();
    (header, rows)
}

const SQ: [&str; 4] = ["--qmax", "4", "--bins-per-decade", "8"];

fn sq(input: &Path, extra: &[&str], out: &Path) -> String {
    let o = bin()
        .arg("sq")
        .arg(input)
        .args(SQ)
        .args(extra)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "sq {extra:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Columns: q_lo,q_hi,q,S,S_err,count,level,alias_bias.
const Q_HI: usize = 1;
const Q: usize = 2;
const S: usize = 3;
const ERR: usize = 4;
const COUNT: usize = 5;

/// The per-frame tables of frames `ks` of `dump`.
fn per_frame(dir: &Path, dump: &Path, ks: &[usize]) -> Vec<Vec<Vec<f64>>> {
    ks.iter()
        .map(|k| {
            let out = dir.join(format!("frame{k}.csv"));
            sq(dump, &["--frame", &k.to_string()], &out);
            table(&out).1
        })
        .collect()
}

/// Checks that `avg` is the frame average of `frames`, bin by bin matched on q_hi: S exactly
/// the mean (summed in frame order), S_err the standard error over frames.
fn assert_average(avg: &[Vec<f64>], frames: &[Vec<Vec<f64>>]) {
    let f = frames.len() as f64;
    assert!(!avg.is_empty());
    for row in avg {
        let per: Vec<&Vec<f64>> = frames
            .iter()
            .map(|t| {
                t.iter()
                    .find(|r| r[Q_HI] == row[Q_HI])
                    .unwrap_or_else(|| panic!("bin q_hi = {} missing in a frame", row[Q_HI]))
            })
            .collect();
        let mut sum = 0.0;
        let mut qsum = 0.0;
        for r in &per {
            sum += r[S];
            qsum += r[Q];
        }
        let mean = sum / f;
        assert_eq!(row[S], mean, "bin q_hi = {}", row[Q_HI]);
        assert_eq!(row[Q], qsum / f);
        let var = per.iter().map(|r| (r[S] - mean).powi(2)).sum::<f64>() / (f - 1.0);
        let se = (var / f).sqrt();
        assert!(
            (row[ERR] - se).abs() <= 1e-12 * se.max(1e-300),
            "S_err {} vs {se}",
            row[ERR]
        );
        assert_eq!(row[COUNT], per.iter().map(|r| r[COUNT]).sum::<f64>());
    }
}

#[test]
fn fixed_box_average_is_exactly_the_mean_of_the_frames_and_fit_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("traj.dump");
    let mut w = DumpWriter::create(&dump).unwrap();
    for k in 0..4u64 {
        w.push(&random_packing(400, 8.0, k), 1000 * k, &[]).unwrap();
    }
    w.finish().unwrap();

    let avg = dir.path().join("avg.csv");
    let err = sq(&dump, &["--frames", "all"], &avg);
    assert!(err.contains("4 frames averaged (fixed box)"), "{err}");
    let (header, rows) = table(&avg);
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
        ],
        "the same columns as one frame"
    );
    let frames = per_frame(dir.path(), &dump, &[0, 1, 2, 3]);
    // a fixed box: the very same bins in every frame
    for t in &frames {
        assert_eq!(t.len(), rows.len());
    }
    assert_average(&rows, &frames);
    // frames differ, so the spread is real
    assert!(rows.iter().all(|r| r[ERR] > 0.0));

    // A:B:S picks frames 1 and 3
    let sel = dir.path().join("sel.csv");
    sq(&dump, &["--frames", "1:4:2"], &sel);
    assert_average(&table(&sel).1, &[frames[1].clone(), frames[3].clone()]);
    // negative indices count from the end: -2: is frames 2 and 3
    let tail = dir.path().join("tail.csv");
    sq(&dump, &["--frames", "-2:"], &tail);
    assert_average(&table(&tail).1, &[frames[2].clone(), frames[3].clone()]);

    // fit and Curve read the averaged table like any other
    let c = Curve::read_csv(&avg).unwrap();
    assert_eq!(c.q.len(), rows.len());
    assert!(c.err.is_some());
    let o = bin()
        .arg("fit")
        .arg(&avg)
        .args(["--qmin", "0.8", "--qmax", "4", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(j["d_f"].as_f64().unwrap().is_finite(), "{j}");
}

#[test]
fn a_dump_series_averages_like_the_multi_frame_dump() {
    let dir = tempfile::tempdir().unwrap();
    let multi = dir.path().join("traj.dump");
    let mut w = DumpWriter::create(&multi).unwrap();
    for k in 0..3u64 {
        let p = random_packing(300, 7.0, 10 + k);
        w.push(&p, 500 * k, &[]).unwrap();
        write_dump(
            &dir.path().join(format!("dump.{}", 500 * k)),
            &p,
            500 * k,
            &[],
        )
        .unwrap();
    }
    w.finish().unwrap();
    let a = dir.path().join("multi.csv");
    let b = dir.path().join("series.csv");
    sq(&multi, &["--frames", "all"], &a);
    let pattern: PathBuf = dir.path().join("dump.*");
    sq(&pattern, &["--frames", "all"], &b);
    assert_eq!(
        std::fs::read_to_string(&a).unwrap(),
        std::fs::read_to_string(&b).unwrap()
    );
}

#[test]
fn a_changing_box_uses_wave_vectors_per_frame_in_the_same_bins_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("npt.dump");
    let mut w = DumpWriter::create(&dump).unwrap();
    // the box grows by 5 % per frame (a barostat at work)
    for k in 0..3u64 {
        let l = 8.0 * 1.05f64.powi(k as i32);
        w.push(&random_packing(400, l, 20 + k), 100 * k, &[])
            .unwrap();
    }
    w.finish().unwrap();
    let avg = dir.path().join("avg.csv");
    let err = sq(&dump, &["--frames", "all"], &avg);
    assert!(err.contains("the box changes between frames"), "{err}");
    assert!(err.contains("own wave vectors"), "{err}");
    let (_, rows) = table(&avg);
    let frames = per_frame(dir.path(), &dump, &[0, 1, 2]);
    // the frames' vectors differ (a bin's mean |q| moves with the box) …
    let first = &frames[0][frames[0].len() / 2];
    let other = frames[1].iter().find(|r| r[Q_HI] == first[Q_HI]).unwrap();
    assert_ne!(first[Q], other[Q]);
    // … but the bins are the same |q| intervals, averaged bin by bin
    assert_average(&rows, &frames);
    // JSON says so too
    let o = bin()
        .arg("sq")
        .arg(&dump)
        .args(SQ)
        .args(["--frames", "all", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["average"]["box_changes"], true);
    assert_eq!(j["average"]["frames"].as_array().unwrap().len(), 3);
    // shells do not line up across boxes: refused
    let o = bin()
        .arg("sq")
        .arg(&dump)
        .args(["--qmax", "2", "--shells", "--frames", "all"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--shells: the box changes"));
}

#[test]
fn refusals_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("two.dump");
    let mut w = DumpWriter::create(&dump).unwrap();
    for k in 0..2u64 {
        w.push(&random_packing(50, 5.0, k), k, &[]).unwrap();
    }
    w.finish().unwrap();
    let data = dir.path().join("one.data");
    powerjam::lammps::data::write_data(&data, &random_packing(50, 5.0, 0), "one").unwrap();
    let cases: [(&Path, &[&str], &str); 4] = [
        (&dump, &["--frames", "5:9"], "selects none of the 2 frames"),
        (&dump, &["--frames", "1:x"], "A:B:S"),
        (&dump, &["--frames", "0:2:0"], "step 0 must be at least 1"),
        (&data, &["--frames", "all"], "is a data file"),
    ];
    for (input, args, msg) in cases {
        let out = dir.path().join("never.csv");
        let o = bin()
            .arg("sq")
            .arg(input)
            .args(args)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(msg), "{args:?}: {err}");
        assert!(!out.exists());
    }
    // --frame and --frames together make no sense
    let o = bin()
        .arg("sq")
        .arg(&dump)
        .args(["--frame", "0", "--frames", "all"])
        .output()
        .unwrap();
    assert!(!o.status.success());
}
