//! Writing dumps: `dump custom` text LAMMPS, OVITO and pandas read, with shortest round-trip
//! floats (what `%.17g` guarantees, in fewer digits), so a frame reads back bit for bit.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use flate2::write::GzEncoder;

use super::bounds::DumpBox;
use crate::error::{Error, Result};
use crate::output::push_f64;
use crate::packing::Packing;

/// Writes one frame in `dump custom` text format: `id type diameter x y z`, then `ix iy iz`
/// when the packing has image flags, `vx vy vz` when it has velocities, `density` when any
/// density differs from 1, then the `extra` columns (rattler flags, contact counts … so OVITO
/// can colour by them). The box header is orthogonal (`pp pp pp`) for an untilted cell and
/// restricted triclinic (`xy xz yz pp pp pp`, bounding-box bounds) otherwise; 2d frames have
/// z = 0 and `zlo zhi = −0.5 0.5`, as LAMMPS writes them.
pub fn write_frame<const D: usize, W: Write>(
    w: &mut W,
    packing: &Packing<D>,
    timestep: u64,
    extra: &[(&str, &[f64])],
) -> std::io::Result<()> {
    let n = packing.len();
    for (name, col) in extra {
        if col.len() != n {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("extra column {name} has {} values for {n} atoms", col.len()),
            ));
        }
        if name.is_empty() || name.bytes().any(|b| b.is_ascii_whitespace()) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("extra column name {name:?} must be one word"),
            ));
        }
    }
    let b = DumpBox::from_cell(&packing.cell);
    let mut s = String::with_capacity(1 << 16);
    s.push_str(&format!(
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{n}\n"
    ));
    let line = |s: &mut String, v: &[f64]| {
        for (k, x) in v.iter().enumerate() {
            if k > 0 {
                s.push(' ');
            }
            push_f64(s, *x);
        }
        s.push('\n');
    };
    if packing.cell.is_orthogonal() {
        s.push_str("ITEM: BOX BOUNDS pp pp pp\n");
        for a in 0..3 {
            line(&mut s, &[b.lo[a], b.hi[a]]);
        }
    } else {
        let (lo_b, hi_b) = b.bounding();
        // the bounding box must give the cell back: a tilt so many times the length it leans
        // on that the length drowns in rounding cannot be written this way
        let lengths = b.lengths();
        let ok = DumpBox::from_bounding(lo_b, hi_b, b.tilt, vec![]).is_ok_and(|c| {
            (0..3).all(|a| (c.lengths()[a] - lengths[a]).abs() <= 1e-9 * lengths[a])
        });
        if !ok {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "tilts xy xz yz = {:?} dwarf the lengths {:?}: a dump's bounding box cannot \
                     hold this cell to 1e-9; write a data file instead",
                    b.tilt, lengths
                ),
            ));
        }
        s.push_str("ITEM: BOX BOUNDS xy xz yz pp pp pp\n");
        for a in 0..3 {
            line(&mut s, &[lo_b[a], hi_b[a], b.tilt[a]]);
        }
    }
    s.push_str("ITEM: ATOMS id type diameter x y z");
    if packing.images.is_some() {
        s.push_str(" ix iy iz");
    }
    if packing.velocities.is_some() {
        s.push_str(" vx vy vz");
    }
    let densities = packing.densities.iter().any(|&r| r != 1.0);
    if densities {
        s.push_str(" density");
    }
    for (name, _) in extra {
        s.push(' ');
        s.push_str(name);
    }
    s.push('\n');
    use std::fmt::Write as _;
    for i in 0..n {
        let _ = write!(s, "{} {} ", packing.ids[i], packing.types[i]);
        push_f64(&mut s, packing.diameters[i]);
        for a in 0..3 {
            s.push(' ');
            push_f64(&mut s, if a < D { packing.positions[i][a] } else { 0.0 });
        }
        if let Some(im) = &packing.images {
            for a in 0..3 {
                let _ = write!(s, " {}", if a < D { im[i][a] } else { 0 });
            }
        }
        if let Some(v) = &packing.velocities {
            for a in 0..3 {
                s.push(' ');
                push_f64(&mut s, if a < D { v[i][a] } else { 0.0 });
            }
        }
        if densities {
            s.push(' ');
            push_f64(&mut s, packing.densities[i]);
        }
        for (_, col) in extra {
            s.push(' ');
            push_f64(&mut s, col[i]);
        }
        s.push('\n');
        if s.len() > (1 << 16) - 1024 {
            w.write_all(s.as_bytes())?;
            s.clear();
        }
    }
    w.write_all(s.as_bytes())
}

/// Writes a one-frame dump file atomically (see [`write_frame`]); a name ending in `.gz` is
/// gzip-compressed.
pub fn write_dump<const D: usize>(
    path: &Path,
    packing: &Packing<D>,
    timestep: u64,
    extra: &[(&str, &[f64])],
) -> Result<()> {
    let mut w = DumpWriter::create(path)?;
    w.push(packing, timestep, extra)?;
    w.finish()
}

enum Sink {
    Plain(BufWriter<fs::File>),
    // boxed: the encoder's state is large beside a plain writer
    Gz(Box<GzEncoder<BufWriter<fs::File>>>),
}

/// A multi-frame dump written to a temporary file beside `path` and renamed over it by
/// [`DumpWriter::finish`]: readers never see a half-written dump, and dropping the writer
/// without finishing leaves the old file (or none). A name ending in `.gz` is compressed.
pub struct DumpWriter {
    path: PathBuf,
    tmp: Option<tempfile::TempPath>,
    sink: Option<Sink>,
    frames: usize,
}

impl DumpWriter {
    /// Starts a dump at `path`.
    pub fn create(path: &Path) -> Result<DumpWriter> {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let tmp = crate::output::temp_beside(path, dir).map_err(|e| {
            let msg = format!("cannot write in output folder {}: {e}", dir.display());
            Error::io(path, std::io::Error::new(e.kind(), msg))
        })?;
        let (file, tmp) = tmp.into_parts();
        let bw = BufWriter::with_capacity(1 << 20, file);
        let sink = if path.to_string_lossy().ends_with(".gz") {
            Sink::Gz(Box::new(GzEncoder::new(bw, flate2::Compression::new(6))))
        } else {
            Sink::Plain(bw)
        };
        Ok(DumpWriter {
            path: path.to_path_buf(),
            tmp: Some(tmp),
            sink: Some(sink),
            frames: 0,
        })
    }

    /// Appends a frame.
    pub fn push<const D: usize>(
        &mut self,
        packing: &Packing<D>,
        timestep: u64,
        extra: &[(&str, &[f64])],
    ) -> Result<()> {
        let r = match self.sink.as_mut() {
            Some(Sink::Plain(w)) => write_frame(w, packing, timestep, extra),
            Some(Sink::Gz(w)) => write_frame(w, packing, timestep, extra),
            None => unreachable!("DumpWriter used after finish"),
        };
        r.map_err(|e| Error::io(&self.path, e))?;
        self.frames += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Flushes, syncs and renames the dump into place.
    pub fn finish(mut self) -> Result<()> {
        let file = match self.sink.take() {
            Some(Sink::Plain(w)) => w.into_inner().map_err(|e| e.into_error()),
            Some(Sink::Gz(w)) => w
                .finish()
                .and_then(|bw| bw.into_inner().map_err(|e| e.into_error())),
            None => unreachable!(),
        }
        .map_err(|e| Error::io(&self.path, e))?;
        file.sync_all().map_err(|e| Error::io(&self.path, e))?;
        drop(file);
        let tmp = self.tmp.take().unwrap();
        tmp.persist(&self.path)
            .map_err(|e| Error::io(&self.path, e.error))?;
        Ok(())
    }
}
