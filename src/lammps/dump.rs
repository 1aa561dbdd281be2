//! LAMMPS text dumps (being written: the streaming reader and the writer).

use std::path::Path;

use crate::error::{Error, Result};
use crate::packing::AnyPacking;

/// One dump frame as a packing, with the per-atom columns the packing does not model
/// (rattler flags, contact counts, ...) in the packing's particle order.
pub struct FramePacking {
    pub packing: AnyPacking,
    pub timestep: u64,
    pub extra: Vec<(String, Vec<f64>)>,
}

/// Reads frame `frame` (0-based; `None` = last) of the dump at `path` as a packing.
pub fn read_packing(
    path: &Path,
    _frame: Option<usize>,
    _dim: Option<usize>,
) -> Result<FramePacking> {
    Err(Error::External(format!(
        "{}: dump reading is not available in this build yet",
        path.display()
    )))
}

/// Number of frames in the dump at `path`.
pub fn count_frames(path: &Path) -> Result<usize> {
    Err(Error::External(format!(
        "{}: dump reading is not available in this build yet",
        path.display()
    )))
}

/// Writes one frame in `dump custom` text format: `id type diameter x y z` (plus `vx vy vz`
/// when the packing has velocities, plus `extra` columns, e.g. rattler flags for OVITO). The
/// box header is orthogonal (`pp pp pp`) for an untilted cell and restricted triclinic
/// (`xy xz yz pp pp pp`, bounding-box bounds) otherwise; 2d frames have z = 0 and
/// `zlo zhi = −0.5 0.5`, as LAMMPS writes them.
pub fn write_frame<const D: usize, W: std::io::Write>(
    w: &mut W,
    packing: &crate::packing::Packing<D>,
    timestep: u64,
    extra: &[(&str, &[f64])],
) -> std::io::Result<()> {
    use crate::output::push_f64;
    let c = &packing.cell;
    let n = packing.len();
    let mut s = String::with_capacity(256);
    s.push_str(&format!(
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{n}\n"
    ));
    let lo = |a: usize| if a < D { c.lo()[a] } else { -0.5 };
    let hi = |a: usize| if a < D { c.hi()[a] } else { 0.5 };
    let tilt = |i: usize, j: usize| if j < D { c.tilt(i, j) } else { 0.0 };
    if c.is_orthogonal() {
        s.push_str("ITEM: BOX BOUNDS pp pp pp\n");
        for a in 0..3 {
            push_f64(&mut s, lo(a));
            s.push(' ');
            push_f64(&mut s, hi(a));
            s.push('\n');
        }
    } else {
        let (xy, xz, yz) = (tilt(0, 1), tilt(0, 2), tilt(1, 2));
        let xlo_b = lo(0) + 0f64.min(xy).min(xz).min(xy + xz);
        let xhi_b = hi(0) + 0f64.max(xy).max(xz).max(xy + xz);
        let ylo_b = lo(1) + 0f64.min(yz);
        let yhi_b = hi(1) + 0f64.max(yz);
        s.push_str("ITEM: BOX BOUNDS xy xz yz pp pp pp\n");
        for (a, b, t) in [(xlo_b, xhi_b, xy), (ylo_b, yhi_b, xz), (lo(2), hi(2), yz)] {
            push_f64(&mut s, a);
            s.push(' ');
            push_f64(&mut s, b);
            s.push(' ');
            push_f64(&mut s, t);
            s.push('\n');
        }
    }
    s.push_str("ITEM: ATOMS id type diameter x y z");
    if packing.velocities.is_some() {
        s.push_str(" vx vy vz");
    }
    for (name, col) in extra {
        assert_eq!(col.len(), n, "extra column {name} has the wrong length");
        s.push(' ');
        s.push_str(name);
    }
    s.push('\n');
    w.write_all(s.as_bytes())?;
    for i in 0..n {
        s.clear();
        s.push_str(&format!("{} {} ", packing.ids[i], packing.types[i]));
        push_f64(&mut s, packing.diameters[i]);
        for a in 0..3 {
            s.push(' ');
            push_f64(&mut s, if a < D { packing.positions[i][a] } else { 0.0 });
        }
        if let Some(v) = &packing.velocities {
            for a in 0..3 {
                s.push(' ');
                push_f64(&mut s, if a < D { v[i][a] } else { 0.0 });
            }
        }
        for (_, col) in extra {
            s.push(' ');
            push_f64(&mut s, col[i]);
        }
        s.push('\n');
        w.write_all(s.as_bytes())?;
    }
    Ok(())
}

/// Writes a one-frame dump file atomically (see [`write_frame`]).
pub fn write_dump<const D: usize>(
    path: &Path,
    packing: &crate::packing::Packing<D>,
    timestep: u64,
    extra: &[(&str, &[f64])],
) -> Result<()> {
    crate::output::write_atomic(path, |w| write_frame(w, packing, timestep, extra))
}
