//! Pictures of a packing: every disk to scale in its triclinic cell, shaded by diameter.
//!
//! **What is drawn.** In 2d, every disk of diameter `D` at its position, wrapped into the cell,
//! together with the periodic images of those that cross an edge, so the picture is one
//! periodic tile with nothing cut away; the cell (a parallelogram when `xy ≠ 0`) is outlined
//! and everything outside it is left blank. Colour follows `log D` on a colour bar from the
//! smallest to the largest diameter of the packing (viridis); rattlers are drawn in a
//! contrasting red. The contact network, when asked for, is a line between the centres of each
//! touching pair (minimum image), of width proportional to the Hookean contact force `k_n δ`.
//!
//! **3d: a slab.** A 3d packing is cut by a slab `z0 ≤ z ≤ z1` (Cartesian z; the default is the
//! plane through the middle of the cell, `z0 = z1`). A sphere is drawn when it intersects the
//! slab (once: by its periodic image in z nearest to the slab), as its *widest cross-section inside the
//! slab*: the full disk of radius `R` when its centre lies in the slab, else the circle where
//! the nearer slab face cuts it, of radius `√(R² − Δz²)`. A zero-thickness slab is therefore an
//! exact plane section (no two circles overlap by more than the packing's own overlaps), and a
//! thick slab shows every sphere it holds at full size; spheres are drawn from low to high z,
//! so the picture is the slab seen from +z. The in-plane cell is the slab's mid-plane section
//! of the triclinic cell: the parallelogram spanned by `a` and `b`, shifted by the tilts `xz`,
//! `yz` to that height; each sphere is wrapped into it along `a` and `b`. Contact lines join
//! the in-plane centres of touching spheres that are both drawn (the contact point itself may
//! lie off the plane).
//!
//! **How it is drawn.** PNGs are rasterised straight into an RGB buffer, in bands of rows on
//! all threads, each disk as scanline spans (a pixel belongs to a disk when its centre does;
//! a disk smaller than a pixel still colours the pixel holding its centre, so none vanishes);
//! plotters then adds the axes, the colour bar and the labels. A million disks take well under
//! a second to rasterise (docs/BENCHMARKS.md). SVGs hold one `<circle>` per disk image with
//! exact coordinates, clipped to the cell.

use std::fmt::Write as _;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;

use crate::cell::Vector;
use crate::contacts::{ContactNetwork, Rattlers};
use crate::error::{Error, Result};
use crate::packing::Packing;

/// Colour of rattlers (matplotlib's tab:red: far from every viridis shade).
pub const RATTLER_COLOR: RGBColor = RGBColor(214, 39, 40);
/// Colour of contact lines.
pub const CONTACT_COLOR: RGBColor = RGBColor(20, 20, 20);
/// Background inside and outside the cell.
pub const BACKGROUND: RGBColor = RGBColor(255, 255, 255);

/// Pixel margins around the cell: axis labels left and below, title above, colour bar right.
const LEFT: u32 = 80;
const TOP: u32 = 40;
const BOTTOM: u32 = 56;
const GAP: u32 = 24;
const BAR: u32 = 150;
/// Rows per band of the parallel rasteriser.
const BAND: usize = 32;

/// A slab `z0 ≤ z ≤ z1` through a 3d cell (Cartesian z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slab {
    pub z0: f64,
    pub z1: f64,
}

impl Slab {
    /// Parses `z0:z1` (two numbers, `z0 ≤ z1`; equal values give a plane section).
    pub fn parse(text: &str) -> std::result::Result<Slab, String> {
        let bad = || {
            format!(
                "slab {text:?}: expected z0:z1, two numbers with z0 ≤ z1 (e.g. 10:12, or 11:11 \
                 for a plane section)"
            )
        };
        let (a, b) = text.split_once(':').ok_or_else(bad)?;
        let z0: f64 = a.trim().parse().map_err(|_| bad())?;
        let z1: f64 = b.trim().parse().map_err(|_| bad())?;
        if !(z0.is_finite() && z1.is_finite()) || z0 > z1 {
            return Err(bad());
        }
        Ok(Slab { z0, z1 })
    }

    /// Mid-plane height.
    pub fn mid(&self) -> f64 {
        0.5 * (self.z0 + self.z1)
    }
}

impl std::fmt::Display for Slab {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.z0, self.z1)
    }
}

/// One disk of the picture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disk {
    /// Index of the particle in the packing.
    pub particle: usize,
    /// Reduced coordinates of the centre in the drawn cell, in `[0, 1)²`.
    pub s: [f64; 2],
    /// Radius drawn (the cross-section radius in a 3d slab).
    pub radius: f64,
    /// Diameter of the particle (sets the colour).
    pub diameter: f64,
    pub rattler: bool,
}

/// One contact line: from the centre of a drawn disk by an in-plane displacement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bond {
    /// Reduced coordinates of the start (a drawn disk's centre).
    pub s: [f64; 2],
    /// Cartesian in-plane displacement to the partner's centre (minimum image).
    pub d: [f64; 2],
    /// Contact force `k_n δ`.
    pub force: f64,
}

/// Where the rattler flags come from.
#[derive(Clone, Debug, PartialEq)]
pub enum RattlerSource {
    /// Flags given (e.g. a dump's rattler column), one per particle.
    Given(Vec<bool>),
    /// Computed from the contacts (`δ > 0`, fewer than `d + 1` stable contacts).
    Compute,
    /// Not marked.
    None,
}

/// The 2d cell a picture is drawn in: origin and `a = (lx, 0)`, `b = (xy, ly)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneCell {
    pub origin: [f64; 2],
    pub lx: f64,
    pub ly: f64,
    pub xy: f64,
}

impl PlaneCell {
    /// Cartesian point of reduced coordinates `s`.
    pub fn point(&self, s: [f64; 2]) -> [f64; 2] {
        [
            self.origin[0] + self.lx * s[0] + self.xy * s[1],
            self.origin[1] + self.ly * s[1],
        ]
    }

    /// Reduced coordinates of a Cartesian point, folded into `[0, 1)²`.
    pub fn wrapped(&self, r: [f64; 2]) -> [f64; 2] {
        let s1 = (r[1] - self.origin[1]) / self.ly;
        let s0 = (r[0] - self.origin[0] - self.xy * s1) / self.lx;
        [fold(s0), fold(s1)]
    }

    /// Reduced displacement of a Cartesian one.
    fn reduced_delta(&self, d: [f64; 2]) -> [f64; 2] {
        let t1 = d[1] / self.ly;
        [(d[0] - self.xy * t1) / self.lx, t1]
    }

    /// Bounding box `(x0, x1, y0, y1)` of the parallelogram.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let x0 = self.origin[0] + self.xy.min(0.0);
        let x1 = self.origin[0] + self.lx + self.xy.max(0.0);
        (x0, x1, self.origin[1], self.origin[1] + self.ly)
    }
}

fn fold(s: f64) -> f64 {
    let f = s - s.floor();
    if f >= 1.0 {
        0.0
    } else {
        f
    }
}

/// Pixel geometry of a picture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    pub width: u32,
    pub height: u32,
    /// Top-left pixel of the cell's bounding box and its size in pixels.
    pub left: u32,
    pub top: u32,
    pub plot_w: u32,
    pub plot_h: u32,
    /// Pixels per length unit.
    pub scale: f64,
    x0: f64,
    y1: f64,
}

impl Layout {
    /// Pixel coordinates (x right, y down, continuous: pixel `(i, j)` spans `[i, i+1)`) of a
    /// Cartesian point.
    pub fn to_pixel(&self, r: [f64; 2]) -> (f64, f64) {
        (
            self.left as f64 + (r[0] - self.x0) * self.scale,
            self.top as f64 + (self.y1 - r[1]) * self.scale,
        )
    }
    fn x1(&self) -> f64 {
        self.x0 + self.plot_w as f64 / self.scale
    }
    fn y0(&self) -> f64 {
        self.y1 - self.plot_h as f64 / self.scale
    }
}

/// A packing ready to draw.
#[derive(Clone, Debug)]
pub struct Snapshot {
    pub cell: PlaneCell,
    /// Disks in drawing order (3d: from low to high z).
    pub disks: Vec<Disk>,
    /// Contact lines (empty unless asked for).
    pub bonds: Vec<Bond>,
    /// Colour-bar range: the smallest and largest diameter of the whole packing.
    pub d_range: (f64, f64),
    /// Particles in the packing (drawn or not).
    pub particles: usize,
    /// Rattlers among the drawn disks.
    pub rattlers_drawn: usize,
    /// Whether rattlers are marked at all.
    pub rattlers_marked: bool,
    /// `k_n` used for the forces.
    pub kn: f64,
    /// The slab of a 3d packing.
    pub slab: Option<Slab>,
    pub title: String,
    /// Width of the picture in pixels.
    pub width: u32,
}

/// What [`Snapshot::save`] drew.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Drawn {
    pub disks: usize,
    /// Disk copies drawn, periodic images included.
    pub images: usize,
    pub bonds: usize,
}

/// Options of [`Snapshot::new`].
#[derive(Clone, Debug)]
pub struct SnapshotOptions {
    pub rattlers: RattlerSource,
    /// Draw the contact network with forces `k_n δ` (`Some(k_n)`).
    pub contacts: Option<f64>,
    /// 3d only: the slab (`None` = the mid-plane of the cell).
    pub slab: Option<Slab>,
    pub title: String,
    pub width: u32,
}

impl Default for SnapshotOptions {
    fn default() -> Self {
        SnapshotOptions {
            rattlers: RattlerSource::Compute,
            contacts: None,
            slab: None,
            title: String::new(),
            width: 1000,
        }
    }
}

impl Snapshot {
    /// The picture of `p`: every disk (2d) or the spheres cut by the slab (3d).
    pub fn new<const D: usize>(p: &Packing<D>, opts: &SnapshotOptions) -> Result<Snapshot> {
        if p.is_empty() {
            return Err(Error::Param("the packing has no particles to draw".into()));
        }
        if !(opts.width >= 400 && opts.width <= 20_000) {
            return Err(Error::Param(format!(
                "--width {}: the picture must be 400 to 20000 pixels wide",
                opts.width
            )));
        }
        if let Some(kn) = opts.contacts {
            if !(kn.is_finite() && kn > 0.0) {
                return Err(Error::Param(format!(
                    "--kn {kn}: the contact stiffness must be a positive number (1 in the paper)"
                )));
            }
        }
        if let RattlerSource::Given(f) = &opts.rattlers {
            if f.len() != p.len() {
                return Err(Error::Param(format!(
                    "{} rattler flags for {} particles",
                    f.len(),
                    p.len()
                )));
            }
        }
        let need_net = opts.contacts.is_some() || matches!(opts.rattlers, RattlerSource::Compute);
        let net = if need_net {
            Some(ContactNetwork::compute(p, 0.0)?)
        } else {
            None
        };
        let computed;
        let flags: Option<&[bool]> = match &opts.rattlers {
            RattlerSource::Given(f) => Some(f),
            RattlerSource::Compute => {
                computed = Rattlers::compute(net.as_ref().expect("network"), D + 1);
                Some(computed.flags())
            }
            RattlerSource::None => None,
        };
        let flag = |i: usize| flags.is_some_and(|f| f[i]);

        let h = p.cell.h();
        let lo = p.cell.lo();
        let (cell, slab, mut disks) =
            if D == 2 {
                if opts.slab.is_some() {
                    return Err(Error::Param(
                        "--slab cuts a 3d packing; this one is 2d (every disk is drawn)".into(),
                    ));
                }
                let cell = PlaneCell {
                    origin: [lo[0], lo[1]],
                    lx: h[(0, 0)],
                    ly: h[(1, 1)],
                    xy: h[(0, 1)],
                };
                let disks = p
                    .positions
                    .iter()
                    .enumerate()
                    .map(|(i, r)| {
                        let s = p.cell.wrapped_reduced(r);
                        Disk {
                            particle: i,
                            s: [s[0], s[1]],
                            radius: 0.5 * p.diameters[i],
                            diameter: p.diameters[i],
                            rattler: flag(i),
                        }
                    })
                    .collect::<Vec<_>>();
                (cell, None, disks)
            } else {
                let lz = h[(2, 2)];
                let (zlo, zhi) = (lo[2], lo[2] + lz);
                let slab = opts.slab.unwrap_or(Slab {
                    z0: zlo + 0.5 * lz,
                    z1: zlo + 0.5 * lz,
                });
                if slab.z0 < zlo || slab.z1 > zhi {
                    return Err(Error::Param(format!(
                        "--slab {slab}: the slab must lie within the cell's z range {zlo}:{zhi}"
                    )));
                }
                let t = (slab.mid() - zlo) / lz;
                let cell = PlaneCell {
                    origin: [lo[0] + t * h[(0, 2)], lo[1] + t * h[(1, 2)]],
                    lx: h[(0, 0)],
                    ly: h[(1, 1)],
                    xy: h[(0, 1)],
                };
                // (depth, disk): sorted by height so higher spheres cover lower ones
                let mut cut: Vec<(f64, Disk)> =
                    p.positions
                        .par_iter()
                        .enumerate()
                        .filter_map(|(i, r)| {
                            let s = p.cell.wrapped_reduced(r);
                            let w = p.cell.to_cartesian(&s);
                            let rad = 0.5 * p.diameters[i];
                            let z = w[2];
                            // the image in z nearest to the slab (each sphere is drawn at most once)
                            let k_lo = ((slab.z0 - rad - z) / lz).floor() as i64;
                            let k_hi = ((slab.z1 + rad - z) / lz).ceil() as i64;
                            let (k, dz) =
                                (k_lo..=k_hi)
                                    .map(|k| {
                                        let zk = z + k as f64 * lz;
                                        (k, (slab.z0 - zk).max(zk - slab.z1).max(0.0))
                                    })
                                    .fold((0i64, f64::INFINITY), |best, c| {
                                        if c.1 < best.1 {
                                            c
                                        } else {
                                            best
                                        }
                                    });
                            if !(dz < rad) {
                                return None;
                            }
                            let kf = k as f64;
                            let xy = [w[0] + kf * h[(0, 2)], w[1] + kf * h[(1, 2)]];
                            Some((
                                z + kf * lz,
                                Disk {
                                    particle: i,
                                    s: cell.wrapped(xy),
                                    radius: (rad * rad - dz * dz).sqrt(),
                                    diameter: p.diameters[i],
                                    rattler: flag(i),
                                },
                            ))
                        })
                        .collect();
                if cut.is_empty() {
                    return Err(Error::Param(format!(
                    "--slab {slab}: no sphere intersects the slab; widen it or move it (the cell \
                     spans z {zlo}:{zhi})"
                )));
                }
                cut.sort_by(|a, b| a.0.total_cmp(&b.0));
                (cell, Some(slab), cut.into_iter().map(|c| c.1).collect())
            };
        disks.shrink_to_fit();

        let mut bonds = Vec::new();
        if let (Some(kn), Some(net)) = (opts.contacts, net.as_ref()) {
            let mut first = vec![u32::MAX; p.len()];
            for (k, d) in disks.iter().enumerate() {
                if first[d.particle] == u32::MAX {
                    first[d.particle] = k as u32;
                }
            }
            for (pair, &delta) in net.pairs().iter().zip(net.overlaps()) {
                let (i, j) = (pair[0] as usize, pair[1] as usize);
                let (di, dj) = (first[i], first[j]);
                if di == u32::MAX || dj == u32::MAX {
                    continue;
                }
                let dr: Vector<D> = p.cell.minimum_image(&(p.positions[j] - p.positions[i]));
                bonds.push(Bond {
                    s: disks[di as usize].s,
                    d: [dr[0], dr[1]],
                    force: kn * delta,
                });
            }
        }
        let (mut dmin, mut dmax) = p
            .diameters
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
        if dmax <= dmin * (1.0 + 1e-9) {
            // one size: a narrow bar around it
            dmin /= 1.05;
            dmax *= 1.05;
        }
        let rattlers_drawn = disks.iter().filter(|d| d.rattler).count();
        Ok(Snapshot {
            cell,
            disks,
            bonds,
            d_range: (dmin, dmax),
            particles: p.len(),
            rattlers_drawn,
            rattlers_marked: flags.is_some(),
            kn: opts.contacts.unwrap_or(1.0),
            slab,
            title: opts.title.clone(),
            width: opts.width,
        })
    }

    /// The pixel geometry: the cell's bounding box fills the width left of the colour bar,
    /// at one scale in x and y.
    pub fn layout(&self) -> Layout {
        let (x0, x1, y0, y1) = self.cell.bounds();
        let plot_w = self.width - LEFT - GAP - BAR;
        let scale = plot_w as f64 / (x1 - x0);
        let plot_h = ((y1 - y0) * scale).round().max(1.0) as u32;
        // the colour bar and its legend need about 330 pixels
        let height = TOP + plot_h.max(330) + BOTTOM;
        Layout {
            width: self.width,
            height,
            left: LEFT,
            top: TOP,
            plot_w,
            plot_h,
            scale,
            x0,
            // keep the scale exact: the rounding of the height goes to the top edge
            y1: y0 + plot_h as f64 / scale,
        }
    }

    /// Colour of a disk.
    pub fn color(&self, d: &Disk) -> RGBColor {
        if d.rattler {
            RATTLER_COLOR
        } else {
            self.shade(d.diameter)
        }
    }

    /// Viridis shade of a diameter on the log scale of the colour bar.
    pub fn shade(&self, diameter: f64) -> RGBColor {
        let (a, b) = self.d_range;
        let t = ((diameter / a).ln() / (b / a).ln()).clamp(0.0, 1.0);
        ViridisRGB::get_color(t as f32)
    }

    fn largest_force(&self) -> f64 {
        self.bonds.iter().map(|b| b.force).fold(0.0, f64::max)
    }

    /// Width in pixels of the line of the largest force.
    fn max_line_px(&self, l: &Layout) -> f64 {
        let dmin = self
            .disks
            .iter()
            .map(|d| d.diameter)
            .fold(f64::INFINITY, f64::min);
        (0.5 * dmin * l.scale).clamp(2.0, 12.0)
    }

    /// Every copy of every disk that reaches into the cell, in pixels: `(cx, cy, r, disk)`.
    fn disk_images(&self, l: &Layout) -> Vec<(f64, f64, f64, u32)> {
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
    fn bond_images(&self, l: &Layout) -> Vec<[f64; 5]> {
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
    fn row_span(&self, l: &Layout, j: usize) -> Option<(f64, f64)> {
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

    /// Writes the picture; the format follows the extension (`.png` or `.svg`). Written to a
    /// temporary file beside `path` and renamed into place.
    pub fn save(&self, path: &Path) -> Result<Drawn> {
        super::register_fonts();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "png" => self.save_png(path),
            "svg" => self.save_svg(path),
            other => Err(Error::Param(format!(
                "{}: unknown picture format {other:?}; use a .png or .svg file name",
                path.display()
            ))),
        }
    }

    fn save_png(&self, path: &Path) -> Result<Drawn> {
        let (l, buf, drawn) = self.rasterize();
        let tmp = super::temp_sibling(path)?;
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
            return Err(super::plot_error(path, e));
        }
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            Error::io(path, e)
        })?;
        Ok(drawn)
    }

    fn save_svg(&self, path: &Path) -> Result<Drawn> {
        let l = self.layout();
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (l.width, l.height)).into_drawing_area();
            self.decorate(&root, &l)
                .map_err(|e| super::plot_error(path, e))?;
            root.present().map_err(|e| super::plot_error(path, e))?;
        }
        // the disks go first, under the axes and labels plotters drew
        let (body, drawn) = self.svg_body(&l);
        let at = text
            .find("<svg")
            .and_then(|k| text[k..].find('>').map(|e| k + e + 1))
            .ok_or_else(|| super::plot_error(path, "plotters wrote no <svg> element"))?;
        text.insert_str(at, &body);
        crate::output::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
        Ok(drawn)
    }

    fn svg_body(&self, l: &Layout) -> (String, Drawn) {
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
    fn corners(&self, l: &Layout) -> Vec<(f64, f64)> {
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]]
            .iter()
            .map(|&s| l.to_pixel(self.cell.point(s)))
            .collect()
    }

    /// Axes, cell outline, title, colour bar and legend, drawn over the disks.
    fn decorate<DB: DrawingBackend>(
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
            .x_label_formatter(&|v| super::tick(*v))
            .y_label_formatter(&|v| super::tick(*v))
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
                super::tick(v),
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
                format!("= {}", super::tick(self.largest_force())),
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
                format!("{} to {}", super::tick(s.z0), super::tick(s.z1)),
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
fn bar_ticks(dmin: f64, dmax: f64) -> Vec<f64> {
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

/// Integer shifts `n` for which `[s + n − e, s + n + e]` meets `[0, 1]`.
fn image_range(s: f64, e: f64) -> std::ops::RangeInclusive<i64> {
    span_range(s - e, s + e)
}

/// Integer shifts `n` for which `[lo + n, hi + n]` meets `[0, 1)`.
fn span_range(lo: f64, hi: f64) -> std::ops::RangeInclusive<i64> {
    let a = (-hi).ceil() as i64;
    let b = (1.0 - lo).ceil() as i64 - 1;
    a..=b.max(a - 1)
}

/// Bands of rows touched by pixel rows `[a, b]`.
fn band_range(a: f64, b: f64, bands: usize) -> std::ops::Range<usize> {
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
fn centres_in(a: f64, b: f64) -> (i64, i64) {
    ((a - 0.5).ceil() as i64, (b - 0.5).ceil() as i64)
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn paint_disk(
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
fn paint_segment(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::Cell;

    #[test]
    fn slab_strings() {
        assert_eq!(Slab::parse("1:2.5").unwrap(), Slab { z0: 1.0, z1: 2.5 });
        assert_eq!(Slab::parse(" 3 : 3 ").unwrap().mid(), 3.0);
        for bad in ["", "1", "2:1", "a:b", "1:2:3", "nan:1", "1:inf"] {
            let e = Slab::parse(bad).unwrap_err();
            assert!(e.contains("z0:z1"), "{bad}: {e}");
        }
    }

    #[test]
    fn image_ranges_cover_the_copies_that_reach_the_cell() {
        assert_eq!(image_range(0.5, 0.1), 0..=0);
        assert_eq!(image_range(0.05, 0.1), 0..=1);
        assert_eq!(image_range(0.95, 0.1), -1..=0);
        let r: Vec<i64> = image_range(0.5, 1.2).collect();
        assert_eq!(r, vec![-1, 0, 1]);
    }

    #[test]
    fn colour_bar_ticks() {
        assert_eq!(bar_ticks(1.0, 32.0), vec![1.0, 2.0, 5.0, 10.0, 20.0]);
        assert_eq!(bar_ticks(1.0, 5.0), vec![1.0, 2.0, 5.0]);
        assert_eq!(bar_ticks(1.0, 4.5), vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(bar_ticks(1.2, 1.3), vec![1.2, 1.3]);
    }

    #[test]
    fn band_ranges_stay_inside_the_picture() {
        assert_eq!(band_range(-5.0, 3.0, 4), 0..1);
        assert_eq!(band_range(40.0, 70.0, 4), 1..3);
        assert_eq!(band_range(200.0, 300.0, 4), 4..4);
        assert_eq!(band_range(-9.0, -2.0, 4), 0..0);
    }

    #[test]
    fn the_axes_plotters_draws_frame_the_rasterised_cell() {
        let cell = Cell::<2>::new(Vector::zeros(), Vector::<2>::new(10.0, 6.0), &[2.0]).unwrap();
        let p = Packing::new(cell, vec![Vector::<2>::new(3.0, 3.0)], vec![1.0]);
        let snap = Snapshot::new(&p, &SnapshotOptions::default()).unwrap();
        let l = snap.layout();
        let mut text = String::new();
        let root = SVGBackend::with_string(&mut text, (l.width, l.height)).into_drawing_area();
        let area = root.clone().shrink(
            (l.left - LEFT + 8, l.top),
            (l.plot_w + LEFT - 8, l.plot_h + BOTTOM - 8),
        );
        let chart = ChartBuilder::on(&area)
            .set_label_area_size(LabelAreaPosition::Left, LEFT - 8)
            .set_label_area_size(LabelAreaPosition::Bottom, BOTTOM - 8)
            .build_cartesian_2d(l.x0..l.x1(), l.y0()..l.y1)
            .unwrap();
        let (xr, yr) = chart.plotting_area().get_pixel_range();
        assert_eq!(xr, l.left as i32..(l.left + l.plot_w) as i32);
        assert_eq!(yr, l.top as i32..(l.top + l.plot_h) as i32);
        // x from −0 (no negative tilt) to lx + xy, at one scale on both axes
        assert!((l.scale - l.plot_w as f64 / 12.0).abs() < 1e-12);
        assert_eq!(l.plot_h, (6.0 * l.scale).round() as u32);
    }
}
