//! Shared by the fuzz harness (examples/fuzz_io.rs) and the corpus regression test: the kind
//! of an outcome, i.e. an error message with its location, numbers, quoted text and
//! parenthesised detail blanked, cut to five words — and the run of one input through both
//! readers that produces those outcomes.

use std::path::Path;

use powerjam::lammps::{data, dump};
use powerjam::packing::AnyPacking;

/// The category of error message `msg`.
pub fn category(msg: &str) -> String {
    let mut out = String::new();
    let mut in_quote = false;
    let mut last_digit = false;
    let mut depth = 0;
    let body = msg.splitn(3, ':').nth(2).unwrap_or(msg);
    let mut escaped = false;
    for ch in body.chars() {
        if in_quote {
            if escaped {
                escaped = false;
                continue;
            }
            if ch == '\\' {
                escaped = true;
                continue;
            }
        }
        match ch {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth -= 1,
            _ => {}
        }
        if depth > 0 || ch == ')' || ch == ']' || ch == '}' {
            continue;
        }
        if ch == '"' {
            in_quote = !in_quote;
            out.push('"');
            continue;
        }
        if in_quote {
            continue;
        }
        if ch.is_ascii_digit() {
            if !last_digit {
                out.push('#');
            }
            last_digit = true;
            continue;
        }
        last_digit = false;
        out.push(ch);
    }
    out.split_whitespace().take(5).collect::<Vec<_>>().join(" ")
}

/// Runs one input; returns (outcome signatures, mismatch description).
pub fn exec(input: &[u8]) -> (Vec<String>, Option<String>) {
    let mut sig = Vec::new();
    let mut mismatch = None;
    match dump::DumpReader::from_bytes("fuzz.dump", input.to_vec()) {
        Err(e) => sig.push(format!("dump-open: {}", category(&e.to_string()))),
        Ok(r) => {
            for (k, f) in r.take(64).enumerate() {
                match f {
                    Err(e) => {
                        sig.push(format!("dump: {}", category(&e.to_string())));
                        break;
                    }
                    Ok(f) => {
                        if k == 0 {
                            sig.push("dump: ok".into());
                        }
                        let _ = f.coordinates();
                        let _ = f.detect_dimension();
                        let mut g = f.clone();
                        g.sort_by_id();
                        for dim in [None, Some(2), Some(3)] {
                            match f.to_packing(dim) {
                                Err(e) => {
                                    sig.push(format!("packing: {}", category(&e.to_string())))
                                }
                                Ok(fp) => {
                                    if let Some(m) = dump_round_trip(&fp) {
                                        mismatch = Some(m);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    if let Ok(text) = std::str::from_utf8(input) {
        for dim in [None, Some(2), Some(3)] {
            match data::parse_data(Path::new("fuzz.data"), text, dim) {
                Err(e) => sig.push(format!("data: {}", category(&e.to_string()))),
                Ok(p) => {
                    sig.push("data: ok".into());
                    if let Some(m) = data_round_trip(&p) {
                        mismatch = Some(m);
                    }
                }
            }
        }
    }
    (sig, mismatch)
}

fn dump_round_trip(fp: &dump::FramePacking) -> Option<String> {
    let extra: Vec<(&str, &[f64])> = fp
        .extra
        .iter()
        .map(|(n, v)| (n.as_str(), v.as_slice()))
        .collect();
    let mut b = Vec::new();
    let wrote = powerjam::with_packing!(&fp.packing, p => dump::write_frame(&mut b, p, fp.timestep, &extra));
    if wrote.is_err() {
        return None; // e.g. an extra column whose name cannot be written back
    }
    let back = dump::DumpReader::from_bytes("rt.dump", b)
        .and_then(|mut r| r.next_frame())
        .and_then(|f| f.ok_or_else(|| powerjam::error::Error::Param("no frame".into())))
        .and_then(|f| f.to_packing(Some(fp.packing.dim())));
    match (back, &fp.packing) {
        (Err(e), _) => Some(format!("written dump does not read back: {e}")),
        (Ok(q), AnyPacking::Two(p)) => match &q.packing {
            AnyPacking::Two(r)
                if r.positions == p.positions
                    && r.ids == p.ids
                    && r.diameters == p.diameters
                    && r.images == p.images =>
            {
                None
            }
            _ => Some("2d dump round trip changed the packing".into()),
        },
        (Ok(q), AnyPacking::Three(p)) => match &q.packing {
            AnyPacking::Three(r)
                if r.positions == p.positions
                    && r.ids == p.ids
                    && r.diameters == p.diameters
                    && r.images == p.images =>
            {
                None
            }
            _ => Some("3d dump round trip changed the packing".into()),
        },
    }
}

fn data_round_trip(p: &AnyPacking) -> Option<String> {
    let text = powerjam::with_packing!(p, q => data::format_data(q, "rt"));
    match data::parse_data(Path::new("rt.data"), &text, Some(p.dim())) {
        Err(e) => Some(format!("written data file does not read back: {e}")),
        Ok(q) => {
            let same = match (p, &q) {
                (AnyPacking::Two(a), AnyPacking::Two(b)) => {
                    a.ids == b.ids && a.diameters == b.diameters
                }
                (AnyPacking::Three(a), AnyPacking::Three(b)) => {
                    a.ids == b.ids && a.diameters == b.diameters
                }
                _ => false,
            };
            (!same).then(|| "data round trip changed ids or diameters".to_string())
        }
    }
}
