//! The dump and data readers against files written by the real LAMMPS (Debian's `lmp`, and
//! the PyPI build for general triclinic boxes): every coordinate form must give the positions
//! LAMMPS itself writes unscaled, to 1e-12 relative to the box.

use std::path::{Path, PathBuf};

use powerjam::lammps::data;
use powerjam::lammps::dump::{self, BoxStyle, CoordinateSource, DumpReader, Frame};
use powerjam::lammps::runner::{Lammps, Target};
use powerjam::packing::AnyPacking;

fn lmp(target: Target) -> Lammps {
    Lammps::find(target).unwrap_or_else(|e| {
        panic!("these tests need LAMMPS ({}): {e}", target.name());
    })
}

/// A tilted box with a non-zero origin, 60 atoms of two sizes at high temperature, so that
/// many cross the periodic boundaries and carry image flags; dumps every 50 steps.
const DECK: &str = "
units lj
dimension ${dim}
atom_style sphere
boundary p p p
region box prism ${box}
create_box 2 box
create_atoms 1 random 60 12345 NULL
set group all type/fraction 2 0.5 777
set type 2 diameter 1.4
velocity all create 20.0 4928
pair_style zero 2.0
pair_coeff * *
fix 1 all nve/sphere
${extra}
dump d1 all atom 50 atom.dump
dump_modify d1 image yes format line \"%d %d %.16g %.16g %.16g %d %d %d\"
dump d2 all custom 50 custom.dump id type diameter x y z xs ys zs xu yu zu xsu ysu zsu ix iy iz vx vy vz
dump_modify d2 format float %.16g units yes time yes
dump d3 all custom 50 custom.dump.gz id type diameter x y z ix iy iz
dump d4 all custom 100 series.* id type radius x y z
dump d5 all custom 50 short.dump id type diameter x y z
run 200
write_data out.data
";

fn run_deck(dir: &Path, dim: usize, extra: &str, ranks: usize) {
    let boxs = if dim == 3 {
        "-1.5 4.5 0.5 5.5 2.0 7.0 1.2 -0.8 0.6"
    } else {
        "-1.5 4.5 0.5 5.5 -0.5 0.5 1.2 0 0"
    };
    let deck = DECK
        .replace("${dim}", &dim.to_string())
        .replace("${box}", boxs)
        .replace("${extra}", extra);
    let deck = if dim == 2 {
        deck.replace(
            "fix 1 all nve/sphere",
            "fix 1 all nve/sphere\nfix 2 all enforce2d",
        )
    } else {
        deck
    };
    lmp(Target::Lammps2021).run(&deck, dir, &[], ranks).unwrap();
}

fn all(path: &Path) -> Vec<Frame> {
    DumpReader::open(path)
        .unwrap()
        .collect::<powerjam::error::Result<Vec<_>>>()
        .unwrap()
}

fn close(a: f64, b: f64, scale: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * scale
}

/// Unwrapped positions from a frame's own coordinates, by id.
fn unwrapped(f: &Frame) -> Vec<(i64, [f64; 3])> {
    let c = f.coordinates().unwrap();
    let ids = f.ids().unwrap();
    let mut v: Vec<(i64, [f64; 3])> = (0..f.len())
        .map(|i| {
            let r = c.positions[i];
            let sh = c.images.as_ref().map_or([0.0; 3], |im| {
                let n = im[i];
                f.bbox.image_shift([n[0] as i64, n[1] as i64, n[2] as i64])
            });
            (ids[i], [r[0] + sh[0], r[1] + sh[1], r[2] + sh[2]])
        })
        .collect();
    v.sort_by_key(|e| e.0);
    v
}

#[test]
fn every_coordinate_form_matches_lammps_unscaled_output() {
    let dir = tempfile::tempdir().unwrap();
    run_deck(dir.path(), 3, "", 1);
    let custom = all(&dir.path().join("custom.dump"));
    assert_eq!(custom.len(), 5, "frames at steps 0, 50 … 200");
    assert_eq!(
        custom.iter().map(|f| f.timestep).collect::<Vec<_>>(),
        [0, 50, 100, 150, 200]
    );
    let scale = 8.0; // largest extent of the box
    let mut crossed = 0;
    for f in &custom {
        assert_eq!(f.units.as_deref(), Some("lj"));
        assert!(close(
            f.time.unwrap(),
            f.timestep as f64 * 0.005,
            1.0,
            1e-12
        ));
        assert_eq!(f.bbox.style, BoxStyle::Triclinic);
        // the bounding box is undone to the cell LAMMPS was given, to its printed precision
        for (a, (lo, hi)) in [(-1.5, 4.5), (0.5, 5.5), (2.0, 7.0)].iter().enumerate() {
            assert!(close(f.bbox.lo[a], *lo, 1.0, 1e-15), "{:?}", f.bbox);
            assert!(close(f.bbox.hi[a], *hi, 1.0, 1e-15), "{:?}", f.bbox);
        }
        assert!(close(f.bbox.tilt[0], 1.2, 1.0, 1e-15));
        let truth = unwrapped(f); // x y z + ix iy iz, LAMMPS's own numbers
        let ix = f.int("ix").unwrap();
        crossed += ix.iter().filter(|&&k| k != 0).count();
        let x = f.float("x").unwrap();
        let xs = f.float("xs").unwrap();
        let (ys, zs) = (f.float("ys").unwrap(), f.float("zs").unwrap());
        // scaled → real with tilt and the origin
        for i in 0..f.len() {
            let r = f.bbox.scaled_to_cartesian([xs[i], ys[i], zs[i]]);
            assert!(
                close(r[0], x[i], scale, 1e-12),
                "xs row {i}: {} vs {}",
                r[0],
                x[i]
            );
            let (y, z) = (f.float("y").unwrap()[i], f.float("z").unwrap()[i]);
            assert!(close(r[1], y, scale, 1e-12) && close(r[2], z, scale, 1e-12));
        }
        // each coordinate set alone gives the same unwrapped trajectory
        for keep in [
            &["id", "xs", "ys", "zs", "ix", "iy", "iz"][..],
            &["id", "xu", "yu", "zu"],
            &["id", "xsu", "ysu", "zsu"],
            &["id", "x", "y", "z", "xu", "yu", "zu"],
        ] {
            let mut g = f.clone();
            g.columns.retain(|c| keep.contains(&c.name.as_str()));
            let got = unwrapped(&g);
            for (a, b) in got.iter().zip(&truth) {
                assert_eq!(a.0, b.0);
                for k in 0..3 {
                    assert!(
                        close(a.1[k], b.1[k], scale, 1e-12),
                        "{keep:?} id {}: {:?} vs {:?}",
                        a.0,
                        a.1,
                        b.1
                    );
                }
            }
        }
    }
    assert!(
        crossed > 5,
        "the run should carry atoms across the boundaries"
    );

    // dump atom: scaled coordinates and image flags, no diameters
    let atom = all(&dir.path().join("atom.dump"));
    assert_eq!(atom.len(), 5);
    for (fa, fc) in atom.iter().zip(&custom) {
        assert_eq!(
            fa.names(),
            ["id", "type", "xs", "ys", "zs", "ix", "iy", "iz"]
        );
        assert_eq!(fa.coordinates().unwrap().source, CoordinateSource::Scaled);
        for (a, b) in unwrapped(fa).iter().zip(&unwrapped(fc)) {
            for k in 0..3 {
                assert!(close(a.1[k], b.1[k], scale, 1e-12));
            }
        }
        assert!(fa.to_packing(None).is_err(), "dump atom has no sizes");
    }

    // LAMMPS's default %g (6 digits) agrees to its precision
    let short = all(&dir.path().join("short.dump"));
    for (fs, fc) in short.iter().zip(&custom) {
        let (a, b) = (fs.float("x").unwrap(), fc.float("x").unwrap());
        for i in 0..a.len() {
            assert!(
                (a[i] - b[i]).abs() <= 5e-6 * b[i].abs().max(1e-3),
                "{} {}",
                a[i],
                b[i]
            );
        }
    }

    // gzip written by LAMMPS itself
    let gz = all(&dir.path().join("custom.dump.gz"));
    assert_eq!(gz.len(), 5);
    for (g, c) in gz.iter().zip(&custom) {
        assert_eq!(g.ids(), c.ids());
        assert_eq!(g.int("iz"), c.int("iz"));
        let fp = g.to_packing(None).unwrap();
        let AnyPacking::Three(p) = fp.packing else {
            panic!("3d")
        };
        assert_eq!(p.images.as_ref().unwrap().len(), 60);
    }
    assert_eq!(
        dump::count_frames(&dir.path().join("custom.dump.gz")).unwrap(),
        5
    );

    // the series.* set, ordered by timestep (100 sorts after 0, before 200)
    let series_path = dir.path().join("series.*");
    let series = all(&series_path);
    assert_eq!(
        series.iter().map(|f| f.timestep).collect::<Vec<_>>(),
        [0, 100, 200]
    );
    let last = dump::read_packing(&series_path, None, None).unwrap();
    assert_eq!(last.timestep, 200);
    let AnyPacking::Three(p) = last.packing else {
        panic!()
    };
    assert!(
        p.diameters.iter().all(|&d| d == 1.0 || d == 1.4),
        "radius → diameter"
    );

    // the data file LAMMPS wrote at step 200 is the last frame, unwrapped
    let AnyPacking::Three(d) = data::read_data(&dir.path().join("out.data"), None).unwrap() else {
        panic!("3d")
    };
    let mut dl = d.clone();
    dl.sort_by_id();
    let truth = unwrapped(&custom[4]);
    for (i, (id, u)) in truth.iter().enumerate() {
        assert_eq!(dl.ids[i], *id as u64);
        let r = dl
            .cell
            .unwrap(&dl.positions[i], &dl.images.as_ref().unwrap()[i]);
        for k in 0..3 {
            assert!(close(r[k], u[k], scale, 1e-12), "data id {id}");
        }
    }
    assert!(dl.velocities.is_some());
}

#[test]
fn our_files_read_back_exactly_and_lammps_reads_them() {
    let dir = tempfile::tempdir().unwrap();
    run_deck(dir.path(), 3, "", 1);
    let fp = dump::read_packing(&dir.path().join("custom.dump"), None, None).unwrap();
    let AnyPacking::Three(p) = fp.packing else {
        panic!()
    };
    let extra: Vec<(&str, &[f64])> = fp
        .extra
        .iter()
        .map(|(n, v)| (n.as_str(), v.as_slice()))
        .collect();
    let names: Vec<&str> = extra.iter().map(|e| e.0).collect();
    assert_eq!(names, Vec::<&str>::new(), "every custom column is modelled");
    // dump → dump and data → data are bit for bit
    let out = dir.path().join("ours.dump");
    dump::write_dump(&out, &p, fp.timestep, &[]).unwrap();
    let AnyPacking::Three(q) = dump::read_packing(&out, None, None).unwrap().packing else {
        panic!()
    };
    assert_eq!(q, p);
    let outd = dir.path().join("ours.data");
    data::write_data(&outd, &p, "round trip").unwrap();
    let AnyPacking::Three(r) = data::read_data(&outd, None).unwrap() else {
        panic!()
    };
    assert_eq!(r.cell, p.cell);
    assert_eq!(r.ids, p.ids);
    assert_eq!(r.velocities, p.velocities);
    // LAMMPS reads our data file and writes the same atoms back
    let deck = "units lj\natom_style sphere\nboundary p p p\nread_data ours.data\n\
                write_dump all custom back.dump id type diameter x y z ix iy iz vx vy vz modify format float %.16g\n";
    lmp(Target::Lammps2021)
        .run(deck, dir.path(), &[], 1)
        .unwrap();
    let back = all(&dir.path().join("back.dump"));
    let AnyPacking::Three(b) = back[0].to_packing(None).unwrap().packing else {
        panic!()
    };
    let mut b = b;
    b.sort_by_id();
    let mut pp = p.clone();
    pp.sort_by_id();
    assert_eq!(b.cell, pp.cell);
    for i in 0..pp.len() {
        let u1 = b
            .cell
            .unwrap(&b.positions[i], &b.images.as_ref().unwrap()[i]);
        let u0 = pp
            .cell
            .unwrap(&pp.positions[i], &pp.images.as_ref().unwrap()[i]);
        assert!((u1 - u0).norm() < 1e-12 * 8.0, "id {}", pp.ids[i]);
        assert_eq!(b.diameters[i], pp.diameters[i]);
    }
}

#[test]
fn two_d_runs_give_two_d_packings() {
    let dir = tempfile::tempdir().unwrap();
    run_deck(dir.path(), 2, "", 1);
    for name in ["custom.dump", "custom.dump.gz", "atom.dump"] {
        let f = all(&dir.path().join(name));
        assert_eq!(f.len(), 5);
        assert_eq!(f[4].detect_dimension(), 2, "{name}");
    }
    let fp = dump::read_packing(&dir.path().join("custom.dump"), None, None).unwrap();
    let AnyPacking::Two(p) = fp.packing else {
        panic!("2d not recognised")
    };
    assert_eq!(p.cell.tilts(), vec![1.2]);
    assert_eq!(p.len(), 60);
    let AnyPacking::Two(d) = data::read_data(&dir.path().join("out.data"), None).unwrap() else {
        panic!("2d data file not recognised")
    };
    assert_eq!(d.cell, p.cell);
}

#[test]
fn per_processor_files_join_into_one_frame() {
    let dir = tempfile::tempdir().unwrap();
    run_deck(
        dir.path(),
        3,
        "dump d6 all custom 100 proc.*.% id type diameter x y z ix iy iz\n\
         dump d7 all custom 100 gathered.dump id type diameter x y z ix iy iz\n\
         dump_modify d6 format float %.16g\ndump_modify d7 format float %.16g",
        2,
    );
    let parts: Vec<PathBuf> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("proc.")
        })
        .collect();
    assert_eq!(parts.len(), 6, "3 snapshots × 2 processors: {parts:?}");
    let joined = all(&dir.path().join("proc.*.%"));
    let gathered = all(&dir.path().join("gathered.dump"));
    assert_eq!(joined.len(), 3);
    for (mut j, mut g) in joined.into_iter().zip(gathered) {
        assert_eq!(j.timestep, g.timestep);
        assert_eq!(j.spans.len(), 2, "one span per processor file");
        assert!(j.spans.iter().all(|s| s.rows > 0), "both ranks own atoms");
        j.sort_by_id();
        g.sort_by_id();
        assert_eq!(j.columns, g.columns);
        assert_eq!(j.bbox, g.bbox);
    }
    assert_eq!(dump::count_frames(&dir.path().join("proc.*.%")).unwrap(), 3);
}

#[test]
fn general_triclinic_matches_the_restricted_dump_of_the_same_run() {
    let lmp = lmp(Target::Lammps2024);
    let dir = tempfile::tempdir().unwrap();
    let deck = "
units lj
atom_style sphere
lattice custom 1.0 a1 1.0 0.2 0.1 a2 0.3 1.1 0.2 a3 0.1 0.25 0.9 basis 0.0 0.0 0.0 triclinic/general
create_box 1 NULL -1 2 -1 2 -1 2
create_atoms 1 box
velocity all create 30.0 1
pair_style zero 1.0
pair_coeff * *
fix 1 all nve/sphere
dump 1 all custom 40 gen.dump id type diameter x y z xu yu zu ix iy iz vx vy vz fx fy fz
dump_modify 1 triclinic/general yes format float %.16g
dump 2 all custom 40 res.dump id type diameter x y z xu yu zu ix iy iz vx vy vz fx fy fz
dump_modify 2 format float %.16g
run 80
write_data gen.data triclinic/general
write_data res.data
";
    lmp.run(deck, dir.path(), &[], 1).unwrap();
    let gen = all(&dir.path().join("gen.dump"));
    let res = all(&dir.path().join("res.dump"));
    assert_eq!(gen.len(), 3);
    for (g, r) in gen.iter().zip(&res) {
        assert_eq!(g.bbox.style, BoxStyle::General);
        let o = g.bbox.general.as_ref().unwrap().origin;
        assert!(
            o.iter().any(|&v| v != 0.0),
            "origin {o:?} should be off zero"
        );
        for a in 0..3 {
            assert!(close(g.bbox.lo[a], r.bbox.lo[a], 4.0, 1e-12));
            assert!(close(g.bbox.hi[a], r.bbox.hi[a], 4.0, 1e-12));
            assert!(close(g.bbox.tilt[a], r.bbox.tilt[a], 4.0, 1e-12));
        }
        for name in ["x", "y", "z", "xu", "yu", "zu", "vx", "vy", "vz"] {
            let (a, b) = (g.float(name).unwrap(), r.float(name).unwrap());
            let scale = b.iter().fold(4.0f64, |m, v| m.max(v.abs()));
            for i in 0..a.len() {
                assert!(
                    close(a[i], b[i], scale, 1e-12),
                    "{name} row {i}: {} vs {}",
                    a[i],
                    b[i]
                );
            }
        }
        assert_eq!(g.int("ix"), r.int("ix"));
        let (AnyPacking::Three(pg), AnyPacking::Three(pr)) = (
            g.to_packing(None).unwrap().packing,
            r.to_packing(None).unwrap().packing,
        ) else {
            panic!("3d")
        };
        assert_eq!(pg.images, pr.images);
        for i in 0..pg.len() {
            assert!((pg.positions[i] - pr.positions[i]).norm() < 1e-12 * 4.0);
        }
        // fx fy fz are extra columns, rotated like every vector
        let fx = g.to_packing(None).unwrap().extra;
        assert_eq!(
            fx.iter().map(|e| e.0.as_str()).collect::<Vec<_>>(),
            ["fx", "fy", "fz"]
        );
    }
    // data files: the general-triclinic one is rotated onto the restricted one
    let AnyPacking::Three(dg) = data::read_data(&dir.path().join("gen.data"), None).unwrap() else {
        panic!()
    };
    let AnyPacking::Three(dr) = data::read_data(&dir.path().join("res.data"), None).unwrap() else {
        panic!()
    };
    assert!((dg.cell.h() - dr.cell.h()).norm() < 1e-12 * 4.0);
    assert!((dg.cell.lo() - dr.cell.lo()).norm() < 1e-12 * 4.0);
    assert_eq!(dg.images, dr.images);
    for i in 0..dg.len() {
        assert!((dg.positions[i] - dr.positions[i]).norm() < 1e-12 * 4.0);
        let (vg, vr) = (
            &dg.velocities.as_ref().unwrap()[i],
            &dr.velocities.as_ref().unwrap()[i],
        );
        assert!((vg - vr).norm() < 1e-12 * (1.0 + vr.norm()));
    }
}
