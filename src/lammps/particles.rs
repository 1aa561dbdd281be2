//! One reader for any particle file: a LAMMPS data file, a dump (text or gzip, many frames), a
//! dump series `dump.*` or a per-processor set `dump.*.%`. [`read_particles`] tells the kind
//! from the name and the first line ([`is_dump`]), picks the frame ([`ReadOptions::frame`],
//! resolved by [`dump::resolve_frame`]) and returns the packing with the dump's extra columns.
//! Both formats convert to a packing through [`crate::lammps::atoms`], so the dimension rule
//! and the 3→D conversion are the same for either.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::lammps::{data, dump};
use crate::packing::AnyPacking;

/// How to read a particle file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Dump frame, 0-based; negative counts from the end; `None` = the last. A data file has
    /// no frames and refuses one.
    pub frame: Option<i64>,
    /// Dimension 2 or 3, overriding detection.
    pub dim: Option<usize>,
}

/// A particle file read as a packing.
#[derive(Clone, Debug)]
pub struct Particles {
    pub packing: AnyPacking,
    /// Per-atom columns beyond what the packing models (dumps only), in packing order.
    pub extra: Vec<(String, Vec<f64>)>,
    /// Timestep of the frame (dumps) or `None` (data files).
    pub timestep: Option<u64>,
    pub source: PathBuf,
}

impl Particles {
    /// An extra per-atom column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.extra
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// True when `path` names a dump rather than a data file: a file-set pattern (`*`, `%`), a
/// `.gz` name, or a first non-blank line that starts with `ITEM:`.
pub fn is_dump(path: &Path) -> Result<bool> {
    let name = path.to_string_lossy();
    if name.contains('*') || name.contains('%') || name.ends_with(".gz") {
        return Ok(true);
    }
    let mut head = [0u8; 4096];
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let n = f.read(&mut head).map_err(|e| Error::io(path, e))?;
    let text = String::from_utf8_lossy(&head[..n]);
    Ok(text
        .lines()
        .find(|l| !l.trim().is_empty())
        .is_some_and(|l| l.trim_start().starts_with("ITEM:")))
}

/// Reads the particle file at `path` (see the module docs).
pub fn read_particles(path: &Path, opts: &ReadOptions) -> Result<Particles> {
    if is_dump(path)? {
        let f = dump::read_frame_at(path, opts.frame)?.to_packing(opts.dim)?;
        return Ok(Particles {
            packing: f.packing,
            extra: f.extra,
            timestep: Some(f.timestep),
            source: path.to_path_buf(),
        });
    }
    if opts.frame.is_some() {
        return Err(Error::Param(format!(
            "--frame applies to dumps; {} is a data file",
            path.display()
        )));
    }
    Ok(Particles {
        packing: data::read_data(path, opts.dim)?,
        extra: Vec::new(),
        timestep: None,
        source: path.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packing::place_dilute;
    use rand::SeedableRng;

    #[test]
    fn data_files_and_dumps_read_the_same_packing_and_frames_resolve_once() {
        let dir = tempfile::tempdir().unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let d: Vec<f64> = (0..40).map(|k| 1.0 + (k % 4) as f64 * 0.5).collect();
        let (p, _) = place_dilute::<2, _>(&d, 0.2, &mut rng).unwrap();
        let data_path = dir.path().join("p.data");
        data::write_data(&data_path, &p, "t").unwrap();
        let dump_path = dir.path().join("p.dump");
        let mut w = dump::DumpWriter::create(&dump_path).unwrap();
        for step in [0, 10, 20] {
            w.push(&p, step, &[("c_z", &vec![step as f64; p.len()][..])])
                .unwrap();
        }
        w.finish().unwrap();
        assert!(!is_dump(&data_path).unwrap() && is_dump(&dump_path).unwrap());
        let a = read_particles(&data_path, &ReadOptions::default()).unwrap();
        let b = read_particles(&dump_path, &ReadOptions::default()).unwrap();
        let (AnyPacking::Two(pa), AnyPacking::Two(pb)) = (&a.packing, &b.packing) else {
            panic!("2d not detected in both")
        };
        assert_eq!(pa.positions, pb.positions);
        assert_eq!(pa.cell, pb.cell);
        assert_eq!((a.timestep, b.timestep), (None, Some(20)));
        assert_eq!(b.column("c_z").unwrap()[0], 20.0);
        let at = |k| {
            read_particles(
                &dump_path,
                &ReadOptions {
                    frame: Some(k),
                    dim: None,
                },
            )
            .map(|r| r.timestep.unwrap())
        };
        assert_eq!(at(0).unwrap(), 0);
        assert_eq!(at(-2).unwrap(), 10);
        assert_eq!(at(-3).unwrap(), 0);
        for bad in [3, -4] {
            let e = at(bad).unwrap_err().to_string();
            assert!(
                e.contains(&format!("--frame {bad}")) && e.contains("3 frames"),
                "{e}"
            );
        }
        let e = read_particles(
            &data_path,
            &ReadOptions {
                frame: Some(0),
                dim: None,
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--frame applies to dumps"), "{e}");
        let three = read_particles(
            &data_path,
            &ReadOptions {
                frame: None,
                dim: Some(3),
            },
        )
        .unwrap();
        assert_eq!(three.packing.dim(), 3);
    }
}
