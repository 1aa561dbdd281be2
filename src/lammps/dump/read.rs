//! The streaming frame reader.
//!
//! Each frame is read in two steps: the header (`ITEM:` lines and box, parsed with nom) and
//! the atom rows. Column kinds are decided once per frame from the names and the first row;
//! the row loop then walks each line's bytes once, with fast-float2 for floats and a plain
//! digit loop for integers, appending to one vector per column. Frames that are not wanted are
//! skipped by counting newlines, so seeking to the last frame of a long dump costs little more
//! than reading it from disk.

use std::path::{Path, PathBuf};

use super::bounds::DumpBox;
use super::frame::{
    int_by_name, numeric_by_name, text_by_name, Column, ColumnData, Frame, FrameInfo, Span,
    VECTOR_TRIPLETS,
};
use super::header::{self, Item};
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

/// A parsed frame header.
struct Header {
    units: Option<String>,
    time: Option<f64>,
    timestep: u64,
    natoms: u64,
    bbox: DumpBox,
    columns: Vec<String>,
    atoms_line: u64,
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
                let carried = self.units.clone();
                let h = read_header(&mut self.parts[k], carried)?;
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

/// How many rows to reserve: the header's count, unless the file is too small to hold it
/// (a corrupt count must not exhaust memory before the rows disagree with it).
fn reserve_cap(total: u64, parts: &[Stream], ncols: usize) -> usize {
    // each row needs at least two bytes per column ("1 " … "1\n")
    let room: Option<u64> = parts
        .iter()
        .map(|p| {
            p.size
                .map(|s| s.saturating_sub(p.chunks.position()) / (2 * ncols.max(1) as u64))
        })
        .sum();
    total.min(room.unwrap_or(1 << 24)).min(1 << 28) as usize
}

fn truncated(path: &Path, line: u64, got: u64, h: &Header) -> Error {
    Error::parse(
        path,
        line,
        format!(
            "the file ends after {got} of {} atom lines of the frame at timestep {} (ITEM: ATOMS \
             at line {}): the frame is truncated",
            h.natoms, h.timestep, h.atoms_line
        ),
    )
}

fn text(b: &[u8]) -> String {
    let s = String::from_utf8_lossy(b);
    let s = s.trim();
    if s.chars().count() > 80 {
        format!("{}…", s.chars().take(80).collect::<String>())
    } else {
        s.to_string()
    }
}

/// Reads a frame header; `None` at a clean end of the stream.
fn read_header(s: &mut Stream, carried_units: Option<String>) -> Result<Option<Header>> {
    let _ = carried_units;
    let mut units = None;
    let mut time = None;
    let mut timestep = None;
    let mut natoms = None;
    let mut bbox: Option<DumpBox> = None;
    let mut seen: Vec<Item> = Vec::new();
    let mut first_item_line = 0;
    let io = |s: &Stream, e: std::io::Error| Error::parse(&s.path, s.chunks.line, e.to_string());
    loop {
        let line_no = s.chunks.line;
        let Some((a, b)) = s.chunks.next_line().map_err(|e| io(s, e))? else {
            if seen.is_empty() {
                return Ok(None);
            }
            return Err(Error::parse(
                &s.path,
                line_no,
                format!(
                    "the file ends inside a frame header (started at line {first_item_line}); \
                     expected {}",
                    expected_next(&seen)
                ),
            ));
        };
        let line = &s.chunks.buf[a..b];
        if header::trim(line).is_empty() && seen.is_empty() {
            continue;
        }
        let (item, words) = match header::item(line) {
            None => {
                return Err(Error::parse(
                    &s.path,
                    line_no,
                    format!("expected {}, found {:?}", expected_next(&seen), text(line)),
                ))
            }
            Some(Err(other)) => {
                let hint = if other.starts_with("ENTRIES") || other.starts_with("NUMBER OF ENTRIES")
                {
                    " (this is a dump local, which holds no atoms)"
                } else {
                    ""
                };
                return Err(Error::parse(
                    &s.path,
                    line_no,
                    format!(
                        "unknown section {:?}{hint}; expected {}",
                        format!("ITEM: {}", text(other.as_bytes())),
                        expected_next(&seen)
                    ),
                ));
            }
            Some(Ok((it, w))) => (it, w.iter().map(|w| text(w)).collect::<Vec<String>>()),
        };
        if seen.is_empty() {
            first_item_line = line_no;
        }
        if seen.contains(&item) {
            return Err(Error::parse(
                &s.path,
                line_no,
                format!(
                    "{} appears twice in the frame that starts at line {first_item_line}; \
                     expected {}",
                    item.name(),
                    expected_next(&seen)
                ),
            ));
        }
        seen.push(item);
        match item {
            Item::Units | Item::Time | Item::Timestep | Item::NumberOfAtoms => {
                if !words.is_empty() {
                    return Err(Error::parse(
                        &s.path,
                        line_no,
                        format!(
                            "unexpected words after {}: {}",
                            item.name(),
                            words.join(" ")
                        ),
                    ));
                }
                let vl = s.chunks.line;
                let Some((a, b)) = s.chunks.next_line().map_err(|e| io(s, e))? else {
                    return Err(Error::parse(
                        &s.path,
                        vl,
                        format!("the file ends after {}; expected its value", item.name()),
                    ));
                };
                let v = &s.chunks.buf[a..b];
                let bad = |what: &str| {
                    Error::parse(
                        &s.path,
                        vl,
                        format!("{}: expected {what}, found {:?}", item.name(), text(v)),
                    )
                };
                match item {
                    Item::Units => {
                        let w = header::trim(v);
                        if w.is_empty() || w.iter().any(|b| b.is_ascii_whitespace()) {
                            return Err(bad("one unit style (lj, real, metal, si …)"));
                        }
                        units = Some(text(w));
                    }
                    Item::Time => {
                        let t = header::floats(v)
                            .filter(|t| t.len() == 1)
                            .ok_or_else(|| bad("a number"))?[0];
                        if !t.is_finite() {
                            return Err(bad("a finite time"));
                        }
                        time = Some(t);
                    }
                    Item::Timestep => {
                        timestep =
                            Some(header::count(v).ok_or_else(|| bad("a non-negative integer"))?)
                    }
                    _ => {
                        natoms = Some(
                            header::count(v)
                                .ok_or_else(|| bad("a non-negative integer atom count"))?,
                        )
                    }
                }
            }
            Item::BoxBounds => {
                bbox = Some(read_box(s, line_no, &words)?);
            }
            Item::Atoms => {
                for (req, name) in [
                    (timestep.is_some(), Item::Timestep),
                    (natoms.is_some(), Item::NumberOfAtoms),
                    (bbox.is_some(), Item::BoxBounds),
                ] {
                    if !req {
                        return Err(Error::parse(
                            &s.path,
                            line_no,
                            format!(
                                "missing section {} before ITEM: ATOMS (frame starts at line \
                                 {first_item_line})",
                                name.name()
                            ),
                        ));
                    }
                }
                for (k, w) in words.iter().enumerate() {
                    if words[..k].contains(w) {
                        return Err(Error::parse(
                            &s.path,
                            line_no,
                            format!(
                                "column {w} appears twice in ITEM: ATOMS; give each column its \
                                 own name (dump_modify colname)"
                            ),
                        ));
                    }
                }
                let natoms = natoms.unwrap_or(0);
                if words.is_empty() && natoms > 0 {
                    return Err(Error::parse(
                        &s.path,
                        line_no,
                        "ITEM: ATOMS names no columns; expected e.g. `ITEM: ATOMS id type x y z`",
                    ));
                }
                return Ok(Some(Header {
                    units,
                    time,
                    timestep: timestep.unwrap_or(0),
                    natoms,
                    bbox: bbox.unwrap(),
                    columns: words,
                    atoms_line: line_no,
                }));
            }
        }
    }
}

fn expected_next(seen: &[Item]) -> String {
    if seen.is_empty() {
        return "ITEM: TIMESTEP (or ITEM: UNITS / ITEM: TIME) to start a frame".into();
    }
    let missing: Vec<&str> = [Item::Timestep, Item::NumberOfAtoms, Item::BoxBounds]
        .iter()
        .filter(|i| !seen.contains(i))
        .map(|i| i.name())
        .collect();
    if missing.is_empty() {
        "ITEM: ATOMS".into()
    } else {
        missing.join(", ")
    }
}

fn read_box(s: &mut Stream, line_no: u64, words: &[String]) -> Result<DumpBox> {
    let w: Vec<&str> = words.iter().map(|s| s.as_str()).collect();
    let (style, flags): (usize, &[&str]) = match w.as_slice() {
        ["abc", "origin", rest @ ..] => (4, rest),
        ["xy", "xz", "yz", rest @ ..] => (3, rest),
        rest => (2, rest),
    };
    // only the plain form predates boundary flags; `xy xz yz` and `abc origin` always carry them
    let pre2009 = flags.is_empty() && style == 2;
    if !pre2009 && flags.len() != 3 {
        return Err(Error::parse(
            &s.path,
            line_no,
            format!(
                "ITEM: BOX BOUNDS has {} boundary flags ({}); expected three, e.g. `pp pp pp`",
                flags.len(),
                flags.join(" ")
            ),
        ));
    }
    for f in flags {
        let ok = f.len() == 2 && f.bytes().all(|b| matches!(b, b'p' | b'f' | b's' | b'm'));
        if !ok {
            return Err(Error::parse(
                &s.path,
                line_no,
                format!(
                    "boundary flag {f:?} in ITEM: BOX BOUNDS is not one of p f s m pairs (e.g. \
                     pp, fs)"
                ),
            ));
        }
    }
    let mut rows = Vec::with_capacity(3);
    for k in 0..3 {
        let ln = s.chunks.line;
        let Some((a, b)) = s
            .chunks
            .next_line()
            .map_err(|e| Error::parse(&s.path, ln, e.to_string()))?
        else {
            return Err(Error::parse(
                &s.path,
                ln,
                format!("the file ends after {k} of the 3 BOX BOUNDS lines"),
            ));
        };
        let line = &s.chunks.buf[a..b];
        let want = if pre2009 { 0 } else { style };
        let what = match style {
            4 => "4 numbers (edge vector and origin component)",
            3 => "3 numbers (lo_bound hi_bound tilt)",
            _ => "2 numbers (lo hi)",
        };
        let v = header::floats(line).ok_or_else(|| {
            Error::parse(
                &s.path,
                ln,
                format!("box line: expected {what}, found {:?}", text(line)),
            )
        })?;
        if (want != 0 && v.len() != want) || (want == 0 && !(2..=3).contains(&v.len())) {
            return Err(Error::parse(
                &s.path,
                ln,
                format!(
                    "box line has {} numbers, expected {what}: {:?}",
                    v.len(),
                    text(line)
                ),
            ));
        }
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            return Err(Error::parse(
                &s.path,
                ln,
                format!("box line holds {x}, expected finite numbers"),
            ));
        }
        rows.push((ln, v));
    }
    let flags: Vec<String> = flags.iter().map(|s| s.to_string()).collect();
    let geo = |e: Error| Error::parse(&s.path, rows[0].0, format!("ITEM: BOX BOUNDS: {e}"));
    let col = |k: usize| [rows[0].1[k], rows[1].1[k], rows[2].1[k]];
    if style == 4 {
        let r = |i: usize| [rows[i].1[0], rows[i].1[1], rows[i].1[2]];
        return DumpBox::from_general(r(0), r(1), r(2), col(3), flags).map_err(geo);
    }
    let tilted = style == 3 || rows.iter().all(|r| r.1.len() == 3);
    let want = if tilted { 3 } else { 2 };
    if rows.iter().any(|r| r.1.len() != want) {
        return Err(Error::parse(
            &s.path,
            line_no,
            "box lines mix 2 and 3 numbers; expected lo hi (orthogonal) or lo hi tilt \
             (triclinic) on every line",
        ));
    }
    if tilted {
        DumpBox::from_bounding(col(0), col(1), col(2), flags).map_err(geo)
    } else {
        DumpBox::orthogonal(col(0), col(1), flags).map_err(geo)
    }
}

/// Destination of one column.
enum Sink {
    Int(Vec<i64>),
    Float(Vec<f64>),
    Str(Vec<String>),
}

/// A vector of `cap` elements whose memory the kernel backs with huge pages where it can:
/// a million-atom column then costs a handful of page faults instead of thousands, which is
/// a fifth of the reading time otherwise.
fn big_vec<T>(cap: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(cap);
    let bytes = cap * std::mem::size_of::<T>();
    #[cfg(target_os = "linux")]
    if bytes >= 4 << 20 {
        let start = (v.as_ptr() as usize).next_multiple_of(4096);
        let end = (v.as_ptr() as usize + bytes) & !4095;
        if end > start {
            // SAFETY: advice on pages this vector owns; it changes no contents.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    v
}

impl Sink {
    fn for_column(name: &str, first: Option<&[u8]>, cap: usize) -> Sink {
        let looks_int = first.map_or(true, |t| parse_int(t).is_some_and(|(_, n)| n == t.len()));
        let looks_num = first.map_or(
            true,
            |t| matches!(fast_float2::parse_partial::<f64, _>(t), Ok((_, n)) if n == t.len()),
        );
        if text_by_name(name) {
            Sink::Str(Vec::with_capacity(cap))
        } else if int_by_name(name) && (looks_int || looks_num || numeric_by_name(name)) {
            Sink::Int(big_vec(cap))
        } else if looks_num || numeric_by_name(name) {
            Sink::Float(big_vec(cap))
        } else {
            Sink::Str(Vec::with_capacity(cap))
        }
    }
    fn into_data(self) -> ColumnData {
        match self {
            Sink::Int(v) => ColumnData::Int(v),
            Sink::Float(v) => ColumnData::Float(v),
            Sink::Str(v) => ColumnData::Str(v),
        }
    }
    fn truncate(&mut self, n: usize) {
        match self {
            Sink::Int(v) => v.truncate(n),
            Sink::Float(v) => v.truncate(n),
            Sink::Str(v) => v.truncate(n),
        }
    }
    fn len(&self) -> usize {
        match self {
            Sink::Int(v) => v.len(),
            Sink::Float(v) => v.len(),
            Sink::Str(v) => v.len(),
        }
    }
}

/// What went wrong on an atom line.
enum RowError {
    Count(usize),
    NotNumber(usize, usize, usize),
    NotInteger(usize, usize, usize),
    NotFinite(usize, usize, usize),
}

#[inline(always)]
fn is_ws(b: u8) -> bool {
    b == b' ' || b == b'\t' || b == b'\r'
}

/// Eight bytes from `b[i]` as a little-endian word (zero-padded past the end: NUL is not a
/// digit).
#[inline(always)]
fn load8(b: &[u8], i: usize) -> u64 {
    if i + 8 <= b.len() {
        u64::from_le_bytes(b[i..i + 8].try_into().unwrap())
    } else {
        let mut w = [0u8; 8];
        let k = b.len().saturating_sub(i);
        w[..k].copy_from_slice(&b[i..i + k]);
        u64::from_le_bytes(w)
    }
}

/// Leading ASCII digits of `b[i..]` (up to 8) and their value, without a branch per digit:
/// bytes are compared to '0'..'9' all at once and combined by the usual multiply-and-shift.
#[inline(always)]
fn digits8(b: &[u8], i: usize) -> (u64, usize) {
    let y = load8(b, i) ^ 0x3030_3030_3030_3030;
    // high bit of each byte set where the byte is not a digit (no carries cross bytes)
    let non = (y | ((y & 0x7f7f_7f7f_7f7f_7f7f) + 0x7676_7676_7676_7676)) & 0x8080_8080_8080_8080;
    let len = (non.trailing_zeros() / 8) as usize;
    if len == 0 {
        return (0, 0);
    }
    let mut v = y << (8 * (8 - len as u32) % 64);
    if len == 8 {
        v = y;
    }
    v = (v.wrapping_mul(10) + (v >> 8)) & 0x00ff_00ff_00ff_00ff;
    v = (v.wrapping_mul(100) + (v >> 16)) & 0x0000_ffff_0000_ffff;
    v = (v.wrapping_mul(10000) + (v >> 32)) & 0xffff_ffff;
    (v, len)
}

/// All leading digits of `b[i..]`: `(value, count, end)`; the value wraps past 19 digits
/// (callers check the count).
#[inline(always)]
fn digits(b: &[u8], mut i: usize) -> (u64, u32, usize) {
    let (mut m, mut len) = digits8(b, i);
    let mut nd = len as u32;
    i += len;
    while len == 8 {
        let (v, l) = digits8(b, i);
        len = l;
        if l == 0 {
            break;
        }
        m = m.wrapping_mul(POW10U[l]).wrapping_add(v);
        nd += l as u32;
        i += l;
    }
    (m, nd, i)
}

const POW10U: [u64; 9] = [
    1,
    10,
    100,
    1000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
];

/// An integer at the start of `t`: `(value, bytes used)`; `None` on overflow or no digits.
#[inline(always)]
fn parse_int(t: &[u8]) -> Option<(i64, usize)> {
    let mut p = 0;
    let neg = match t.first() {
        Some(b'-') => {
            p = 1;
            true
        }
        Some(b'+') => {
            p = 1;
            false
        }
        _ => false,
    };
    let (m, nd, e) = digits(t, p);
    if nd == 0 {
        return None;
    }
    if nd > 18 {
        // slow, exact path for the longest ids
        let s = std::str::from_utf8(&t[..e]).ok()?;
        return s.parse::<i64>().ok().map(|v| (v, e));
    }
    let v = m as i64;
    Some((if neg { -v } else { v }, e))
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A float starting at `b[p]`: `(value, end)`. Short decimals (what `%g` and `%.16g` write)
/// take Clinger's exact path — an integer mantissa below 2⁵³ times or over an exact power of
/// ten is one correctly rounded operation — and everything else goes to fast-float2. `None`
/// when no number starts here.
#[inline(always)]
fn parse_float_at(b: &[u8], p: usize) -> Option<(f64, usize)> {
    let n = b.len();
    let mut i = p;
    let neg = b[i] == b'-';
    if neg || b[i] == b'+' {
        i += 1;
    }
    let (mut m, mut nd, e1) = digits(b, i);
    i = e1;
    let mut frac = 0i32;
    if i < n && b[i] == b'.' {
        let (f, fd, e2) = digits(b, i + 1);
        if fd > 0 {
            if fd as usize >= POW10U.len() || nd + fd > 19 {
                return slow_float(b, p);
            }
            m = m.wrapping_mul(POW10U[fd as usize]).wrapping_add(f);
            nd += fd;
            frac = fd as i32;
        }
        i = e2;
    }
    if nd == 0 || nd > 19 {
        return slow_float(b, p);
    }
    let mut e: i32 = 0;
    if i < n && (b[i] | 0x20) == b'e' {
        let mut j = i + 1;
        let eneg = j < n && b[j] == b'-';
        if j < n && (b[j] == b'-' || b[j] == b'+') {
            j += 1;
        }
        let s = j;
        while j < n && b[j].is_ascii_digit() && j - s < 6 {
            e = e * 10 + (b[j] - b'0') as i32;
            j += 1;
        }
        if j == s || (j < n && b[j].is_ascii_digit()) {
            return slow_float(b, p);
        }
        if eneg {
            e = -e;
        }
        i = j;
    }
    let exp = e - frac;
    if m > (1u64 << 53) || !(-22..=22).contains(&exp) {
        return slow_float(b, p);
    }
    let v = if exp < 0 {
        m as f64 / POW10[(-exp) as usize]
    } else {
        m as f64 * POW10[exp as usize]
    };
    Some((if neg { -v } else { v }, i))
}

#[cold]
fn slow_float(b: &[u8], p: usize) -> Option<(f64, usize)> {
    match fast_float2::parse_partial::<f64, _>(&b[p..]) {
        Ok((v, k)) if k > 0 => Some((v, p + k)),
        _ => None,
    }
}

#[inline(always)]
fn ends_token(b: &[u8], i: usize) -> bool {
    i == b.len() || b[i] <= b' '
}

/// Where one row's values go: numbers straight into reserved column memory (no per-value
/// length and capacity bookkeeping), text into its vector.
#[derive(Clone, Copy)]
enum Slot {
    Int(*mut i64),
    Float(*mut f64),
    Str(usize),
}

/// Parses the atom line starting at `b[p]` (which has a `\n` ahead) as row `k` of the current
/// batch; returns the start of the next line. On error the batch's row `k` is garbage; the
/// caller discards the frame.
///
/// SAFETY: every `Slot::Int`/`Slot::Float` pointer must be valid for writing `k + 1` values.
#[inline]
unsafe fn parse_row(
    b: &[u8],
    mut p: usize,
    slots: &[Slot],
    k: usize,
    strs: &mut [&mut Vec<String>],
) -> std::result::Result<usize, RowError> {
    for (c, slot) in slots.iter().enumerate() {
        while is_ws(b[p]) {
            p += 1;
        }
        if b[p] == b'\n' {
            return Err(RowError::Count(c));
        }
        match *slot {
            Slot::Float(dst) => match parse_float_at(b, p) {
                Some((x, e)) if ends_token(b, e) => {
                    if !x.is_finite() {
                        return Err(RowError::NotFinite(c, p, e));
                    }
                    *dst.add(k) = x;
                    p = e;
                }
                _ => return Err(RowError::NotNumber(c, p, token_end(b, p))),
            },
            Slot::Int(dst) => match parse_int(&b[p..]) {
                Some((x, n)) if ends_token(b, p + n) => {
                    *dst.add(k) = x;
                    p += n;
                }
                _ => {
                    // `%g`-written integers ("1e+06", "3.0") are accepted when exact
                    let e = token_end(b, p);
                    match fast_float2::parse::<f64, _>(&b[p..e]) {
                        Ok(x) if x.is_finite() && x.fract() == 0.0 && x.abs() < 9.007e15 => {
                            *dst.add(k) = x as i64;
                            p = e;
                        }
                        Ok(x) if !x.is_finite() => return Err(RowError::NotFinite(c, p, e)),
                        Ok(_) => return Err(RowError::NotInteger(c, p, e)),
                        Err(_) => return Err(RowError::NotNumber(c, p, e)),
                    }
                }
            },
            Slot::Str(j) => {
                let e = token_end(b, p);
                strs[j].push(String::from_utf8_lossy(&b[p..e]).into_owned());
                p = e;
            }
        }
    }
    while is_ws(b[p]) {
        p += 1;
    }
    if b[p] != b'\n' {
        let end = memchr::memchr(b'\n', &b[p..]).map_or(b.len(), |k| p + k);
        let extra = b[p..end]
            .split(|&x| is_ws(x))
            .filter(|t| !t.is_empty())
            .count();
        return Err(RowError::Count(slots.len() + extra));
    }
    Ok(p + 1)
}

#[inline]
fn token_end(b: &[u8], p: usize) -> usize {
    b[p..]
        .iter()
        .position(|&x| x <= b' ')
        .map_or(b.len(), |k| p + k)
}

/// Reads the `h.natoms` rows of one part.
fn read_rows(s: &mut Stream, h: &Header, names: &[String], sinks: &mut [Sink]) -> Result<()> {
    let mut left = h.natoms;
    let base = sinks.first().map_or(0, |k| k.len());
    while left > 0 {
        // rows that fit the reserved memory of every numeric column
        let room = sinks
            .iter()
            .filter_map(|k| match k {
                Sink::Int(v) => Some(v.capacity() - v.len()),
                Sink::Float(v) => Some(v.capacity() - v.len()),
                Sink::Str(_) => None,
            })
            .min()
            .unwrap_or(usize::MAX);
        if room == 0 {
            let more = (left as usize).min(base.max(1 << 16));
            for k in sinks.iter_mut() {
                match k {
                    Sink::Int(v) => v.reserve(more),
                    Sink::Float(v) => v.reserve(more),
                    Sink::Str(v) => v.reserve(more.min(1 << 16)),
                }
            }
            continue;
        }
        let batch = (left as usize).min(room);
        let mut strs: Vec<&mut Vec<String>> = Vec::new();
        let mut slots = Vec::with_capacity(sinks.len());
        let mut lens = Vec::with_capacity(sinks.len());
        for k in sinks.iter_mut() {
            match k {
                Sink::Int(v) => {
                    lens.push(v.len());
                    slots.push(Slot::Int(v.spare_capacity_mut().as_mut_ptr().cast()));
                }
                Sink::Float(v) => {
                    lens.push(v.len());
                    slots.push(Slot::Float(v.spare_capacity_mut().as_mut_ptr().cast()));
                }
                Sink::Str(v) => {
                    lens.push(v.len());
                    slots.push(Slot::Str(strs.len()));
                    strs.push(v);
                }
            }
        }
        let (mut p, end) = (s.chunks.start, s.chunks.end);
        let buf = &s.chunks.buf[..end];
        let mut done = 0usize;
        let mut failure = None;
        if let Some(last) = memchr::memrchr(b'\n', &buf[p..]) {
            // every line that starts before `limit` ends inside the buffer
            let limit = p + last + 1;
            while done < batch && p < limit {
                // SAFETY: each numeric column has room for `batch` more values
                match unsafe { parse_row(buf, p, &slots, done, &mut strs) } {
                    Ok(next) => p = next,
                    Err(e) => {
                        let le = memchr::memchr(b'\n', &buf[p..]).map_or(end, |k| p + k);
                        failure = Some((e, p, buf[p..le].to_vec()));
                        break;
                    }
                }
                done += 1;
            }
        }
        drop(strs);
        for (k, len) in sinks.iter_mut().zip(lens) {
            // SAFETY: rows 0..done of the batch were written in full
            unsafe {
                match k {
                    Sink::Int(v) => v.set_len(len + done),
                    Sink::Float(v) => v.set_len(len + done),
                    Sink::Str(v) => v.truncate(len + done),
                }
            }
        }
        s.chunks.start = p;
        s.chunks.line += done as u64;
        left -= done as u64;
        if let Some((e, start, line)) = failure {
            for k in sinks.iter_mut() {
                k.truncate(base);
            }
            let e = e.shift(start);
            return Err(row_error(
                s,
                h,
                names,
                s.chunks.line,
                &line,
                e,
                h.natoms - left,
            ));
        }
        if left > 0 && done < batch {
            let more = s
                .chunks
                .fill()
                .map_err(|e| Error::parse(&s.path, s.chunks.line, e.to_string()))?;
            if !more {
                return Err(truncated(&s.path, s.chunks.line, h.natoms - left, h));
            }
            if s.chunks.end - s.chunks.start > source::MAX_LINE {
                return Err(Error::parse(
                    &s.path,
                    s.chunks.line,
                    format!(
                        "an atom line longer than {} MiB: not a LAMMPS dump",
                        source::MAX_LINE >> 20
                    ),
                ));
            }
        }
    }
    Ok(())
}

impl RowError {
    /// Makes byte positions relative to the line start.
    fn shift(self, start: usize) -> RowError {
        match self {
            RowError::Count(k) => RowError::Count(k),
            RowError::NotNumber(c, a, b) => RowError::NotNumber(c, a - start, b - start),
            RowError::NotInteger(c, a, b) => RowError::NotInteger(c, a - start, b - start),
            RowError::NotFinite(c, a, b) => RowError::NotFinite(c, a - start, b - start),
        }
    }
}

fn row_error(
    s: &Stream,
    h: &Header,
    names: &[String],
    line_no: u64,
    line: &[u8],
    e: RowError,
    row: u64,
) -> Error {
    let expected = || format!("{} ({})", names.len(), names.join(" "));
    if line.starts_with(b"ITEM:") || (header::trim(line).is_empty() && row < h.natoms) {
        let found = if line.starts_with(b"ITEM:") {
            format!("{:?}", text(line))
        } else {
            "a blank line".into()
        };
        return Error::parse(
            &s.path,
            line_no,
            format!(
                "the frame at timestep {} has only {row} of its {} atom lines (ITEM: ATOMS at \
                 line {}): found {found}; the frame is truncated or NUMBER OF ATOMS is wrong",
                h.timestep, h.natoms, h.atoms_line
            ),
        );
    }
    let msg = match e {
        RowError::Count(k) => format!(
            "atom line has {k} values, expected {}: {:?}",
            expected(),
            text(line)
        ),
        RowError::NotNumber(c, a, b) => format!(
            "column {}: expected a number, found {:?}",
            names[c],
            text(&line[a..b])
        ),
        RowError::NotInteger(c, a, b) => format!(
            "column {}: expected an integer, found {:?}",
            names[c],
            text(&line[a..b])
        ),
        RowError::NotFinite(c, a, b) => format!(
            "column {}: {} is not a finite number (NaN or infinity); the run that wrote it had \
             blown up",
            names[c],
            text(&line[a..b])
        ),
    };
    Error::parse(&s.path, line_no, msg)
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn fast_floats_are_exactly_the_correctly_rounded_values() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut cases: Vec<String> = vec![
            "0",
            "-0",
            "1",
            "1.",
            ".5",
            "-.5",
            "+3.25",
            "13.4364",
            "1e5",
            "1E-5",
            "2.5e+300",
            "4.9e-324",
            "1.7976931348623157e308",
            "123456789012345678901234",
            "0.30000000000000004",
            "9007199254740993",
            "1e22",
            "1e23",
            "-2.2250738585072014e-308",
            "00000000000000000001.5",
        ]
        .into_iter()
        .map(String::from)
        .collect();
        for _ in 0..20000 {
            let x: f64 =
                f64::from_bits(rng.random::<u64>() >> 2) * if rng.random() { 1.0 } else { -1.0 };
            if x.is_finite() {
                cases.push(format!("{x}"));
                cases.push(format!("{x:e}"));
                cases.push(format!("{:.6}", x));
            }
            let y: f64 = rng.random_range(-1000.0..1000.0);
            cases.push(format!("{y:.5}"));
            cases.push(format!("{:.15e}", y));
            cases.push(format!("{}", (y * 1e4).round() / 1e4));
        }
        for c in &cases {
            let want: f64 = c.parse().unwrap();
            let mut b = c.as_bytes().to_vec();
            b.push(b'\n');
            let (v, e) = parse_float_at(&b, 0).unwrap();
            assert_eq!(v.to_bits(), want.to_bits(), "{c}");
            assert_eq!(e, c.len(), "{c}");
        }
        for bad in ["x", "-", ".", "e5", ""] {
            let mut b = bad.as_bytes().to_vec();
            b.push(b'\n');
            assert!(
                parse_float_at(&b, 0).map_or(true, |(_, e)| !ends_token(&b, e) || e == 0),
                "{bad}"
            );
        }
    }

    #[test]
    fn integers_in_full_range() {
        for v in [
            0i64,
            1,
            -1,
            7,
            12345678,
            123456789,
            -987654321012,
            i64::MAX,
            i64::MIN + 1,
        ] {
            let s = v.to_string();
            assert_eq!(parse_int(s.as_bytes()), Some((v, s.len())), "{s}");
        }
        assert_eq!(parse_int(b"9223372036854775808"), None);
        assert_eq!(parse_int(b"12a"), Some((12, 2)));
    }
}
