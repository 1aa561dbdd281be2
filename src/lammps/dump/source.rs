//! Where dump bytes come from: plain or gzip files (decompressed on their own thread), in-memory
//! buffers, and the file sets LAMMPS writes for `dump.*` (one file per snapshot, ordered by
//! timestep) and `dump.%` (one file per processor, read in lockstep and assembled into one
//! frame).
//!
//! [`Chunks`] reads big blocks into one reusable buffer and hands out whole lines as byte
//! slices, so the atom loop never allocates per line.

use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use flate2::read::MultiGzDecoder;

use crate::error::{Error, Result};

/// The first bytes of a gzip member and of a zstd frame.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];
const ZSTD_MAGIC: [u8; 4] = [0x28, 0xb5, 0x2f, 0xfd];

/// Size of each read from the source.
const BLOCK: usize = 1 << 20;
/// Longest line accepted; a longer one means the file is not a dump.
pub(crate) const MAX_LINE: usize = 64 << 20;

/// A byte stream with its name (for errors) and whether it was gzip-compressed.
pub(crate) struct Stream {
    pub path: PathBuf,
    pub gz: bool,
    /// Uncompressed size when known (plain files and buffers).
    pub size: Option<u64>,
    pub chunks: Chunks,
}

/// Opens `path` (gzip recognised by its magic bytes, whatever the name).
pub(crate) fn open_file(path: &Path) -> Result<Stream> {
    let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = [0u8; 4];
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(Error::io(path, e)),
        }
    }
    let head = head[..n].to_vec();
    let size = f.metadata().ok().map(|m| m.len());
    let compressed = head.starts_with(&GZIP_MAGIC) || head.starts_with(&ZSTD_MAGIC);
    if !compressed && size.is_some_and(|s| s >= MAP_MIN) {
        // SAFETY: the map is only read. A file truncated by another process while it is read
        // would fault; dumps are written once and read after
        if let Ok(map) = unsafe { memmap2::Mmap::map(&f) } {
            #[cfg(unix)]
            let _ = map.advise(memmap2::Advice::Sequential);
            return Ok(Stream {
                path: path.to_path_buf(),
                gz: false,
                size,
                chunks: Chunks::mapped(map),
            });
        }
    }
    let src = io::Cursor::new(head.clone()).chain(f);
    stream_from(path.to_path_buf(), &head, Box::new(src), size)
}

/// True when `path` starts with the gzip magic bytes.
pub(crate) fn is_gzip_file(path: &Path) -> Result<bool> {
    let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = [0u8; 2];
    let n = f.read(&mut head).map_err(|e| Error::io(path, e))?;
    Ok(n == 2 && head == GZIP_MAGIC)
}

/// A stream over bytes in memory (gzip recognised by its magic bytes).
pub(crate) fn open_bytes(name: PathBuf, bytes: Vec<u8>) -> Result<Stream> {
    let head: Vec<u8> = bytes.iter().take(4).copied().collect();
    let size = Some(bytes.len() as u64);
    stream_from(name, &head, Box::new(io::Cursor::new(bytes)), size)
}

fn stream_from(
    path: PathBuf,
    head: &[u8],
    src: Box<dyn Read + Send>,
    size: Option<u64>,
) -> Result<Stream> {
    if head.starts_with(&ZSTD_MAGIC) {
        return Err(Error::parse(
            &path,
            1,
            "this is a zstd-compressed dump; decompress it first (`zstd -d`) or write it with \
             dump custom/gz",
        ));
    }
    let gz = head.starts_with(&GZIP_MAGIC);
    let src: Box<dyn Read + Send> = if gz {
        Box::new(GzThread::spawn(src))
    } else {
        src
    };
    Ok(Stream {
        path,
        gz,
        size: if gz { None } else { size },
        chunks: Chunks::new(src).with_size_hint(if gz { None } else { size }),
    })
}

/// Decompresses a gzip stream (all members, as `dump … .gz` with `append yes` writes them) on
/// its own thread and hands blocks over a bounded channel, so inflating and parsing overlap.
struct GzThread {
    rx: mpsc::Receiver<io::Result<Vec<u8>>>,
    back: mpsc::Sender<Vec<u8>>,
    cur: Vec<u8>,
    pos: usize,
    done: bool,
}

impl GzThread {
    fn spawn(src: Box<dyn Read + Send>) -> Self {
        let (tx, rx) = mpsc::sync_channel::<io::Result<Vec<u8>>>(3);
        let (back, spare) = mpsc::channel::<Vec<u8>>();
        std::thread::spawn(move || {
            let mut dec = MultiGzDecoder::new(io::BufReader::with_capacity(1 << 20, src));
            loop {
                let mut block = spare.try_recv().unwrap_or_default();
                block.resize(1 << 20, 0);
                let mut filled = 0;
                let res = loop {
                    if filled == block.len() {
                        break Ok(());
                    }
                    match dec.read(&mut block[filled..]) {
                        Ok(0) => break Ok(()),
                        Ok(k) => filled += k,
                        Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                        Err(e) => break Err(e),
                    }
                };
                block.truncate(filled);
                let end = filled == 0;
                let msg = match res {
                    Ok(()) => Ok(block),
                    Err(e) => Err(e),
                };
                let failed = msg.is_err();
                if tx.send(msg).is_err() || end || failed {
                    return;
                }
            }
        });
        GzThread {
            rx,
            back,
            cur: Vec::new(),
            pos: 0,
            done: false,
        }
    }
}

impl Read for GzThread {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        while self.pos == self.cur.len() {
            if self.done {
                return Ok(0);
            }
            match self.rx.recv() {
                Ok(Ok(block)) => {
                    let old = std::mem::replace(&mut self.cur, block);
                    let _ = self.back.send(old);
                    self.pos = 0;
                    if self.cur.is_empty() {
                        self.done = true;
                    }
                }
                Ok(Err(e)) => {
                    self.done = true;
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        format!("gzip data is corrupt or truncated: {e}"),
                    ));
                }
                Err(_) => {
                    self.done = true;
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        "gzip decompression stopped unexpectedly",
                    ));
                }
            }
        }
        let k = out.len().min(self.cur.len() - self.pos);
        out[..k].copy_from_slice(&self.cur[self.pos..self.pos + k]);
        self.pos += k;
        Ok(k)
    }
}

/// A reusable block buffer that yields complete lines.
pub(crate) struct Chunks {
    src: Box<dyn Read + Send>,
    buf: Vec<u8>,
    /// A large plain file mapped into memory: its bytes are parsed where the page cache
    /// holds them instead of being copied into `buf` (that copy was a fifth of the work of
    /// the reading thread beside the parsing ones).
    map: Option<Mapped>,
    /// First unconsumed byte.
    pub(crate) start: usize,
    /// End of valid data.
    pub(crate) end: usize,
    eof: bool,
    /// 1-based number of the line at `start`.
    pub(crate) line: u64,
    /// Bytes consumed before `buf[0]`.
    pub(crate) consumed: u64,
    /// Bytes asked of the source per read (smaller for small inputs, so that a short file
    /// does not cost a big zeroed buffer).
    block: usize,
}

/// Bytes of a mapped file added to the window at each [`Chunks::fill`]: larger than [`BLOCK`]
/// because they cost no memory beyond the page cache's (pages behind the parse are released).
pub(crate) const MAPPED_BLOCK: usize = 2 << 20;
/// Plain files at least this large are mapped rather than read.
const MAP_MIN: u64 = 1 << 20;

/// A mapped file and how much of its front has been handed back to the kernel.
struct Mapped {
    map: memmap2::Mmap,
    released: usize,
}

impl Mapped {
    /// Drops the pages before `start` (all parsed) from this process's memory every few MiB,
    /// so that reading a file of any size holds a few MiB of it, as the block buffer did.
    fn release_before(&mut self, start: usize) {
        let upto = start & !(PAGE - 1);
        if upto >= self.released + MAPPED_BLOCK {
            // SAFETY: the pages are a read-only view of the file and nothing refers into
            // them any more (everything before `start` is parsed); touched again, they are
            // read from the file anew
            #[cfg(unix)]
            let _ = unsafe {
                self.map.unchecked_advise_range(
                    memmap2::UncheckedAdvice::DontNeed,
                    self.released,
                    upto - self.released,
                )
            };
            self.released = upto;
        }
    }
}

const PAGE: usize = 4096;

impl Chunks {
    pub(crate) fn new(src: Box<dyn Read + Send>) -> Self {
        Chunks {
            src,
            buf: Vec::new(),
            map: None,
            start: 0,
            end: 0,
            eof: false,
            line: 1,
            consumed: 0,
            block: BLOCK,
        }
    }

    /// A mapped file, read in place (`block` bytes more of it at each [`Chunks::fill`]).
    fn mapped(map: memmap2::Mmap) -> Self {
        let mut c = Chunks::new(Box::new(io::empty()));
        c.map = Some(Mapped { map, released: 0 });
        c.block = MAPPED_BLOCK;
        c
    }

    /// The bytes `start..end` index.
    #[inline]
    pub(crate) fn data(&self) -> &[u8] {
        match &self.map {
            Some(m) => &m.map[..self.end],
            None => &self.buf[..self.end],
        }
    }

    /// A mapped file's bytes up to the end of the window that the next [`Chunks::fill`]
    /// makes (`None` for other sources, whose next block is not read yet).
    pub(crate) fn lookahead(&self) -> Option<&[u8]> {
        self.map
            .as_ref()
            .map(|m| &m.map[..(self.end + self.block).min(m.map.len())])
    }

    /// Reads in blocks no bigger than a source of `size` bytes needs.
    pub(crate) fn with_size_hint(mut self, size: Option<u64>) -> Self {
        if let Some(s) = size {
            self.block = (s as usize + 1).clamp(4096, BLOCK);
        }
        self
    }

    /// Total bytes of the stream handed out so far.
    pub(crate) fn position(&self) -> u64 {
        self.consumed + self.start as u64
    }

    /// Moves the unconsumed tail to the front and reads one more block. Returns false when
    /// the source is exhausted (a final line without `\n` then gets one appended).
    pub(crate) fn fill(&mut self) -> io::Result<bool> {
        if self.eof {
            return Ok(false);
        }
        if let Some(m) = &mut self.map {
            m.release_before(self.start);
            let len = m.map.len();
            if self.end < len {
                self.end = (self.end + self.block).min(len);
                return Ok(true);
            }
            self.eof = true;
            if self.start < len && m.map[len - 1] != b'\n' {
                // the final line gets its `\n` in a copy of its own
                self.buf = m.map[self.start..].to_vec();
                self.buf.push(b'\n');
                self.consumed += self.start as u64;
                self.end = self.buf.len();
                self.start = 0;
                self.map = None;
                return Ok(true);
            }
            return Ok(false);
        }
        if self.start > 0 {
            self.buf.copy_within(self.start..self.end, 0);
            self.consumed += self.start as u64;
            self.end -= self.start;
            self.start = 0;
        }
        let want = self.end + self.block;
        if self.buf.len() < want {
            self.buf.resize(want, 0);
        }
        loop {
            match self.src.read(&mut self.buf[self.end..]) {
                Ok(0) => {
                    self.eof = true;
                    if self.end > 0 && self.buf[self.end - 1] != b'\n' {
                        self.buf[self.end] = b'\n';
                        self.end += 1;
                        return Ok(true);
                    }
                    return Ok(false);
                }
                Ok(k) => {
                    self.end += k;
                    return Ok(true);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// The next line (without `\n`) as a range of `buf`, or `None` at the end of the stream.
    pub(crate) fn next_line(&mut self) -> io::Result<Option<(usize, usize)>> {
        let mut scanned = self.start;
        loop {
            if let Some(k) = memchr::memchr(b'\n', &self.data()[scanned..]) {
                let s = self.start;
                let e = scanned + k;
                self.start = e + 1;
                self.line += 1;
                return Ok(Some((s, e)));
            }
            if self.end - self.start > MAX_LINE {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!(
                        "a line longer than {} MiB: not a LAMMPS dump",
                        MAX_LINE >> 20
                    ),
                ));
            }
            let offset = self.end - self.start;
            if !self.fill()? {
                return Ok(None);
            }
            scanned = self.start + offset;
        }
    }

    /// Peeks at the next line without consuming it.
    pub(crate) fn peek_line(&mut self) -> io::Result<Option<&[u8]>> {
        let l0 = self.line;
        match self.next_line()? {
            Some((s, e)) => {
                // `next_line` may have compacted the buffer; the line starts at `s` now
                self.start = s;
                self.line = l0;
                Ok(Some(&self.data()[s..e]))
            }
            None => Ok(None),
        }
    }

    /// Skips `n` lines without looking at them; returns how many were there.
    pub(crate) fn skip_lines(&mut self, n: u64) -> io::Result<u64> {
        let mut left = n;
        while left > 0 {
            let hay = &self.data()[self.start..];
            let mut it = memchr::memchr_iter(b'\n', hay);
            let mut last = None;
            let mut k = 0;
            while k < left {
                match it.next() {
                    Some(p) => {
                        last = Some(p);
                        k += 1;
                    }
                    None => break,
                }
            }
            if let Some(p) = last {
                self.start += p + 1;
                self.line += k;
                left -= k;
            }
            if left > 0 && !self.fill()? {
                break;
            }
        }
        Ok(n - left)
    }
}

/// The files of a dump given by name: a plain file, or a LAMMPS wildcard set.
#[derive(Clone, Debug)]
pub(crate) struct FileSet {
    /// Snapshot groups in timestep order; each group holds its per-processor parts in
    /// processor order (one part for an ordinary file).
    pub groups: Vec<Vec<PathBuf>>,
}

/// Resolves `path`: an existing file is itself; otherwise `*` stands for the timestep and
/// `%` for the processor (or file-group) number, as in LAMMPS's dump file names.
pub(crate) fn resolve(path: &Path) -> Result<FileSet> {
    if path.is_file() {
        return Ok(FileSet {
            groups: vec![vec![path.to_path_buf()]],
        });
    }
    let text = path.to_string_lossy().to_string();
    let star = text.matches('*').count();
    let pct = text.matches('%').count();
    if star == 0 && pct == 0 {
        return Err(Error::io(
            path,
            io::Error::new(io::ErrorKind::NotFound, "no such file"),
        ));
    }
    if star > 1 || pct > 1 {
        return Err(Error::Param(format!(
            "{text}: a dump name may hold one `*` (timestep) and one `%` (processor), as LAMMPS \
             writes them"
        )));
    }
    // literal pieces between the wildcards, and which wildcard each gap is
    let mut pieces: Vec<String> = vec![String::new()];
    let mut gaps: Vec<char> = Vec::new();
    for ch in text.chars() {
        if ch == '*' || ch == '%' {
            gaps.push(ch);
            pieces.push(String::new());
        } else {
            pieces.last_mut().unwrap().push(ch);
        }
    }
    let pattern: String = pieces
        .iter()
        .map(|p| glob::Pattern::escape(p))
        .collect::<Vec<_>>()
        .join("*");
    let matches = glob::glob(&pattern).map_err(|e| Error::Param(format!("{text}: {e}")))?;
    let mut found: Vec<(u64, u64, PathBuf)> = Vec::new();
    for m in matches.flatten() {
        let s = m.to_string_lossy().to_string();
        if let Some(nums) = match_pieces(&s, &pieces) {
            let mut step = 0;
            let mut proc_ = 0;
            for (g, v) in gaps.iter().zip(nums) {
                if *g == '*' {
                    step = v;
                } else {
                    proc_ = v;
                }
            }
            if m.is_file() {
                found.push((step, proc_, m));
            }
        }
    }
    if found.is_empty() {
        return Err(Error::io(
            path,
            io::Error::new(
                io::ErrorKind::NotFound,
                "no files match (`*` stands for a timestep and `%` for a processor number)",
            ),
        ));
    }
    found.sort();
    let mut groups: Vec<Vec<PathBuf>> = Vec::new();
    let mut last = None;
    for (step, _, p) in found {
        if last != Some(step) {
            groups.push(Vec::new());
            last = Some(step);
        }
        groups.last_mut().unwrap().push(p);
    }
    if pct == 1 {
        let n = groups[0].len();
        if let Some(g) = groups.iter().find(|g| g.len() != n) {
            return Err(Error::Param(format!(
                "{text}: snapshot {} has {} processor files but {} has {n}; the set is incomplete",
                g[0].display(),
                g.len(),
                groups[0][0].display()
            )));
        }
    }
    Ok(FileSet { groups })
}

/// Matches `s` against literal `pieces` with a run of digits in each gap.
fn match_pieces(s: &str, pieces: &[String]) -> Option<Vec<u64>> {
    let mut rest = s.strip_prefix(pieces[0].as_str())?;
    let mut nums = Vec::new();
    for (k, p) in pieces.iter().enumerate().skip(1) {
        let digits = rest.bytes().take_while(|b| b.is_ascii_digit()).count();
        if digits == 0 {
            return None;
        }
        let v: u64 = rest[..digits].parse().ok()?;
        rest = &rest[digits..];
        rest = rest.strip_prefix(p.as_str())?;
        nums.push(v);
        if k == pieces.len() - 1 && !rest.is_empty() {
            return None;
        }
    }
    if pieces.len() == 1 && !rest.is_empty() {
        return None;
    }
    Some(nums)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_across_blocks_and_a_missing_final_newline() {
        let text = "a\nbb\n\nccc";
        let mut c = Chunks::new(Box::new(io::Cursor::new(text.as_bytes().to_vec())));
        let mut got = Vec::new();
        while let Some((s, e)) = c.next_line().unwrap() {
            got.push(String::from_utf8(c.buf[s..e].to_vec()).unwrap());
        }
        assert_eq!(got, ["a", "bb", "", "ccc"]);
        assert_eq!(c.line, 5);
    }

    #[test]
    fn skipping_counts_lines() {
        let text: String = (0..1000).map(|k| format!("{k}\n")).collect();
        let mut c = Chunks::new(Box::new(io::Cursor::new(text.into_bytes())));
        assert_eq!(c.skip_lines(998).unwrap(), 998);
        let (s, e) = c.next_line().unwrap().unwrap();
        assert_eq!(&c.buf[s..e], b"998");
        assert_eq!(c.skip_lines(5).unwrap(), 1);
    }

    #[test]
    fn wildcard_pieces() {
        let p = vec!["d/dump.".to_string(), ".".to_string(), String::new()];
        assert_eq!(match_pieces("d/dump.100.3", &p), Some(vec![100, 3]));
        assert_eq!(match_pieces("d/dump.100.x", &p), None);
        assert_eq!(match_pieces("d/dump.lammpstrj", &p), None);
    }
}
