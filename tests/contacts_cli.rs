//! `powerjam rattlers` end to end: statistics, the flagged dump OVITO colours by, the per-size
//! CSV, and clear failures on bad input.

use std::path::Path;
use std::process::Command;

use powerjam::contacts::{rattler_flags, ContactNetwork, Hemisphere, Rattlers};
use powerjam::lammps::data::write_data;
use powerjam::lammps::dump::read_packing;
use powerjam::packing::AnyPacking;
use powerjam::packing::Packing;
use powerjam::{Cell, Vector};

fn powerjam() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_powerjam"));
    c.env("POWERJAM_NO_PROGRESS", "1");
    c
}

/// A triangular crystal of disks, periodic in x only (4–6 contacts each, none a rattler), with
/// a hole, plus a loose two-row strip that rattles entirely.
fn scene() -> Packing<2> {
    let (nx, ny) = (12usize, 12usize);
    let h = 0.75f64.sqrt();
    let cell = Cell::<2>::new(
        Vector::<2>::zeros(),
        Vector::<2>::new(nx as f64, ny as f64 * h + 6.0),
        &[0.0],
    )
    .unwrap();
    let mut pos = Vec::new();
    let mut dia = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            pos.push(Vector::<2>::new(
                i as f64 + 0.5 * (j % 2) as f64,
                j as f64 * h,
            ));
            dia.push(1.02);
        }
    }
    // the crystal is not periodic in y (the cell is taller): its top and bottom rows have four
    // contacts and stay; the hole removes the two lower neighbours of disk (6, 6)
    let c = pos[6 * nx + 6];
    let keep: Vec<bool> = pos
        .iter()
        .map(|r| {
            let d = r - c;
            !(d.norm() < 1.01 && d[1] < -0.1)
        })
        .collect();
    let p = Packing::new(cell.clone(), pos, dia).subset(&keep);
    let (mut positions, mut diameters) = (p.positions, p.diameters);
    for k in 0..8 {
        positions.push(Vector::<2>::new(1.0 + k as f64, ny as f64 * h + 2.0));
        positions.push(Vector::<2>::new(1.5 + k as f64, ny as f64 * h + 2.0 + h));
        diameters.extend([1.01, 1.01]);
    }
    Packing::new(cell, positions, diameters)
}

fn run_ok(args: &[&str]) -> String {
    let out = powerjam().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "powerjam {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn rattlers_cli_writes_flags_statistics_and_bins() {
    let dir = tempfile::tempdir().unwrap();
    let p = scene();
    let data = dir.path().join("scene.data");
    write_data(&data, &p, "crystal with a hole and a loose strip").unwrap();
    let dump = dir.path().join("flagged.dump");
    let bins = dir.path().join("bins.csv");
    let stats = dir.path().join("stats.json");
    let text = run_ok(&[
        "rattlers",
        data.to_str().unwrap(),
        "-o",
        dump.to_str().unwrap(),
        "--bins-csv",
        bins.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
        "--hemisphere",
        "--size-bins",
        "1",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let flags = rattler_flags(&p, None).unwrap();
    let expected = flags.iter().filter(|&&f| f).count();
    assert_eq!(v["rattlers"], expected);
    assert_eq!(
        expected, 16,
        "the strip of 16 disks rattles, the crystal does not"
    );
    assert_eq!(v["n"], p.len());
    assert_eq!(v["zmin"], 3);
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    let hemi = Hemisphere::compute(&p, &net, &Rattlers::compute(&net, 3));
    // the disks above and below the hole, and the crystal's top and bottom rows
    assert_eq!(hemi.failing, 2 + 2 * 12);
    assert_eq!(v["hemisphere"]["failing"], hemi.failing);
    assert_eq!(v["size_bins"][0]["rattlers"], 16);
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(saved, v);

    // the dump: LAMMPS custom format ending in rattler/contacts/one_sided columns; read back
    let text = std::fs::read_to_string(&dump).unwrap();
    let header = text.lines().find(|l| l.starts_with("ITEM: ATOMS")).unwrap();
    assert!(
        header.starts_with("ITEM: ATOMS id type diameter x y z")
            && header.ends_with(" rattler contacts one_sided"),
        "{header}"
    );
    let frame = read_packing(&dump, None, None).unwrap();
    let col = |name: &str| {
        frame
            .extra
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no {name} column"))
            .1
            .clone()
    };
    let (rattler, contacts, one_sided) = (col("rattler"), col("contacts"), col("one_sided"));
    let q = match frame.packing {
        AnyPacking::Two(q) => q,
        AnyPacking::Three(_) => panic!("a 2d scene read back as 3d"),
    };
    assert_eq!(q.len(), p.len());
    for k in 0..q.len() {
        let i = p.ids.iter().position(|&id| id == q.ids[k]).unwrap();
        assert_eq!(
            rattler[k] == 1.0,
            flags[i],
            "rattler flag of id {}",
            q.ids[k]
        );
        assert_eq!(contacts[k] as usize, net.degree(i));
        assert_eq!(one_sided[k] == 1.0, hemi.fails[i]);
    }

    // the per-size CSV reads back
    let csv = std::fs::read_to_string(&bins).unwrap();
    assert!(csv.starts_with("d_lo,d_hi,particles,rattlers,rattler_fraction\n"));

    // the text summary names the paper's quantities
    let text = run_ok(&["rattlers", data.to_str().unwrap()]);
    for key in ["φ_R", "ρ_NR", "Z_NR", "isostatic", "tol"] {
        assert!(text.contains(key), "{key} missing from\n{text}");
    }
    // --zmin 2 (the paper's wording, "at least d stable neighbours") keeps the strip
    let v: serde_json::Value = serde_json::from_str(&run_ok(&[
        "rattlers",
        data.to_str().unwrap(),
        "--zmin",
        "2",
        "--json",
    ]))
    .unwrap();
    assert_eq!(v["rattlers"], 0);
}

#[test]
fn rattlers_cli_fails_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = powerjam()
        .args(["rattlers", "/nonexistent/packing.data"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/packing.data"));

    // a cell too small for its largest particle is refused with the fix, and no dump appears
    let p = Packing::new(
        Cell::<3>::cube(6.0).unwrap(),
        vec![Vector::<3>::zeros(), Vector::<3>::repeat(2.0)],
        vec![4.0, 1.0],
    );
    let data = dir.path().join("small.data");
    write_data(&data, &p, "too small").unwrap();
    let dump = dir.path().join("never.dump");
    let out = powerjam()
        .args([
            "rattlers",
            data.to_str().unwrap(),
            "-o",
            dump.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("too small") && err.contains("replicate"),
        "{err}"
    );
    assert!(!Path::new(&dump).exists());
}
