//! Full jamming runs with both engines on several seeds: the native engine (deform-pressure)
//! and LAMMPS ≥ 2024 (`fix deform/pressure`, the deck of `powerjam deck`), both through
//! `powerjam jam`. The trajectories are chaotic, so the engines are compared statistically:
//! the means over seeds of φ, the rattler fraction φ_R and the non-rattler contact number Z_NR
//! must agree within four standard errors of their difference. (A bound of one seed-to-seed
//! spread, used before, is crossed by chance about one time in five: every change of rounding,
//! such as the order of a row's neighbors, re-rolls the trajectories and so the verdict. Four
//! standard errors of five seeds are crossed by chance about once in 250 per quantity, and still
//! catch a bias of 2.5 seed spreads: a wrong force law or barostat moves φ and Z_NR by far more.)
//! A fast protocol keeps each LAMMPS run to seconds: p_a = 1e-3, r_max = 4e-3, Δt = 0.05,
//! γ_n = 3, tol_ke = 1e-10; both engines run the same one.

#[path = "common/dem.rs"]
mod dem_common;

use std::path::Path;
use std::process::Command;

const PROTOCOL: &[&str] = &[
    "--pressure",
    "1e-3",
    "--rate-max",
    "4e-3",
    "--dt",
    "0.05",
    "--gamma-n",
    "3",
    "--tol-ke",
    "1e-10",
    "--thermo-every",
    "20000",
    "--max-steps",
    "1000000",
];

fn jam(data: &Path, out: &Path, engine: &str) -> serde_json::Value {
    let st = Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .arg("jam")
        .arg(data)
        .args(["--engine", engine, "-o"])
        .arg(out)
        .args(PROTOCOL)
        .env("POWERJAM_NO_PROGRESS", "1")
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{engine}: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

fn stats(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    (m, var.sqrt())
}

fn compare<const D: usize>(n: usize, lambda: f64, seeds: &[u64]) {
    let _ = dem_common::lmp2024();
    let dir = tempfile::tempdir().unwrap();
    let mut vals: [Vec<[f64; 3]>; 2] = [Vec::new(), Vec::new()];
    for &seed in seeds {
        let data = dir.path().join(format!("in{seed}.data"));
        let pk = dem_common::dilute::<D>(seed, n, 2.5 + D as f64 / 4.0, lambda, 0.3);
        powerjam::lammps::data::write_data(&data, &pk, "jam parity").unwrap();
        for (k, engine) in ["rust", "lammps-2024"].iter().enumerate() {
            let out = dir.path().join(format!("{engine}{seed}"));
            let s = jam(&data, &out, engine);
            assert_eq!(s["halted"], true, "{engine} seed {seed} did not jam: {s}");
            let fin = powerjam::lammps::data::read_data_dim::<D>(&out.join("final.data")).unwrap();
            let (phi_r, z_nr) = dem_common::network(&fin);
            let phi = s["rho"].as_f64().unwrap();
            // the data file is the run's state to within one step of box motion: LAMMPS 2024
            // writes it one barostat step after the thermo row it halts on (seen as 1.4e-6 and
            // 2.0e-6 in ρ on seeds 45 and 41), and one step moves the volume by at most
            // d·r_max·Δt relative (this protocol: r_max = 4e-3, Δt = 0.05)
            let one_step = D as f64 * 4e-3 * 0.05 * phi;
            let tol = if *engine == "rust" { 1e-6 } else { one_step };
            assert!(
                (fin.rho() - phi).abs() < tol,
                "{engine} seed {seed}: ρ of final.data {} against the run's φ {phi}",
                fin.rho()
            );
            vals[k].push([phi, phi_r, z_nr]);
        }
    }
    for (q, name) in ["φ", "φ_R", "Z_NR"].iter().enumerate() {
        let r: Vec<f64> = vals[0].iter().map(|v| v[q]).collect();
        let l: Vec<f64> = vals[1].iter().map(|v| v[q]).collect();
        let ((mr, sr), (ml, sl)) = (stats(&r), stats(&l));
        let se = (sr * sr / r.len() as f64 + sl * sl / l.len() as f64).sqrt();
        eprintln!(
            "{D}d {name}: rust {mr:.5} ± {sr:.5}, lammps {ml:.5} ± {sl:.5} (per seed {r:?} vs {l:?})"
        );
        assert!(
            (mr - ml).abs() <= (4.0 * se).max(1e-9),
            "{name}: the engines' means differ by {} beyond four standard errors ({se} each)",
            (mr - ml).abs()
        );
    }
}

#[test]
fn jammed_states_agree_within_the_seed_spread_3d() {
    compare::<3>(200, 3.0, &[41, 42, 43, 47, 48]);
}

#[test]
fn jammed_states_agree_within_the_seed_spread_2d() {
    compare::<2>(200, 5.0, &[44, 45, 46, 49, 50]);
}
