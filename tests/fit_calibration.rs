//! The fit calibrated on fractals of known dimension: over many realisations of random Cantor
//! dusts (2d and 3d, several dimensions) and Lévy dusts, with S(q) computed as `powerjam sq`
//! does, the default estimator is unbiased and its ±1σ/±2σ intervals cover the truth as often
//! as they claim. docs/FIT_CALIBRATION.md has the full numbers (scripts/fit_calibration.sh).

use powerjam::fractal::calibration::{calibrate, calibration_set, summarise, Fixture};
use powerjam::fractal::FitOptions;

#[test]
fn default_window_fit_is_unbiased_and_its_errors_cover_the_truth() {
    let set = calibration_set();
    let rows = calibrate(&set, 10, &FitOptions::default()).unwrap();
    assert_eq!(rows.len(), 60);
    let (win, auto) = summarise(&rows, |_| true);
    eprintln!("window fit, all fixtures: {win:?}");
    assert_eq!(
        win.refused, 0,
        "the default window of every fixture holds enough points"
    );
    assert!(win.bias.abs() < 0.05, "bias {}", win.bias);
    assert!(
        (0.55..=0.80).contains(&win.within_1sigma),
        "±1σ covers {}",
        win.within_1sigma
    );
    assert!(
        win.within_2sigma >= 0.90,
        "±2σ covers {}",
        win.within_2sigma
    );
    // --auto on the Cantor dusts, whose power law holds across the search range
    let cantor = |r: &powerjam::fractal::calibration::Realisation| r.fixture.starts_with("cantor");
    let (_, auto_cantor) = summarise(&rows, cantor);
    eprintln!("--auto, all fixtures: {auto:?}\n--auto, Cantor dusts: {auto_cantor:?}");
    assert!(
        auto_cantor.refused * 5 <= auto_cantor.fitted,
        "{auto_cantor:?}"
    );
    assert!(auto_cantor.bias.abs() < 0.05, "bias {}", auto_cantor.bias);
    assert!(auto_cantor.within_1sigma >= 0.55, "{auto_cantor:?}");
    assert!(auto_cantor.within_2sigma >= 0.90, "{auto_cantor:?}");
    // every fixture is a different system: check the truths are what the constructions say
    let truths: Vec<f64> = set.iter().map(Fixture::dimension).collect();
    assert!((truths[1] - 1.5).abs() < 1e-12 && (truths[3] - 2.0).abs() < 1e-12);
}
