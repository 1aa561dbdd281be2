//! Checkpoints: the complete engine state, so that a resumed run continues bit for bit.
//!
//! Format (little endian): the magic `POWERJAM-DEM-CKPT`, a format version, the dimension, a
//! JSON header (parameters, options, box, barostat state, counters, thermo rows and the caller's
//! own metadata; floats in shortest round-trip form, parsed exactly), then every per-particle
//! array as raw IEEE-754 bits, and an FNV-1a checksum of everything before it. Files are written
//! with [`crate::output::write_atomic`], so a kill leaves the previous checkpoint intact.
//!
//! The neighbor list is not stored: it is rebuilt from the positions and box held at its last
//! build, which reproduces it exactly, pair order included.

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::cell::Vector;
use crate::dem::barostat::Barostat;
use crate::dem::domain::Domain;
use crate::dem::engine::{Engine, EngineOptions, ThermoRow};
use crate::dem::force::Particle;
use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::protocol::JamParams;

const MAGIC: &[u8; 17] = b"POWERJAM-DEM-CKPT";
const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(bound = "")]
struct Header<const D: usize> {
    params: JamParams,
    options: EngineOptions,
    n: usize,
    step: u64,
    builds: u64,
    halted: bool,
    virial: [f64; 6],
    mv2: f64,
    domain: Domain<D>,
    held_domain: Domain<D>,
    barostat: Barostat<D>,
    thermo: Vec<ThermoRow>,
    limits: (f64, f64),
    meta: serde_json::Value,
}

/// The engine state a checkpoint restores.
pub(crate) struct Parts<const D: usize> {
    pub p: Vec<Particle<D>>,
    pub f: Vec<Vector<D>>,
    pub held: Vec<Vector<D>>,
    pub ids: Vec<u64>,
    pub types: Vec<u32>,
    pub diam: Vec<f64>,
    pub dens: Vec<f64>,
    pub orig: Vec<u32>,
    pub image: Vec<[i32; D]>,
    pub held_domain: Domain<D>,
    pub domain: Domain<D>,
    pub barostat: Barostat<D>,
    pub step: u64,
    pub virial: [f64; 6],
    pub mv2: f64,
    pub builds: u64,
    pub thermo: Vec<ThermoRow>,
    pub halted: bool,
    pub limits: (f64, f64),
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

struct Out(Vec<u8>);
impl Out {
    fn f(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    fn vecs<const D: usize>(&mut self, v: &[Vector<D>]) {
        for x in v {
            for a in 0..D {
                self.f(x[a]);
            }
        }
    }
}

struct In<'a> {
    b: &'a [u8],
    at: usize,
    path: &'a Path,
}
impl In<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8]> {
        if self.at + n > self.b.len() {
            return Err(Error::parse(
                self.path,
                0,
                "checkpoint is truncated (shorter than its header says)",
            ));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn f(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn vecs<const D: usize>(&mut self, n: usize) -> Result<Vec<Vector<D>>> {
        (0..n)
            .map(|_| {
                let mut v = Vector::<D>::zeros();
                for a in 0..D {
                    v[a] = self.f()?;
                }
                Ok(v)
            })
            .collect()
    }
}

/// Writes the engine's state to `path` (atomically), with `meta` stored alongside for the
/// caller (e.g. how much of its trajectory file belongs to this state).
pub fn save<const D: usize>(
    engine: &Engine<D>,
    meta: serde_json::Value,
    path: &Path,
) -> Result<()> {
    let header = Header::<D> {
        params: engine.params.clone(),
        options: engine.opts.clone(),
        n: engine.len(),
        step: engine.step,
        builds: engine.builds,
        halted: engine.halted,
        virial: engine.virial,
        mv2: engine.mv2,
        domain: engine.domain,
        held_domain: engine.held_domain,
        barostat: engine.barostat.clone(),
        thermo: engine.thermo.clone(),
        limits: engine.limits,
        meta,
    };
    let json = serde_json::to_vec(&header).map_err(|e| Error::External(e.to_string()))?;
    let n = engine.len();
    let mut o = Out(Vec::with_capacity(64 + json.len() + n * (12 * D + 6) * 8));
    o.0.extend_from_slice(MAGIC);
    o.0.extend_from_slice(&VERSION.to_le_bytes());
    o.0.extend_from_slice(&(D as u32).to_le_bytes());
    o.0.extend_from_slice(&(json.len() as u64).to_le_bytes());
    o.0.extend_from_slice(&json);
    for q in &engine.p {
        for a in 0..D {
            o.f(q.x[a]);
        }
        for a in 0..D {
            o.f(q.v[a]);
        }
        o.f(q.radius);
        o.f(q.mass);
    }
    o.vecs(&engine.f);
    o.vecs(&engine.held);
    for i in 0..n {
        o.0.extend_from_slice(&engine.ids[i].to_le_bytes());
        o.0.extend_from_slice(&engine.types[i].to_le_bytes());
        o.f(engine.diam[i]);
        o.f(engine.dens[i]);
        o.0.extend_from_slice(&engine.orig[i].to_le_bytes());
        for a in 0..D {
            o.0.extend_from_slice(&engine.image[i][a].to_le_bytes());
        }
    }
    let sum = fnv1a(&o.0);
    o.0.extend_from_slice(&sum.to_le_bytes());
    write_atomic(path, |w| w.write_all(&o.0))
}

/// The dimension stored in a checkpoint.
pub fn dimension(path: &Path) -> Result<usize> {
    let b = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if b.len() < MAGIC.len() + 8 || &b[..MAGIC.len()] != MAGIC {
        return Err(Error::parse(path, 0, "not a powerjam DEM checkpoint"));
    }
    Ok(u32::from_le_bytes(b[MAGIC.len() + 4..MAGIC.len() + 8].try_into().unwrap()) as usize)
}

/// Reads a checkpoint: the engine (with `threads` overriding the stored thread count when
/// `Some`) and the caller's metadata.
pub fn load<const D: usize>(
    path: &Path,
    threads: Option<usize>,
) -> Result<(Engine<D>, serde_json::Value)> {
    let b = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if b.len() < MAGIC.len() + 24 || &b[..MAGIC.len()] != MAGIC {
        return Err(Error::parse(path, 0, "not a powerjam DEM checkpoint"));
    }
    let body = &b[..b.len() - 8];
    let sum = u64::from_le_bytes(b[b.len() - 8..].try_into().unwrap());
    if fnv1a(body) != sum {
        return Err(Error::parse(
            path,
            0,
            "checkpoint checksum mismatch: the file is damaged; delete it to start over",
        ));
    }
    let mut r = In {
        b: body,
        at: MAGIC.len(),
        path,
    };
    let version = r.u32()?;
    if version != VERSION {
        return Err(Error::parse(
            path,
            0,
            format!("checkpoint format {version} is not {VERSION}"),
        ));
    }
    let dim = r.u32()? as usize;
    if dim != D {
        return Err(Error::parse(
            path,
            0,
            format!("checkpoint is {dim}d, expected {D}d"),
        ));
    }
    let len = r.u64()? as usize;
    let header: Header<D> = serde_json::from_slice(r.take(len)?)
        .map_err(|e| Error::parse(path, 0, format!("checkpoint header: {e}")))?;
    let n = header.n;
    let mut p = Vec::with_capacity(n);
    for _ in 0..n {
        let mut q = Particle {
            x: Vector::<D>::zeros(),
            v: Vector::<D>::zeros(),
            radius: 0.0,
            mass: 0.0,
        };
        for a in 0..D {
            q.x[a] = r.f()?;
        }
        for a in 0..D {
            q.v[a] = r.f()?;
        }
        q.radius = r.f()?;
        q.mass = r.f()?;
        p.push(q);
    }
    let f = r.vecs::<D>(n)?;
    let held = r.vecs::<D>(n)?;
    let (mut ids, mut types, mut diam, mut dens, mut orig, mut image) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for _ in 0..n {
        ids.push(r.u64()?);
        types.push(r.u32()?);
        diam.push(r.f()?);
        dens.push(r.f()?);
        orig.push(r.u32()?);
        let mut im = [0i32; D];
        for v in im.iter_mut() {
            *v = r.u32()? as i32;
        }
        image.push(im);
    }
    if r.at != body.len() {
        return Err(Error::parse(path, 0, "checkpoint has trailing data"));
    }
    let mut options = header.options;
    if let Some(t) = threads {
        options.threads = t;
    }
    let parts = Parts {
        p,
        f,
        held,
        ids,
        types,
        diam,
        dens,
        orig,
        image,
        held_domain: header.held_domain,
        domain: header.domain,
        barostat: header.barostat,
        step: header.step,
        virial: header.virial,
        mv2: header.mv2,
        builds: header.builds,
        thermo: header.thermo,
        halted: header.halted,
        limits: header.limits,
    };
    Ok((Engine::restore(header.params, options, parts)?, header.meta))
}

const MIN_MAGIC: &[u8; 17] = b"POWERJAM-MIN-CKPT";

/// Saves a minimiser's whole state ([`crate::dem::minimize::MinimizeState`], postcard-encoded,
/// CRC-32 checked), atomically; `meta` is the caller's own JSON.
pub fn save_minimizer<const D: usize>(
    m: &crate::dem::minimize::Minimizer<D>,
    meta: serde_json::Value,
    path: &Path,
) -> Result<()> {
    let body = postcard::to_stdvec(&(m.snapshot(), meta.to_string()))
        .map_err(|e| Error::External(format!("cannot encode the minimiser state: {e}")))?;
    let crc = crc32fast::hash(&body);
    write_atomic(path, |w| {
        w.write_all(MIN_MAGIC)?;
        w.write_all(&(D as u32).to_le_bytes())?;
        w.write_all(&crc.to_le_bytes())?;
        w.write_all(&body)
    })
}

/// True when `path` holds a minimiser checkpoint (not an engine one).
pub fn is_minimizer(path: &Path) -> bool {
    std::fs::File::open(path)
        .and_then(|mut f| {
            let mut b = [0u8; 17];
            std::io::Read::read_exact(&mut f, &mut b)?;
            Ok(&b == MIN_MAGIC)
        })
        .unwrap_or(false)
}

/// The dimension and state of a minimiser checkpoint, with the caller's JSON.
pub fn load_minimizer(
    path: &Path,
) -> Result<(
    usize,
    crate::dem::minimize::MinimizeState,
    serde_json::Value,
)> {
    let b = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let head = MIN_MAGIC.len() + 8;
    if b.len() < head || &b[..MIN_MAGIC.len()] != MIN_MAGIC {
        return Err(Error::parse(path, 0, "not a powerjam minimiser checkpoint"));
    }
    let dim = u32::from_le_bytes(b[17..21].try_into().unwrap()) as usize;
    let crc = u32::from_le_bytes(b[21..25].try_into().unwrap());
    let body = &b[head..];
    if crc32fast::hash(body) != crc {
        return Err(Error::parse(
            path,
            0,
            "checksum mismatch: the checkpoint is damaged; start again without --resume",
        ));
    }
    let (state, meta): (crate::dem::minimize::MinimizeState, String) =
        postcard::from_bytes(body)
            .map_err(|e| Error::parse(path, 0, format!("cannot decode the state: {e}")))?;
    let meta = serde_json::from_str(&meta).unwrap_or(serde_json::Value::Null);
    Ok((dim, state, meta))
}
