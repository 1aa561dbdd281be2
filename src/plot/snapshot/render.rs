//! Writing a [`Snapshot`]: PNG (the raster plus plotters' axes, colour bar and labels) and SVG
//! (one circle per disk image, clipped to the cell).

use std::fmt::Write as _;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Drawn, Layout, Snapshot, BOTTOM, CONTACT_COLOR, GAP, LEFT, RATTLER_COLOR};
use crate::error::{Error, Result};

impl Snapshot {
    /// Writes the picture; the format follows the extension (`.png` or `.svg`). Written to a
    /// temporary file beside `path` and renamed into place.
    pub fn save(&self, path: &Path) -> Result<Drawn> {
        crate::plot::register_fonts();
        match crate::plot::picture_format(path).as_str() {
            "png" => self.save_png(path),
            "svg" => self.save_svg(path),
            other => Err(Error::Param(format!(
                "{}: unknown picture format {other:?}; use a .png or .svg file name",
                path.display()
            ))),
        }
    }

    pub(super) fn save_png(&self, path: &Path) -> Result<Drawn> {
        let (l, buf, drawn) = self.rasterize();
        let tmp = crate::plot::temp_sibling(path)?;
        let res = (|| -> std::result::Result<(), String> {
            let mut backend = BitMapBackend::new(&tmp, (l.width, l.height));
            backend
                .blit_bitmap((0, 0), (l.width, l.height), &buf)
                .map_err(|e| e.to_string())?;
            let root = backend.into_drawing_area();
            self.decorate(&root, &l)?;
            root.present().map_err(|e| e.to_string())?;
            Ok(())
        })();
        if let Err(e) = res {
            let _ = std::fs::remove_file(&tmp);
            return Err(crate::plot::plot_error(path, e));
        }
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            Error::io(path, e)
        })?;
        Ok(drawn)
    }

    pub(super) fn save_svg(&self, path: &Path) -> Result<Drawn> {
        let l = self.layout();
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (l.width, l.height)).into_drawing_area();
            self.decorate(&root, &l)
                .map_err(|e| crate::plot::plot_error(path, e))?;
            root.present()
                .map_err(|e| crate::plot::plot_error(path, e))?;
        }
        // the disks go first, under the axes and labels plotters drew
        let (body, drawn) = self.svg_body(&l);
        let at = text
            .find("<svg")
            .and_then(|k| text[k..].find('>').map(|e| k + e + 1))
            .ok_or_else(|| crate::plot::plot_error(path, "plotters wrote no <svg> element"))?;
        text.insert_str(at, &body);
        crate::output::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
        Ok(drawn)
    }

    pub(super) fn svg_body(&self, l: &Layout) -> (String, Drawn) {
        let images = self.disk_images(l);
        let bonds = self.bond_images(l);
        let mut s = String::with_capacity(64 * images.len() + 80 * bonds.len() + 512);
        let _ = write!(
            s,
            "\n<rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"#ffffff\"/>\n",
            l.width, l.height
        );
        let corners = self.corners(l);
        s.push_str("<defs><clipPath id=\"cell\"><polygon points=\"");
        for (x, y) in &corners[..4] {
            let _ = write!(s, "{x:.3},{y:.3} ");
        }
        s.push_str("\"/></clipPath></defs>\n<g clip-path=\"url(#cell)\">\n");
        for &(cx, cy, r, d) in &images {
            let c = self.color(&self.disks[d as usize]);
            let hex = format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2);
            if r >= 3.0 {
                let e = |v: u8| (v as f64 * 0.55) as u8;
                let _ = writeln!(
                    s,
                    "<circle cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"{:.3}\" fill=\"{hex}\" \
                     stroke=\"#{:02x}{:02x}{:02x}\"/>",
                    r - 0.5,
                    e(c.0),
                    e(c.1),
                    e(c.2)
                );
            } else {
                let _ = writeln!(
                    s,
                    "<circle cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"{:.3}\" fill=\"{hex}\"/>",
                    r.max(0.5)
                );
            }
        }
        if !bonds.is_empty() {
            let c = CONTACT_COLOR;
            let _ = writeln!(
                s,
                "<g stroke=\"#{:02x}{:02x}{:02x}\" stroke-linecap=\"round\">",
                c.0, c.1, c.2
            );
            for b in &bonds {
                let _ = writeln!(
                    s,
                    "<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\" stroke-width=\"{:.3}\"/>",
                    b[0],
                    b[1],
                    b[2],
                    b[3],
                    2.0 * b[4]
                );
            }
            s.push_str("</g>\n");
        }
        s.push_str("</g>\n");
        let drawn = Drawn {
            disks: self.disks.len(),
            images: images.len(),
            bonds: self.bonds.len(),
        };
        (s, drawn)
    }

    /// The cell's corners in pixels, closed (5 points).
    pub(super) fn corners(&self, l: &Layout) -> Vec<(f64, f64)> {
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]]
            .iter()
            .map(|&s| l.to_pixel(self.cell.point(s)))
            .collect()
    }

    /// Axes, cell outline, title, colour bar and legend, drawn over the disks.
    pub(super) fn decorate<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        l: &Layout,
    ) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        // axes in length units around the cell's bounding box
        let area = root.clone().shrink(
            (l.left - LEFT + 8, l.top),
            (l.plot_w + LEFT - 8, l.plot_h + BOTTOM - 8),
        );
        let mut chart = ChartBuilder::on(&area)
            .set_label_area_size(LabelAreaPosition::Left, LEFT - 8)
            .set_label_area_size(LabelAreaPosition::Bottom, BOTTOM - 8)
            .build_cartesian_2d(l.x0..l.x1(), l.y0()..l.y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x")
            .y_desc("y")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .x_label_formatter(&|v| crate::plot::tick(*v))
            .y_label_formatter(&|v| crate::plot::tick(*v))
            .draw()
            .map_err(e)?;
        let to_i = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
        let outline: Vec<(i32, i32)> = self.corners(l).into_iter().map(to_i).collect();
        root.draw(&PathElement::new(outline, BLACK.stroke_width(1)))
            .map_err(e)?;
        let title = if self.title.is_empty() {
            "packing".to_string()
        } else {
            self.title.clone()
        };
        root.draw(&Text::new(
            title,
            (l.left as i32, 12),
            ("sans-serif", 17).into_font().color(&BLACK),
        ))
        .map_err(e)?;

        // colour bar: log D, with the labels on its right
        let bx = (l.left + l.plot_w + GAP) as i32;
        root.draw(&Text::new(
            "diameter D",
            (bx, l.top as i32),
            ("sans-serif", 15).into_font().color(&BLACK),
        ))
        .map_err(e)?;
        let bar_h = 220i32;
        let (bar_x, bar_y) = (bx, (l.top + 24) as i32);
        let (dmin, dmax) = self.d_range;
        let span = (dmax / dmin).ln();
        let steps = 110;
        for k in 0..steps {
            let (y0, y1) = (bar_y + bar_h * k / steps, bar_y + bar_h * (k + 1) / steps);
            let t = 1.0 - (k as f64 + 0.5) / steps as f64;
            root.draw(&Rectangle::new(
                [(bar_x, y0), (bar_x + 24, y1)],
                ViridisRGB::get_color(t as f32).filled(),
            ))
            .map_err(e)?;
        }
        root.draw(&Rectangle::new(
            [(bar_x, bar_y), (bar_x + 24, bar_y + bar_h)],
            BLACK.stroke_width(1),
        ))
        .map_err(e)?;
        let tick_font = ("sans-serif", 13).into_font().color(&BLACK);
        for v in bar_ticks(dmin, dmax) {
            let y = bar_y + (bar_h as f64 * (1.0 - (v / dmin).ln() / span)).round() as i32;
            root.draw(&PathElement::new(
                vec![(bar_x + 24, y), (bar_x + 29, y)],
                BLACK.stroke_width(1),
            ))
            .map_err(e)?;
            root.draw(&Text::new(
                crate::plot::tick(v),
                (bar_x + 33, y - 7),
                tick_font.clone(),
            ))
            .map_err(e)?;
        }
        let bar_h = bar_h as u32;
        // legend
        let mut y = (l.top + 24 + bar_h + 20) as i32;
        let font = ("sans-serif", 13).into_font().color(&BLACK);
        if self.rattlers_marked {
            root.draw(&Rectangle::new(
                [(bx, y), (bx + 14, y + 14)],
                RATTLER_COLOR.filled(),
            ))
            .map_err(e)?;
            root.draw(&Text::new(
                format!("rattlers ({})", self.rattlers_drawn),
                (bx + 20, y),
                font.clone(),
            ))
            .map_err(e)?;
            y += 22;
        }
        if !self.bonds.is_empty() {
            root.draw(&PathElement::new(
                vec![(bx, y + 7), (bx + 14, y + 7)],
                CONTACT_COLOR.stroke_width(3),
            ))
            .map_err(e)?;
            root.draw(&Text::new(
                format!("contacts ({})", self.bonds.len()),
                (bx + 20, y),
                font.clone(),
            ))
            .map_err(e)?;
            y += 18;
            root.draw(&Text::new(
                "width ∝ k_n δ, widest".to_string(),
                (bx, y),
                font.clone(),
            ))
            .map_err(e)?;
            y += 16;
            root.draw(&Text::new(
                format!("= {}", crate::plot::tick(self.largest_force())),
                (bx, y),
                font.clone(),
            ))
            .map_err(e)?;
            y += 22;
        }
        if let Some(s) = self.slab {
            root.draw(&Text::new("slab in z:", (bx, y), font.clone()))
                .map_err(e)?;
            y += 16;
            root.draw(&Text::new(
                format!("{} to {}", crate::plot::tick(s.z0), crate::plot::tick(s.z1)),
                (bx, y),
                font.clone(),
            ))
            .map_err(e)?;
            y += 22;
        }
        root.draw(&Text::new(
            format!("{} of {} drawn", self.disks.len(), self.particles),
            (bx, y),
            font,
        ))
        .map_err(e)?;
        Ok(())
    }
}

/// Tick values of the log colour bar: 1-2-5 steps, or every integer multiple of the decade
/// when the range is too short for three of those.
pub(super) fn bar_ticks(dmin: f64, dmax: f64) -> Vec<f64> {
    let inside = |v: f64| v >= dmin * (1.0 - 1e-9) && v <= dmax * (1.0 + 1e-9);
    let (k0, k1) = (dmin.log10().floor() as i32, dmax.log10().ceil() as i32);
    let pick = |ms: &[f64]| -> Vec<f64> {
        (k0..=k1)
            .flat_map(|k| ms.iter().map(move |m| m * 10f64.powi(k)))
            .filter(|&v| inside(v))
            .collect()
    };
    let t = pick(&[1.0, 2.0, 5.0]);
    if t.len() >= 3 {
        return t;
    }
    let t = pick(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    if t.len() >= 2 {
        return t;
    }
    vec![dmin, dmax]
}
