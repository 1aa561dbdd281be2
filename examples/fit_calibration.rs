//! Calibration of `powerjam fit` on fractals of known dimension: bias and ±1σ/±2σ coverage of
//! the default window fit and of `--auto`, per fixture and pooled, as JSON tables and charts of
//! estimated against true d_f with error bars; for the Lévy dusts also the slope of their
//! realisation-averaged S(q) and, per bin, the scatter of ln S between realisations over the
//! bins' standard errors (`fit_calibration_mean_curves.json`).
//!
//! `cargo run --release --example fit_calibration -- [REALISATIONS] [OUT_DIR]`
//! (defaults 50 and docs/figures; scripts/fit_calibration.sh runs it).

use std::path::PathBuf;

use powerjam::fractal::calibration::{
    calibrate, calibration_set, summarise, Fixture, Realisation, Q_MAX,
};
use powerjam::fractal::{fit_power_law_with, lambda_window, Curve, FitOptions};
use powerjam::plot::{Chart, Series, Style};
use rayon::prelude::*;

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
        /// What the fits are held to (Fixture::window_dimension).
        truth: f64,
        /// The construction's dimension.
        nominal: f64,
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
                truth: f.window_dimension()?,
                nominal: f.dimension(),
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
                nominal: f64::NAN,
                lambda: f64::NAN,
                estimator: est,
                c,
            });
        }
    }
    println!(
        "{:<22} {:>7} {:>6} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} {:>6}",
        "fixture", "nominal", "truth", "est.", "fitted", "bias", "rms", "mean σ", "±1σ", "±2σ"
    );
    for l in &table {
        println!(
            "{:<22} {:>7.3} {:>6.3} {:>7} {:>7} {:>+7.3} {:>7.3} {:>7.3} {:>5.0}% {:>5.0}%",
            l.fixture,
            l.nominal,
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
    // the fixtures whose realisations share one cell (the Lévy dusts) also have an ensemble
    // mean S(q): its slope over the default window is what a finite sample of the fractal
    // shows there, against which the estimator's own bias can be told apart
    let mut mean_curve = Vec::new();
    for f in set
        .iter()
        .filter(|f| matches!(f, Fixture::Levy2(_) | Fixture::Levy3(_)))
    {
        let curves: Vec<Curve> = (0..n)
            .into_par_iter()
            .map(|s| f.structure_factor(s, Q_MAX).map(|r| Curve::from(&r)))
            .collect::<powerjam::error::Result<_>>()?;
        let s: Vec<f64> = (0..curves[0].q.len())
            .map(|k| curves.iter().map(|c| c.s[k]).sum::<f64>() / n as f64)
            .collect();
        let count: Vec<f64> = curves[0]
            .count
            .clone()
            .unwrap_or_default()
            .iter()
            .map(|c| c * n as f64)
            .collect();
        let mean = Curve::from_slices(&curves[0].q, &s, None, Some(&count))?;
        let (lo, hi) = lambda_window(f.lambda())?;
        let fit = fit_power_law_with(&mean, lo, hi, &FitOptions::default())?;
        // the scatter of ln S from one realisation to the next against what the bins' standard
        // errors claim: about 1 where the wave vectors of a bin are independent
        let ratio: Vec<(f64, f64)> = (0..mean.q.len())
            .filter(|&k| mean.q[k] >= lo && mean.q[k] <= hi)
            .map(|k| {
                let ln: Vec<f64> = curves.iter().map(|c| c.s[k].ln()).collect();
                let m = ln.iter().sum::<f64>() / n as f64;
                let sd =
                    (ln.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt();
                let mut rel: Vec<f64> = curves
                    .iter()
                    .map(|c| c.err.as_ref().map_or(f64::NAN, |e| e[k] / c.s[k]))
                    .collect();
                rel.sort_by(f64::total_cmp);
                (mean.q[k], sd / rel[rel.len() / 2])
            })
            .collect();
        eprintln!(
            "{}: scatter of ln S between realisations over the median standard error, per bin \
             of the window: {}",
            f.name(),
            ratio
                .iter()
                .map(|(q, r)| format!("{q:.3}: {r:.2}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        eprintln!(
            "{}: d_f of the mean S(q) over {n} realisations, default window: {:.3} (exact \
             mean: {:.3})",
            f.name(),
            fit.d_f,
            f.window_dimension()?
        );
        mean_curve.push(serde_json::json!({
            "fixture": f.name(),
            "nominal": f.dimension(),
            "truth": f.window_dimension()?,
            "mean_curve_d_f": fit.d_f,
            "q": ratio.iter().map(|v| v.0).collect::<Vec<_>>(),
            "scatter_over_stderr": ratio.iter().map(|v| v.1).collect::<Vec<_>>(),
        }));
    }
    powerjam::output::write_json(&out.join("fit_calibration_mean_curves.json"), &mean_curve)?;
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
