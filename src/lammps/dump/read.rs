//! The streaming frame reader: frames one after another from a file, a series or a
//! per-processor set.
//!
//! Each frame is read in two steps: the header ([`super::header`]: `ITEM:` lines and box) and
//! the atom rows ([`super::rows`]). Frames that are not wanted are skipped by counting
//! newlines, so seeking to the last frame of a long dump costs little more than reading it
//! from disk.

use std::path::{Path, PathBuf};

use super::bounds::DumpBox;
use super::frame::{Column, ColumnData, Frame, FrameInfo, Span, VECTOR_TRIPLETS};
use super::header::{read_header, Header};
use super::rows::{read_rows, reserve_cap, truncated, Sink};
use super::source::{self, FileSet, Stream};
use crate::error::{Error, Result};

/// Reads the frames of a dump one at a time (an [`Iterator`] of `Result<Frame>`).
///
/// A dump is a file (plain or gzip), a `dump.*` series of files ordered by timestep, or a
/// `dump.*.%` / `dump.%` per-processor set whose parts are read in lockstep and joined into
/// one frame per snapshot (rows in processor order).
pub struct DumpReader {
    /// Bytes of files already finished.
    done_bytes: u64,
    set: FileSet,
    next_group: usize,
    parts: Vec<Stream>,
    units: Option<String>,
    index: usize,
    failed: bool,
}

impl DumpReader {
    /// Opens a dump file, a `dump.*` series or a per-processor `dump.%` set.
    pub fn open(path: &Path) -> Result<DumpReader> {
        let set = source::resolve(path)?;
        Ok(DumpReader {
            done_bytes: 0,
            set,
            next_group: 0,
            parts: Vec::new(),
            units: None,
            index: 0,
            failed: false,
        })
    }

    /// A reader over bytes in memory (`name` labels errors); gzip is recognised.
    pub fn from_bytes(name: impl Into<PathBuf>, bytes: Vec<u8>) -> Result<DumpReader> {
        let s = source::open_bytes(name.into(), bytes)?;
        Ok(DumpReader {
            done_bytes: 0,
            set: FileSet { groups: vec![] },
            next_group: 0,
            parts: vec![s],
            units: None,
            index: 0,
            failed: false,
        })
    }

    /// Number of snapshot groups (files, or per-processor sets) behind this reader.
    pub fn file_count(&self) -> usize {
        self.set
            .groups
            .iter()
            .map(|g| g.len())
            .sum::<usize>()
            .max(1)
    }

    /// True when the dump (its open parts, or else its first file) is gzip-compressed.
    pub fn is_gzip_set(&self) -> Result<bool> {
        if !self.parts.is_empty() {
            return Ok(self.parts.iter().any(|p| p.gz));
        }
        match self.set.groups.first().and_then(|g| g.first()) {
            Some(p) => source::is_gzip_file(p),
            None => Ok(false),
        }
    }

    /// Uncompressed bytes consumed so far, in all files.
    pub fn total_bytes_read(&self) -> u64 {
        self.done_bytes + self.bytes_read()
    }

    /// Uncompressed bytes consumed so far in the open files.
    pub fn bytes_read(&self) -> u64 {
        self.parts.iter().map(|p| p.chunks.position()).sum()
    }

    /// Opens the next group of files when the current one is exhausted. False at the end.
    fn advance(&mut self) -> Result<bool> {
        if !self.parts.is_empty() {
            return Ok(true);
        }
        let Some(g) = self.set.groups.get(self.next_group) else {
            return Ok(false);
        };
        self.next_group += 1;
        self.parts = g
            .iter()
            .map(|p| source::open_file(p))
            .collect::<Result<_>>()?;
        Ok(true)
    }

    /// Reads the headers of the next frame from every part, or `None` at the end.
    fn headers(&mut self) -> Result<Option<Vec<Header>>> {
        loop {
            if !self.advance()? {
                return Ok(None);
            }
            let mut hs = Vec::with_capacity(self.parts.len());
            for k in 0..self.parts.len() {
                let h = read_header(&mut self.parts[k])?;
                hs.push(h);
            }
            if hs.iter().all(|h| h.is_none()) {
                self.done_bytes += self.bytes_read();
                self.parts.clear();
                continue;
            }
            if let Some(k) = hs.iter().position(|h| h.is_none()) {
                let other = hs.iter().position(|h| h.is_some()).unwrap_or(0);
                return Err(Error::parse(
                    &self.parts[k].path,
                    self.parts[k].chunks.line,
                    format!(
                        "this processor file ends while {} has another frame; the set is \
                         incomplete",
                        self.parts[other].path.display()
                    ),
                ));
            }
            let hs: Vec<Header> = hs.into_iter().map(|h| h.unwrap()).collect();
            for (k, h) in hs.iter().enumerate().skip(1) {
                let h0 = &hs[0];
                let what = if h.timestep != h0.timestep {
                    Some(format!(
                        "timestep {} (expected {})",
                        h.timestep, h0.timestep
                    ))
                } else if h.bbox != h0.bbox {
                    Some("a different box".to_string())
                } else if h.columns != h0.columns {
                    Some(format!(
                        "columns {} (expected {})",
                        h.columns.join(" "),
                        h0.columns.join(" ")
                    ))
                } else {
                    None
                };
                if let Some(w) = what {
                    return Err(Error::parse(
                        &self.parts[k].path,
                        h.atoms_line,
                        format!(
                            "processor file has {w} where {} has its frame: not parts of one \
                             snapshot",
                            self.parts[0].path.display()
                        ),
                    ));
                }
            }
            if hs[0].units.is_some() {
                self.units = hs[0].units.clone();
            }
            return Ok(Some(hs));
        }
    }

    /// Skips the next frame; returns its header, or `None` at the end.
    pub fn skip_frame(&mut self) -> Result<Option<FrameInfo>> {
        let Some(hs) = self.guard(|r| r.headers())? else {
            return Ok(None);
        };
        let mut natoms = 0;
        for (k, h) in hs.iter().enumerate() {
            let s = &mut self.parts[k];
            let got = s
                .chunks
                .skip_lines(h.natoms)
                .map_err(|e| Error::parse(&s.path, s.chunks.line, e.to_string()))?;
            if got < h.natoms {
                self.failed = true;
                return Err(truncated(&s.path, s.chunks.line, got, h));
            }
            natoms += h.natoms;
        }
        let h = &hs[0];
        let info = FrameInfo {
            index: self.index,
            units: h.units.clone(),
            time: h.time,
            timestep: h.timestep,
            natoms,
            bbox: h.bbox.clone(),
            columns: h.columns.clone(),
            path: self.parts[0].path.clone(),
            atoms_line: h.atoms_line,
        };
        self.index += 1;
        Ok(Some(info))
    }

    fn guard<T>(&mut self, f: impl FnOnce(&mut Self) -> Result<T>) -> Result<T> {
        let r = f(self);
        if r.is_err() {
            self.failed = true;
        }
        r
    }

    /// Reads the next frame, or `None` at the end.
    pub fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.failed {
            return Ok(None);
        }
        let r = self.read_frame();
        if r.is_err() {
            self.failed = true;
        }
        r
    }

    fn read_frame(&mut self) -> Result<Option<Frame>> {
        let Some(hs) = self.headers()? else {
            return Ok(None);
        };
        let total: u64 = hs.iter().map(|h| h.natoms).sum();
        let names = &hs[0].columns;
        // kinds from the names and the first row of the first part with atoms
        let mut first_row: Option<Vec<Vec<u8>>> = None;
        for (k, h) in hs.iter().enumerate() {
            if h.natoms > 0 {
                let s = &mut self.parts[k];
                let (path, line) = (s.path.clone(), s.chunks.line);
                if let Some(l) = s
                    .chunks
                    .peek_line()
                    .map_err(|e| Error::parse(&path, line, e.to_string()))?
                {
                    first_row = Some(
                        l.split(|b| matches!(b, b' ' | b'\t' | b'\r'))
                            .filter(|t| !t.is_empty())
                            .map(|t| t.to_vec())
                            .collect(),
                    );
                }
                break;
            }
        }
        let cap = reserve_cap(total, &self.parts, names.len());
        let mut sinks: Vec<Sink> = names
            .iter()
            .enumerate()
            .map(|(c, name)| {
                let tok = first_row.as_ref().and_then(|r| r.get(c));
                Sink::for_column(name, tok.map(|t| t.as_slice()), cap)
            })
            .collect();
        let mut spans = Vec::with_capacity(hs.len());
        for (k, h) in hs.iter().enumerate() {
            let s = &mut self.parts[k];
            spans.push(Span {
                path: s.path.clone(),
                first_line: s.chunks.line,
                rows: h.natoms as usize,
            });
            read_rows(s, h, names, &mut sinks)?;
        }
        let h0 = &hs[0];
        let mut columns: Vec<Column> = names
            .iter()
            .zip(sinks)
            .map(|(n, s)| Column {
                name: n.clone(),
                data: s.into_data(),
            })
            .collect();
        let mut frame_box = h0.bbox.clone();
        if frame_box.general.is_some() {
            rotate_general(&frame_box, &mut columns)
                .map_err(|m| Error::parse(&self.parts[0].path, h0.atoms_line, m))?;
            frame_box.style = super::bounds::BoxStyle::General;
        }
        let frame = Frame {
            index: self.index,
            units: h0.units.clone().or_else(|| self.units.clone()),
            time: h0.time,
            timestep: h0.timestep,
            bbox: frame_box,
            columns,
            spans,
            atoms_line: h0.atoms_line,
        };
        check_unique_ids(&frame)?;
        self.index += 1;
        Ok(Some(frame))
    }

    /// Counts the remaining frames (by skipping them).
    pub fn count(mut self) -> Result<usize> {
        let mut n = 0;
        while self.skip_frame()?.is_some() {
            n += 1;
        }
        Ok(n)
    }
}

impl Iterator for DumpReader {
    type Item = Result<Frame>;
    fn next(&mut self) -> Option<Result<Frame>> {
        self.next_frame().transpose()
    }
}

/// Rotates the vector columns of a general-triclinic frame onto the restricted cell.
fn rotate_general(b: &DumpBox, cols: &mut [Column]) -> std::result::Result<(), String> {
    let find = |cols: &[Column], n: &str| cols.iter().position(|c| c.name == n);
    let mut triplets: Vec<([&str; 3], bool)> =
        vec![(["x", "y", "z"], true), (["xu", "yu", "zu"], true)];
    triplets.extend(VECTOR_TRIPLETS.iter().map(|t| (*t, false)));
    for (names, point) in triplets {
        let idx: Vec<Option<usize>> = names.iter().map(|n| find(cols, n)).collect();
        let present = idx.iter().filter(|i| i.is_some()).count();
        if present == 0 {
            continue;
        }
        if present < 3 {
            return Err(format!(
                "a general triclinic dump needs all of {} to rotate them onto the LAMMPS cell",
                names.join(" ")
            ));
        }
        let idx: Vec<usize> = idx.into_iter().map(|i| i.unwrap()).collect();
        let mut v: Vec<Vec<f64>> = Vec::with_capacity(3);
        for &i in &idx {
            match &cols[i].data {
                ColumnData::Float(x) => v.push(x.clone()),
                ColumnData::Int(x) => v.push(x.iter().map(|&a| a as f64).collect()),
                ColumnData::Str(_) => {
                    return Err(format!(
                        "column {} holds text, expected numbers",
                        cols[i].name
                    ))
                }
            }
        }
        for r in 0..v[0].len() {
            let p = [v[0][r], v[1][r], v[2][r]];
            let q = if point {
                b.rotate_point(p)
            } else {
                b.rotate_vector(p)
            };
            for a in 0..3 {
                v[a][r] = q[a];
            }
        }
        for (a, &i) in idx.iter().enumerate() {
            cols[i].data = ColumnData::Float(std::mem::take(&mut v[a]));
        }
    }
    Ok(())
}

/// Refuses a frame in which an id appears twice, naming both lines.
fn check_unique_ids(f: &Frame) -> Result<()> {
    let Some(ids) = f.ids() else { return Ok(()) };
    let n = ids.len();
    if n < 2 {
        return Ok(());
    }
    let (lo, hi) = ids
        .iter()
        .fold((i64::MAX, i64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    let span = (hi as i128 - lo as i128) as u128;
    let dup: Option<i64> = if span < 8 * n as u128 + 64 {
        let mut bits = vec![0u64; (span as usize >> 6) + 1];
        let mut d = None;
        for &x in ids {
            let k = (x - lo) as usize;
            let (w, m) = (k >> 6, 1u64 << (k & 63));
            if bits[w] & m != 0 {
                d = Some(x);
                break;
            }
            bits[w] |= m;
        }
        d
    } else {
        let mut s = ids.to_vec();
        s.sort_unstable();
        s.windows(2).find(|w| w[0] == w[1]).map(|w| w[0])
    };
    if let Some(id) = dup {
        let rows: Vec<usize> = ids
            .iter()
            .enumerate()
            .filter(|(_, &x)| x == id)
            .map(|(i, _)| i)
            .take(2)
            .collect();
        let (p1, l1) = f.line_of(rows[0]);
        let (p2, l2) = f.line_of(rows[1]);
        let first = if p1 == p2 {
            format!("line {l1}")
        } else {
            format!("{}:{l1}", p1.display())
        };
        return Err(Error::parse(
            p2,
            l2,
            format!(
                "atom id {id} appears twice in the frame at timestep {} (also at {first}); ids \
                 must be unique",
                f.timestep
            ),
        ));
    }
    Ok(())
}
