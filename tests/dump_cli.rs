//! `powerjam info` and `powerjam convert` as a user runs them.

use std::process::Command;

use powerjam::cell::{Cell, Vector};
use powerjam::lammps::{data, dump};
use powerjam::packing::{AnyPacking, Packing};

fn pj(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn sample() -> Packing<3> {
    let cell = Cell::new(
        Vector::<3>::new(-2.0, 1.0, 0.5),
        Vector::<3>::new(8.0, 7.0, 6.0),
        &[1.5, -1.0, 0.75],
    )
    .unwrap();
    let pos = (0..30)
        .map(|k| {
            let s = Vector::<3>::new(
                (k as f64 * 0.37) % 1.0,
                (k as f64 * 0.61) % 1.0,
                (k as f64 * 0.13) % 1.0,
            );
            cell.to_cartesian(&s)
        })
        .collect();
    let mut p = Packing::new(
        cell,
        pos,
        (0..30).map(|k| 1.0 + (k % 4) as f64 * 0.25).collect(),
    );
    p.images = Some((0..30).map(|k| [k % 3 - 1, 1, 0]).collect());
    p
}

#[test]
fn info_reports_frames_box_and_columns() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.dump");
    let p = sample();
    let mut w = dump::DumpWriter::create(&path).unwrap();
    let rattler: Vec<f64> = (0..30).map(|k| (k % 5 == 0) as u8 as f64).collect();
    for t in [0u64, 1000, 2000] {
        w.push(&p, t, &[("c_ratt", &rattler)]).unwrap();
    }
    w.finish().unwrap();
    let (ok, out, err) = pj(&["info", path.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["frames"], 3);
    assert_eq!(v["timesteps"], serde_json::json!([0, 1000, 2000]));
    assert_eq!(v["frame"]["dimension"], 3);
    assert_eq!(v["frame"]["box"]["style"], "triclinic");
    let lo: Vec<f64> = serde_json::from_value(v["frame"]["box"]["lo"].clone()).unwrap();
    assert!((lo[0] + 2.0).abs() < 1e-12 && (lo[1] - 1.0).abs() < 1e-12);
    let h = &v["frame"]["box"]["h"];
    assert!(
        (h[0][1].as_f64().unwrap() - 1.5).abs() < 1e-12,
        "xy in H[0][1]: {h}"
    );
    let cols: Vec<String> = v["frame"]["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap().to_string())
        .collect();
    assert!(cols.contains(&"c_ratt".to_string()));
    let (ok, out, _) = pj(&["info", path.to_str().unwrap(), "--frame", "0"]);
    assert!(ok);
    assert!(
        out.contains("3 frames") && out.contains("frame 0 (timestep 0)"),
        "{out}"
    );
}

#[test]
fn convert_between_dump_and_data_keeps_the_packing() {
    let dir = tempfile::tempdir().unwrap();
    let p = sample();
    let src = dir.path().join("in.data");
    data::write_data(&src, &p, "cli").unwrap();
    let d = dir.path().join("out.dump.gz");
    let (ok, _, err) = pj(&["convert", src.to_str().unwrap(), "-o", d.to_str().unwrap()]);
    assert!(ok, "{err}");
    let back = dir.path().join("back.data");
    let (ok, _, err) = pj(&[
        "convert",
        d.to_str().unwrap(),
        "-o",
        back.to_str().unwrap(),
        "--frame",
        "-1",
    ]);
    assert!(ok, "{err}");
    let AnyPacking::Three(q) = data::read_data(&back, None).unwrap() else {
        panic!()
    };
    let AnyPacking::Three(r) = data::read_data(&src, None).unwrap() else {
        panic!()
    };
    assert_eq!(q.ids, r.ids);
    assert_eq!(q.positions, r.positions);
    assert_eq!(q.images, r.images);
    assert_eq!(q.diameters, r.diameters);
    // errors: non-zero exit, file and line on stderr, nothing written
    let bad = dir.path().join("bad.dump");
    std::fs::write(&bad, "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\nITEM: ATOMS id type x y z diameter\n1 1 0.5 0.5 0.5 1\n").unwrap();
    let out = dir.path().join("never.data");
    let (ok, _, err) = pj(&[
        "convert",
        bad.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        err.contains("bad.dump:11:") && err.contains("truncated"),
        "{err}"
    );
    assert!(!out.exists());
    let (ok, _, err) = pj(&[
        "convert",
        src.to_str().unwrap(),
        "-o",
        dir.path().join("x.weird").to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("--to data or --to dump"), "{err}");
    // the positional output still works, with a deprecation note, and gives the same file
    let old = dir.path().join("old.data");
    let (ok, _, err) = pj(&["convert", d.to_str().unwrap(), old.to_str().unwrap()]);
    assert!(
        ok && err.contains("deprecated") && err.contains("-o"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&old)
            .unwrap()
            .replace("old.data", ""),
        std::fs::read_to_string(&back)
            .unwrap()
            .replace("back.data", "")
    );
    // both forms at once are refused
    let (ok, _, _) = pj(&[
        "convert",
        d.to_str().unwrap(),
        old.to_str().unwrap(),
        "-o",
        back.to_str().unwrap(),
    ]);
    assert!(!ok);
}
