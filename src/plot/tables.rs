//! Charts of the project's tables: S(q) curves on log–log axes with their fitted power laws
//! `S ≈ A q^−d_f` (dashed, drawn a factor 2 beyond the window) and the fit windows shaded, and
//! columns of a thermo table against the step.

use super::{Chart, Series, Style};
use crate::fractal::{Curve, PowerLawFit};

/// S(q) curves on log–log axes with their fits (dashed) and fit windows (shaded).
pub fn sq_chart(title: &str, curves: &[Curve], fits: &[Option<PowerLawFit>]) -> Chart {
    let mut chart = Chart::new(title, "q σ", "S(q)").log_log();
    let mut windows: Vec<(f64, f64, String)> = Vec::new();
    for (k, c) in curves.iter().enumerate() {
        let mut s =
            Series::new(c.label.clone(), c.q.clone(), c.s.clone(), Style::Points).with_color(k);
        if let Some(e) = &c.err {
            s = s.with_err(e.clone());
        }
        chart.push(s);
        if let Some(Some(f)) = fits.get(k) {
            // drawn a factor 2 beyond the window so that it shows beside the points
            let (a, b) = (f.q_min / 2.0, f.q_max * 2.0);
            let xs: Vec<f64> = (0..=40)
                .map(|t| a * (b / a).powf(t as f64 / 40.0))
                .collect();
            let ys: Vec<f64> = xs.iter().map(|&q| f.eval(q)).collect();
            chart.push(
                Series::new(
                    format!("d_f = {:.3} ± {:.3}", f.d_f, f.uncertainty),
                    xs,
                    ys,
                    Style::Dashed,
                )
                // black for a lone curve, the curve's colour when several share the chart
                .with_color(if curves.len() == 1 { 6 } else { k }),
            );
            let same = |w: &(f64, f64, String)| {
                (w.0 / f.q_min - 1.0).abs() < 1e-9 && (w.1 / f.q_max - 1.0).abs() < 1e-9
            };
            if !windows.iter().any(same) {
                windows.push((f.q_min, f.q_max, c.label.clone()));
            }
        }
    }
    // one shaded band per distinct window, named after its curve only when they differ
    let single = windows.len() == 1;
    for (a, b, label) in windows {
        let name = if single {
            "fit window".to_string()
        } else {
            format!("fit window ({label})")
        };
        chart.band(a, b, name);
    }
    chart
}

/// Columns `ys` (name, values) against `x` (named `x_name`) on one chart, coloured from
/// `first_color` on: a lone column is titled "Y vs X" and names the y axis; several share
/// `title`.
pub fn series_chart(
    title: &str,
    x_name: &str,
    x: &[f64],
    ys: &[(&str, &[f64])],
    (log_x, log_y): (bool, bool),
    first_color: usize,
) -> Chart {
    let (title, y_label) = match ys {
        [(name, _)] => (format!("{name} vs {x_name}"), name.to_string()),
        _ => (title.to_string(), String::new()),
    };
    let mut chart = Chart::new(title, x_name, y_label).log_y(log_y).log_x(log_x);
    // a missing value (`nan`, e.g. a run that did not finish) leaves a gap; on a log axis so
    // does a value ≤ 0
    let keep = |v: f64, log: bool| v.is_finite() && (!log || v > 0.0);
    // a short table (a benchmark series) shows its points
    let style = if x.len() <= 30 {
        Style::LinePoints
    } else {
        Style::Line
    };
    for (c, (name, y)) in ys.iter().enumerate() {
        let (xs, vs): (Vec<f64>, Vec<f64>) = x
            .iter()
            .zip(y.iter())
            .filter(|(a, b)| keep(**a, log_x) && keep(**b, log_y))
            .map(|(a, b)| (*a, *b))
            .unzip();
        chart.push(Series::new(*name, xs, vs, style).with_color(first_color + c));
    }
    chart
}
