//! Our data files and decks run in real LAMMPS (both builds) to the halt.
//!
//! These tests need LAMMPS: the Debian package (`lmp`, 29 Sep 2021) and the PyPI `lammps` wheel
//! in the project's `.venv` (`scripts/test` installs both). They fail, loudly, when it is missing.

use std::path::Path;

use powerjam::lammps::data::{read_data_dim, write_data};
use powerjam::lammps::deck::{DeckSpec, NeighborStyle};
use powerjam::lammps::runner::{Lammps, RunOutput, Target};
use powerjam::packing::{place_dilute, Packing};
use powerjam::protocol::{HaltKe, JamParams};
use powerjam::psd::PowerLaw;
use rand::SeedableRng;

fn lammps(target: Target) -> Lammps {
    Lammps::find(target).unwrap_or_else(|e| panic!("LAMMPS is required for this test: {e}"))
}

fn packing<const D: usize>(
    beta: f64,
    lambda: f64,
    n: usize,
    n_big: usize,
    phi0: f64,
    seed: u64,
) -> Packing<D> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let law = PowerLaw::new(beta, lambda).unwrap();
    let d = law.sample_guaranteed(n, n_big, &mut rng).unwrap();
    place_dilute::<D, _>(&d, phi0, &mut rng).unwrap().0
}

/// Values printed by the decks' `print "FINAL: ..."` lines as (name, value) pairs.
fn final_values(out: &RunOutput) -> Vec<(String, f64)> {
    let mut v = Vec::new();
    for line in out.lines_starting("FINAL:") {
        let t: Vec<&str> = line.split_whitespace().skip(1).collect();
        let mut k = 0;
        while k + 1 < t.len() {
            if let Ok(x) = t[k + 1].parse::<f64>() {
                v.push((t[k].to_string(), x));
                k += 2;
            } else {
                k += 1;
            }
        }
    }
    v
}

fn get(v: &[(String, f64)], name: &str) -> f64 {
    v.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no FINAL value {name} in {v:?}"))
        .1
}

/// Runs a deck to the halt and checks the final state meets every halt criterion.
fn jam_to_halt<const D: usize>(
    target: Target,
    p: &Packing<D>,
    params: JamParams,
    dir: &Path,
) -> Vec<(String, f64)> {
    let lmp = lammps(target);
    write_data(&dir.join("in.data"), p, "powerjam test").unwrap();
    let spec = DeckSpec::for_packing(target, params.clone(), NeighborStyle::Multi, p);
    let out = lmp.run(&spec.render().unwrap(), dir, &[], 1).unwrap();
    assert!(
        out.log.contains("Fix halt condition for fix-id stop met"),
        "did not halt:\n{}",
        out.log
    );
    let v = final_values(&out);
    let step = get(&v, "step");
    assert!(step < params.max_steps as f64, "ran to the step limit");
    let ke = match params.halt_ke {
        HaltKe::All => "KE/N",
        HaltKe::Backbone => "backbone-KE/N",
    };
    assert!(
        get(&v, ke) < params.tol_ke,
        "{ke} {} ≥ {}",
        get(&v, ke),
        params.tol_ke
    );
    assert_eq!(get(&v, "okp"), 1.0);
    let pa = params.pressure;
    let diag: &[&str] = if D == 2 {
        &["Pxx", "Pyy"]
    } else {
        &["Pxx", "Pyy", "Pzz"]
    };
    let off: &[&str] = if D == 2 {
        &["Pxy"]
    } else {
        &["Pxy", "Pxz", "Pyz"]
    };
    for n in diag {
        assert!(
            (get(&v, n) / pa - 1.0).abs() < params.tol_p,
            "{n} = {}",
            get(&v, n)
        );
    }
    for n in off {
        assert!(
            (get(&v, n) / pa).abs() < params.tol_p,
            "{n} = {}",
            get(&v, n)
        );
    }
    // the final data file reads back as the same particles in a jammed, tilted cell
    let q: Packing<D> = read_data_dim(&dir.join("jam.data")).unwrap();
    assert_eq!(q.len(), p.len());
    let phi = get(&v, "phi");
    assert!(
        (q.rho() - phi).abs() < 1e-8,
        "φ {} vs LAMMPS {phi}",
        q.rho()
    );
    assert!(dir.join("jam.dump").is_file());
    v
}

/// What LAMMPS must report for a written data file: N, the cell line, (id, diameter, mass) of
/// a few atoms, the lengths and the tilts.
type Expected = (usize, String, Vec<(u64, f64, f64)>, Vec<f64>, Vec<f64>);

#[test]
fn debian_lammps_reads_our_files_with_the_same_n_box_and_masses() {
    let lmp = lammps(Target::Lammps2021);
    for dim in [2usize, 3] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("in.data");
        // a tilted cell with a non-zero origin, and velocities
        let (n, cell_line, masses_expected, lengths, tilts): Expected = if dim == 3 {
            let mut p = packing::<3>(3.3, 6.0, 120, 5, 0.1, 7);
            let l = p.cell.lengths();
            p.cell = powerjam::Cell::new(
                powerjam::Vector::<3>::new(-3.5, 1.25, 0.5),
                l,
                &[0.2 * l[0], -0.1 * l[0], 0.3 * l[1]],
            )
            .unwrap();
            p.velocities = Some(p.positions.iter().map(|r| r * 1e-3).collect());
            write_data(&path, &p, "t").unwrap();
            (
                p.len(),
                "3d".into(),
                (0..p.len())
                    .map(|i| (p.ids[i], p.mass(i), p.diameters[i]))
                    .collect(),
                l.as_slice().to_vec(),
                p.cell.tilts(),
            )
        } else {
            let mut p = packing::<2>(2.5, 8.0, 150, 5, 0.2, 8);
            let l = p.cell.lengths();
            p.cell = powerjam::Cell::new(powerjam::Vector::<2>::new(2.0, -1.0), l, &[-0.25 * l[0]])
                .unwrap();
            write_data(&path, &p, "t").unwrap();
            (
                p.len(),
                "2d".into(),
                (0..p.len())
                    .map(|i| (p.ids[i], p.mass(i), p.diameters[i]))
                    .collect(),
                l.as_slice().to_vec(),
                p.cell.tilts(),
            )
        };
        let deck = format!(
            "units lj\natom_style sphere\ndimension {dim}\nboundary p p p\nread_data in.data\n\
             print \"BOX: $(atoms) $(lx:%.17g) $(ly:%.17g) $(lz:%.17g) $(xy:%.17g) $(xz:%.17g) $(yz:%.17g)\"\n\
             write_dump all custom masses.dump id mass diameter modify format float %.17g\n"
        );
        let out = lmp.run(&deck, dir.path(), &[], 1).unwrap();
        let line = out.lines_starting("BOX:")[0].to_string();
        let v: Vec<f64> = line
            .split_whitespace()
            .skip(1)
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(v[0] as usize, n, "{cell_line}: atom count");
        for a in 0..dim {
            assert!(
                (v[1 + a] / lengths[a] - 1.0).abs() < 1e-15,
                "{cell_line}: length {a}"
            );
        }
        let lmp_tilts: Vec<f64> = if dim == 3 {
            v[4..7].to_vec()
        } else {
            vec![v[4]]
        };
        for (a, b) in lmp_tilts.iter().zip(&tilts) {
            assert!(
                (a - b).abs() <= 1e-15 * b.abs().max(1.0),
                "{cell_line}: tilt {a} vs {b}"
            );
        }
        if dim == 2 {
            assert_eq!(v[3], 1.0, "2d z extent must be ±0.5");
        }
        let dump = std::fs::read_to_string(dir.path().join("masses.dump")).unwrap();
        let rows: Vec<Vec<f64>> = dump
            .lines()
            .skip(9)
            .map(|l| l.split_whitespace().map(|s| s.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), n);
        for r in rows {
            let (_, m, d) = masses_expected
                .iter()
                .find(|(id, _, _)| *id == r[0] as u64)
                .unwrap();
            // LAMMPS: mass = density · (4/3)π r³ in 2d as well (π D³/6 for density 1)
            assert!(
                (r[1] / m - 1.0).abs() < 1e-14,
                "{cell_line}: mass {} vs {m}",
                r[1]
            );
            assert!((r[2] / d - 1.0).abs() < 1e-15);
            assert!((m - std::f64::consts::PI * d.powi(3) / 6.0).abs() < 1e-13 * m);
        }
    }
}

#[test]
fn deck_2021_jams_300_spheres_to_the_halt() {
    let dir = tempfile::tempdir().unwrap();
    let p = packing::<3>(3.0, 3.0, 300, 10, 0.3, 1);
    let v = jam_to_halt(
        Target::Lammps2021,
        &p,
        JamParams::paper(3, 1e-4),
        dir.path(),
    );
    let phi = get(&v, "phi");
    // jammed frictionless polydisperse spheres near p = 0: φ ≈ 0.64–0.68 (random close packing
    // of monodisperse spheres is 0.64; a narrow size spread packs slightly denser)
    assert!((0.63..0.70).contains(&phi), "φ = {phi}");
}

#[test]
fn deck_2021_jams_300_disks_to_the_halt() {
    let dir = tempfile::tempdir().unwrap();
    let p = packing::<2>(2.5, 5.0, 300, 50, 0.4, 2);
    let v = jam_to_halt(
        Target::Lammps2021,
        &p,
        JamParams::paper(2, 1e-4),
        dir.path(),
    );
    let phi = get(&v, "phi");
    assert!((0.82..0.90).contains(&phi), "φ = {phi}");
}

#[test]
fn deck_2024_jams_to_the_halt_and_reports_rattlers() {
    let dir = tempfile::tempdir().unwrap();
    let p = packing::<3>(3.0, 3.0, 300, 10, 0.3, 3);
    let v = jam_to_halt(
        Target::Lammps2024,
        &p,
        JamParams::paper(3, 1e-4),
        dir.path(),
    );
    assert!((0.63..0.70).contains(&get(&v, "phi")));
    let dump = std::fs::read_to_string(dir.path().join("jam.dump")).unwrap();
    assert!(dump.contains("ITEM: ATOMS id type diameter x y z vx vy vz c_ratt c_nc"));
}

#[test]
fn deck_2024_halts_on_the_backbone_kinetic_energy_in_2d() {
    let dir = tempfile::tempdir().unwrap();
    let p = packing::<2>(2.5, 5.0, 300, 50, 0.4, 5);
    let mut params = JamParams::paper(2, 1e-4);
    params.halt_ke = HaltKe::Backbone;
    let v = jam_to_halt(Target::Lammps2024, &p, params, dir.path());
    // the rattlers hold kinetic energy the backbone test ignores
    assert!(get(&v, "KE/N") >= get(&v, "backbone-KE/N"));
    assert!((0.82..0.90).contains(&get(&v, "phi")));
}

#[test]
fn deck_runs_unchanged_under_mpirun_with_two_ranks() {
    let lmp = lammps(Target::Lammps2021);
    let dir = tempfile::tempdir().unwrap();
    let p = packing::<3>(3.0, 3.0, 300, 10, 0.3, 4);
    write_data(&dir.path().join("in.data"), &p, "t").unwrap();
    let mut params = JamParams::paper(3, 1e-4);
    params.max_steps = 3000;
    params.thermo_every = 1000;
    let spec = DeckSpec {
        target: Target::Lammps2021,
        params,
        neighbor: NeighborStyle::Multi,
        d_min: 1.0,
        d_max: 3.0,
        data: "in.data".into(),
        out: "jam".into(),
        masses: None,
    };
    let out = lmp
        .run(&spec.render().unwrap(), dir.path(), &[], 2)
        .unwrap();
    assert!(
        out.log.contains("on 2 procs"),
        "not run on 2 ranks:\n{}",
        out.log
    );
    let thermo = out.thermo.first().expect("thermo block");
    assert_eq!(thermo.last("Step"), Some(3000.0));
    // the box shrank under the applied pressure
    let q: Packing<3> = read_data_dim(&dir.path().join("jam.data")).unwrap();
    assert!(q.cell.volume() < p.cell.volume());
    // and the same deck on one rank gives the same run: the domain decomposition changes only
    // the order of sums (here the particles start at rest and apart, so the compression is the
    // barostat's alone and the two runs agree to round-off)
    let one_dir = tempfile::tempdir().unwrap();
    write_data(&one_dir.path().join("in.data"), &p, "t").unwrap();
    let one = lmp
        .run(&spec.render().unwrap(), one_dir.path(), &[], 1)
        .unwrap();
    assert!(one.log.contains("on 1 procs"), "{}", one.log);
    let thermo1 = one.thermo.first().expect("thermo block");
    assert_eq!(thermo1.columns, thermo.columns);
    assert_eq!(thermo1.rows.len(), thermo.rows.len());
    for (r1, r2) in thermo1.rows.iter().zip(&thermo.rows) {
        for ((name, a), b) in thermo.columns.iter().zip(r1).zip(r2) {
            assert!(
                (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-15,
                "{name}: one rank {a}, two ranks {b}"
            );
        }
    }
    let q1: Packing<3> = read_data_dim(&one_dir.path().join("jam.data")).unwrap();
    assert!((q1.cell.volume() / q.cell.volume() - 1.0).abs() < 1e-9);
    for a in 0..3 {
        assert!((q1.cell.lengths()[a] - q.cell.lengths()[a]).abs() < 1e-9 * q.cell.lengths()[a]);
    }
}

/// `deck --masses`: the masses LAMMPS itself holds after the deck's `set` lines (its `mass`
/// dump column), whatever densities the data file carried, are the formula of the choice:
/// paper `π D³/6`, surface `π D^(d−1)/6`, equal `π/6` — in both builds and both dimensions.
#[test]
fn deck_masses_are_the_formula_in_both_builds() {
    use powerjam::packing::Masses;
    let pi6 = std::f64::consts::PI / 6.0;
    for target in [Target::Lammps2021, Target::Lammps2024] {
        let lmp = lammps(target);
        for dim in [2usize, 3] {
            for (masses, law) in [
                (Masses::Surface, dim as i32 - 1),
                (Masses::Equal, 0),
                (Masses::Paper, 3),
            ] {
                let dir = tempfile::tempdir().unwrap();
                // the file's densities are none of the choices: the deck must replace them
                let (spec, n) = if dim == 2 {
                    let mut p = packing::<2>(2.5, 5.0, 60, 5, 0.3, 11);
                    p.densities.iter_mut().for_each(|r| *r = 2.5);
                    write_data(&dir.path().join("in.data"), &p, "t").unwrap();
                    let s = DeckSpec::for_packing(
                        target,
                        JamParams::paper(2, 1e-4),
                        NeighborStyle::Multi,
                        &p,
                    );
                    (s, p.len())
                } else {
                    let mut p = packing::<3>(3.3, 5.0, 60, 3, 0.2, 12);
                    p.densities.iter_mut().for_each(|r| *r = 2.5);
                    write_data(&dir.path().join("in.data"), &p, "t").unwrap();
                    let s = DeckSpec::for_packing(
                        target,
                        JamParams::paper(3, 1e-4),
                        NeighborStyle::Multi,
                        &p,
                    );
                    (s, p.len())
                };
                let mut spec = spec;
                spec.masses = Some(masses);
                spec.params.max_steps = 10;
                let deck = spec.render().unwrap()
                    + "write_dump all custom masses.dump id diameter mass modify format float %.17g\n";
                let what = format!("{} {dim}d {masses:?}", target.name());
                lmp.run(&deck, dir.path(), &[], 1)
                    .unwrap_or_else(|e| panic!("{what}: {e}"));
                let dump = std::fs::read_to_string(dir.path().join("masses.dump")).unwrap();
                let rows: Vec<Vec<f64>> = dump
                    .lines()
                    .skip(9)
                    .map(|l| l.split_whitespace().map(|s| s.parse().unwrap()).collect())
                    .collect();
                assert_eq!(rows.len(), n, "{what}");
                for r in rows {
                    let (d, m) = (r[1], r[2]);
                    let want = pi6 * d.powi(law);
                    assert!(
                        (m / want - 1.0).abs() < 1e-14,
                        "{what}: atom {} of diameter {d} has mass {m}, the formula {want}",
                        r[0]
                    );
                }
            }
        }
    }
}
