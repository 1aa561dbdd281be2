//! Fuzz harness for the dump and data readers that runs on stable Rust (no cargo-fuzz).
//!
//! A seeded mutator (ChaCha8) starts from a seed corpus of valid dumps and data files — built
//! in, plus every file in `--corpus` — and applies byte mutations (bit flips, random bytes,
//! inserts, deletes, duplicated or truncated ranges) and structure-aware ones (tokens replaced
//! by hostile numbers such as `nan`, `1e309`, `9223372036854775808`; lines deleted, repeated,
//! swapped; `ITEM:` headers, box flags and column names swapped in; splices of two inputs;
//! gzip members, whole and truncated). Each input goes through
//!   * the dump reader: every frame, its coordinates, its packing in 2d and 3d, and a
//!     write → read round trip that must reproduce the packing exactly;
//!   * the data reader: parse in 2d/3d/detected, and a write → read round trip.
//!
//! A panic (caught, saved as `panic-*`), a round-trip mismatch (`mismatch-*`) or an input that
//! runs longer than `--timeout-ms` (a watchdog thread saves it as `hang-*` and aborts) is a
//! finding. Inputs whose outcome (the error message with its numbers and quotes blanked) was
//! never seen before join the working corpus; the malformed ones are written to `--save`,
//! which is how `tests/data/fuzz_corpus/` was made.
//!
//! ```text
//! cargo run --release --example fuzz_io -- --execs 10000000 --seed 1 \
//!     --corpus tests/data/fuzz_corpus --save /tmp/fuzz-found
//! ```

use std::collections::HashSet;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use powerjam::cell::{Cell, Vector};
use powerjam::lammps::{data, dump};
use powerjam::packing::Packing;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[path = "../tests/common/fuzz_outcome.rs"]
mod fuzz_outcome;
use fuzz_outcome::exec;

const MAX_INPUT: usize = 1 << 16;

struct Opts {
    execs: u64,
    seed: u64,
    corpus: Option<PathBuf>,
    save: Option<PathBuf>,
    timeout_ms: u64,
}

fn opts() -> Opts {
    let mut o = Opts {
        execs: 1_000_000,
        seed: 1,
        corpus: None,
        save: None,
        timeout_ms: 5000,
    };
    let a: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < a.len() {
        let v = a.get(i + 1).cloned().unwrap_or_default();
        match a[i].as_str() {
            "--execs" => o.execs = v.parse().expect("--execs N"),
            "--seed" => o.seed = v.parse().expect("--seed N"),
            "--corpus" => o.corpus = Some(v.into()),
            "--save" => o.save = Some(v.into()),
            "--timeout-ms" => o.timeout_ms = v.parse().expect("--timeout-ms N"),
            other => panic!("unknown option {other}; see the file's docs"),
        }
        i += 2;
    }
    o
}

fn packing3(seed: u64, n: usize, tilted: bool) -> Packing<3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cell = Cell::new(
        Vector::<3>::new(-1.5, 0.5, 2.0),
        Vector::<3>::new(6.0, 5.0, 5.0),
        &if tilted { [1.2, -0.8, 0.6] } else { [0.0; 3] },
    )
    .unwrap();
    let pos = (0..n)
        .map(|_| cell.to_cartesian(&Vector::<3>::new(rng.random(), rng.random(), rng.random())))
        .collect();
    let d = (0..n).map(|k| 1.0 + (k % 3) as f64 * 0.4).collect();
    let mut p = Packing::new(cell, pos, d);
    p.images = Some((0..n).map(|k| [k as i32 % 3 - 1, 0, 1]).collect());
    p.velocities = Some(
        (0..n)
            .map(|k| Vector::<3>::new(k as f64, -0.5, 0.25))
            .collect(),
    );
    p
}

fn seeds() -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let p = packing3(1, 5, true);
    let mut b = Vec::new();
    dump::write_frame(&mut b, &p, 100, &[("c_nc", &[1.0, 2.0, 3.0, 4.0, 5.0])]).unwrap();
    dump::write_frame(
        &mut b,
        &packing3(2, 3, false),
        200,
        &[("c_nc", &[1.0, 2.0, 3.0])],
    )
    .unwrap();
    out.push(b);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (p2, _) =
        powerjam::packing::place_dilute::<2, _>(&[1.0, 1.5, 2.0, 1.0], 0.1, &mut rng).unwrap();
    let mut b = Vec::new();
    dump::write_frame(&mut b, &p2, 0, &[]).unwrap();
    out.push(b);
    out.push(data::format_data(&p, "seed 3d").into_bytes());
    out.push(data::format_data(&p2, "seed 2d").into_bytes());
    out.push(
        b"ITEM: UNITS\nlj\nITEM: TIME\n0.25\nITEM: TIMESTEP\n50\nITEM: NUMBER OF ATOMS\n3\n\
ITEM: BOX BOUNDS xy xz yz pp pp pp\n-2.3 5.7 1.2\n0.5 6.1 -0.8\n2 7 0.6\n\
ITEM: ATOMS id type xs ys zs ix iy iz xu yu zu xsu ysu zsu element radius mass\n\
2 1 0.307 0.0795 0.9968 0 0 -1 -0.35 1.49 6.98 0.307 0.0795 -0.0032 Ni 0.5 0.52\n\
3 2 0.269 0.509 0.709 1 0 0 0.15 3.47 5.54 1.269 0.509 0.709 C 0.7 1.4\n\
13 1 0.145 0.293 0.423 0 -2 0 -0.61 2.22 4.11 0.145 -1.707 0.423 Ni 0.5 0.52\n\
ITEM: TIMESTEP\n60\nITEM: NUMBER OF ATOMS\n0\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n-0.5 0.5\nITEM: ATOMS id type x y\n"
            .to_vec(),
    );
    out.push(
        b"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS abc origin pp pp pp\n\
2.08 0.41 0.2 1\n0.62 2.29 0.41 -1\n0.2 0.52 1.87 0.5\n\
ITEM: ATOMS id type diameter x y z vx vy vz fx fy fz\n\
1 1 1 1 -1 0.5 1 2 3 0.1 0.2 0.3\n2 1 1.5 2.3 0.4 1.4 -1 0 1 0 0 0\n"
            .to_vec(),
    );
    out.push(
        b"ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS\n0 10\n0 10\n0 10\n\
ITEM: ATOMS id type x y z diameter\n1 1 1e+00 2 3 1\n2 1 4 5 6 1\n"
            .to_vec(),
    );
    out.push(
        b"LAMMPS data file via write_data\n\n2 atoms\n1 atom types\n\n\
2.08 0.41 0.2 avec\n0.62 2.29 0.41 bvec\n0.2 0.52 1.87 cvec\n0 0 0 abc origin\n\n\
Masses\n\n1 1\n\nPair Coeffs # zero\n\n1\n\nAtoms # sphere\n\n\
1 1 1 1 0 0 0 0 0 0\n2 1 1 1 0.3 1.1 0.2 0 -1 0\n\nVelocities\n\n1 1 2 3 0 0 0\n2 -1 0 1 0 0 0\n"
            .to_vec(),
    );
    out
}

const TOKENS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "infinity",
    "1e309",
    "-1e309",
    "1e-400",
    "-0",
    "0",
    "1",
    "-1",
    "2",
    "3",
    "0.5",
    "1e+06",
    "9223372036854775807",
    "9223372036854775808",
    "-9223372036854775809",
    "18446744073709551616",
    "99999999999999999999999",
    "4294967296",
    "2147483648",
    "1.7976931348623157e308",
    "4.9e-324",
    "abc",
    "",
    "+",
    ".",
    "e5",
    "1..2",
    "0x10",
    "1e",
    "--1",
    "ITEM:",
    "xy",
    "xz",
    "yz",
    "pp",
    "ff",
    "abc",
    "origin",
    "#",
    "atoms",
    "Atoms",
    "x",
    "xs",
    "xu",
    "xsu",
    "ix",
    "id",
    "type",
    "diameter",
    "radius",
    "mass",
    "\t",
];

const ITEM_LINES: &[&str] = &[
    "ITEM: TIMESTEP",
    "ITEM: NUMBER OF ATOMS",
    "ITEM: BOX BOUNDS pp pp pp",
    "ITEM: BOX BOUNDS xy xz yz pp pp pp",
    "ITEM: BOX BOUNDS abc origin pp pp pp",
    "ITEM: BOX BOUNDS",
    "ITEM: ATOMS id type x y z",
    "ITEM: ATOMS id type xs ys zs ix iy iz diameter",
    "ITEM: ATOMS id id x",
    "ITEM: ATOMS",
    "ITEM: UNITS",
    "ITEM: TIME",
    "ITEM: ENTRIES c_1",
    "Atoms # sphere",
    "Velocities",
    "Masses",
    "PairIJ Coeffs",
    "1000000000000 atoms",
    "3 atom types",
    "0 1 xlo xhi",
    "1 2 3 xy xz yz",
    "1 0 0 avec",
    "",
];

const COLUMNS: &[&str] = &[
    "id", "type", "x", "y", "z", "xs", "ys", "zs", "xu", "yu", "zu", "xsu", "ysu", "zsu", "ix",
    "iy", "iz", "vx", "vy", "vz", "fx", "fy", "fz", "radius", "diameter", "mass", "density",
    "element", "c_nc", "mol",
];

fn token_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    let mut i = 0;
    while i < b.len() {
        while i < b.len() && b[i].is_ascii_whitespace() {
            i += 1;
        }
        let s = i;
        while i < b.len() && !b[i].is_ascii_whitespace() {
            i += 1;
        }
        if i > s {
            v.push((s, i));
        }
    }
    v
}

fn line_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    let mut s = 0;
    for (i, &c) in b.iter().enumerate() {
        if c == b'\n' {
            v.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < b.len() {
        v.push((s, b.len()));
    }
    v
}

fn mutate(rng: &mut ChaCha8Rng, input: &[u8], other: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    let rounds = 1 + rng.random_range(0..4);
    for _ in 0..rounds {
        let n = b.len();
        match rng.random_range(0..16) {
            0 if n > 0 => {
                let i = rng.random_range(0..n);
                b[i] ^= 1 << rng.random_range(0..8);
            }
            1 if n > 0 => {
                let i = rng.random_range(0..n);
                b[i] = rng.random();
            }
            2 => {
                let i = rng.random_range(0..=n);
                let c = *[b'\n', b' ', b'\r', 0, 0xff, b'#', b'-', b'.', b'e', b'9']
                    .get(rng.random_range(0..10))
                    .unwrap();
                b.insert(i, c);
            }
            3 if n > 0 => {
                let i = rng.random_range(0..n);
                let k = rng.random_range(1..=(n - i).min(64));
                b.drain(i..i + k);
            }
            4 if n > 0 => {
                let i = rng.random_range(0..n);
                let k = rng.random_range(1..=(n - i).min(256));
                let chunk = b[i..i + k].to_vec();
                let j = rng.random_range(0..=b.len());
                b.splice(j..j, chunk);
            }
            5 if n > 0 => b.truncate(rng.random_range(0..n)),
            6..=8 => {
                let t = token_spans(&b);
                if !t.is_empty() {
                    let (s, e) = t[rng.random_range(0..t.len())];
                    let tok = TOKENS[rng.random_range(0..TOKENS.len())];
                    b.splice(s..e, tok.bytes());
                }
            }
            9 => {
                let l = line_spans(&b);
                if !l.is_empty() {
                    let (s, e) = l[rng.random_range(0..l.len())];
                    b.drain(s..e);
                }
            }
            10 => {
                let l = line_spans(&b);
                if !l.is_empty() {
                    let (s, e) = l[rng.random_range(0..l.len())];
                    let line = b[s..e].to_vec();
                    b.splice(s..s, line);
                }
            }
            11 => {
                let l = line_spans(&b);
                if l.len() >= 2 {
                    let (i, j) = (rng.random_range(0..l.len()), rng.random_range(0..l.len()));
                    let (a, c) = (l[i.min(j)], l[i.max(j)]);
                    if a != c {
                        let mut v = b[..a.0].to_vec();
                        v.extend_from_slice(&b[c.0..c.1]);
                        v.extend_from_slice(&b[a.1..c.0]);
                        v.extend_from_slice(&b[a.0..a.1]);
                        v.extend_from_slice(&b[c.1..]);
                        b = v;
                    }
                }
            }
            12 => {
                let l = line_spans(&b);
                let at = if l.is_empty() {
                    0
                } else {
                    l[rng.random_range(0..l.len())].0
                };
                let mut ins = ITEM_LINES[rng.random_range(0..ITEM_LINES.len())]
                    .as_bytes()
                    .to_vec();
                ins.push(b'\n');
                b.splice(at..at, ins);
            }
            13 => {
                // a new column list for an ATOMS header
                if let Some(p) = find(&b, b"ITEM: ATOMS") {
                    let e = b[p..]
                        .iter()
                        .position(|&c| c == b'\n')
                        .map_or(b.len(), |k| p + k);
                    let k = rng.random_range(0..8);
                    let mut h = b"ITEM: ATOMS".to_vec();
                    for _ in 0..k {
                        h.push(b' ');
                        h.extend_from_slice(COLUMNS[rng.random_range(0..COLUMNS.len())].as_bytes());
                    }
                    b.splice(p..e, h);
                }
            }
            14 if !other.is_empty() => {
                let i = rng.random_range(0..=b.len());
                let j = rng.random_range(0..other.len());
                b.truncate(i);
                b.extend_from_slice(&other[j..]);
            }
            _ => {
                // a number nudged: digits changed in place
                let t = token_spans(&b);
                if !t.is_empty() {
                    let (s, e) = t[rng.random_range(0..t.len())];
                    for c in &mut b[s..e] {
                        if c.is_ascii_digit() && rng.random_bool(0.5) {
                            *c = b'0' + rng.random_range(0..10);
                        }
                    }
                }
            }
        }
    }
    b.truncate(MAX_INPUT);
    b
}

fn find(h: &[u8], n: &[u8]) -> Option<usize> {
    h.windows(n.len()).position(|w| w == n)
}

fn gzip(b: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn hash(b: &[u8]) -> u64 {
    // FNV-1a: stable names for saved inputs
    let mut h: u64 = 0xcbf29ce484222325;
    for &c in b {
        h ^= c as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

fn save(dir: &Option<PathBuf>, kind: &str, input: &[u8], note: &str) {
    if let Some(d) = dir {
        let _ = std::fs::create_dir_all(d);
        let name = format!("{kind}-{:016x}", hash(input));
        let _ = std::fs::write(d.join(&name), input);
        if !note.is_empty() {
            let _ = std::fs::write(d.join(format!("{name}.why")), note);
        }
    }
}

fn main() {
    let o = opts();
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let mut corpus = seeds();
    if let Some(dir) = &o.corpus {
        if let Ok(rd) = std::fs::read_dir(dir) {
            let mut files: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
            files.sort();
            for p in files {
                if p.extension().is_some_and(|e| e == "why" || e == "md") {
                    continue;
                }
                if let Ok(b) = std::fs::read(&p) {
                    corpus.push(b);
                }
            }
        }
    }
    eprintln!(
        "fuzz_io: {} seeds, {} executions, seed {}",
        corpus.len(),
        o.execs,
        o.seed
    );
    // quiet panics: they are caught, counted and saved
    std::panic::set_hook(Box::new(|_| {}));
    let started = Arc::new(AtomicU64::new(0));
    let current: Arc<Mutex<Vec<u8>>> = Arc::new(Mutex::new(Vec::new()));
    let t0 = Instant::now();
    {
        let (started, current, save_dir, limit) = (
            started.clone(),
            current.clone(),
            o.save.clone(),
            o.timeout_ms,
        );
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(100));
            let s = started.load(Ordering::Relaxed);
            let now = t0.elapsed().as_millis() as u64 + 1;
            if s != 0 && now > s + limit {
                let input = current.lock().map(|g| g.clone()).unwrap_or_default();
                save(
                    &save_dir,
                    "hang",
                    &input,
                    "ran past the per-input time limit",
                );
                eprintln!("fuzz_io: HANG: an input ran longer than {limit} ms (saved); aborting");
                std::process::abort();
            }
        });
    }
    let mut seen: HashSet<String> = HashSet::new();
    let (mut panics, mut mismatches, mut saved) = (0u64, 0u64, 0u64);
    for i in 0..o.execs {
        let a = &corpus[rng.random_range(0..corpus.len())];
        let b = &corpus[rng.random_range(0..corpus.len())];
        let mut input = mutate(&mut rng, a, b);
        if rng.random_range(0..64) == 0 {
            input = gzip(&input);
            if rng.random_bool(0.3) {
                let k = rng.random_range(0..input.len());
                input.truncate(k);
            }
        }
        if let Ok(mut g) = current.lock() {
            g.clear();
            g.extend_from_slice(&input);
        }
        started.store(t0.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
        let r = std::panic::catch_unwind(|| exec(&input));
        started.store(0, Ordering::Relaxed);
        match r {
            Err(p) => {
                panics += 1;
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                eprintln!("fuzz_io: PANIC at execution {i}: {msg}");
                save(&o.save, "panic", &input, &msg);
            }
            Ok((sigs, mismatch)) => {
                if let Some(m) = mismatch {
                    mismatches += 1;
                    eprintln!("fuzz_io: MISMATCH at execution {i}: {m}");
                    save(&o.save, "mismatch", &input, &m);
                }
                let mut novel = false;
                for s in &sigs {
                    if seen.insert(s.clone()) {
                        novel = true;
                        if !s.ends_with(": ok") && saved < 300 && input.len() <= 4096 {
                            saved += 1;
                            save(&o.save, "malformed", &input, s);
                        }
                    }
                }
                if novel && corpus.len() < 4000 {
                    corpus.push(input);
                }
            }
        }
        if (i + 1) % 1_000_000 == 0 {
            eprintln!(
                "fuzz_io: {} executions, {:.0}/s, {} outcomes, {} panics, {} mismatches",
                i + 1,
                (i + 1) as f64 / t0.elapsed().as_secs_f64(),
                seen.len(),
                panics,
                mismatches
            );
        }
    }
    if let Ok(f) = std::env::var("FUZZ_OUTCOMES") {
        let mut v: Vec<&String> = seen.iter().collect();
        v.sort();
        let _ = std::fs::write(f, v.iter().map(|s| format!("{s}\n")).collect::<String>());
    }
    println!(
        "fuzz_io: {} executions in {:.0} s, seed {}: {} panics, {} hangs, {} round-trip mismatches, {} distinct outcomes, {} malformed inputs saved",
        o.execs,
        t0.elapsed().as_secs_f64(),
        o.seed,
        panics,
        0,
        mismatches,
        seen.len(),
        saved
    );
    if panics + mismatches > 0 {
        std::process::exit(1);
    }
}
