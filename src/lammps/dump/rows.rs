//! The atom rows of a frame.
//!
//! Column kinds are decided once per frame from the names and the first row; the row loop
//! then walks each line's bytes once ([`super::number`] for the values), writing straight into
//! one reserved vector per column.

use std::path::Path;

use super::frame::{int_by_name, numeric_by_name, text_by_name, ColumnData};
use super::header::{self, text, Header};
use super::number::{
    ends_token, fixed_point, general_float, is_ws, parse_int, short_int, FIXED_AHEAD,
};
use super::source::{self, Stream};
use crate::error::{Error, Result};

/// How many rows to reserve: the header's count, unless the file is too small to hold it
/// (a corrupt count must not exhaust memory before the rows disagree with it).
pub(super) fn reserve_cap(total: u64, parts: &[Stream], ncols: usize) -> usize {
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

pub(super) fn truncated(path: &Path, line: u64, got: u64, h: &Header) -> Error {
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

/// Destination of one column.
pub(super) enum Sink {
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
    pub(super) fn for_column(name: &str, first: Option<&[u8]>, cap: usize) -> Sink {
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
    pub(super) fn into_data(self) -> ColumnData {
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
        // the forms LAMMPS writes for coordinates and ids, without the general checks: they
        // end their token and are finite by construction
        let room = p + FIXED_AHEAD <= b.len();
        match *slot {
            Slot::Float(dst) if room => {
                if let Some((x, e)) = fixed_point(b, p) {
                    *dst.add(k) = x;
                    p = e;
                    continue;
                }
            }
            Slot::Int(dst) if room => {
                if let Some((x, e)) = short_int(b, p) {
                    *dst.add(k) = x;
                    p = e;
                    continue;
                }
            }
            _ => {}
        }
        match *slot {
            // the fixed-point form was tried above where it could be
            Slot::Float(dst) => match general_float(b, p) {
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
pub(super) fn read_rows(
    s: &mut Stream,
    h: &Header,
    names: &[String],
    sinks: &mut [Sink],
) -> Result<()> {
    let mut left = h.natoms;
    let base = sinks.first().map_or(0, |k| k.len());
    // the pieces of the next window of a mapped file, counted while this one was parsed
    let mut next_pieces: Option<Vec<Piece>> = None;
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
        let mut done = 0usize;
        let mut failure = None;
        let buf = s.chunks.data();
        if let Some(last) = memchr::memrchr(b'\n', &buf[p..]) {
            // every line that starts before `limit` ends inside the buffer
            let limit = p + last + 1;
            // text columns grow one vector each: those frames stay on one thread
            let pieces = if strs.is_empty() {
                next_pieces
                    .take()
                    .filter(|pc| pc.first().is_some_and(|f| f.start == p))
                    .or_else(|| split_for_threads(buf, p, limit))
                    .filter(|pc| rows_of(pc) <= batch)
            } else {
                None
            };
            if let Some(pieces) = pieces {
                let next = s.chunks.lookahead();
                match next.filter(|_| (rows_of(&pieces) as u64) < left) {
                    Some(next) => {
                        // the frame goes on past this window: the pool counts the lines of
                        // the next one in the same pass as it parses this one
                        let lim =
                            memchr::memrchr(b'\n', &next[limit..]).map_or(limit, |k| limit + k + 1);
                        let ends =
                            (lim - limit >= PARALLEL_BYTES).then(|| cut_points(next, limit, lim));
                        let counts;
                        (done, p, failure, counts) = parse_and_count(
                            buf,
                            &pieces,
                            &slots,
                            next,
                            ends.as_deref().unwrap_or(&[]),
                        );
                        next_pieces = ends.map(|e| pieces_of(&e, &counts));
                    }
                    None => (done, p, failure, _) = parse_and_count(buf, &pieces, &slots, buf, &[]),
                }
            }
            while failure.is_none() && done < batch && p < limit {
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

/// A run of whole atom lines parsed by one thread: bytes `start..end` hold rows
/// `row0..row0 + rows` of the batch.
struct Piece {
    start: usize,
    end: usize,
    row0: usize,
    rows: usize,
}

/// Blocks smaller than this are parsed on the calling thread.
const PARALLEL_BYTES: usize = 256 << 10;

/// Rows held by `pieces`.
fn rows_of(pieces: &[Piece]) -> usize {
    pieces.last().map_or(0, |pc| pc.row0 + pc.rows)
}

/// Splits the complete lines `buf[p..limit]` at line ends into pieces for the threads, when
/// there are threads to use and the block is big enough to pay for them; the lines are
/// counted on the pool. The caller parses the pieces only when every line is a row of its
/// batch (a block where the frame ends is parsed in order: the next frame's header follows
/// the last row).
fn split_for_threads(buf: &[u8], p: usize, limit: usize) -> Option<Vec<Piece>> {
    use rayon::prelude::*;
    if rayon::current_num_threads() < 2 || limit - p < PARALLEL_BYTES {
        return None;
    }
    let ends = cut_points(buf, p, limit);
    let rows: Vec<usize> = ends
        .par_windows(2)
        .map(|w| memchr::memchr_iter(b'\n', &buf[w[0]..w[1]]).count())
        .collect();
    Some(pieces_of(&ends, &rows))
}

/// Line ends that cut `buf[p..limit]` into pieces of about equal size: several a thread, so
/// that a thread slowed by other work on its core leaves its pieces to the others.
fn cut_points(buf: &[u8], p: usize, limit: usize) -> Vec<usize> {
    let threads = rayon::current_num_threads();
    let n = (4 * threads).min((limit - p) / (PARALLEL_BYTES / 4)).max(1);
    let mut ends = Vec::with_capacity(n + 1);
    ends.push(p);
    for j in 1..n {
        let target = (p + (limit - p) * j / n).max(ends[j - 1]);
        ends.push(memchr::memchr(b'\n', &buf[target..limit]).map_or(limit, |k| target + k + 1));
    }
    ends.push(limit);
    ends
}

/// The pieces between consecutive `ends`, holding `rows[j]` lines each.
fn pieces_of(ends: &[usize], rows: &[usize]) -> Vec<Piece> {
    let mut row0 = 0;
    let mut pieces = Vec::with_capacity(rows.len());
    for (w, &r) in ends.windows(2).zip(rows) {
        pieces.push(Piece {
            start: w[0],
            end: w[1],
            row0,
            rows: r,
        });
        row0 += r;
    }
    pieces
}

/// The slots of a batch, shared by the threads of [`parse_pieces`]: each writes only the
/// rows of its own piece.
struct SharedSlots<'a>(&'a [Slot]);
// SAFETY: the pointers address disjoint rows per piece; nothing reads them concurrently.
unsafe impl Sync for SharedSlots<'_> {}

impl SharedSlots<'_> {
    // a method, so that closures capture the wrapper and not the slice inside it
    fn slots(&self) -> &[Slot] {
        self.0
    }
}

/// Parses the pieces in parallel and, in the same pass, counts the lines between consecutive
/// `count_ends` of `next` (the next block); returns the rows done in file order, where the
/// next row starts, the first failure in file order (as the sequential loop reports it) and
/// the counts.
#[allow(clippy::type_complexity)]
fn parse_and_count(
    buf: &[u8],
    pieces: &[Piece],
    slots: &[Slot],
    next: &[u8],
    count_ends: &[usize],
) -> (usize, usize, Option<(RowError, usize, Vec<u8>)>, Vec<usize>) {
    use rayon::prelude::*;
    let shared = SharedSlots(slots);
    let shared = &shared;
    let counts = count_ends.len().saturating_sub(1);
    // counting jobs first: each is short, and the parse jobs then balance the threads
    let results: Vec<std::result::Result<usize, (usize, RowError, usize)>> = (0..counts
        + pieces.len())
        .into_par_iter()
        .map(|j| {
            if j < counts {
                let (a, b) = (count_ends[j], count_ends[j + 1]);
                return Ok(memchr::memchr_iter(b'\n', &next[a..b]).count());
            }
            let pc = &pieces[j - counts];
            let mut q = pc.start;
            for k in 0..pc.rows {
                // SAFETY: row0 + rows ≤ batch, for which every numeric column has room
                match unsafe { parse_row(buf, q, shared.slots(), pc.row0 + k, &mut []) } {
                    Ok(next) => q = next,
                    Err(e) => return Err((k, e, q)),
                }
            }
            Ok(0)
        })
        .collect();
    let rows: Vec<usize> = results[..counts]
        .iter()
        .map(|r| *r.as_ref().unwrap_or(&0))
        .collect();
    for (pc, r) in pieces.iter().zip(results.into_iter().skip(counts)) {
        if let Err((k, e, q)) = r {
            let le = memchr::memchr(b'\n', &buf[q..]).map_or(buf.len(), |i| q + i);
            return (pc.row0 + k, q, Some((e, q, buf[q..le].to_vec())), rows);
        }
    }
    let last = pieces.last().expect("at least one piece");
    (last.row0 + last.rows, last.end, None, rows)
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

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::super::DumpReader;
    use super::super::Frame;

    /// Two frames big enough for the parallel path (several 1 MiB blocks each).
    fn big_dump(rows: usize) -> Vec<String> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut lines = Vec::new();
        for step in [0, 100] {
            lines.extend([
                "ITEM: TIMESTEP".to_string(),
                format!("{step}"),
                "ITEM: NUMBER OF ATOMS".into(),
                format!("{rows}"),
                "ITEM: BOX BOUNDS pp pp pp".into(),
                "0 100".into(),
                "0 100".into(),
                "0 100".into(),
                "ITEM: ATOMS id type x y z c_flag".into(),
            ]);
            for i in 0..rows {
                let v: [f64; 3] = std::array::from_fn(|_| rng.random_range(0.0..100.0));
                // %.16g-like, shortest round trip and %g-like values, mixed
                lines.push(format!(
                    "{} {} {:.14} {} {:.5} {}",
                    i + 1,
                    1 + i % 3,
                    v[0],
                    v[1],
                    v[2],
                    i % 2
                ));
            }
        }
        lines
    }

    /// The frames of `lines` read on `threads` threads from memory, or (`file`) from a file,
    /// which is mapped rather than read; errors with the file's name replaced by `big.dump`.
    fn read(threads: usize, lines: &[String], file: bool) -> Result<Vec<Frame>, String> {
        let text = lines.join("\n") + "\n";
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.dump");
        let reader = if file {
            std::fs::write(&path, text).unwrap();
            DumpReader::open(&path).unwrap()
        } else {
            DumpReader::from_bytes("big.dump", text.into_bytes()).unwrap()
        };
        pool.install(|| {
            reader.collect::<crate::Result<Vec<Frame>>>().map_err(|e| {
                e.to_string()
                    .replace(&path.display().to_string(), "big.dump")
            })
        })
    }

    #[test]
    fn duplicate_ids_in_large_frames_are_named_as_in_small_ones() {
        let rows = 200_000;
        let mut lines = big_dump(rows);
        lines.truncate(9 + rows);
        let row = |r: usize| 9 + r;
        let set_id = |l: &mut Vec<String>, r: usize, id: usize| {
            let rest: Vec<&str> = l[row(r)].splitn(2, ' ').collect();
            l[row(r)] = format!("{id} {}", rest[1]);
        };
        // (row whose id is replaced, the earlier row whose id it takes, and a second pair
        // whose duplicate comes later in the file)
        for (r, of) in [(150_000, 10), (120_001, 120_000), (199_999, 0), (1, 0)] {
            let mut l = lines.clone();
            set_id(&mut l, r, of + 1);
            if r < 199_998 {
                set_id(&mut l, 199_998, 199_990);
            }
            let want = format!(
                "big.dump:{}: atom id {} appears twice in the frame at timestep 0 (also at line {})",
                row(r) + 1,
                of + 1,
                row(of) + 1
            );
            for (threads, file) in [(1, false), (2, false), (2, true)] {
                let e = read(threads, &l, file).unwrap_err();
                assert!(e.starts_with(&want), "{threads} {file}: {e}");
            }
        }
        assert_eq!(read(2, &lines, true).unwrap()[0].len(), rows);
    }

    #[test]
    fn threads_read_the_same_frames_and_report_the_same_errors() {
        let rows = 50_000;
        let lines = big_dump(rows);
        let one = read(1, &lines, false).unwrap();
        let two = read(2, &lines, false).unwrap();
        assert_eq!(one.len(), 2);
        assert_eq!(one, two);
        // a file this size is mapped, and its blocks are counted as the previous is parsed
        let text_bytes: usize = lines.iter().map(|l| l.len() + 1).sum();
        assert!(
            text_bytes > 2 * super::super::source::MAPPED_BLOCK,
            "{text_bytes}"
        );
        let content = |f: &Vec<Frame>| -> Vec<_> {
            f.iter()
                .map(|f| (f.timestep, f.bbox.clone(), f.columns.clone()))
                .collect()
        };
        for threads in [1, 2] {
            let mapped = read(threads, &lines, true).unwrap();
            assert_eq!(content(&mapped), content(&one), "{threads} threads");
        }
        let x = one[1].float("x").unwrap()[12345];
        let want: f64 = lines[9 + rows + 9 + 12345]
            .split(' ')
            .nth(2)
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(x.to_bits(), want.to_bits());
        // a bad value, NaN, a missing or extra column, a blank line and a short frame, at
        // the start, the middle (a piece boundary of some block) and the end of each frame
        let atoms = |f: usize, r: usize| 9 + f * (rows + 9) + r;
        let mut broken = 0;
        for f in 0..2 {
            for r in [0, 1, 7000, 15_999, 16_000, 20_001, rows / 2, rows - 1] {
                for edit in 0..5 {
                    if edit == 4 && r > 0 {
                        continue;
                    }
                    let mut l = lines.clone();
                    let k = atoms(f, r);
                    let mut w: Vec<String> = l[k].split(' ').map(String::from).collect();
                    match edit {
                        0 => w[3] = "1.2.3".into(),
                        1 => w[4] = "nan".into(),
                        2 => drop(w.pop()),
                        3 => w.clear(),
                        _ => l[3 + f * (rows + 9)] = format!("{}", rows + 1),
                    }
                    if edit < 4 {
                        l[k] = w.join(" ");
                    }
                    let e1 = read(1, &l, false).unwrap_err();
                    for (threads, file) in [(2, false), (1, true), (2, true)] {
                        let e2 = read(threads, &l, file).unwrap_err();
                        assert_eq!(e1, e2, "frame {f} row {r} edit {edit} {threads} {file}");
                    }
                    assert!(e1.starts_with("big.dump:"), "{e1}");
                    broken += 1;
                }
            }
        }
        assert_eq!(broken, 66);
    }
}
