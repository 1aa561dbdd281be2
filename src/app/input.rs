//! The particle file every analysis subcommand takes: a LAMMPS data file or a dump frame.

use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::lammps::{data, dump};
use crate::packing::AnyPacking;

/// Positional particle file with `--frame` and `--dim`.
#[derive(Debug, Clone, clap::Args)]
pub struct InputArgs {
    /// LAMMPS data file or dump (text, .gz, `dump.*` series, `dump.*.%` per-processor set).
    pub input: PathBuf,
    /// Dump frame to use, 0-based; negative counts from the end (default: the last).
    #[arg(long, allow_hyphen_values = true)]
    pub frame: Option<i64>,
    /// Dimension, overriding detection (data: z bounds ±0.5, zero z tilts, all z = 0;
    /// dump: zero z extent or all z = 0).
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: Option<u8>,
}

/// A loaded particle file.
pub struct Loaded {
    pub packing: AnyPacking,
    /// Per-atom columns beyond what the packing models (dumps only), in packing order.
    pub extra: Vec<(String, Vec<f64>)>,
    /// Timestep of the frame (dumps) or `None` (data files).
    pub timestep: Option<u64>,
    pub source: PathBuf,
}

impl Loaded {
    /// An extra per-atom column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.extra
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// True when `path` looks like a dump rather than a data file.
pub fn is_dump(path: &Path) -> anyhow::Result<bool> {
    let name = path.to_string_lossy();
    if name.contains('*') || name.contains('%') || name.ends_with(".gz") {
        return Ok(true);
    }
    let mut head = [0u8; 4096];
    let mut f =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let n = f
        .read(&mut head)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let text = String::from_utf8_lossy(&head[..n]);
    Ok(text
        .lines()
        .find(|l| !l.trim().is_empty())
        .is_some_and(|l| l.trim_start().starts_with("ITEM:")))
}

impl InputArgs {
    /// Loads the file named on the command line.
    pub fn load(&self) -> anyhow::Result<Loaded> {
        let dim = self.dim.map(|d| d as usize);
        if is_dump(&self.input)? {
            let frame = match self.frame {
                None => None,
                Some(k) if k >= 0 => Some(k as usize),
                Some(k) => {
                    let n = dump::count_frames(&self.input)?;
                    let idx = n as i64 + k;
                    anyhow::ensure!(
                        idx >= 0,
                        "--frame {k}: {} has only {n} frames",
                        self.input.display()
                    );
                    Some(idx as usize)
                }
            };
            let f = dump::read_packing(&self.input, frame, dim)?;
            Ok(Loaded {
                packing: f.packing,
                extra: f.extra,
                timestep: Some(f.timestep),
                source: self.input.clone(),
            })
        } else {
            anyhow::ensure!(
                self.frame.is_none(),
                "--frame applies to dumps; {} is a data file",
                self.input.display()
            );
            Ok(Loaded {
                packing: data::read_data(&self.input, dim)?,
                extra: Vec::new(),
                timestep: None,
                source: self.input.clone(),
            })
        }
    }
}
