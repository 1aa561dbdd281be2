//! Property tests on random triclinic cells: every way LAMMPS can write a position reads back
//! to the same point, and what we write reads back bit for bit.

use powerjam::cell::{Cell, Vector};
use powerjam::lammps::data;
use powerjam::lammps::dump::{self, DumpBox, DumpReader};
use powerjam::output::fmt_f64;
use powerjam::packing::{AnyPacking, Packing};
use proptest::prelude::*;

fn cell3() -> impl Strategy<Value = Cell<3>> {
    (
        prop::array::uniform3(-50.0f64..50.0),
        prop::array::uniform3(0.5f64..40.0),
        prop::array::uniform3(-1.5f64..1.5),
    )
        .prop_map(|(lo, l, t)| {
            // tilts up to 1.5 lengths: beyond LAMMPS's default half, as `flip no` allows
            Cell::new(
                Vector::<3>::from(lo),
                Vector::<3>::from(l),
                &[t[0] * l[1], t[1] * l[2], t[2] * l[2]],
            )
            .unwrap()
        })
}

fn header(b: &DumpBox, n: usize, cols: &str) -> String {
    let (lb, hb) = b.bounding();
    let mut s = format!(
        "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS xy xz yz pp pp pp\n"
    );
    for a in 0..3 {
        s.push_str(&format!(
            "{} {} {}\n",
            fmt_f64(lb[a]),
            fmt_f64(hb[a]),
            fmt_f64(b.tilt[a])
        ));
    }
    s.push_str(&format!("ITEM: ATOMS {cols}\n"));
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn scaled_unwrapped_and_imaged_positions_agree(
        cell in cell3(),
        pts in prop::collection::vec((prop::array::uniform3(0.0f64..1.0), prop::array::uniform3(-3i32..4)), 1..20),
    ) {
        let b = DumpBox::from_cell(&cell);
        let n = pts.len();
        let mut text = header(&b, n, "id x y z xs ys zs xu yu zu xsu ysu zsu ix iy iz");
        let mut truth = Vec::new();
        for (i, (s, im)) in pts.iter().enumerate() {
            let x = b.scaled_to_cartesian(*s);
            let sh = b.image_shift([im[0] as i64, im[1] as i64, im[2] as i64]);
            let xu = [x[0] + sh[0], x[1] + sh[1], x[2] + sh[2]];
            truth.push(xu);
            let su = [s[0] + im[0] as f64, s[1] + im[1] as f64, s[2] + im[2] as f64];
            let f = |v: &[f64; 3]| v.iter().map(|x| fmt_f64(*x)).collect::<Vec<_>>().join(" ");
            text.push_str(&format!("{} {} {} {} {} {} {} {}\n", i + 1, f(&x), f(s), f(&xu), f(&su), im[0], im[1], im[2]));
        }
        let frame = DumpReader::from_bytes("p.dump", text.into_bytes()).unwrap().next_frame().unwrap().unwrap();
        // the box read back is the cell (bounding box undone)
        let back = frame.bbox.cell::<3>().unwrap();
        let scale = cell.lengths().max() + cell.tilts().iter().fold(0.0f64, |m, t| m.max(t.abs())) + 50.0;
        prop_assert!((back.h() - cell.h()).norm() <= 1e-12 * scale);
        prop_assert!((back.lo() - cell.lo()).norm() <= 1e-12 * scale);
        for keep in [&["id", "x", "y", "z", "ix", "iy", "iz"][..], &["id", "xs", "ys", "zs", "ix", "iy", "iz"], &["id", "xu", "yu", "zu"], &["id", "xsu", "ysu", "zsu"], &["id", "x", "y", "z", "xu", "yu", "zu"]] {
            let mut g = frame.clone();
            g.columns.retain(|c| keep.contains(&c.name.as_str()));
            let c = g.coordinates().unwrap();
            for i in 0..n {
                let r = c.positions[i];
                let sh = c.images.as_ref().map_or([0.0; 3], |im| g.bbox.image_shift([im[i][0] as i64, im[i][1] as i64, im[i][2] as i64]));
                for a in 0..3 {
                    prop_assert!((r[a] + sh[a] - truth[i][a]).abs() <= 1e-12 * scale * 4.0, "{:?} row {}", keep, i);
                }
            }
        }
    }

    #[test]
    fn written_dumps_and_data_files_read_back_bit_for_bit(
        cell in cell3(),
        pts in prop::collection::vec((prop::array::uniform3(-0.5f64..1.5), 0.3f64..3.0, prop::array::uniform3(-2i32..3)), 1..30),
        with_images in any::<bool>(),
        ids_offset in 0u64..(1u64 << 62),
    ) {
        let n = pts.len();
        let positions: Vec<Vector<3>> = pts.iter().map(|(s, _, _)| cell.to_cartesian(&Vector::<3>::from(*s))).collect();
        let mut p = Packing::new(cell.clone(), positions, pts.iter().map(|x| x.1).collect());
        p.ids = (0..n as u64).map(|k| ids_offset + 3 * k + 1).collect();
        if with_images {
            p.images = Some(pts.iter().map(|x| x.2).collect());
        }
        let mut buf = Vec::new();
        dump::write_frame(&mut buf, &p, 3, &[]).unwrap();
        let f = DumpReader::from_bytes("w.dump", buf).unwrap().next_frame().unwrap().unwrap();
        let AnyPacking::Three(q) = f.to_packing(Some(3)).unwrap().packing else { panic!() };
        prop_assert_eq!(&q.ids, &p.ids);
        prop_assert_eq!(&q.positions, &p.positions);
        prop_assert_eq!(&q.diameters, &p.diameters);
        prop_assert_eq!(&q.images, &p.images);
        prop_assert!((q.cell.h() - p.cell.h()).norm() <= 1e-13 * (1.0 + p.cell.h().norm()));
        // data files wrap the positions and keep the trajectory through image flags
        let text = data::format_data(&p, "prop");
        let AnyPacking::Three(d) = data::parse_data(std::path::Path::new("w.data"), &text, Some(3)).unwrap() else { panic!() };
        // files store lo and hi, so a length comes back as (lo + l) − lo: within an ulp
        prop_assert!((d.cell.h() - p.cell.h()).norm() <= 1e-13 * (1.0 + p.cell.h().norm()));
        prop_assert_eq!(d.cell.lo(), p.cell.lo());
        for i in 0..n {
            let u0 = p.cell.unwrap(&p.positions[i], &p.images.as_ref().map_or([0; 3], |v| v[i]));
            let u1 = d.cell.unwrap(&d.positions[i], &d.images.as_ref().unwrap()[i]);
            prop_assert!((u0 - u1).norm() <= 1e-12 * (1.0 + u0.norm()));
        }
        prop_assert_eq!(&d.diameters, &p.diameters);
        prop_assert_eq!(&d.ids, &p.ids);
    }
}
