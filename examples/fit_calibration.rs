//! Calibration of `powerjam fit` on fractals of known dimension: bias and ±1σ/±2σ coverage of
//! the default window fit and of `--auto`, per fixture and pooled, as CSV and JSON tables and a
//! chart of estimated against true d_f with error bars.
//!
//! `cargo run --release --example fit_calibration -- [REALISATIONS] [OUT_DIR]`
//! (defaults 50 and docs/figures; scripts/fit_calibration.sh runs it).

use std::path::PathBuf;

use powerjam::fractal::calibration::{calibrate, calibration_set, summarise, Realisation};
use powerjam::fractal::FitOptions;
use powerjam::plot::{Chart, Series, Style};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(50);
    let out = PathBuf::from(args.next().unwrap_or_else(|| "docs/figures".into()));
    std::fs::create_dir_all(&out)?;
    let set = calibration_set();
    let t0 = std::time::Instant::now();
    let rows = calibrate(&set, n, &FitOptions::default())?;
    eprintln!(
        "{} realisations in {:.1} s",
        rows.len(),
        t0.elapsed().as_secs_f64()
    );

    #[derive(serde::Serialize)]
    struct Line {
        fixture: String,
        truth: f64,
        lambda: f64,
        estimator: &'static str,
        #[serde(flatten)]
        c: powerjam::fractal::calibration::Coverage,
    }
    let mut table = Vec::new();
    let names: Vec<String> = set.iter().map(|f| f.name()).collect();
    for (f, name) in set.iter().zip(&names) {
        let (w, a) = summarise(&rows, |r| &r.fixture == name);
        for (est, c) in [("window", w), ("auto", a)] {
            table.push(Line {
                fixture: name.clone(),
                truth: f.dimension(),
                lambda: f.lambda(),
                estimator: est,
                c,
            });
        }
    }
    for (label, keep) in [
        (
            "all",
            &(|_: &Realisation| true) as &dyn Fn(&Realisation) -> bool,
        ),
        ("cantor", &|r: &Realisation| r.fixture.starts_with("cantor")),
        ("levy", &|r: &Realisation| r.fixture.starts_with("levy")),
    ] {
        let (w, a) = summarise(&rows, keep);
        for (est, c) in [("window", w), ("auto", a)] {
            table.push(Line {
                fixture: label.into(),
                truth: f64::NAN,
                lambda: f64::NAN,
                estimator: est,
                c,
            });
        }
    }
    println!(
        "{:<22} {:>6} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} {:>6}",
        "fixture", "truth", "est.", "fitted", "bias", "rms", "mean σ", "±1σ", "±2σ"
    );
    for l in &table {
        println!(
            "{:<22} {:>6.3} {:>7} {:>7} {:>+7.3} {:>7.3} {:>7.3} {:>5.0}% {:>5.0}%",
            l.fixture,
            l.truth,
            l.estimator,
            format!("{}/{}", l.c.fitted, l.c.fitted + l.c.refused),
            l.c.bias,
            l.c.rms_error,
            l.c.mean_sigma,
            100.0 * l.c.within_1sigma,
            100.0 * l.c.within_2sigma
        );
    }
    powerjam::output::write_json(&out.join("fit_calibration.json"), &table)?;
    powerjam::output::write_json(&out.join("fit_calibration_realisations.json"), &rows)?;

    // estimated against true d_f, one chart per estimator; each fixture's realisations are
    // spread a little along x so that their error bars can be told apart
    for est in ["window", "auto"] {
        let mut chart = Chart::new(
            format!("fit calibration ({est}): {n} realisations per fixture, ±1σ"),
            "true d_f",
            "estimated d_f",
        );
        for (k, name) in names.iter().enumerate() {
            let fits: Vec<(f64, f64, f64)> = rows
                .iter()
                .filter(|r| &r.fixture == name)
                .enumerate()
                .filter_map(|(j, r)| {
                    let f = if est == "window" { &r.window } else { &r.auto };
                    f.as_ref().map(|f| {
                        (
                            r.truth + 0.04 * (j as f64 / n as f64 - 0.5),
                            f.d_f,
                            f.uncertainty,
                        )
                    })
                })
                .collect();
            if fits.is_empty() {
                continue;
            }
            chart.push(
                Series::new(
                    name.clone(),
                    fits.iter().map(|v| v.0).collect(),
                    fits.iter().map(|v| v.1).collect(),
                    Style::Points,
                )
                .with_err(fits.iter().map(|v| v.2).collect())
                .with_color(k),
            );
        }
        // the truth line runs to 2.8 so that the legend (top right) leaves the data free
        chart.push(
            Series::new("truth", vec![1.0, 2.8], vec![1.0, 2.8], Style::Dashed).with_color(7),
        );
        let path = out.join(format!("fit_calibration_{est}.png"));
        chart.save(&path)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
