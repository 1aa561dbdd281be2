//! Writing results so that nothing is ever half-written.
//!
//! Every file goes to a temporary file in the destination's folder and is renamed over the
//! destination only once complete, so a crash, a full disk or an error leaves either the old
//! file or none. Floats are written in their shortest round-trip form (what `%.17g` guarantees,
//! in fewer digits), so a written value reads back bit for bit.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};

/// Writes `path` atomically: `body` fills a buffered temporary file in the same folder, which
/// then replaces `path`. On any error the temporary file is removed and `path` is untouched.
pub fn write_atomic<F>(path: &Path, body: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<&mut fs::File>) -> std::io::Result<()>,
{
    let dir = output_folder(path)?;
    let mut tmp = temp_beside(path, dir).map_err(|e| Error::io(path, e))?;
    {
        let file = tmp.as_file_mut();
        let mut w = BufWriter::with_capacity(1 << 20, file);
        body(&mut w).map_err(|e| Error::io(path, e))?;
        w.flush().map_err(|e| Error::io(path, e))?;
    }
    tmp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Creates the temporary file of an atomic write of `path` in `dir`: hidden, named after it,
/// with the permissions a plain `File::create` gives (`0o666` less the umask; a temporary
/// file's own default, owner-only, would leave results that collaborators cannot read).
pub fn temp_beside(path: &Path, dir: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let prefix = format!(".{name}.");
    let mut b = tempfile::Builder::new();
    b.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir)
}

/// The folder `path` will be written in (its parent, or `.`), which must exist: the temporary
/// file of an atomic write goes there so that the final rename never crosses file systems.
pub fn output_folder(path: &Path) -> Result<&Path> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("output folder {} does not exist", dir.display()),
            ),
        ));
    }
    Ok(dir)
}

/// Writes a value as pretty JSON, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(std::io::Error::other)?;
        writeln!(w)
    })
}

/// Writes rows as CSV with a header, atomically.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<()> {
    write_atomic(path, |w| {
        let mut cw = csv::Writer::from_writer(&mut *w);
        for r in rows {
            cw.serialize(r).map_err(std::io::Error::other)?;
        }
        cw.flush()
    })
}

/// Shortest text that parses back to exactly `x` (scientific notation outside 1e-5..1e16,
/// which LAMMPS, pandas and OVITO all read).
pub fn fmt_f64(x: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, x);
    s
}

/// Appends the shortest round-trip text of `x` to `out`.
pub fn push_f64(out: &mut String, x: f64) {
    use std::fmt::Write as _;
    let a = x.abs();
    if x == 0.0 || (1e-5..1e16).contains(&a) {
        let _ = write!(out, "{x}");
    } else {
        let _ = write!(out, "{x:e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_round_trip_bit_for_bit() {
        let vals = [
            0.0,
            -0.0,
            1.0,
            0.1,
            1.0 / 3.0,
            std::f64::consts::PI * 1e-9,
            6.02214076e23,
            -2.2250738585072014e-308,
            f64::MAX,
            1e-5,
            9.999999999999998e15,
        ];
        for v in vals {
            let s = fmt_f64(v);
            assert_eq!(
                s.parse::<f64>().unwrap().to_bits(),
                v.to_bits(),
                "{v} -> {s}"
            );
        }
    }

    #[test]
    fn atomic_write_leaves_nothing_on_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        let r = write_atomic(&p, |w| {
            writeln!(w, "partial")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert!(!p.exists());
        assert_eq!(
            fs::read_dir(dir.path()).unwrap().count(),
            0,
            "temporary file left behind"
        );
        write_atomic(&p, |w| writeln!(w, "ok")).unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "ok\n");
    }

    /// A result written atomically gets what a plain `File::create` would give it (0o666 less
    /// the umask), not a temporary file's owner-only mode.
    #[cfg(unix)]
    #[test]
    fn atomic_write_has_the_permissions_of_a_plain_create() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain.csv");
        fs::File::create(&plain).unwrap();
        let ours = dir.path().join("ours.csv");
        write_atomic(&ours, |w| w.write_all(b"a,b\n")).unwrap();
        let mode = |p: &Path| fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&ours), mode(&plain));
    }

    #[test]
    fn missing_folder_is_an_error_naming_it() {
        let e = write_atomic(Path::new("/nonexistent-dir-xyz/out.txt"), |_| Ok(())).unwrap_err();
        assert!(e.to_string().contains("nonexistent-dir-xyz"));
    }
}
