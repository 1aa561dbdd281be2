//! `powerjam fit` end to end on fractals of known dimension written as LAMMPS dumps and
//! analysed by `powerjam sq`, and its refusals where there is no fractal: Poisson points and
//! jammed packings at small λ (S(q) tables of the quick demo scenes, 2d λ = 8 and 3d λ = 3).

use std::path::Path;
use std::process::Command;

use powerjam::fractal::calibration::{calibration_set, Fixture};

fn powerjam() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_powerjam"));
    c.env("POWERJAM_NO_PROGRESS", "1");
    c
}

fn run(args: &[&str]) -> std::process::Output {
    powerjam().args(args).output().unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "powerjam {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn refused(args: &[&str]) -> String {
    let out = run(args);
    assert!(!out.status.success(), "powerjam {args:?} should refuse");
    String::from_utf8(out.stderr).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn cantor_dust_dump_through_sq_and_fit_finds_its_dimension() {
    let dir = tempfile::tempdir().unwrap();
    // the 3d dust of dimension 2 (b = 3, m = 9): a realisation at least as large as the
    // nominal one (λ ≥ 81, about a decade of search range for --auto)
    let base = calibration_set()
        .into_iter()
        .find(|f| matches!(f, Fixture::Cantor3(d) if d.keep == 9))
        .unwrap();
    let seed = (0..20)
        .find(|&k| base.realisation(k).lambda() >= base.lambda())
        .unwrap();
    let fixture = base.realisation(seed);
    let dump = dir.path().join("dust.dump");
    fixture.write_dump(&dump, seed).unwrap();
    let sq = dir.path().join("sq.csv");
    ok(&["sq", s(&dump), "--qmax", "2", "-o", s(&sq)]);
    let lambda = format!("{}", fixture.lambda());
    let v: serde_json::Value =
        serde_json::from_str(&ok(&["fit", s(&sq), "--lambda", &lambda, "--json"])).unwrap();
    let (d_f, sigma) = (
        v["d_f"].as_f64().unwrap(),
        v["uncertainty"].as_f64().unwrap(),
    );
    assert_eq!(v["window_source"], "lambda-default");
    assert!((d_f - 2.0).abs() < 2.0 * sigma, "d_f = {d_f} ± {sigma}");
    assert!(sigma < 0.3, "an error too wide to use: {sigma}");
    let v: serde_json::Value = serde_json::from_str(&ok(&[
        "fit",
        s(&sq),
        "--auto",
        "--lambda",
        &lambda,
        "--json",
    ]))
    .unwrap();
    let (d_f, sigma) = (
        v["d_f"].as_f64().unwrap(),
        v["uncertainty"].as_f64().unwrap(),
    );
    assert!(
        (d_f - 2.0).abs() < 2.0 * sigma,
        "--auto: d_f = {d_f} ± {sigma}"
    );
    assert!(v["decades"].as_f64().unwrap() >= 0.8);
    // the library path hands the S(q) result to the fit without a CSV: same numbers
    let res = fixture.structure_factor(seed, 2.0).unwrap();
    let curve = powerjam::fractal::Curve::from(&res);
    let (lo, hi) = powerjam::fractal::lambda_window(fixture.lambda()).unwrap();
    let f = powerjam::fractal::fit_power_law(&curve, lo, hi).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&ok(&["fit", s(&sq), "--lambda", &lambda, "--json"])).unwrap();
    assert!((f.d_f - v["d_f"].as_f64().unwrap()).abs() < 1e-9);
}

#[test]
fn poisson_points_and_small_lambda_packings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    // Poisson points: S(q) = 1 at every q, straight and flat
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let l = 200.0;
    let pos: Vec<_> = (0..20_000)
        .map(|_| powerjam::cell::Vector::<3>::from_fn(|_, _| rng.random::<f64>() * l))
        .collect();
    let n = pos.len();
    let p =
        powerjam::packing::Packing::new(powerjam::cell::Cell::cube(l).unwrap(), pos, vec![1.0; n]);
    let dump = dir.path().join("poisson.dump");
    powerjam::lammps::dump::write_dump(&dump, &p, 0, &[]).unwrap();
    let sq = dir.path().join("poisson.csv");
    ok(&["sq", s(&dump), "--qmax", "2", "-o", s(&sq)]);
    let e = refused(&["fit", s(&sq), "--auto", "--lambda", "200"]);
    assert!(
        e.contains("no fractal regime") && e.contains("flatter than"),
        "{e}"
    );
    let e = refused(&["fit", s(&sq), "--auto"]);
    assert!(e.contains("no fractal regime"), "{e}");

    // jammed packings of the quick demo: λ = 8 in 2d, λ = 3 in 3d
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    for (file, lambda) in [
        ("sq_jammed_2d_lambda8.csv", "8"),
        ("sq_jammed_3d_lambda3.csv", "3"),
    ] {
        let f = data.join(file);
        let e = refused(&["fit", s(&f), "--auto", "--lambda", lambda]);
        assert!(e.contains("no fractal regime"), "{file}: {e}");
        // searched from the data's smallest q instead: still no fractal
        let e = refused(&["fit", s(&f), "--auto"]);
        assert!(e.contains("no fractal regime"), "{file}: {e}");
        // and the λ-default window is empty: a clear refusal, not a number
        let e = refused(&["fit", s(&f), "--lambda", lambda]);
        assert!(e.contains("which is empty"), "{file}: {e}");
    }

    // the paper's own refusal: 3d β = 3.3, λ = 32 ("the fractal range is insufficient"), on a
    // packing jammed by `jam --protocol minimize` (generate --dim 3 --beta 3.3 --lambda 32
    // --n-big 1 --phi0 0.3 --seed 1: 23,123 spheres, ρ = 0.8233, φ_R = 0.873)
    let f = data.join("sq_jammed_3d_beta3.3_lambda32.csv");
    let e = refused(&["fit", s(&f), "--auto", "--lambda", "32"]);
    assert!(
        e.contains("no fractal regime") && e.contains("a larger λ widens it"),
        "{e}"
    );
}
