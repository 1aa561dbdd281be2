//! `plot snapshot` of 3d packings: which spheres a slab selects and at what section radius,
//! periodic images in z, tilted cells, and the refusals (empty slab, bad `--slab`).

use std::process::Command;

use nalgebra::Vector3;
use powerjam::cell::Cell;
use powerjam::packing::Packing;
use powerjam::plot::snapshot::{RattlerSource, Slab, Snapshot, SnapshotOptions};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_powerjam"));
    c.env("POWERJAM_NO_PROGRESS", "1");
    c
}

/// Spheres of radius 1 in a 10³ cube at heights chosen around the slab 4.5 ≤ z ≤ 5.5.
fn column() -> Packing<3> {
    let cell = Cell::<3>::cube(10.0).unwrap();
    let zs = [5.0, 6.2, 7.0, 3.6, 9.8, 0.6];
    let pos = zs
        .iter()
        .enumerate()
        .map(|(k, &z)| Vector3::new(1.0 + 1.5 * k as f64, 5.0, z))
        .collect();
    Packing::new(cell, pos, vec![2.0; zs.len()])
}

fn opts(slab: Option<Slab>) -> SnapshotOptions {
    SnapshotOptions {
        rattlers: RattlerSource::None,
        slab,
        ..SnapshotOptions::default()
    }
}

/// `(particle, section radius)` of the drawn disks, by particle.
fn drawn(s: &Snapshot) -> Vec<(usize, f64)> {
    let mut v: Vec<(usize, f64)> = s.disks.iter().map(|d| (d.particle, d.radius)).collect();
    v.sort_by_key(|d| d.0);
    v
}

fn close(a: &[(usize, f64)], b: &[(usize, f64)]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.0 == y.0 && (x.1 - y.1).abs() < 1e-12)
}

#[test]
fn a_slab_draws_each_sphere_it_cuts_as_its_widest_section_inside_it() {
    let p = column();
    let s = Snapshot::new(&p, &opts(Some(Slab { z0: 4.5, z1: 5.5 }))).unwrap();
    // z = 5 inside: full radius; 6.2 is 0.7 above: √(1 − 0.49); 3.6 is 0.9 below: √(1 − 0.81);
    // 7.0, 9.8 and 0.6 are more than 1 away
    let want = vec![(0, 1.0), (1, 0.51f64.sqrt()), (3, 0.19f64.sqrt())];
    assert!(close(&drawn(&s), &want), "{:?}", drawn(&s));
    // drawn from low to high z: the sphere at 3.6 first, 6.2 last
    let order: Vec<usize> = s.disks.iter().map(|d| d.particle).collect();
    assert_eq!(order, vec![3, 0, 1]);
    assert_eq!(s.particles, 6);
}

#[test]
fn the_default_slab_is_the_mid_plane_section() {
    let p = column();
    let s = Snapshot::new(&p, &opts(None)).unwrap();
    assert_eq!(s.slab, Some(Slab { z0: 5.0, z1: 5.0 }));
    // z = 5: radius 1; 6.2 is 1.2 away (out); 3.6 is 1.4 away (out)
    assert!(close(&drawn(&s), &[(0, 1.0)]), "{:?}", drawn(&s));
}

#[test]
fn spheres_reach_the_slab_through_the_periodic_boundary_in_z() {
    let p = column();
    // 0 ≤ z ≤ 0.5: the sphere at 9.8 reaches it as its image at −0.2, 0.2 below (radius
    // √0.96); the one at 0.6 has its centre 0.1 above (radius √0.99)
    let s = Snapshot::new(&p, &opts(Some(Slab { z0: 0.0, z1: 0.5 }))).unwrap();
    let want = vec![(4, 0.96f64.sqrt()), (5, 0.99f64.sqrt())];
    assert!(close(&drawn(&s), &want), "{:?}", drawn(&s));
    // the whole cell: every sphere once, at full size (the image of the one at 9.8 that also
    // reaches z = 0 is not drawn a second time)
    let all = Snapshot::new(&p, &opts(Some(Slab { z0: 0.0, z1: 10.0 }))).unwrap();
    assert_eq!(all.disks.len(), 6);
    assert!(all.disks.iter().all(|d| d.radius == 1.0));
}

#[test]
fn tilted_cells_shift_the_section_by_xz_and_yz() {
    // xz = 4, yz = 2: at height z the cell's base is shifted by (4, 2)·z/lz; a sphere at
    // (6, 6, 5) cut by the mid-plane sits at in-plane reduced coordinates ((6 − 2)/10,
    // (6 − 1)/10) of the mid-plane cell, whose origin is (2, 1)
    let cell = Cell::<3>::new(
        Vector3::zeros(),
        Vector3::new(10.0, 10.0, 10.0),
        &[0.0, 4.0, 2.0],
    )
    .unwrap();
    let p = Packing::new(cell, vec![Vector3::new(6.0, 6.0, 5.0)], vec![2.0]);
    let s = Snapshot::new(&p, &opts(None)).unwrap();
    assert_eq!(s.cell.origin, [2.0, 1.0]);
    let d = s.disks[0];
    assert!(
        (d.s[0] - 0.4).abs() < 1e-12 && (d.s[1] - 0.5).abs() < 1e-12,
        "{:?}",
        d.s
    );
    // a sphere whose z image is used carries the tilt shift: (6, 6, 9.8) seen in 0:0.5 is its
    // image at z = −0.2, shifted by −c = (−4, −2, −10) to (2, 4); the section cell at z = 0.25
    // starts at (0.1, 0.05)
    let p = Packing::new(p.cell.clone(), vec![Vector3::new(6.0, 6.0, 9.8)], vec![2.0]);
    let s = Snapshot::new(&p, &opts(Some(Slab { z0: 0.0, z1: 0.5 }))).unwrap();
    let d = s.disks[0];
    let r = s.cell.point(d.s);
    assert!(
        (r[0] - 2.0).abs() < 1e-9 && (r[1] - 4.0).abs() < 1e-9,
        "{r:?}"
    );
}

#[test]
fn empty_and_outside_slabs_are_refused() {
    let p = column();
    // between the spheres at 7.0 (reaches 8.0) and 9.8 (from 8.8)
    let e = Snapshot::new(&p, &opts(Some(Slab { z0: 8.1, z1: 8.7 }))).unwrap_err();
    assert!(e.to_string().contains("no sphere intersects"), "{e}");
    let e = Snapshot::new(&p, &opts(Some(Slab { z0: 9.0, z1: 11.0 }))).unwrap_err();
    assert!(e.to_string().contains("z range 0:10"), "{e}");
}

#[test]
fn cli_draws_a_slab_and_refuses_bad_or_empty_ones() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("c.data");
    powerjam::lammps::data::write_data(&data, &column(), "column").unwrap();
    let png = dir.path().join("slab.png");
    let o = bin()
        .args(["plot", "snapshot"])
        .arg(&data)
        .args(["--slab", "4.5:5.5", "--no-rattlers", "-o"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("3 of 6 particles drawn"), "{out}");
    let dec = png::Decoder::new(std::fs::File::open(&png).unwrap());
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    // the sphere at z = 5 (full radius 1, the only size: the shade of D = 2) at (1, 5)
    let s = Snapshot::new(&column(), &opts(Some(Slab { z0: 4.5, z1: 5.5 }))).unwrap();
    let l = s.layout();
    assert_eq!((info.width, info.height), (l.width, l.height));
    let (x, y) = l.to_pixel([1.0, 5.0]);
    let o3 = ((y as usize) * info.width as usize + x as usize) * 3;
    let c = s.shade(2.0);
    assert_eq!(&buf[o3..o3 + 3], &[c.0, c.1, c.2]);

    for (slab, msg) in [
        ("8.1:8.7", "no sphere intersects"),
        ("3", "expected z0:z1"),
        ("5:4", "expected z0:z1"),
        ("a:b", "expected z0:z1"),
        ("-1:2", "z range"),
    ] {
        let bad = dir.path().join("bad.png");
        let o = bin()
            .args(["plot", "snapshot"])
            .arg(&data)
            .arg(format!("--slab={slab}"))
            .arg("-o")
            .arg(&bad)
            .output()
            .unwrap();
        assert!(!o.status.success(), "--slab {slab} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(msg), "--slab {slab}: {err}");
        assert!(!bad.exists(), "nothing is written for --slab {slab}");
    }
}
