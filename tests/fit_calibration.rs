//! The fit calibrated on fractals of known dimension: over many realisations of random Cantor
//! dusts (2d and 3d, several dimensions) and Lévy dusts, with S(q) computed as `powerjam sq`
//! does, the default window fit and `--auto` are unbiased and their ±1σ/±2σ intervals cover the
//! truth as often as they claim. docs/FIT_CALIBRATION.md has the full numbers, 50 realisations
//! per fixture (scripts/fit_calibration.sh); here 20 per fixture, 120 in all.

use powerjam::fractal::calibration::{
    calibrate, calibration_set, summarise, Coverage, Fixture, Realisation,
};
use powerjam::fractal::FitOptions;

/// The targets over the pooled realisations: at least 50 fitted, |bias| < 0.05, ±1σ
/// covering the truth in 55–80 % of them, ±2σ in at least 90 %.
fn assert_calibrated(name: &str, c: &Coverage) {
    eprintln!("{name}: {c:?}");
    assert!(c.fitted >= 50, "{name}: only {} fitted", c.fitted);
    assert!(c.bias.abs() < 0.05, "{name}: bias {}", c.bias);
    assert!(
        (0.55..=0.80).contains(&c.within_1sigma),
        "{name}: ±1σ covers {}",
        c.within_1sigma
    );
    assert!(
        c.within_2sigma >= 0.90,
        "{name}: ±2σ covers {}",
        c.within_2sigma
    );
}

#[test]
fn window_fit_and_auto_are_unbiased_and_their_errors_cover_the_truth() {
    let set = calibration_set();
    let rows = calibrate(&set, 20, &FitOptions::default()).unwrap();
    assert_eq!(rows.len(), 120);
    let (win, auto) = summarise(&rows, |_| true);
    assert_eq!(
        win.refused, 0,
        "the default window of every fixture holds enough points"
    );
    assert_calibrated("window fit", &win);
    assert_calibrated("--auto", &auto);
    // --auto may refuse only where λ leaves it about one decade to search (the 3d dusts)
    assert!(auto.refused * 10 <= rows.len(), "{auto:?}");
    // neither family is far off on its own (40 and 80 realisations: looser bounds)
    for fam in ["cantor", "levy"] {
        let (w, a) = summarise(&rows, |r: &Realisation| r.fixture.starts_with(fam));
        for (est, c) in [("window", w), ("auto", a)] {
            assert!(c.bias.abs() < 0.05, "{fam} {est}: {c:?}");
            assert!(
                (0.5..=0.85).contains(&c.within_1sigma),
                "{fam} {est}: {c:?}"
            );
            assert!(c.within_2sigma >= 0.85, "{fam} {est}: {c:?}");
        }
    }
    // the truths: the constructions' dimensions, and for the Lévy dusts the slope of their
    // exact mean S(q) over the window, a little below α (a finite flight's slow rollover)
    let nominal: Vec<f64> = set.iter().map(Fixture::dimension).collect();
    assert!((nominal[1] - 1.5).abs() < 1e-12 && (nominal[3] - 2.0).abs() < 1e-12);
    for f in &set {
        let t = f.window_dimension().unwrap();
        match f {
            Fixture::Levy2(_) | Fixture::Levy3(_) => {
                let gap = f.dimension() - t;
                assert!(
                    (0.01..0.08).contains(&gap),
                    "{}: window truth {t}",
                    f.name()
                );
            }
            _ => assert_eq!(t, f.dimension()),
        }
    }
}
