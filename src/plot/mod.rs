//! Charts as PNG or SVG (plotters, with an embedded DejaVu font so no system fonts are needed).
//!
//! One small description type, [`Chart`], covers what the toolkit draws: S(q) on log–log axes
//! with a fitted power law and its window shaded, curves before and after a collapse, time
//! series of φ and P, and speed-versus-accuracy scatter charts. The format follows the file
//! extension; files are written atomically like every other output.
//!
//! Pictures of the particles themselves (disks to scale in the cell, shaded by size, rattlers
//! marked, the contact network) are in [`snapshot`].

pub mod snapshot;
pub mod tables;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::error::{Error, Result};

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    Line,
    Dashed,
    Points,
    LinePoints,
}

/// One data series.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Symmetric error bars on y (same length as y), drawn when present.
    pub y_err: Option<Vec<f64>>,
    pub style: Style,
    /// Palette index; `None` takes the series' position.
    pub color: Option<usize>,
}

impl Series {
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, style: Style) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            y_err: None,
            style,
            color: None,
        }
    }
    pub fn with_err(mut self, err: Vec<f64>) -> Self {
        self.y_err = Some(err);
        self
    }
    pub fn with_color(mut self, c: usize) -> Self {
        self.color = Some(c);
        self
    }
}

/// A chart: axes, series, shaded x-bands and vertical marker lines.
#[derive(Clone, Debug)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    pub series: Vec<Series>,
    /// Shaded x-intervals with a legend label (e.g. a fit window).
    pub bands: Vec<(f64, f64, String)>,
    /// Vertical lines with a label (e.g. an instability edge).
    pub vlines: Vec<(f64, String)>,
    pub size: (u32, u32),
    /// The legend in the lower right corner instead of the upper right (for data that rise).
    pub legend_lower: bool,
}

impl Chart {
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_log: false,
            y_log: false,
            series: Vec::new(),
            bands: Vec::new(),
            vlines: Vec::new(),
            size: (900, 650),
            legend_lower: false,
        }
    }
    pub fn log_log(mut self) -> Self {
        self.x_log = true;
        self.y_log = true;
        self
    }
    pub fn log_x(mut self, on: bool) -> Self {
        self.x_log = on;
        self
    }
    pub fn log_y(mut self, on: bool) -> Self {
        self.y_log = on;
        self
    }
    pub fn push(&mut self, s: Series) -> &mut Self {
        self.series.push(s);
        self
    }
    pub fn band(&mut self, lo: f64, hi: f64, label: impl Into<String>) -> &mut Self {
        self.bands.push((lo, hi, label.into()));
        self
    }
    pub fn vline(&mut self, x: f64, label: impl Into<String>) -> &mut Self {
        self.vlines.push((x, label.into()));
        self
    }

    /// Writes the chart; the format follows the extension (`.png` or `.svg`).
    pub fn save(&self, path: &Path) -> Result<()> {
        register_fonts();
        match picture_format(path).as_str() {
            "svg" => {
                let mut text = String::new();
                {
                    let root = SVGBackend::with_string(&mut text, self.size).into_drawing_area();
                    self.draw(&root).map_err(|e| plot_error(path, e))?;
                    root.present().map_err(|e| plot_error(path, e))?;
                }
                crate::output::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))
            }
            "png" => {
                let tmp = temp_sibling(path)?;
                let res = (|| -> std::result::Result<(), String> {
                    let root = BitMapBackend::new(&tmp, self.size).into_drawing_area();
                    self.draw(&root).map_err(|e| e.to_string())?;
                    root.present().map_err(|e| e.to_string())?;
                    Ok(())
                })();
                if let Err(e) = res {
                    let _ = std::fs::remove_file(&tmp);
                    return Err(Error::External(format!(
                        "{}: cannot draw chart: {e}",
                        path.display()
                    )));
                }
                std::fs::rename(&tmp, path).map_err(|e| {
                    let _ = std::fs::remove_file(&tmp);
                    Error::io(path, e)
                })
            }
            other => Err(Error::Param(format!(
                "{}: unknown chart format {other:?}; use a .png or .svg file name",
                path.display()
            ))),
        }
    }

    fn finite_points(&self, s: &Series) -> Vec<(f64, f64, f64)> {
        s.x.iter()
            .zip(&s.y)
            .enumerate()
            .filter(|(_, (x, y))| {
                x.is_finite()
                    && y.is_finite()
                    && (!self.x_log || **x > 0.0)
                    && (!self.y_log || **y > 0.0)
            })
            .map(|(k, (x, y))| (*x, *y, s.y_err.as_ref().map(|e| e[k]).unwrap_or(0.0)))
            .collect()
    }

    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for s in &self.series {
            for (x, y, e) in self.finite_points(s) {
                x0 = x0.min(x);
                x1 = x1.max(x);
                let lo = if self.y_log && y - e <= 0.0 { y } else { y - e };
                y0 = y0.min(lo);
                y1 = y1.max(y + e);
            }
        }
        for (a, b, _) in &self.bands {
            if !self.x_log || *a > 0.0 {
                x0 = x0.min(*a);
            }
            x1 = x1.max(*b);
        }
        if !x0.is_finite() || !x1.is_finite() {
            (x0, x1) = if self.x_log { (0.1, 10.0) } else { (0.0, 1.0) };
        }
        if !y0.is_finite() || !y1.is_finite() {
            (y0, y1) = if self.y_log { (0.1, 10.0) } else { (0.0, 1.0) };
        }
        (pad(x0, x1, self.x_log), pad(y0, y1, self.y_log))
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let ((x0, x1), (y0, y1)) = self.ranges();
        let mut builder = ChartBuilder::on(root);
        builder
            .caption(&self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80);
        macro_rules! body {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(&self.x_label)
                    .y_desc(&self.y_label)
                    .label_style(("sans-serif", 15))
                    .axis_desc_style(("sans-serif", 17))
                    // plotters crowds a log axis's light lines at some decades into a grey band
                    .max_light_lines(2)
                    .light_line_style(BLACK.mix(0.06))
                    .x_label_formatter(&|v| tick(*v))
                    .y_label_formatter(&|v| tick(*v))
                    .draw()
                    .map_err(|e| e.to_string())?;
                for (k, (a, b, label)) in self.bands.iter().enumerate() {
                    let c = palette(7 + k).mix(0.15);
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(*a, y0), (*b, y1)],
                            c.filled(),
                        )))
                        .map_err(|e| e.to_string())?
                        .label(label.clone())
                        .legend(move |(x, y)| {
                            Rectangle::new([(x, y - 6), (x + 18, y + 6)], c.filled())
                        });
                }
                for (k, (x, label)) in self.vlines.iter().enumerate() {
                    let c = palette(5 + k);
                    chart
                        .draw_series(LineSeries::new(vec![(*x, y0), (*x, y1)], c.stroke_width(2)))
                        .map_err(|e| e.to_string())?
                        .label(label.clone())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                        });
                }
                for (k, s) in self.series.iter().enumerate() {
                    let c = palette(s.color.unwrap_or(k));
                    let pts = self.finite_points(s);
                    let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
                    if s.y_err.is_some() {
                        chart
                            .draw_series(pts.iter().filter(|p| p.2 > 0.0).map(|p| {
                                let lo = if self.y_log && p.1 - p.2 <= 0.0 {
                                    p.1
                                } else {
                                    p.1 - p.2
                                };
                                ErrorBar::new_vertical(
                                    p.0,
                                    lo,
                                    p.1,
                                    p.1 + p.2,
                                    c.stroke_width(1),
                                    4,
                                )
                            }))
                            .map_err(|e| e.to_string())?;
                    }
                    let anno = match s.style {
                        Style::Line => chart.draw_series(LineSeries::new(xy, c.stroke_width(2))),
                        Style::Dashed => {
                            chart.draw_series(DashedLineSeries::new(xy, 8, 5, c.stroke_width(2)))
                        }
                        Style::Points => {
                            chart.draw_series(xy.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                        }
                        Style::LinePoints => {
                            chart
                                .draw_series(LineSeries::new(xy.clone(), c.stroke_width(1)))
                                .map_err(|e| e.to_string())?;
                            chart.draw_series(xy.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                        }
                    }
                    .map_err(|e| e.to_string())?;
                    if !s.label.is_empty() {
                        let style = s.style;
                        let (radius, line) = match style {
                            Style::Points => (3, c.mix(0.0)),
                            Style::LinePoints => (3, c.mix(1.0)),
                            _ => (0, c.mix(1.0)),
                        };
                        anno.label(s.label.clone()).legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + Circle::new((9, 0), radius, c.filled())
                                + PathElement::new(vec![(0, 0), (18, 0)], line.stroke_width(2))
                        });
                    }
                }
                chart
                    .configure_series_labels()
                    .position(if self.legend_lower {
                        SeriesLabelPosition::LowerRight
                    } else {
                        SeriesLabelPosition::UpperRight
                    })
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 14))
                    .draw()
                    .map_err(|e| e.to_string())?;
            }};
        }
        match (self.x_log, self.y_log) {
            (true, true) => body!(builder
                .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                .map_err(|e| e.to_string())?),
            (true, false) => body!(builder
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(|e| e.to_string())?),
            (false, true) => body!(builder
                .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                .map_err(|e| e.to_string())?),
            (false, false) => body!(builder
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| e.to_string())?),
        }
        Ok(())
    }
}

fn pad(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if log {
        let (a, b) = (lo.ln(), hi.ln());
        let m = ((b - a) * 0.05).max(0.05);
        let (lo, hi) = ((a - m).exp(), (b + m).exp());
        // plotters labels a log axis at the powers of ten it holds and their multiples: a
        // range with no power of ten inside (2,251 … 6,753 particles) would carry no label, so
        // it is widened to the decade around it
        let (k0, k1) = (lo.log10().ceil(), hi.log10().floor());
        if k0 > k1 && lo > 0.0 && hi.is_finite() {
            return (10f64.powi(k1 as i32), 10f64.powi(k0 as i32));
        }
        (lo, hi)
    } else {
        let m = ((hi - lo) * 0.05).max(1e-12 * hi.abs().max(1.0));
        (lo - m, hi + m)
    }
}

fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e4).contains(&a) {
        // three significant digits, trailing zeros dropped: 150000 → 1.5e5, not 2e5
        let s = format!("{v:.2e}");
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// A colour-blind-friendly palette (Okabe–Ito), cycled.
pub fn palette(k: usize) -> RGBColor {
    const C: [(u8, u8, u8); 8] = [
        (0, 114, 178),
        (213, 94, 0),
        (0, 158, 115),
        (204, 121, 167),
        (230, 159, 0),
        (86, 180, 233),
        (0, 0, 0),
        (240, 228, 66),
    ];
    let (r, g, b) = C[k % C.len()];
    RGBColor(r, g, b)
}

/// The picture format a file name asks for: its extension, lower case (empty when none).
fn picture_format(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default()
}

pub(crate) fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

pub(crate) fn temp_sibling(path: &Path) -> Result<PathBuf> {
    let dir = crate::output::output_folder(path)?;
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    Ok(dir.join(format!(".{name}.{}.tmp.png", std::process::id())))
}

pub(crate) fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::External(format!("{}: cannot draw chart: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_range_within_one_decade_is_widened_to_it() {
        let (a, b) = pad(2251.0, 6753.0, true);
        assert_eq!((a, b), (1000.0, 10_000.0));
        // a range that holds a power of ten keeps its 5 % margins
        let (a, b) = pad(6.0, 220.0, true);
        assert!(a > 4.9 && a < 6.0 && b > 220.0 && b < 270.0, "{a} {b}");
    }

    #[test]
    fn tick_labels_keep_the_digits_that_tell_ticks_apart() {
        assert_eq!(tick(150000.0), "1.5e5");
        assert_eq!(tick(200000.0), "2e5");
        assert_eq!(tick(-2.5e-5), "-2.5e-5");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(0.0), "0");
    }

    fn sample() -> Chart {
        let x: Vec<f64> = (1..50).map(|k| 0.01 * 1.1f64.powi(k)).collect();
        let y: Vec<f64> = x.iter().map(|q| q.powf(-2.0)).collect();
        let mut c = Chart::new("S(q)", "q", "S(q)").log_log();
        c.push(
            Series::new("data", x.clone(), y.clone(), Style::Points)
                .with_err(y.iter().map(|v| 0.1 * v).collect()),
        );
        c.push(Series::new("fit", x, y, Style::Dashed));
        c.band(0.08, 0.8, "fit window");
        c.vline(0.1, "2π/λ");
        c
    }

    #[test]
    fn png_and_svg_are_written_and_readable() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("c.png");
        let svg = dir.path().join("c.svg");
        sample().save(&png).unwrap();
        sample().save(&svg).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg") && text.contains("fit window"));
        // only the two charts remain: no temporary files
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn unknown_format_is_refused() {
        let e = sample().save(Path::new("chart.bmp")).unwrap_err();
        assert!(e.to_string().contains(".png or .svg"));
    }
}
