//! `jam --protocol minimize` and `--protocol hybrid` judged by LAMMPS: Debian's `lmp` (29Sep2021) reads the written
//! `final.data`, zeroes the velocities and evaluates the paper's elastic force law itself
//! (`gran/hooke`, `compute pressure NULL virial`, `run 0`; the deck is
//! `lammps::deck::static_deck`). Its own numbers must meet the minimiser's halt: every stress
//! component within `tol_p · p_a` of its target (diagonal `p_a`, off-diagonal 0) and every
//! particle's `|F_i| / (p_a D_i^(d−1))` below `tol_f`. No slack is allowed: the data file and
//! LAMMPS's output both carry every digit (shortest round-trip text and `%.17g`), so the two
//! evaluations differ only by the order of the sums. The test fails, loudly, without `lmp`.

#[path = "common/dem.rs"]
mod dem_common;

use std::path::Path;
use std::process::Command;

use powerjam::lammps::data::read_data_dim;
use powerjam::lammps::deck::{static_deck, STATIC_FORCES_DUMP, STATIC_PRESSURE_LINE};

const PA: f64 = 1e-4;
const TOL_P: f64 = 1e-3;
const TOL_F: f64 = 1e-3;

fn powerjam(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .args(args)
        .env("POWERJAM_NO_PROGRESS", "1")
        .output()
        .expect("powerjam runs");
    assert!(
        out.status.success(),
        "powerjam {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null)
}

/// Generates a dilute packing and jams it by `route` (a route that ends in the minimiser);
/// returns the summary.
fn jam(dir: &Path, dim: usize, n: &str, phi0: &str, route: &[&str]) -> serde_json::Value {
    let data = dir.join("in.data").display().to_string();
    powerjam(&[
        "generate",
        "--dim",
        &dim.to_string(),
        "--beta",
        "2.5",
        "--lambda",
        "4",
        "--n",
        n,
        "--n-big",
        "2",
        "--phi0",
        phi0,
        "--seed",
        "7",
        "-o",
        &data,
    ]);
    let out = dir.join("jam").display().to_string();
    let (p, tp, tf) = (PA.to_string(), TOL_P.to_string(), TOL_F.to_string());
    let mut args = vec!["jam", &data];
    args.extend_from_slice(route);
    args.extend_from_slice(&[
        "--pressure",
        &p,
        "--tol-p",
        &tp,
        "--tol-f",
        &tf,
        "-o",
        &out,
        "--json",
    ]);
    powerjam(&args)
}

fn lammps_judges<const D: usize>(n: &str, phi0: &str, route: &[&str]) {
    lammps_judges_state::<D>(n, phi0, route, None);
}

/// Jams by `route` and has LAMMPS judge the final state, or (`cage_sweeps`) that state after
/// `powerjam cages`: the rattlers sampled over their cages, which must leave the stresses and
/// the force balance as they were, every non-rattler where it was, and every rattler without a
/// contact, so with no force at all by LAMMPS's own neighbor search.
fn lammps_judges_state<const D: usize>(
    n: &str,
    phi0: &str,
    route: &[&str],
    cage_sweeps: Option<&str>,
) {
    let lmp = dem_common::lmp2021();
    let dir = tempfile::tempdir().unwrap();
    let summary = jam(dir.path(), D, n, phi0, route);
    assert_eq!(summary["halted"], true, "{summary}");
    let jammed = read_data_dim::<D>(&dir.path().join("jam/final.data")).unwrap();
    let judged = match cage_sweeps {
        None => dir.path().join("jam/final.data"),
        Some(k) => {
            let out = dir.path().join("cages.data");
            let (src, dst) = (
                dir.path().join("jam/final.data").display().to_string(),
                out.display().to_string(),
            );
            let report = powerjam(&["cages", &src, "--sweeps", k, "-o", &dst, "--json"]);
            assert!(report["accepted"].as_u64().unwrap() > 0, "{report}");
            out
        }
    };
    let fin = read_data_dim::<D>(&judged).unwrap();
    let rattler = powerjam::contacts::rattler_flags(&jammed, None).unwrap();
    let judge = dir.path().join("lammps");
    std::fs::create_dir_all(&judge).unwrap();
    std::fs::copy(&judged, judge.join("in.data")).unwrap();
    let (d_min, d_max) = fin
        .diameters
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
    let deck = static_deck(D, 1.0, 0.3, d_min, d_max);
    let run = lmp.run(&deck, &judge, &[], 1).unwrap();

    // stresses: LAMMPS's virial-only tensor, xx yy zz xy xz yz
    let line = run.lines_starting(STATIC_PRESSURE_LINE);
    assert_eq!(line.len(), 1, "no pressure line in\n{}", run.log);
    let p: Vec<f64> = line[0][STATIC_PRESSURE_LINE.len()..]
        .split_whitespace()
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(p.len(), 6);
    let slots: &[(usize, &str)] = if D == 3 {
        &[
            (0, "xx"),
            (1, "yy"),
            (2, "zz"),
            (3, "xy"),
            (4, "xz"),
            (5, "yz"),
        ]
    } else {
        &[(0, "xx"), (1, "yy"), (3, "xy")]
    };
    for &(k, name) in slots {
        let target = if k < D { PA } else { 0.0 };
        assert!(
            (p[k] - target).abs() < TOL_P * PA,
            "LAMMPS P{name} = {} against the target {target} (tolerance {})",
            p[k],
            TOL_P * PA
        );
    }
    // and it is the tensor the minimiser reported, to round-off (after the cage sampling, to
    // what the rattlers' contacts carried: at most tol_f p_a D^(d-1) each)
    let slack = if cage_sweeps.is_some() { 1e-4 } else { 1e-9 };
    let native = summary["pressure"].as_array().unwrap();
    for (&(k, name), q) in slots.iter().zip(native) {
        let q = q.as_f64().unwrap();
        assert!(
            (p[k] - q).abs() < slack * PA,
            "P{name}: LAMMPS {} against the minimiser's {q}",
            p[k]
        );
    }
    if cage_sweeps.is_some() {
        let mut moved = 0;
        for i in 0..fin.len() {
            assert_eq!(fin.ids[i], jammed.ids[i]);
            let dr = fin
                .cell
                .minimum_image(&(fin.positions[i] - jammed.positions[i]))
                .norm();
            if rattler[i] {
                moved += usize::from(dr > 0.0);
            } else {
                assert_eq!(dr, 0.0, "non-rattler {} moved by {dr}", fin.ids[i]);
            }
        }
        assert!(
            moved * 2 > rattler.iter().filter(|&&r| r).count(),
            "only {moved} rattlers moved"
        );
    }

    // every particle in force balance by LAMMPS's forces
    let frames = dem_common::read_frames(&judge.join(STATIC_FORCES_DUMP));
    assert_eq!(frames.len(), 1);
    let f = &frames[0];
    assert_eq!(f.atoms.len(), fin.len());
    let (cd, cx, cy, cz) = (f.col("diameter"), f.col("fx"), f.col("fy"), f.col("fz"));
    let mut worst = (0u64, 0.0f64);
    for (&id, row) in &f.atoms {
        if D == 2 {
            assert_eq!(row[cz], 0.0, "atom {id}: a 2d force with a z component");
        }
        let force = (row[cx].powi(2) + row[cy].powi(2) + row[cz].powi(2)).sqrt();
        if cage_sweeps.is_some() {
            let i = jammed.ids.iter().position(|&x| x == id).unwrap();
            if rattler[i] {
                assert_eq!(
                    force, 0.0,
                    "rattler {id} overlaps something after the sampling"
                );
            }
        }
        let r = force / (PA * row[cd].powi(D as i32 - 1));
        if r > worst.1 {
            worst = (id, r);
        }
    }
    eprintln!(
        "{D}d: LAMMPS worst |F|/(p_a D^(d-1)) = {:.6e} (atom {}), minimiser reported {}",
        worst.1, worst.0, summary["residual"]
    );
    assert!(
        worst.1 < TOL_F,
        "atom {} carries |F|/(p_a D^(d-1)) = {} ≥ tol_f {TOL_F} by LAMMPS's forces",
        worst.0,
        worst.1
    );
    // the minimiser's own worst residual is LAMMPS's, to round-off (a contact it missed or
    // counted wrongly would show here first). The round-off is that of the written positions:
    // ε L per coordinate moves each contact force by k_n ε L, and a net force of ~10⁻³ p_a D²
    // is a near-cancellation of a dozen such forces, so the bound is absolute:
    // 20 k_n ε L / p_a ≈ 10⁻⁹ for L ≈ 30, p_a = 10⁻⁴ (a missed contact would be ≳ 10⁻²).
    let own = summary["residual"].as_f64().unwrap();
    if cage_sweeps.is_some() {
        return;
    }
    assert!(
        (worst.1 - own).abs() < 1e-9,
        "worst residual: LAMMPS {} against the minimiser's {own}",
        worst.1
    );
}

#[test]
fn lammps_finds_minimized_disks_at_the_target_stress_and_in_force_balance() {
    lammps_judges::<2>("300", "0.4", &["--protocol", "minimize"]);
}

/// LAMMPS's own dynamics (the Debian deck) to the hand-over, then the native minimiser.
#[test]
fn lammps_finds_hybrid_disks_from_its_own_dynamics_in_force_balance() {
    lammps_judges::<2>(
        "300",
        "0.4",
        &[
            "--protocol",
            "hybrid",
            "--engine",
            "lammps-2021",
            "--dt",
            "0.1",
        ],
    );
}

#[test]
fn lammps_finds_hybrid_spheres_at_the_target_stress_and_in_force_balance() {
    lammps_judges::<3>("250", "0.3", &["--protocol", "hybrid", "--dt", "0.1"]);
}

#[test]
fn lammps_finds_minimized_spheres_at_the_target_stress_and_in_force_balance() {
    lammps_judges::<3>("250", "0.3", &["--protocol", "minimize"]);
}

/// The cage-sampled state of a minimised packing, judged as the packing itself is.
#[test]
fn lammps_finds_the_cage_sampled_spheres_at_the_jammed_stress_with_force_free_rattlers() {
    lammps_judges_state::<3>("250", "0.3", &["--protocol", "minimize"], Some("300"));
}

#[test]
fn lammps_finds_the_cage_sampled_disks_at_the_jammed_stress_with_force_free_rattlers() {
    lammps_judges_state::<2>("300", "0.4", &["--protocol", "minimize"], Some("300"));
}
