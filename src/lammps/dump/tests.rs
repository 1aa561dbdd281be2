//! Reader tests on hand-written dumps (the LAMMPS-written ones are in tests/dump_*.rs).

use std::path::Path;

use super::*;
use crate::packing::AnyPacking;

fn frames(text: &str) -> Result<Vec<Frame>> {
    DumpReader::from_bytes("t.dump", text.as_bytes().to_vec())?.collect()
}

fn err(text: &str) -> String {
    match frames(text) {
        Ok(f) => panic!("expected an error, read {} frames", f.len()),
        Err(e) => e.to_string(),
    }
}

const ORTHO: &str = "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n0 10\n0 10\n0 10\nITEM: ATOMS id type x y z diameter c_nc\n3 1 1 2 3 1.5 4\n1 2 4 5 6 1 6\n2 1 7 8 9 1 5\n";

#[test]
fn orthogonal_frame_keeps_file_order_and_extra_columns() {
    let f = frames(ORTHO).unwrap();
    assert_eq!(f.len(), 1);
    let f = &f[0];
    assert_eq!(f.timestep, 100);
    assert_eq!(f.ids().unwrap(), &[3, 1, 2]);
    assert_eq!(f.float("x").unwrap(), &[1.0, 4.0, 7.0]);
    let fp = f.to_packing(None).unwrap();
    let AnyPacking::Three(p) = &fp.packing else {
        panic!("3d expected")
    };
    assert_eq!(p.ids, vec![3, 1, 2]);
    assert_eq!(p.diameters, vec![1.5, 1.0, 1.0]);
    assert_eq!(fp.extra, vec![("c_nc".to_string(), vec![4.0, 6.0, 5.0])]);
    let mut g = f.clone();
    g.sort_by_id();
    assert_eq!(g.ids().unwrap(), &[1, 2, 3]);
    assert_eq!(g.float("c_nc").unwrap(), &[6.0, 5.0, 4.0]);
}

#[test]
fn triclinic_scaled_and_unwrapped_agree() {
    // lo = (1, -2, 0.5), l = (4, 5, 6), tilts xy = 1, xz = -0.5, yz = 2
    let (lo, l, t) = ([1.0, -2.0, 0.5], [4.0, 5.0, 6.0], [1.0, -0.5, 2.0]);
    let b = DumpBox {
        style: BoxStyle::Triclinic,
        boundary: vec![],
        lo,
        hi: [lo[0] + l[0], lo[1] + l[1], lo[2] + l[2]],
        tilt: t,
        general: None,
    };
    let (lb, hb) = b.bounding();
    let s = [0.25, 0.5, 0.75];
    let x = b.scaled_to_cartesian(s);
    let im = [1i64, -2, 3];
    let sh = b.image_shift(im);
    let xu = [x[0] + sh[0], x[1] + sh[1], x[2] + sh[2]];
    let text = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS xy xz yz pp pp pp\n{} {} {}\n{} {} {}\n{} {} {}\nITEM: ATOMS id xs ys zs x y z xu yu zu ix iy iz xsu ysu zsu\n1 {} {} {} {} {} {} {} {} {} {} {} {} {} {} {}\n",
        lb[0], hb[0], t[0], lb[1], hb[1], t[1], lb[2], hb[2], t[2],
        s[0], s[1], s[2], x[0], x[1], x[2], xu[0], xu[1], xu[2], im[0], im[1], im[2],
        s[0] + 1.0, s[1] - 2.0, s[2] + 3.0
    );
    let f = &frames(&text).unwrap()[0];
    assert_eq!(f.bbox.lo, lo);
    for a in 0..3 {
        assert!((f.bbox.hi[a] - b.hi[a]).abs() < 1e-12);
    }
    let c = f.coordinates().unwrap();
    assert_eq!(c.source, CoordinateSource::Real);
    assert_eq!(c.images.as_ref().unwrap()[0], [1, -2, 3]);
    // drop columns one set at a time: each must give the same unwrapped point
    for keep in [
        "id xs ys zs ix iy iz",
        "id xu yu zu",
        "id xsu ysu zsu",
        "id x y z xu yu zu",
    ] {
        let mut g = f.clone();
        let names: Vec<&str> = keep.split(' ').collect();
        g.columns.retain(|c| names.contains(&c.name.as_str()));
        let c = g.coordinates().unwrap();
        let r = c.positions[0];
        let u = match &c.images {
            Some(im) => {
                let sh = g
                    .bbox
                    .image_shift([im[0][0] as i64, im[0][1] as i64, im[0][2] as i64]);
                [r[0] + sh[0], r[1] + sh[1], r[2] + sh[2]]
            }
            None => r,
        };
        for a in 0..3 {
            assert!((u[a] - xu[a]).abs() < 1e-12, "{keep}: {u:?} vs {xu:?}");
        }
    }
}

#[test]
fn general_triclinic_rotates_points_and_vectors() {
    let (a, b, c) = ([2.0, 0.4, 0.2], [0.6, 2.3, 0.4], [0.2, 0.5, 1.9]);
    let o = [1.0, -1.0, 0.5];
    // a point at s = (0.5, 0.25, 0.5) in the general frame, velocity along a
    let r: Vec<f64> = (0..3)
        .map(|k| o[k] + 0.5 * a[k] + 0.25 * b[k] + 0.5 * c[k])
        .collect();
    let text = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS abc origin pp pp pp\n{} {} {} {}\n{} {} {} {}\n{} {} {} {}\nITEM: ATOMS id x y z vx vy vz xs ys zs\n1 {} {} {} {} {} {} 0.5 0.25 0.5\n",
        a[0], a[1], a[2], o[0], b[0], b[1], b[2], o[1], c[0], c[1], c[2], o[2],
        r[0], r[1], r[2], a[0], a[1], a[2]
    );
    let f = &frames(&text).unwrap()[0];
    assert_eq!(f.bbox.style, BoxStyle::General);
    let x = [
        f.float("x").unwrap()[0],
        f.float("y").unwrap()[0],
        f.float("z").unwrap()[0],
    ];
    let fromscaled = f.bbox.scaled_to_cartesian([0.5, 0.25, 0.5]);
    for k in 0..3 {
        assert!((x[k] - fromscaled[k]).abs() < 1e-12, "{x:?} {fromscaled:?}");
    }
    let la = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    assert!((f.float("vx").unwrap()[0] - la.sqrt()).abs() < 1e-12);
    assert!(f.float("vy").unwrap()[0].abs() < 1e-12);
    assert!(f.float("vz").unwrap()[0].abs() < 1e-12);
}

#[test]
fn two_d_is_detected_from_z() {
    let text = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS xy xz yz pp pp pp\n0 11 1\n0 10 0\n-0.5 0.5 0\nITEM: ATOMS id type xs ys zs radius\n1 1 0.1 0.2 0.5 0.5\n2 1 0.3 0.4 0.5 0.7\n";
    let f = &frames(text).unwrap()[0];
    assert_eq!(f.detect_dimension(), 2);
    let fp = f.to_packing(None).unwrap();
    let AnyPacking::Two(p) = fp.packing else {
        panic!("2d expected")
    };
    assert_eq!(p.diameters, vec![1.0, 1.4]);
    assert_eq!(p.cell.tilts(), vec![1.0]);
    assert!((p.positions[0][0] - (0.1 * 10.0 + 0.2 * 1.0)).abs() < 1e-12);
    // forced 3d reads the same frame as a slab
    assert_eq!(f.to_packing(Some(3)).unwrap().packing.dim(), 3);
}

#[test]
fn series_of_frames_units_time_and_changing_counts() {
    let text = "ITEM: UNITS\nlj\nITEM: TIME\n0.5\nITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS\n0 1\n0 1\n0 1\nITEM: ATOMS id x y z\n1 0.5 0.5 0.5\n\
ITEM: TIME\n1\nITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n0\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\nITEM: ATOMS id x y z\n\
ITEM: TIMESTEP\n20\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff pp sm\n0 1\n0 1\n0 1\nITEM: ATOMS id element x y z   \n1 Ni 0.5 0.5 0.5  \n9223372036854775807 C 0.1 0.2 0.3\n";
    let f = frames(text).unwrap();
    assert_eq!(f.len(), 3);
    assert_eq!(f[0].units.as_deref(), Some("lj"));
    assert_eq!(f[1].units.as_deref(), Some("lj"));
    assert_eq!(f[0].time, Some(0.5));
    assert_eq!(f[1].len(), 0);
    assert_eq!(f[2].ids().unwrap()[1], i64::MAX);
    assert_eq!(
        f[2].column("element"),
        Some(&ColumnData::Str(vec!["Ni".into(), "C".into()]))
    );
    assert!(f[0].bbox.boundary.is_empty());
    assert_eq!(f[2].bbox.boundary, vec!["ff", "pp", "sm"]);
    let mut r = DumpReader::from_bytes("t", text.as_bytes().to_vec()).unwrap();
    assert_eq!(r.skip_frame().unwrap().unwrap().timestep, 0);
    assert_eq!(r.next_frame().unwrap().unwrap().timestep, 10);
    assert_eq!(r.count().unwrap(), 1);
}

#[test]
fn every_malformation_names_file_line_and_expectation() {
    let cases: Vec<(String, &str)> = vec![
        (ORTHO.lines().take(11).collect::<Vec<_>>().join("\n"), "t.dump:12: the file ends after 2 of 3 atom lines"),
        (ORTHO.replace("1 2 4 5 6 1 6", "1 2 4 5 6 1"), "t.dump:11: atom line has 6 values, expected 7"),
        (ORTHO.replace("1 2 4 5 6 1 6", "1 2 4 5 6 1 6 7"), "t.dump:11: atom line has 8 values"),
        (ORTHO.replace("1 2 4 5 6 1 6", "1 2 4 abc 6 1 6"), "t.dump:11: column y: expected a number, found \"abc\""),
        (ORTHO.replace("1 2 4 5 6 1 6", "1 2 4 5 nan 1 6"), "t.dump:11: column z: nan is not a finite number"),
        (ORTHO.replace("1 2 4 5 6 1 6", "1 2 4 5 -inf 1 6"), "t.dump:11: column z: -inf is not a finite"),
        (ORTHO.replace("1 2 4 5 6 1 6", "3 2 4 5 6 1 6"), "t.dump:11: atom id 3 appears twice in the frame at timestep 100 (also at line 10)"),
        (ORTHO.replace("ITEM: TIMESTEP\n100\n", ""), "t.dump:7: missing section ITEM: TIMESTEP before ITEM: ATOMS"),
        (ORTHO.replace("ITEM: BOX BOUNDS pp pp pp\n0 10\n0 10\n0 10\n", ""), "t.dump:5: missing section ITEM: BOX BOUNDS"),
        (ORTHO.replace("BOX BOUNDS pp pp pp\n0 10\n0 10\n0 10\n", "BOX BOUNDS xy xz yz pp pp pp\n0 10 11\n0 10 0\n0 10 0\n"), "tilt larger than the box allows"),
        (ORTHO.replace("0 10\n0 10\n0 10", "0 10\n5 1\n0 10"), "yhi = 1 is not above ylo = 5"),
        (ORTHO.replace("\n3\nITEM: BOX", "\nthree\nITEM: BOX"), "t.dump:4: ITEM: NUMBER OF ATOMS: expected a non-negative integer atom count, found \"three\""),
        (ORTHO.replace("ITEM: NUMBER OF ATOMS\n3", "ITEM: NUMBER OF ATOMS\n4"), "t.dump:13: the file ends after 3 of 4 atom lines"),
        (format!("{}{ORTHO}", ORTHO.replace("\n3\nITEM: BOX", "\n4\nITEM: BOX")), "t.dump:13: the frame at timestep 100 has only 3 of its 4 atom lines"),
        (ORTHO.replace("ITEM: ATOMS", "ITEM: ENTRIES"), "unknown section \"ITEM: ENTRIES"),
        ("hello\n".into(), "t.dump:1: expected ITEM: TIMESTEP"),
        (ORTHO.replace("0 10\n0 10\n0 10", "0 10\n0 10 1\n0 10"), "box line has 3 numbers, expected 2"),
        (ORTHO.replace("0 10\n0 10\n0 10", "0 10\n0 1e999\n0 10"), "finite"),
        (ORTHO.replace("id type x y z diameter c_nc", "id type x y z x c_nc"), "column x appears twice"),
        (ORTHO.replace("3 1 1 2 3 1.5 4", "3.5 1 1 2 3 1.5 4"), "t.dump:10: column id: expected an integer, found \"3.5\""),
    ];
    for (text, want) in cases {
        let e = err(&text);
        assert!(e.contains(want), "expected {want:?} in\n{e}");
        assert!(e.starts_with("t.dump:"), "{e}");
    }
    // a frame is whole or absent: the good first frame comes, then the error
    let two = format!(
        "{ORTHO}{}",
        ORTHO.lines().take(11).collect::<Vec<_>>().join("\n")
    );
    let mut r = DumpReader::from_bytes("t.dump", two.into_bytes()).unwrap();
    assert!(r.next_frame().unwrap().is_some());
    assert!(r.next_frame().is_err());
    assert!(r.next_frame().unwrap().is_none());
}

#[test]
fn packings_need_sizes_and_say_so() {
    let text = ORTHO
        .replace(" diameter c_nc", " c_nc")
        .replace(" 1.5 4", " 4")
        .replace(" 1 6\n", " 6\n")
        .replace(" 1 5\n", " 5\n");
    let f = &frames(&text).unwrap()[0];
    let e = f.to_packing(None).err().unwrap().to_string();
    assert!(e.contains("no diameter or radius column"), "{e}");
}

#[test]
fn write_read_round_trip_is_exact() {
    use crate::cell::{Cell, Vector};
    use crate::packing::place_dilute;
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let d: Vec<f64> = (0..40).map(|k| 1.0 + (k % 5) as f64 * 0.37).collect();
    let (mut p, _) = place_dilute::<3, _>(&d, 0.1, &mut rng).unwrap();
    p.cell = Cell::new(
        Vector::<3>::new(-1.5, 0.25, 3.0),
        p.cell.lengths(),
        &[0.7, -0.4, 0.3],
    )
    .unwrap();
    p.velocities = Some(p.positions.iter().map(|r| r * 1e-3).collect());
    p.images = Some((0..40).map(|k| [k % 3 - 1, 0, k % 2]).collect());
    p.densities[3] = 2.5;
    let rattler: Vec<f64> = (0..40).map(|k| (k % 2) as f64).collect();
    let dir = tempfile::tempdir().unwrap();
    for name in ["a.dump", "a.dump.gz"] {
        let path = dir.path().join(name);
        write_dump(&path, &p, 42, &[("rattler", &rattler)]).unwrap();
        let fp = read_packing(&path, None, None).unwrap();
        assert_eq!(fp.timestep, 42);
        let AnyPacking::Three(q) = fp.packing else {
            panic!()
        };
        assert_eq!(q, p, "{name}");
        assert_eq!(fp.extra, vec![("rattler".to_string(), rattler.clone())]);
        assert_eq!(count_frames(&path).unwrap(), 1);
    }
    // multi-frame writer, and 2d
    let (p2, _) = place_dilute::<2, _>(&d, 0.2, &mut rng).unwrap();
    let path = dir.path().join("m.dump");
    let mut w = DumpWriter::create(&path).unwrap();
    for t in 0..3 {
        w.push(&p2, t * 10, &[]).unwrap();
    }
    assert!(!path.exists(), "visible before finish");
    w.finish().unwrap();
    assert_eq!(count_frames(&path).unwrap(), 3);
    let fp = read_packing(&path, Some(1), None).unwrap();
    assert_eq!(fp.timestep, 10);
    let AnyPacking::Two(q) = fp.packing else {
        panic!("2d")
    };
    assert_eq!(q, p2);
    assert!(read_packing(&path, Some(3), None).is_err());
    let _ = Path::new("");
}

#[test]
fn a_cell_the_bounding_box_cannot_hold_is_refused_by_the_writer() {
    // found by fuzzing: xz ~ 1e18 lx leaves nothing of lx in the bounding box
    use crate::cell::{Cell, Vector};
    let cell = Cell::new(
        Vector::<3>::new(1.0, 0.0, 0.0),
        Vector::<3>::new(1.0, 2.0, 3.0),
        &[1.085, 8.66e17, 0.0],
    )
    .unwrap();
    let p = crate::packing::Packing::new(cell, vec![Vector::<3>::new(1.5, 1.0, 1.0)], vec![1.0]);
    let mut buf = Vec::new();
    let e = write_frame(&mut buf, &p, 0, &[]).unwrap_err().to_string();
    assert!(e.contains("bounding box cannot hold"), "{e}");
}

#[test]
fn general_box_without_boundary_flags_is_an_error_not_a_panic() {
    // found by fuzzing: `abc origin` with no flags took the pre-2009 path and read 2 numbers
    let text = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n0\nITEM: BOX BOUNDS abc origin\n0 8\n0 8\n-0.5 0.5\nITEM: ATOMS id x y z\n";
    let e = err(text);
    assert!(
        e.contains("t.dump:5:") && e.contains("boundary flags"),
        "{e}"
    );
    let e = err(&text.replace(" abc origin", " xy xz yz"));
    assert!(e.contains("boundary flags"), "{e}");
}

#[test]
fn series_are_ordered_by_timestep_and_processor_sets_joined() {
    let dir = tempfile::tempdir().unwrap();
    let frame = |step: u64, ids: &[i64]| {
        let mut s = format!("ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS pp pp pp\n0 10\n0 10\n0 10\nITEM: ATOMS id x y z\n", ids.len());
        for id in ids {
            s.push_str(&format!("{id} 1 2 3\n"));
        }
        s
    };
    // `*` in numeric order (5 < 40 < 300, unlike the names), gzip mixed in
    for step in [300u64, 5, 40] {
        let p = dir.path().join(format!("s.{step}.dump"));
        let text = frame(step, &[1, 2]);
        if step == 40 {
            let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
            std::io::Write::write_all(&mut e, text.as_bytes()).unwrap();
            std::fs::write(&p, e.finish().unwrap()).unwrap();
        } else {
            std::fs::write(&p, text).unwrap();
        }
    }
    std::fs::write(dir.path().join("s.notastep.dump"), "junk").unwrap();
    let steps: Vec<u64> = DumpReader::open(&dir.path().join("s.*.dump"))
        .unwrap()
        .map(|f| f.unwrap().timestep)
        .collect();
    assert_eq!(steps, [5, 40, 300]);
    // `%` alone: two processors, two frames each, joined in processor order
    std::fs::write(dir.path().join("p.0"), frame(0, &[1, 3]) + &frame(10, &[3])).unwrap();
    std::fs::write(dir.path().join("p.1"), frame(0, &[2]) + &frame(10, &[1, 2])).unwrap();
    let f: Vec<Frame> = DumpReader::open(&dir.path().join("p.%"))
        .unwrap()
        .collect::<Result<_>>()
        .unwrap();
    assert_eq!(f.len(), 2);
    assert_eq!(f[0].ids().unwrap(), &[1, 3, 2]);
    assert_eq!(f[1].ids().unwrap(), &[3, 1, 2]);
    let (p, line) = f[1].line_of(1);
    assert!(p.ends_with("p.1") && line == 20, "{p:?}:{line}");
    // a part that disagrees is named
    std::fs::write(dir.path().join("p.1"), frame(0, &[2]) + &frame(20, &[1, 2])).unwrap();
    let e = DumpReader::open(&dir.path().join("p.%"))
        .unwrap()
        .collect::<Result<Vec<_>>>()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("p.1:") && e.contains("timestep 20 (expected 10)"),
        "{e}"
    );
    assert_eq!(count_frames(&dir.path().join("s.*.dump")).unwrap(), 3);
    assert!(DumpReader::open(&dir.path().join("none.*")).is_err());
}
