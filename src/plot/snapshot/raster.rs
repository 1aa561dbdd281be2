//! Rasterising a [`Snapshot`]: the periodic images of disks and contact lines in pixels, painted
//! as scanline spans in bands of rows on all threads.

use rayon::prelude::*;

use super::{Drawn, Layout, Snapshot, BAND, CONTACT_COLOR};

impl Snapshot {
    /// Every copy of every disk that reaches into the cell, in pixels: `(cx, cy, r, disk)`.
    pub(super) fn disk_images(&self, l: &Layout) -> Vec<(f64, f64, f64, u32)> {
        let c = &self.cell;
        // half-extents in reduced units: distance between opposite faces is ly (along b) and
        // lx·ly/|b| (along a)
        let wa = c.lx * c.ly / (c.xy * c.xy + c.ly * c.ly).sqrt();
        let wb = c.ly;
        let mut out = Vec::with_capacity(self.disks.len() + self.disks.len() / 16);
        for (k, d) in self.disks.iter().enumerate() {
            let (ea, eb) = (d.radius / wa, d.radius / wb);
            for na in image_range(d.s[0], ea) {
                for nb in image_range(d.s[1], eb) {
                    let r = c.point([d.s[0] + na as f64, d.s[1] + nb as f64]);
                    let (px, py) = l.to_pixel(r);
                    out.push((px, py, d.radius * l.scale, k as u32));
                }
            }
        }
        out
    }

    /// Every copy of every contact line that reaches into the cell, in pixels:
    /// `(x0, y0, x1, y1, half width)`.
    pub(super) fn bond_images(&self, l: &Layout) -> Vec<[f64; 5]> {
        let fmax = self.largest_force();
        let wmax = self.max_line_px(l);
        let c = &self.cell;
        let mut out = Vec::with_capacity(self.bonds.len());
        for b in &self.bonds {
            let t = c.reduced_delta(b.d);
            let w = if fmax > 0.0 {
                wmax * b.force / fmax
            } else {
                1.0
            };
            let half = 0.5 * w.max(1.0);
            let (lo0, hi0) = (b.s[0].min(b.s[0] + t[0]), b.s[0].max(b.s[0] + t[0]));
            let (lo1, hi1) = (b.s[1].min(b.s[1] + t[1]), b.s[1].max(b.s[1] + t[1]));
            for na in span_range(lo0, hi0) {
                for nb in span_range(lo1, hi1) {
                    let a = c.point([b.s[0] + na as f64, b.s[1] + nb as f64]);
                    let (x0, y0) = l.to_pixel(a);
                    let (x1, y1) = l.to_pixel([a[0] + b.d[0], a[1] + b.d[1]]);
                    out.push([x0, y0, x1, y1, half]);
                }
            }
        }
        out
    }

    /// The cell's left and right edges in pixels at pixel row `j` (centre `j + ½`), or `None`
    /// when the row is above or below the cell.
    pub(super) fn row_span(&self, l: &Layout, j: usize) -> Option<(f64, f64)> {
        let c = &self.cell;
        let y = l.y1 - (j as f64 + 0.5 - l.top as f64) / l.scale;
        let t = (y - c.origin[1]) / c.ly;
        if !(0.0..1.0).contains(&t) {
            return None;
        }
        let xl = c.origin[0] + t * c.xy;
        let pl = l.left as f64 + (xl - l.x0) * l.scale;
        Some((pl, pl + c.lx * l.scale))
    }

    /// The picture as RGB pixels (row-major, 3 bytes per pixel), without axes and labels.
    pub fn rasterize(&self) -> (Layout, Vec<u8>, Drawn) {
        let l = self.layout();
        let (w, h) = (l.width as usize, l.height as usize);
        let mut buf = vec![255u8; w * h * 3];
        let images = self.disk_images(&l);
        let bonds = self.bond_images(&l);
        let colors: Vec<[u8; 3]> = self
            .disks
            .iter()
            .map(|d| {
                let c = self.color(d);
                [c.0, c.1, c.2]
            })
            .collect();
        // bucket shapes by the bands of rows they touch, keeping drawing order in each band
        let bands = h.div_ceil(BAND);
        let mut disk_bands: Vec<Vec<u32>> = vec![Vec::new(); bands];
        for (k, &(_, cy, r, _)) in images.iter().enumerate() {
            for b in band_range(cy - r - 1.0, cy + r + 1.0, bands) {
                disk_bands[b].push(k as u32);
            }
        }
        let mut bond_bands: Vec<Vec<u32>> = vec![Vec::new(); bands];
        for (k, s) in bonds.iter().enumerate() {
            let (a, b) = (s[1].min(s[3]) - s[4] - 1.0, s[1].max(s[3]) + s[4] + 1.0);
            for band in band_range(a, b, bands) {
                bond_bands[band].push(k as u32);
            }
        }
        let spans: Vec<Option<(f64, f64)>> = (0..h).map(|j| self.row_span(&l, j)).collect();
        buf.par_chunks_mut(BAND * w * 3)
            .enumerate()
            .for_each(|(band, rows)| {
                let j0 = band * BAND;
                let j1 = (j0 + BAND).min(h);
                for &k in &disk_bands[band] {
                    let (cx, cy, r, d) = images[k as usize];
                    let fill = colors[d as usize];
                    let edge = fill.map(|v| (v as f64 * 0.55) as u8);
                    paint_disk(rows, w, j0, j1, &spans, cx, cy, r, fill, edge);
                }
                let ink = [CONTACT_COLOR.0, CONTACT_COLOR.1, CONTACT_COLOR.2];
                for &k in &bond_bands[band] {
                    paint_segment(rows, w, j0, j1, &spans, &bonds[k as usize], ink);
                }
            });
        let drawn = Drawn {
            disks: self.disks.len(),
            images: images.len(),
            bonds: self.bonds.len(),
        };
        (l, buf, drawn)
    }
}

/// Integer shifts `n` for which `[s + n − e, s + n + e]` meets `[0, 1]`.
pub(super) fn image_range(s: f64, e: f64) -> std::ops::RangeInclusive<i64> {
    span_range(s - e, s + e)
}

/// Integer shifts `n` for which `[lo + n, hi + n]` meets `[0, 1)`.
pub(super) fn span_range(lo: f64, hi: f64) -> std::ops::RangeInclusive<i64> {
    let a = (-hi).ceil() as i64;
    let b = (1.0 - lo).ceil() as i64 - 1;
    a..=b.max(a - 1)
}

/// Bands of rows touched by pixel rows `[a, b]`.
pub(super) fn band_range(a: f64, b: f64, bands: usize) -> std::ops::Range<usize> {
    let lo = (a.max(0.0) as usize) / BAND;
    let hi = if b < 0.0 {
        0
    } else {
        ((b as usize) / BAND + 1).min(bands)
    };
    lo.min(hi)..hi
}

/// First and one-past-last pixel index whose centre `i + ½` lies in `[a, b)`.
#[inline]
pub(super) fn centres_in(a: f64, b: f64) -> (i64, i64) {
    ((a - 0.5).ceil() as i64, (b - 0.5).ceil() as i64)
}

#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn paint_disk(
    rows: &mut [u8],
    w: usize,
    j0: usize,
    j1: usize,
    spans: &[Option<(f64, f64)>],
    cx: f64,
    cy: f64,
    r: f64,
    fill: [u8; 3],
    edge: [u8; 3],
) {
    let put = |rows: &mut [u8], i: i64, j: usize, c: [u8; 3]| {
        let o = ((j - j0) * w + i as usize) * 3;
        rows[o..o + 3].copy_from_slice(&c);
    };
    let (ja, jb) = centres_in(cy - r, cy + r);
    if ja >= jb || r < std::f64::consts::FRAC_1_SQRT_2 {
        // smaller than a pixel: the pixel holding the centre
        let (i, j) = (cx.floor() as i64, cy.floor() as i64);
        if j < j0 as i64 || j >= j1 as i64 || i < 0 || i >= w as i64 {
            return;
        }
        if let Some((a, b)) = spans[j as usize] {
            let (ia, ib) = centres_in(a, b);
            if i >= ia && i < ib {
                put(rows, i, j as usize, fill);
            }
        }
        return;
    }
    let ring = r >= 3.0;
    let ri = r - 1.0;
    for j in ja.max(j0 as i64)..jb.min(j1 as i64) {
        let j = j as usize;
        let Some((a, b)) = spans[j] else { continue };
        let (ca, cb) = centres_in(a, b);
        let dy = j as f64 + 0.5 - cy;
        let hw = (r * r - dy * dy).max(0.0).sqrt();
        let (ia, ib) = centres_in(cx - hw, cx + hw);
        let (ia, ib) = (ia.max(ca).max(0), ib.min(cb).min(w as i64));
        if ia >= ib {
            continue;
        }
        if ring {
            let hi = if dy.abs() < ri {
                (ri * ri - dy * dy).sqrt()
            } else {
                -1.0
            };
            let (ka, kb) = if hi > 0.0 {
                centres_in(cx - hi, cx + hi)
            } else {
                (ib, ib)
            };
            for i in ia..ib {
                put(rows, i, j, if i >= ka && i < kb { fill } else { edge });
            }
        } else {
            for i in ia..ib {
                put(rows, i, j, fill);
            }
        }
    }
}

#[inline]
pub(super) fn paint_segment(
    rows: &mut [u8],
    w: usize,
    j0: usize,
    j1: usize,
    spans: &[Option<(f64, f64)>],
    seg: &[f64; 5],
    ink: [u8; 3],
) {
    let [x0, y0, x1, y1, half] = *seg;
    let (dx, dy) = (x1 - x0, y1 - y0);
    let len2 = dx * dx + dy * dy;
    let (ja, jb) = centres_in(y0.min(y1) - half, y0.max(y1) + half);
    for j in ja.max(j0 as i64)..jb.min(j1 as i64) {
        let j = j as usize;
        let Some((a, b)) = spans[j] else { continue };
        let (ca, cb) = centres_in(a, b);
        let (ia, ib) = centres_in(x0.min(x1) - half, x0.max(x1) + half);
        let py = j as f64 + 0.5;
        for i in ia.max(ca).max(0)..ib.min(cb).min(w as i64) {
            let px = i as f64 + 0.5;
            let t = if len2 > 0.0 {
                (((px - x0) * dx + (py - y0) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (ex, ey) = (px - x0 - t * dx, py - y0 - t * dy);
            if ex * ex + ey * ey <= half * half {
                let o = ((j - j0) * w + i as usize) * 3;
                rows[o..o + 3].copy_from_slice(&ink);
            }
        }
    }
}
