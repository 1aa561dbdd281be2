//! Checkpoints: a run's whole state on disk, so that a resumed run continues bit for bit.
//!
//! One format for the engine ([`crate::dem::engine::EngineState`]) and the minimiser
//! ([`crate::dem::minimize::MinimizeState`]):
//!
//! ```text
//! POWERJAM-CKPT  kind (1 byte: E engine, M minimiser)  version (u32 LE)  dimension (u32 LE)
//! postcard(state, metadata as JSON text)  CRC-32 of everything before it (u32 LE)
//! ```
//!
//! postcard writes every float as its IEEE-754 bits, so nothing is rounded on the way; the
//! metadata is the caller's own (e.g. how much of its trajectory file belongs to this state).
//! A file is refused whole, never half-read: a foreign or older format, a damaged file (the
//! checksum), a checkpoint of the other kind or dimension each get their own error. Files are
//! written with [`crate::output::write_atomic`], so a kill leaves the previous checkpoint intact.

use std::io::{Read, Write};
use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::dem::engine::{Engine, EngineState};
use crate::dem::minimize::{MinimizeState, MinimizeStateV2, MinimizeStateV3, Minimizer};
use crate::error::{Error, Result};
use crate::output::write_atomic;

const MAGIC: &[u8; 13] = b"POWERJAM-CKPT";
/// Format 1 was the engine's hand-written layout and the minimiser's unversioned one; format 3
/// added the minimiser's adaptive skin, format 4 its choice for particles without contacts
/// (states of formats 2 and 3 are still read, and resume as they ran: fixed skin in 2, free
/// particles moved in both; engine states are the same in all three).
const VERSION: u32 = 4;
/// The oldest format still read.
const OLDEST: u32 = 2;
/// The magics of format 1, recognised only to say that such a file is too old.
const OLD_MAGICS: [&[u8; 17]; 2] = [b"POWERJAM-DEM-CKPT", b"POWERJAM-MIN-CKPT"];
const HEADER: usize = MAGIC.len() + 1 + 4 + 4;
const CRC: usize = 4;

/// Which run a checkpoint holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The step-for-step engine (`--protocol paper`).
    Engine,
    /// The enthalpy minimiser (`--protocol minimize`).
    Minimizer,
}

impl Kind {
    fn tag(self) -> u8 {
        match self {
            Kind::Engine => b'E',
            Kind::Minimizer => b'M',
        }
    }
    fn from_tag(t: u8) -> Option<Self> {
        match t {
            b'E' => Some(Kind::Engine),
            b'M' => Some(Kind::Minimizer),
            _ => None,
        }
    }
    fn word(self) -> &'static str {
        match self {
            Kind::Engine => "engine",
            Kind::Minimizer => "minimiser",
        }
    }
    fn name(self) -> &'static str {
        match self {
            Kind::Engine => "an engine (--protocol paper) run",
            Kind::Minimizer => "a minimiser (--protocol minimize) run",
        }
    }
}

/// What the fixed-size header of a checkpoint says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    pub kind: Kind,
    pub dim: usize,
    pub version: u32,
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("four bytes"))
}

/// Parses the header at the start of `b` (the whole file or its first [`HEADER`] bytes).
fn parse_header(path: &Path, b: &[u8]) -> Result<Header> {
    if OLD_MAGICS.iter().any(|m| b.starts_with(&m[..])) {
        return Err(Error::parse(
            path,
            0,
            format!(
                "a checkpoint in format 1, written by an older powerjam; this one reads format \
                 {VERSION}: start again without --resume (or finish the run with the powerjam \
                 that wrote it)"
            ),
        ));
    }
    if b.len() < HEADER || &b[..MAGIC.len()] != MAGIC {
        return Err(Error::parse(path, 0, "not a powerjam checkpoint"));
    }
    let version = u32_at(b, MAGIC.len() + 1);
    if !(OLDEST..=VERSION).contains(&version) {
        return Err(Error::parse(
            path,
            0,
            format!(
                "checkpoint format {version}, but this powerjam reads formats {OLDEST} to \
                 {VERSION}: start again without --resume (or use the powerjam that wrote it)"
            ),
        ));
    }
    let kind = Kind::from_tag(b[MAGIC.len()]).ok_or_else(|| {
        Error::parse(
            path,
            0,
            "checkpoint of an unknown kind: the file is damaged; start again without --resume",
        )
    })?;
    Ok(Header {
        kind,
        dim: u32_at(b, MAGIC.len() + 5) as usize,
        version,
    })
}

/// The first two bytes of a gzip stream (RFC 1952), which no plain checkpoint starts with.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// The bytes of the checkpoint at `path` (at most `limit` of them), decompressed where the file
/// is gzipped: one reader for both encodings, so that the header and the whole state are read
/// the same way.
fn read_plain(path: &Path, limit: Option<u64>) -> Result<Vec<u8>> {
    use std::io::BufRead;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let size = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let limit = limit.unwrap_or(u64::MAX);
    let mut r = std::io::BufReader::new(file);
    let gzipped = r
        .fill_buf()
        .map_err(|e| Error::io(path, e))?
        .starts_with(&GZIP_MAGIC);
    let src: Box<dyn Read> = if gzipped {
        Box::new(flate2::bufread::GzDecoder::new(r))
    } else {
        Box::new(r)
    };
    // a plain file is read into one allocation of its size, as `fs::read` does
    let mut b = Vec::with_capacity(size.min(limit) as usize);
    src.take(limit).read_to_end(&mut b).map_err(|e| {
        if gzipped {
            Error::parse(
                path,
                0,
                format!("the gzipped checkpoint cannot be read ({e}): it is damaged or cut short"),
            )
        } else {
            Error::io(path, e)
        }
    })?;
    Ok(b)
}

/// Reads only the header of the checkpoint at `path`.
pub fn header(path: &Path) -> Result<Header> {
    let b = read_plain(path, Some(HEADER.max(OLD_MAGICS[0].len()) as u64))?;
    parse_header(path, &b)
}

/// Writes `state` of a `dim`-dimensional run of `kind` to `path`, atomically, with `meta`;
/// gzipped where `gzip` (the reader recognises either).
fn write<T: Serialize>(
    path: &Path,
    kind: Kind,
    dim: usize,
    state: &T,
    meta: &serde_json::Value,
    gzip: bool,
) -> Result<()> {
    let mut b = Vec::with_capacity(1 << 16);
    b.extend_from_slice(MAGIC);
    b.push(kind.tag());
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.extend_from_slice(&(dim as u32).to_le_bytes());
    let mut b = postcard::to_extend(&(state, meta.to_string()), b)
        .map_err(|e| Error::External(format!("cannot encode the {} state: {e}", kind.word())))?;
    let crc = crc32fast::hash(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    if gzip {
        write_atomic(path, |w| {
            let mut e = flate2::write::GzEncoder::new(w, flate2::Compression::new(6));
            e.write_all(&b)?;
            e.finish().map(|_| ())
        })
    } else {
        write_atomic(path, |w| w.write_all(&b))
    }
}

/// A state kept in checkpoints, with the layouts of the older formats still read.
trait Stored: DeserializeOwned {
    /// Decodes `(state, metadata)` from `b`, written in format `version` ([`OLDEST`] to
    /// [`VERSION`]), returning the bytes after it; by default every format has one layout.
    fn take(_version: u32, b: &[u8]) -> postcard::Result<((Self, String), &[u8])> {
        postcard::take_from_bytes(b)
    }
}

/// Decodes `(Old, metadata)` and converts the state.
fn take_as<Old: DeserializeOwned + Into<T>, T>(b: &[u8]) -> postcard::Result<((T, String), &[u8])> {
    let ((old, meta), rest): ((Old, String), _) = postcard::take_from_bytes(b)?;
    Ok(((old.into(), meta), rest))
}

impl<const D: usize> Stored for EngineState<D> {}

impl Stored for MinimizeState {
    fn take(version: u32, b: &[u8]) -> postcard::Result<((Self, String), &[u8])> {
        match version {
            2 => take_as::<MinimizeStateV2, _>(b),
            3 => take_as::<MinimizeStateV3, _>(b),
            _ => postcard::take_from_bytes(b),
        }
    }
}

/// Reads a checkpoint of `kind` (and of dimension `dim` when `Some`): its dimension, state and
/// the caller's metadata. A file of an older format still read is decoded in that format's
/// layout and converted.
fn read<T: Stored>(
    path: &Path,
    kind: Kind,
    dim: Option<usize>,
) -> Result<(usize, T, serde_json::Value)> {
    let b = read_plain(path, None)?;
    let head = parse_header(path, &b)?;
    if b.len() < HEADER + CRC {
        return Err(Error::parse(path, 0, "checkpoint is truncated"));
    }
    let (body, crc) = b.split_at(b.len() - CRC);
    if crc32fast::hash(body) != u32_at(crc, 0) {
        return Err(Error::parse(
            path,
            0,
            "checkpoint checksum mismatch: the file is damaged (or cut short); start again \
             without --resume",
        ));
    }
    if head.kind != kind {
        return Err(Error::parse(
            path,
            0,
            format!(
                "the checkpoint holds {}, not {}",
                head.kind.name(),
                kind.name()
            ),
        ));
    }
    if let Some(d) = dim.filter(|&d| d != head.dim) {
        return Err(Error::parse(
            path,
            0,
            format!("the checkpoint is {}d, expected {d}d", head.dim),
        ));
    }
    let undecodable = |e| Error::parse(path, 0, format!("cannot decode the checkpoint: {e}"));
    let ((state, meta), rest) = T::take(head.version, &body[HEADER..]).map_err(undecodable)?;
    if !rest.is_empty() {
        return Err(Error::parse(path, 0, "checkpoint has trailing data"));
    }
    let meta = serde_json::from_str(&meta)
        .map_err(|e| Error::parse(path, 0, format!("checkpoint metadata is not JSON: {e}")))?;
    Ok((head.dim, state, meta))
}

/// Writes the engine's state to `path` (atomically), with `meta` stored alongside for the
/// caller.
pub fn save<const D: usize>(
    engine: &Engine<D>,
    meta: serde_json::Value,
    path: &Path,
) -> Result<()> {
    write(path, Kind::Engine, D, engine.state(), &meta, false)
}

/// The dimension stored in a checkpoint (of either kind).
pub fn dimension(path: &Path) -> Result<usize> {
    Ok(header(path)?.dim)
}

/// Reads an engine checkpoint: the engine (with `threads` overriding the stored thread count
/// when `Some`) and the caller's metadata.
pub fn load<const D: usize>(
    path: &Path,
    threads: Option<usize>,
) -> Result<(Engine<D>, serde_json::Value)> {
    let (_, state, meta) = read::<EngineState<D>>(path, Kind::Engine, Some(D))?;
    let engine = Engine::from_state(state, threads).map_err(|e| match e {
        Error::Param(m) => Error::parse(path, 0, m),
        other => other,
    })?;
    Ok((engine, meta))
}

/// Saves a minimiser's whole state ([`MinimizeState`]), atomically; `meta` is the caller's own
/// JSON.
pub fn save_minimizer<const D: usize>(
    m: &Minimizer<D>,
    meta: serde_json::Value,
    path: &Path,
) -> Result<()> {
    write(path, Kind::Minimizer, D, &m.snapshot(), &meta, false)
}

/// Saves a minimiser's state without its history ([`MinimizeState::without_history`]),
/// atomically, in the same format gzipped (its per-particle constants and the preconditioner's
/// repeated stiffnesses halve it: 17 → 8.3 MB at 231,227 spheres): [`load_minimizer`] reads either.
pub fn save_minimizer_lean<const D: usize>(
    m: &Minimizer<D>,
    meta: serde_json::Value,
    path: &Path,
) -> Result<()> {
    write(path, Kind::Minimizer, D, &m.lean_snapshot(), &meta, true)
}

/// True when `path` holds a minimiser checkpoint (not an engine one).
pub fn is_minimizer(path: &Path) -> bool {
    header(path).is_ok_and(|h| h.kind == Kind::Minimizer)
}

/// The dimension and state of a minimiser checkpoint, with the caller's JSON.
pub fn load_minimizer(path: &Path) -> Result<(usize, MinimizeState, serde_json::Value)> {
    read::<MinimizeState>(path, Kind::Minimizer, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Floats whose bits a text format or a careless encoder would not keep.
    fn awkward() -> Vec<f64> {
        vec![
            0.1 + 0.2,
            -0.0,
            f64::MIN_POSITIVE / 3.0,
            f64::from_bits(0x7ff8_0000_dead_beef),
            f64::INFINITY,
            1e308,
        ]
    }

    #[test]
    fn round_trip_keeps_every_bit_and_the_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.bin");
        let meta = serde_json::json!({"traj_bytes": 1234});
        for gzip in [false, true] {
            write(&path, Kind::Engine, 2, &awkward(), &meta, gzip).unwrap();
            assert_eq!(std::fs::read(&path).unwrap().starts_with(&GZIP_MAGIC), gzip);
            assert_eq!(
                header(&path).unwrap(),
                Header {
                    kind: Kind::Engine,
                    dim: 2,
                    version: VERSION
                }
            );
            let (dim, v, m) = read::<Vec<f64>>(&path, Kind::Engine, Some(2)).unwrap();
            assert_eq!(dim, 2);
            assert_eq!(m, meta);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&v), bits(&awkward()));
        }
    }

    /// A lean checkpoint cut short (a copy that stopped) is refused by name, not half-read.
    #[test]
    fn a_gzipped_checkpoint_cut_short_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.bin");
        let long: Vec<f64> = (0..10_000).map(|k| (k as f64).sqrt()).collect();
        write(
            &path,
            Kind::Minimizer,
            3,
            &long,
            &serde_json::Value::Null,
            true,
        )
        .unwrap();
        let good = std::fs::read(&path).unwrap();
        std::fs::write(&path, &good[..good.len() / 2]).unwrap();
        let err = read::<Vec<f64>>(&path, Kind::Minimizer, None)
            .expect_err("refused")
            .to_string();
        assert!(err.contains("damaged or cut short"), "{err}");
        // the header alone is still legible: the file says what it was
        assert!(is_minimizer(&path));
    }

    #[test]
    fn wrong_kind_dimension_version_and_damage_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.bin");
        let null = serde_json::Value::Null;
        write(&path, Kind::Minimizer, 3, &awkward(), &null, false).unwrap();
        let err = |k, d| {
            read::<Vec<f64>>(&path, k, d)
                .expect_err("refused")
                .to_string()
        };
        assert!(
            err(Kind::Engine, None).contains("minimiser"),
            "{}",
            err(Kind::Engine, None)
        );
        assert!(err(Kind::Minimizer, Some(2)).contains("3d, expected 2d"));
        let good = std::fs::read(&path).unwrap();

        let mut b = good.clone();
        b[MAGIC.len() + 1] = 7;
        std::fs::write(&path, &b).unwrap();
        assert!(err(Kind::Minimizer, None).contains("format 7"));

        let mut b = good.clone();
        let k = b.len() - 9;
        b[k] ^= 0x10;
        std::fs::write(&path, &b).unwrap();
        assert!(err(Kind::Minimizer, None).contains("checksum"));

        std::fs::write(&path, &good[..good.len() - 3]).unwrap();
        assert!(err(Kind::Minimizer, None).contains("checksum"));

        let mut old = b"POWERJAM-DEM-CKPT".to_vec();
        old.extend_from_slice(&[1, 0, 0, 0, 3, 0, 0, 0]);
        std::fs::write(&path, &old).unwrap();
        assert!(err(Kind::Engine, None).contains("older powerjam"));
        assert!(!is_minimizer(&path));

        std::fs::write(&path, b"ITEM: TIMESTEP\n0\n").unwrap();
        assert!(err(Kind::Engine, None).contains("not a powerjam checkpoint"));
    }

    /// The tests' stand-in state, the same in every format.
    impl Stored for Vec<f64> {}

    /// The state after a format change, whose older layout is converted on reading.
    #[derive(serde::Deserialize, Debug, PartialEq)]
    struct Grown(Vec<f64>, bool);
    impl From<Vec<f64>> for Grown {
        fn from(v: Vec<f64>) -> Self {
            Grown(v, false)
        }
    }
    impl Stored for Grown {
        fn take(version: u32, b: &[u8]) -> postcard::Result<((Self, String), &[u8])> {
            if version < VERSION {
                take_as::<Vec<f64>, _>(b)
            } else {
                postcard::take_from_bytes(b)
            }
        }
    }

    /// A file of the previous format is decoded in its own layout and converted; one older than
    /// the oldest format read is refused by its number.
    #[test]
    fn the_previous_format_is_read_through_its_own_layout() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.bin");
        let meta = serde_json::json!({"k": 1});
        write(&path, Kind::Minimizer, 3, &vec![1.5, -2.0], &meta, false).unwrap();
        let with_version = |v: u32| {
            let mut b = std::fs::read(&path).unwrap();
            b.truncate(b.len() - CRC);
            b[MAGIC.len() + 1..MAGIC.len() + 5].copy_from_slice(&v.to_le_bytes());
            let crc = crc32fast::hash(&b);
            b.extend_from_slice(&crc.to_le_bytes());
            b
        };
        let old = dir.path().join("old.bin");
        std::fs::write(&old, with_version(OLDEST)).unwrap();
        assert_eq!(header(&old).unwrap().version, OLDEST);
        let (dim, g, m) = read::<Grown>(&old, Kind::Minimizer, None).unwrap();
        assert_eq!((dim, m), (3, meta));
        assert_eq!(g, Grown(vec![1.5, -2.0], false));
        std::fs::write(&old, with_version(OLDEST - 1)).unwrap();
        let err = read::<Grown>(&old, Kind::Minimizer, None)
            .expect_err("refused")
            .to_string();
        assert!(err.contains(&format!("format {}", OLDEST - 1)), "{err}");
    }
}
