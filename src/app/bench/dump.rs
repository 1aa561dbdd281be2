//! `powerjam bench dump`: dump reading throughput and memory.
//!
//! Reads every frame of the given dump `--repeat` times (large frames parse on rayon's threads;
//! `RAYON_NUM_THREADS=1` keeps them on one; a `.gz` dump inflates on a thread of its own) and
//! reports MB/s of uncompressed text (1 MB = 10⁶ bytes), the bytes held by the largest frame's
//! arrays, and the process's peak resident memory (VmHWM) as
//! a multiple of them. `scripts/bench_dump.sh` generates the dump with LAMMPS and runs the
//! peers (OVITO, pandas) on the same file.

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::lammps::dump::DumpReader;

/// Arguments of `powerjam bench dump`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dump to read (plain, .gz, or a LAMMPS `dump.*` / `dump.*.%` set).
    pub input: PathBuf,
    /// Timed passes; the best is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct Report {
    input: String,
    gzip: bool,
    file_bytes: u64,
    text_bytes: u64,
    frames: usize,
    atoms_last_frame: usize,
    best_seconds: f64,
    mb_per_s: f64,
    /// CPU seconds of the best pass (all threads: the gzip thread too).
    best_cpu_seconds: f64,
    mb_per_cpu_s: f64,
    frame_array_bytes: usize,
    peak_rss_bytes: Option<u64>,
    peak_over_frame_arrays: Option<f64>,
}

/// CPU seconds used by this process so far (all threads).
fn cpu_seconds() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Peak resident set size of this process (Linux `VmHWM`).
fn peak_rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let l = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = l.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.repeat >= 1, "--repeat must be at least 1");
    let file_bytes = crate::lammps::dump::file_bytes(&args.input)?;
    let mut best = f64::INFINITY;
    let mut best_cpu = f64::INFINITY;
    let (mut frames, mut atoms, mut text_bytes, mut arrays, mut gzip) = (0, 0, 0, 0, false);
    for _ in 0..args.repeat {
        let t = Instant::now();
        let c0 = cpu_seconds();
        let mut r = DumpReader::open(&args.input)?;
        gzip = r.is_gzip_set()?;
        let mut nf = 0;
        let mut bytes = 0;
        while let Some(f) = r.next_frame()? {
            nf += 1;
            atoms = f.len();
            arrays = arrays.max(f.bytes());
            bytes = r.bytes_read().max(bytes);
            drop(f);
        }
        let dt = t.elapsed().as_secs_f64();
        best = best.min(dt);
        best_cpu = best_cpu.min(cpu_seconds() - c0);
        frames = nf;
        text_bytes = r.total_bytes_read().max(bytes);
    }
    let peak = peak_rss();
    let rep = Report {
        input: args.input.display().to_string(),
        gzip,
        file_bytes,
        text_bytes,
        frames,
        atoms_last_frame: atoms,
        best_seconds: best,
        mb_per_s: text_bytes as f64 / best / 1e6,
        best_cpu_seconds: best_cpu,
        mb_per_cpu_s: text_bytes as f64 / best_cpu / 1e6,
        frame_array_bytes: arrays,
        peak_rss_bytes: peak,
        peak_over_frame_arrays: peak.map(|p| p as f64 / arrays.max(1) as f64),
    };
    if args.json {
        crate::app::print_json(&rep)?;
    } else {
        println!(
            "{}: {} frames, {} atoms in the last, {:.1} MB of text{} in {:.3} s: {:.0} MB/s \
             ({:.3} CPU s: {:.0} MB per CPU second)",
            rep.input,
            rep.frames,
            rep.atoms_last_frame,
            rep.text_bytes as f64 / 1e6,
            if gzip {
                format!(" ({:.1} MB gzip)", file_bytes as f64 / 1e6)
            } else {
                String::new()
            },
            rep.best_seconds,
            rep.mb_per_s,
            rep.best_cpu_seconds,
            rep.mb_per_cpu_s
        );
        if let (Some(p), Some(r)) = (rep.peak_rss_bytes, rep.peak_over_frame_arrays) {
            println!(
                "peak memory {:.1} MB = {r:.2} × the {:.1} MB of one frame's arrays",
                p as f64 / 1e6,
                arrays as f64 / 1e6
            );
        }
    }
    Ok(())
}
