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

use plotters::prelude::*;
use rayon::prelude::*;

use crate::cell::Vector;
use crate::contacts::{ContactNetwork, Rattlers};
use crate::error::{Error, Result};
use crate::packing::Packing;

mod raster;
mod render;
#[cfg(test)]
mod tests;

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
}
