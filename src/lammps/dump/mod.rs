//! LAMMPS text dumps: a streaming reader that gets the box right in every variant, and a
//! writer.
//!
//! Reading ([`DumpReader`], an iterator of [`Frame`]) goes one frame at a time through a
//! window of a few MiB (a plain file of 1 MiB or more is mapped and parsed in place, its pages
//! released behind the parse; other sources are read into a reusable block buffer), so a file
//! of any length costs the memory of one frame. It handles
//! `ITEM: UNITS`, `ITEM: TIME`, `ITEM: TIMESTEP`, `ITEM: NUMBER OF ATOMS` (zero, and changing
//! between frames), every form of `ITEM: BOX BOUNDS` (see [`bounds`]: orthogonal, restricted
//! triclinic with its bounding box, general triclinic `abc origin`, pre-2009 without flags)
//! and `ITEM: ATOMS` with any columns in any order: coordinates `x`, `xs` (scaled, with tilt:
//! `x = lo + H s`), `xu` and `xsu` (unwrapped), image flags (unwrapping with tilt:
//! `xu = x + H n`), `radius` or `diameter`, text columns (`element`, type labels) and any
//! renamed (`dump_modify colname`) column. Files may be gzip (decompressed on a thread of
//! their own), hold many frames, or be LAMMPS file sets: `dump.*` (one file per snapshot,
//! ordered by timestep) and `dump.*.%` / `dump.%` (one file per processor, joined into one
//! frame). Rows keep file order ([`Frame::sort_by_id`] sorts them).
//!
//! Nothing is ever guessed: a truncated frame, a wrong column count, a non-number, NaN or
//! infinity, a missing section, a tilt larger than the bounding box allows, a duplicate id —
//! each is an error naming the file, the line and what was expected, and a frame is returned
//! whole or not at all.

pub mod bounds;
mod frame;
mod header;
mod number;
mod read;
mod rows;
mod source;
mod write;

use std::path::Path;

pub use bounds::{BoxStyle, DumpBox, GeneralBox};
pub use frame::{
    Column, ColumnData, CoordinateSource, Coordinates, ExtraColumns, Frame, FrameInfo,
    FramePacking, Span,
};
pub use read::DumpReader;
pub use write::{write_dump, write_frame, DumpWriter};

use crate::error::{Error, Result};

/// Reads frame `frame` (0-based; `None` = last) of the dump at `path` as a packing of
/// dimension `dim` (`None`: detected, see [`Frame::detect_dimension`]).
pub fn read_packing(path: &Path, frame: Option<usize>, dim: Option<usize>) -> Result<FramePacking> {
    read_frame(path, frame)?.to_packing(dim)
}

/// The 0-based index of frame `requested` in a dump of `n` frames: negative counts from the
/// end (`-1` is the last). The one place a `--frame` is resolved.
pub fn resolve_frame(path: &Path, requested: i64, n: usize) -> Result<usize> {
    let k = if requested < 0 {
        n as i64 + requested
    } else {
        requested
    };
    if k < 0 || k as usize >= n {
        return Err(frame_out_of_range(path, requested, n));
    }
    Ok(k as usize)
}

fn frame_out_of_range(path: &Path, requested: i64, n: usize) -> Error {
    Error::Param(format!(
        "--frame {requested}: {} has only {n} frames (0-based; -1 is the last)",
        path.display()
    ))
}

/// Reads frame `frame` of the dump at `path` (0-based, negative from the end; `None` = the
/// last) with all its columns.
pub fn read_frame_at(path: &Path, frame: Option<i64>) -> Result<Frame> {
    match frame {
        None => read_frame(path, None),
        Some(k) if k >= 0 => read_frame(path, Some(k as usize)),
        Some(k) => read_frame(path, Some(resolve_frame(path, k, count_frames(path)?)?)),
    }
}

/// Reads frame `frame` (0-based; `None` = last) with all its columns.
pub fn read_frame(path: &Path, frame: Option<usize>) -> Result<Frame> {
    let k = match frame {
        Some(k) => k,
        None => {
            let r = DumpReader::open(path)?;
            if r.is_gzip_set()? {
                // inflating twice would cost more than parsing every frame once
                let mut last = None;
                for f in DumpReader::open(path)? {
                    last = Some(f?);
                }
                return last.ok_or_else(|| no_frames(path));
            }
            let n = r.count()?;
            if n == 0 {
                return Err(no_frames(path));
            }
            n - 1
        }
    };
    let mut r = DumpReader::open(path)?;
    for i in 0..k {
        if r.skip_frame()?.is_none() {
            return Err(frame_out_of_range(path, k as i64, i));
        }
    }
    let mut f = r
        .next_frame()?
        .ok_or_else(|| frame_out_of_range(path, k as i64, k))?;
    f.index = k;
    Ok(f)
}

fn no_frames(path: &Path) -> Error {
    Error::parse(
        path,
        1,
        "no frames: expected ITEM: TIMESTEP … ITEM: ATOMS (a LAMMPS dump atom or dump custom)",
    )
}

/// Number of frames in the dump at `path`.
pub fn count_frames(path: &Path) -> Result<usize> {
    DumpReader::open(path)?.count()
}

/// Headers of every frame (atoms skipped, not parsed).
pub fn scan(path: &Path) -> Result<Vec<FrameInfo>> {
    let mut r = DumpReader::open(path)?;
    let mut out = Vec::new();
    while let Some(h) = r.skip_frame()? {
        out.push(h);
    }
    Ok(out)
}

/// Bytes on disk of the dump at `path` (all files of a set).
pub fn file_bytes(path: &Path) -> Result<u64> {
    let set = source::resolve(path)?;
    let mut n = 0;
    for p in set.groups.iter().flatten() {
        n += std::fs::metadata(p).map_err(|e| Error::io(p, e))?.len();
    }
    Ok(n)
}

#[cfg(test)]
mod tests;
