//! Regression tests from fuzzing: every malformed input the harness (examples/fuzz_io.rs) kept
//! in tests/data/fuzz_corpus/ must still be refused the same way — no panic, no hang, no
//! round-trip mismatch, the recorded kind of error, and an error that names the file and line.

#[path = "common/fuzz_outcome.rs"]
mod fuzz_outcome;

use std::path::Path;
use std::time::{Duration, Instant};

use powerjam::lammps::{data, dump};

#[test]
fn fuzz_corpus_inputs_are_refused_as_recorded() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz_corpus");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_none())
        .collect();
    files.sort();
    assert!(files.len() >= 100, "the corpus has {} inputs", files.len());
    for f in &files {
        let input = std::fs::read(f).unwrap();
        let why = std::fs::read_to_string(f.with_extension("why")).unwrap();
        let t = Instant::now();
        let (sigs, mismatch) = fuzz_outcome::exec(&input);
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "{} took {:?}",
            f.display(),
            t.elapsed()
        );
        assert!(mismatch.is_none(), "{}: {mismatch:?}", f.display());
        assert!(
            sigs.iter().any(|s| s == why.trim()),
            "{}: recorded {why:?}, now {sigs:?}",
            f.display()
        );
        // every error names the file and a line
        let errors = dump::DumpReader::from_bytes("c.dump", input.clone())
            .map(|r| {
                r.filter_map(|x| x.err())
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
            })
            .unwrap_or_else(|e| vec![e.to_string()]);
        let data_err = std::str::from_utf8(&input)
            .ok()
            .and_then(|t| data::parse_data(Path::new("c.data"), t, None).err())
            .map(|e| e.to_string());
        for (e, name) in errors
            .iter()
            .map(|e| (e.clone(), "c.dump"))
            .chain(data_err.map(|e| (e, "c.data")))
        {
            let rest = e
                .strip_prefix(&format!("{name}:"))
                .unwrap_or_else(|| panic!("{e}"));
            let line: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
            assert!(
                !line.is_empty() && rest[line.len()..].starts_with(": "),
                "{e}"
            );
        }
    }
}
