//! What validation leaves in its output folder: `index.md` (the table with numbers and
//! verdicts), `report.json` (everything), and the charts.
//!
//! * Trajectories: `validate.json`, `validate.csv`, `validate.png` — every compared quantity
//!   against the step on a log axis, the tolerance drawn as a line on that axis, and deviations
//!   that are exactly zero drawn on a floor below the smallest non-zero one, in a series of
//!   their own whose label says so.
//! * States: `sq.png` and `sq_nr.png` (both sides' S(q) with errors and their ratio on one
//!   chart), `overlaps.png` (the overlap distribution), `forces.png` (the contact-force
//!   distribution P(f/⟨f⟩)) and `residuals.png` (the distribution of `|F_i|/(p_a D_i^(d−1))`
//!   with the jamming limit).

use std::fmt::Write as _;
use std::path::Path;

use crate::error::Result;
use crate::plot::{Chart, Series, Style};
use crate::validate::compare::{Comparison, Curve, Side};
use crate::validate::trajectory::Validation;

/// A number for a table: 6 significant digits, `—` for NaN.
pub fn g(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else if x == 0.0 {
        "0".into()
    } else if x.is_infinite() {
        if x > 0.0 { "∞" } else { "−∞" }.into()
    } else if (1e-3..1e5).contains(&x.abs()) {
        let digits = (5 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.4e}")
    }
}

/// One deviation of a compared step.
type Measure = fn(&crate::validate::trajectory::StepDeviation) -> f64;

/// Writes the trajectory report into `dir`.
pub fn write_trajectory(dir: &Path, v: &Validation) -> Result<()> {
    crate::output::write_json(&dir.join("validate.json"), v)?;
    crate::output::write_csv(&dir.join("validate.csv"), &v.series)?;
    let steps: Vec<f64> = v.series.iter().map(|s| s.step as f64).collect();
    let cols: [(&str, Measure); 4] = [
        ("pressure (relative)", |s| s.pressure),
        ("forces (relative)", |s| s.forces),
        ("box (absolute)", |s| s.box_),
        ("positions (/D_min)", |s| s.positions),
    ];
    let tol = v.comparisons.first().map(|c| c.tolerance).unwrap_or(0.0);
    let smallest = v
        .series
        .iter()
        .flat_map(|s| cols.iter().map(move |c| (c.1)(s)))
        .filter(|&x| x > 0.0)
        .fold(f64::INFINITY, f64::min);
    let floor = if smallest.is_finite() {
        smallest.min(if tol > 0.0 { tol } else { smallest }) / 10.0
    } else if tol > 0.0 {
        tol / 10.0
    } else {
        1e-18
    };
    let mut c = Chart::new(
        format!(
            "{} vs {} ({}), N = {}",
            v.engines[0].split(" (").next().unwrap_or(""),
            v.engines[1].split(" (").next().unwrap_or(""),
            v.barostat,
            v.particles
        ),
        "step",
        "deviation",
    )
    .log_y(true);
    let mut zx = Vec::new();
    for (k, (name, f)) in cols.iter().enumerate() {
        let (x, y): (Vec<f64>, Vec<f64>) = steps
            .iter()
            .zip(&v.series)
            .filter(|(_, s)| f(s) > 0.0)
            .map(|(&x, s)| (x, f(s)))
            .unzip();
        zx.extend(
            steps
                .iter()
                .zip(&v.series)
                .filter(|(_, s)| !(f(s) > 0.0))
                .map(|(&x, _)| x),
        );
        if !x.is_empty() {
            c.push(Series::new(*name, x, y, Style::LinePoints).with_color(k));
        }
    }
    if !zx.is_empty() {
        let n = zx.len();
        c.push(
            Series::new(
                format!("exactly 0 ({n} points, drawn at {floor:.0e})"),
                zx,
                vec![floor; n],
                Style::Points,
            )
            .with_color(6),
        );
    }
    if tol > 0.0 && !steps.is_empty() {
        let (lo, hi) = (steps[0], *steps.last().unwrap());
        c.push(
            Series::new(
                format!("tolerance {tol:.0e}"),
                vec![lo, hi],
                vec![tol, tol],
                Style::Dashed,
            )
            .with_color(7),
        );
    }
    c.save(&dir.join("validate.png"))?;
    Ok(())
}

fn log_hist(values: &[f64], lo: f64, hi: f64, bins: usize) -> (Vec<f64>, Vec<f64>) {
    let (l0, l1) = (lo.ln(), hi.ln());
    let w = (l1 - l0) / bins as f64;
    let mut counts = vec![0usize; bins];
    let mut total = 0usize;
    for &v in values {
        if !(v > 0.0) {
            continue;
        }
        total += 1;
        let k = ((v.ln() - l0) / w).floor();
        if k >= 0.0 && (k as usize) < bins {
            counts[k as usize] += 1;
        } else if (k as usize) == bins {
            counts[bins - 1] += 1;
        }
    }
    let mut x = Vec::new();
    let mut y = Vec::new();
    for (k, &c) in counts.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let a = (l0 + w * k as f64).exp();
        let b = (l0 + w * (k + 1) as f64).exp();
        x.push((a * b).sqrt());
        y.push(c as f64 / (total as f64 * (b - a)));
    }
    (x, y)
}

fn lin_hist(values: &[f64], hi: f64, bins: usize) -> (Vec<f64>, Vec<f64>) {
    let w = hi / bins as f64;
    let mut counts = vec![0usize; bins];
    for &v in values {
        let k = (v / w).floor();
        if k >= 0.0 && (k as usize) < bins {
            counts[k as usize] += 1;
        }
    }
    let n = values.len().max(1) as f64;
    counts
        .iter()
        .enumerate()
        .filter(|(_, &c)| c > 0)
        .map(|(k, &c)| ((k as f64 + 0.5) * w, c as f64 / (n * w)))
        .unzip()
}

fn sq_chart(title: &str, a: &Side, b: &Side, ca: &Curve, cb: &Curve) -> Chart {
    let mut c = Chart::new(title, "q", "S(q);  ratio B/A").log_log();
    c.push(
        Series::new(
            format!("A: {}", a.label),
            ca.q.clone(),
            ca.s.clone(),
            Style::LinePoints,
        )
        .with_err(ca.err.clone())
        .with_color(0),
    );
    c.push(
        Series::new(
            format!("B: {}", b.label),
            cb.q.clone(),
            cb.s.clone(),
            Style::LinePoints,
        )
        .with_err(cb.err.clone())
        .with_color(1),
    );
    let (mut rq, mut rs) = (Vec::new(), Vec::new());
    for (i, k) in ca.keys.iter().enumerate() {
        if let Some(j) = cb.keys.iter().position(|x| x == k) {
            if ca.s[i] > 0.0 && cb.s[j] > 0.0 {
                rq.push(ca.q[i]);
                rs.push(cb.s[j] / ca.s[i]);
            }
        }
    }
    if !rq.is_empty() {
        c.push(Series::new("ratio B/A", rq, rs, Style::Points).with_color(2));
    }
    c
}

/// Writes the state comparison into `dir`.
pub fn write_comparison(dir: &Path, cmp: &Comparison, command: &str) -> Result<()> {
    crate::output::write_json(&dir.join("report.json"), cmp)?;
    let (a, b) = (&cmp.a, &cmp.b);
    sq_chart("S(q), all particles", a, b, &a.sq, &b.sq).save(&dir.join("sq.png"))?;
    sq_chart("S(q), non-rattlers", a, b, &a.sq_nr, &b.sq_nr).save(&dir.join("sq_nr.png"))?;
    let pool = |s: &Side, f: fn(&crate::validate::state::State) -> &Vec<f64>| -> Vec<f64> {
        s.states.iter().flat_map(|x| f(x).iter().copied()).collect()
    };
    // overlaps
    let (oa, ob) = (pool(a, |s| &s.overlaps), pool(b, |s| &s.overlaps));
    let pos = |v: &[f64]| v.iter().copied().filter(|&x| x > 0.0).collect::<Vec<_>>();
    let all: Vec<f64> = pos(&oa).into_iter().chain(pos(&ob)).collect();
    if !all.is_empty() {
        let lo = all.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = all.iter().cloned().fold(0.0, f64::max) * 1.0001;
        let mut c =
            Chart::new("overlap distribution", "overlap δ", "probability density").log_log();
        for (k, (s, v)) in [(a, &oa), (b, &ob)].into_iter().enumerate() {
            let (x, y) = log_hist(v, lo, hi.max(lo * 1.0001), 30);
            c.push(Series::new(s.label.clone(), x, y, Style::LinePoints).with_color(k));
        }
        c.save(&dir.join("overlaps.png"))?;
    }
    // contact forces, each state normalised by its mean
    let norm = |s: &Side| -> Vec<f64> {
        s.states
            .iter()
            .flat_map(|x| {
                let m = x.pair_forces.iter().sum::<f64>() / x.pair_forces.len().max(1) as f64;
                x.pair_forces.iter().map(move |f| f / m)
            })
            .collect()
    };
    let mut c = Chart::new("contact-force distribution", "f / ⟨f⟩", "P(f/⟨f⟩)").log_y(true);
    for (k, s) in [a, b].into_iter().enumerate() {
        let (x, y) = lin_hist(&norm(s), 6.0, 30);
        c.push(Series::new(s.label.clone(), x, y, Style::LinePoints).with_color(k));
    }
    c.save(&dir.join("forces.png"))?;
    let (ra, rb) = (pool(a, |s| &s.residuals), pool(b, |s| &s.residuals));
    let all: Vec<f64> = pos(&ra).into_iter().chain(pos(&rb)).collect();
    if !all.is_empty() {
        let lo = all.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = all.iter().cloned().fold(0.0, f64::max) * 1.0001;
        let mut c = Chart::new(
            "force residual per particle",
            "|F_i| / (p_a D_i^(d-1))",
            "probability density",
        )
        .log_log();
        for (k, (s, v)) in [(a, &ra), (b, &rb)].into_iter().enumerate() {
            let (x, y) = log_hist(v, lo, hi.max(lo * 1.0001), 30);
            c.push(Series::new(s.label.clone(), x, y, Style::LinePoints).with_color(k));
        }
        c.vline(cmp.options.state.max_residual, "jamming limit");
        c.save(&dir.join("residuals.png"))?;
    }
    crate::output::write_atomic(&dir.join("index.md"), |w| {
        std::io::Write::write_all(w, index_md(cmp, command).as_bytes())
    })?;
    Ok(())
}

/// The markdown report of a comparison.
pub fn index_md(cmp: &Comparison, command: &str) -> String {
    let mut s = String::new();
    let (a, b) = (&cmp.a, &cmp.b);
    let fails = cmp.failures();
    let _ = writeln!(
        s,
        "# Jammed-state comparison ({}d)\n\n`{command}`\n\n- **A**: {} ({} state(s))\n- **B**: {} ({} state(s))\n- target p_a = {:e}; verdict: **{}**\n",
        cmp.dim,
        a.label,
        a.states.len(),
        b.label,
        b.states.len(),
        cmp.options.state.pressure,
        if fails.is_empty() {
            "everything agrees".to_string()
        } else {
            format!(
                "{} differ(s) or not jammed: {}",
                fails.len(),
                fails
                    .iter()
                    .map(|r| r.quantity.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    s +=
        "| quantity | A | ± | B | ± | B − A | expected spread / limit | score | verdict | note |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|\n";
    for r in &cmp.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | **{}** | {} |",
            r.quantity,
            g(r.a),
            g(r.a_err),
            g(r.b),
            g(r.b_err),
            g(r.difference),
            g(r.spread),
            g(r.score),
            r.verdict.text(),
            r.note
        );
    }
    s += "\nPressure rows: values are ⟨P⟩/p_a, the ± columns the largest |P − target|/p_a of the \
          side, the limit the tolerance. Curve rows: difference = χ², spread = bins.\n\n";
    s += "## States\n\n| side | file | N | ρ | φ_R | Z_NR | N_c,NR − iso | residual (backbone) | KE/N | not jammed because |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for (name, side) in [("A", a), ("B", b)] {
        for (st, f) in side.states.iter().zip(&side.failures) {
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                st.source,
                st.particles,
                g(st.rho.value),
                g(st.phi_r.value),
                g(st.z_nr.value),
                st.excess_contacts,
                g(st.residual_nr),
                st.ke_per_particle.map(g).unwrap_or_else(|| "—".into()),
                if f.is_empty() {
                    "—".into()
                } else {
                    f.join("; ")
                }
            );
        }
    }
    let _ = writeln!(s, "\n## Expected spread\n\n{}\n", cmp.spread_estimate);
    s += "## Charts\n\n![S(q)](sq.png)\n![S_NR(q)](sq_nr.png)\n![overlaps](overlaps.png)\n![contact forces](forces.png)\n![residuals](residuals.png)\n";
    s
}
