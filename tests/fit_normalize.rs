//! `powerjam sq --exclude-rattlers --normalize subset|all`: the rattler-free S(q) divided by
//! N_NR (the paper's choice, S → 1 at large q) or by N (S scaled by N_NR/N).

use std::process::Command;

use rand::{Rng, SeedableRng};

fn sq(args: &[&str]) -> Vec<(f64, f64)> {
    let out = Command::new(env!("CARGO_BIN_EXE_powerjam"))
        .env("POWERJAM_NO_PROGRESS", "1")
        .arg("sq")
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[2].parse().unwrap(), f[3].parse().unwrap())
        })
        .collect()
}

#[test]
fn all_divides_by_every_particle_subset_by_the_non_rattlers() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let l = 30.0;
    let n = 4000;
    let pos: Vec<_> = (0..n)
        .map(|_| powerjam::cell::Vector::<3>::from_fn(|_, _| rng.random::<f64>() * l))
        .collect();
    let p =
        powerjam::packing::Packing::new(powerjam::cell::Cell::cube(l).unwrap(), pos, vec![1.0; n]);
    // every fourth particle a rattler: N_NR/N = 3/4
    let flags: Vec<f64> = (0..n).map(|i| (i % 4 == 0) as u8 as f64).collect();
    let dump = dir.path().join("p.dump");
    powerjam::lammps::dump::write_dump(&dump, &p, 0, &[("rattler", &flags)]).unwrap();
    let d = dump.to_str().unwrap();
    let subset = sq(&[d, "--exclude-rattlers", "--qmax", "3"]);
    let default = sq(&[
        d,
        "--exclude-rattlers",
        "--qmax",
        "3",
        "--normalize",
        "subset",
    ]);
    let all = sq(&[d, "--exclude-rattlers", "--qmax", "3", "--normalize", "all"]);
    assert_eq!(subset, default, "subset is the default");
    assert_eq!(subset.len(), all.len());
    for ((q, s), (q2, a)) in subset.iter().zip(&all) {
        assert_eq!(q, q2);
        assert!((a - 0.75 * s).abs() <= 1e-12 * s, "q = {q}: {a} vs {s}");
    }
    // Poisson points: the subset normalisation keeps S ≈ 1 at large q
    let tail: Vec<f64> = subset
        .iter()
        .filter(|(q, _)| *q > 2.0)
        .map(|x| x.1)
        .collect();
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    assert!((mean - 1.0).abs() < 0.05, "{mean}");
    // without a subset the two agree
    assert_eq!(
        sq(&[d, "--qmax", "3"]),
        sq(&[d, "--qmax", "3", "--normalize", "all"])
    );
}
