//! LAMMPS data files for `atom_style sphere`.
//!
//! Layout written and read (LAMMPS `read_data` / `write_data`):
//!
//! ```text
//! <title line>
//!
//! N atoms
//! T atom types
//!
//! xlo xhi xlo xhi
//! ylo yhi ylo yhi
//! zlo zhi zlo zhi
//! xy xz yz xy xz yz
//!
//! Atoms # sphere
//!
//! id type diameter density x y z [ix iy iz]
//!
//! Velocities
//!
//! id vx vy vz wx wy wz
//! ```
//!
//! A 2d file is a 3d file with `zlo zhi = −0.5 0.5`, zero `xz yz` and every `z = 0`: that is
//! what LAMMPS requires for `dimension 2`, and it is how the reader recognises 2d (unless told).
//! The tilt line is always written, even for an orthogonal box, so that `fix deform` may tilt it.

use std::fs;
use std::io::Write;
use std::path::Path;

use crate::cell::{Cell, Vector};
use crate::error::{Error, Result};
use crate::output::{push_f64, write_atomic};
use crate::packing::{AnyPacking, Packing};

/// What a data file holds before it is given a dimension.
#[derive(Clone, Debug)]
struct RawData {
    lo: [f64; 3],
    hi: [f64; 3],
    tilt: [f64; 3],
    atom_types: usize,
    ids: Vec<u64>,
    types: Vec<u32>,
    diameters: Vec<f64>,
    densities: Vec<f64>,
    positions: Vec<[f64; 3]>,
    images: Option<Vec<[i32; 3]>>,
    velocities: Option<Vec<[f64; 3]>>,
}

/// Reads a data file. `dim` forces 2 or 3; `None` recognises 2d from the z extent ±0.5, zero
/// z tilts and all z = 0.
pub fn read_data(path: &Path, dim: Option<usize>) -> Result<AnyPacking> {
    let text = read_text(path)?;
    parse_data(path, &text, dim)
}

/// The file as text; bytes that are not UTF-8 are an error naming their line.
fn read_text(path: &Path) -> Result<String> {
    let bytes = fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() as u64 + 1;
        Error::parse(
            path,
            line,
            "bytes that are not text (UTF-8): expected a LAMMPS data file; a binary restart \
             file must be converted with `write_data` first",
        )
    })
}

/// Reads a data file known to be `D`-dimensional.
pub fn read_data_dim<const D: usize>(path: &Path) -> Result<Packing<D>> {
    let text = read_text(path)?;
    let raw = parse_raw(path, &text)?;
    into_packing::<D>(path, raw)
}

/// Parses data-file text (`path` only names the source in errors).
pub fn parse_data(path: &Path, text: &str, dim: Option<usize>) -> Result<AnyPacking> {
    let raw = parse_raw(path, text)?;
    let dim = match dim {
        Some(d @ (2 | 3)) => d,
        Some(d) => {
            return Err(Error::Param(format!(
                "--dim {d}: only 2 and 3 are supported"
            )))
        }
        None => detect_dim(&raw),
    };
    Ok(match dim {
        2 => AnyPacking::Two(into_packing::<2>(path, raw)?),
        _ => AnyPacking::Three(into_packing::<3>(path, raw)?),
    })
}

fn detect_dim(raw: &RawData) -> usize {
    let flat_z = raw.lo[2] == -0.5 && raw.hi[2] == 0.5 && raw.tilt[1] == 0.0 && raw.tilt[2] == 0.0;
    if flat_z && raw.positions.iter().all(|p| p[2] == 0.0) {
        2
    } else {
        3
    }
}

fn into_packing<const D: usize>(path: &Path, raw: RawData) -> Result<Packing<D>> {
    let geo = |e: Error| Error::parse(path, 0, format!("box: {e}"));
    if D == 2 {
        if raw.tilt[1] != 0.0 || raw.tilt[2] != 0.0 {
            return Err(Error::parse(path, 0, "a 2d box cannot have xz or yz tilts"));
        }
        if let Some(i) = raw.positions.iter().position(|p| p[2] != 0.0) {
            return Err(Error::parse(
                path,
                0,
                format!(
                    "atom id {} has z = {} in a 2d system; 2d atoms must have z = 0",
                    raw.ids[i], raw.positions[i][2]
                ),
            ));
        }
    }
    let lo = Vector::<D>::from_fn(|a, _| raw.lo[a]);
    let len = Vector::<D>::from_fn(|a, _| raw.hi[a] - raw.lo[a]);
    let tilts: Vec<f64> = if D == 2 {
        vec![raw.tilt[0]]
    } else {
        raw.tilt.to_vec()
    };
    let cell = Cell::<D>::new(lo, len, &tilts).map_err(geo)?;
    let positions: Vec<Vector<D>> = raw
        .positions
        .iter()
        .map(|p| Vector::<D>::from_fn(|a, _| p[a]))
        .collect();
    let velocities = raw.velocities.map(|v| {
        v.iter()
            .map(|p| Vector::<D>::from_fn(|a, _| p[a]))
            .collect()
    });
    let images: Option<Vec<[i32; D]>> = raw.images.map(|v| {
        v.iter()
            .map(|im| {
                let mut o = [0i32; D];
                o.copy_from_slice(&im[..D]);
                o
            })
            .collect()
    });
    let _ = raw.atom_types;
    check_reach(&cell, &positions, images.as_deref(), &raw.ids)
        .map_err(|m| Error::parse(path, 0, m))?;
    let p = Packing {
        cell,
        ids: raw.ids,
        types: raw.types,
        diameters: raw.diameters,
        densities: raw.densities,
        positions,
        velocities,
        images,
    };
    p.validate()
        .map_err(|e| Error::parse(path, 0, e.to_string()))?;
    Ok(p)
}

/// Refuses positions so far outside the cell (or image flags so large) that wrapping them
/// would overflow LAMMPS's integer image flags: such a file cannot be written back.
pub(crate) fn check_reach<const D: usize>(
    cell: &Cell<D>,
    positions: &[Vector<D>],
    images: Option<&[[i32; D]]>,
    ids: &[u64],
) -> std::result::Result<(), String> {
    const REACH: f64 = (1u64 << 30) as f64;
    for (i, r) in positions.iter().enumerate() {
        let s = cell.to_reduced(r);
        let im = images.map_or([0; D], |v| v[i]);
        for a in 0..D {
            if !(s[a].abs() < REACH) || im[a].unsigned_abs() >= 1 << 30 {
                return Err(format!(
                    "atom id {} lies {:e} box lengths from the cell along {} (image {}): more \
                     than 2^30, which image flags cannot hold",
                    ids[i],
                    s[a],
                    ["x", "y", "z"][a],
                    im[a]
                ));
            }
        }
    }
    Ok(())
}

struct Lines<'a> {
    path: &'a Path,
    it: std::iter::Peekable<std::iter::Enumerate<std::str::Lines<'a>>>,
}

impl<'a> Lines<'a> {
    /// Next line with its comment removed, and its 1-based number.
    fn next(&mut self) -> Option<(u64, &'a str)> {
        self.it
            .next()
            .map(|(i, l)| (i as u64 + 1, strip_comment(l).trim()))
    }
    /// Next non-blank line.
    fn next_content(&mut self) -> Option<(u64, &'a str)> {
        loop {
            let (n, l) = self.next()?;
            if !l.is_empty() {
                return Some((n, l));
            }
        }
    }
    fn err(&self, line: u64, msg: impl Into<String>) -> Error {
        Error::parse(self.path, line, msg)
    }
}

fn strip_comment(l: &str) -> &str {
    match l.find('#') {
        Some(k) => &l[..k],
        None => l,
    }
}

fn num(lines: &Lines, line: u64, tok: &str, what: &str) -> Result<f64> {
    let v: f64 = fast_float2::parse(tok)
        .map_err(|_| lines.err(line, format!("{what}: expected a number, found {tok:?}")))?;
    if !v.is_finite() {
        return Err(lines.err(line, format!("{what}: {tok} is not a finite number")));
    }
    Ok(v)
}

fn int<T: std::str::FromStr>(lines: &Lines, line: u64, tok: &str, what: &str) -> Result<T> {
    tok.parse::<T>()
        .map_err(|_| lines.err(line, format!("{what}: expected an integer, found {tok:?}")))
}

const SECTIONS: &[&str] = &[
    "Atom Type Labels",
    "Atoms",
    "Velocities",
    "Masses",
    "Pair Coeffs",
    "PairIJ Coeffs",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
];

fn parse_raw(path: &Path, text: &str) -> Result<RawData> {
    let mut lines = Lines {
        path,
        it: text.lines().enumerate().peekable(),
    };
    if lines.next().is_none() {
        return Err(Error::parse(
            path,
            1,
            "empty file: a LAMMPS data file starts with a title line",
        ));
    }
    let (mut natoms, mut ntypes) = (None::<usize>, 1usize);
    let (mut lo, mut hi, mut tilt) = ([f64::NAN; 3], [f64::NAN; 3], [0.0f64; 3]);
    let mut general: [Option<[f64; 3]>; 3] = [None; 3];
    let mut origin: Option<[f64; 3]> = None;
    let mut general_line = 0;
    // header
    let mut section: Option<(u64, String, String)> = None;
    while let Some((n, raw_line)) = lines.it.next().map(|(i, l)| (i as u64 + 1, l)) {
        let l = strip_comment(raw_line).trim();
        if l.is_empty() {
            continue;
        }
        if let Some(name) = SECTIONS.iter().find(|s| l.starts_with(**s)) {
            let style = raw_line
                .find('#')
                .map(|k| raw_line[k + 1..].trim().to_string())
                .unwrap_or_default();
            section = Some((n, name.to_string(), style));
            break;
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            [v, "atoms"] => natoms = Some(int(&lines, n, v, "atom count")?),
            [v, "atom", "types"] => ntypes = int(&lines, n, v, "atom type count")?,
            [a, b, "xlo", "xhi"] => {
                lo[0] = num(&lines, n, a, "xlo")?;
                hi[0] = num(&lines, n, b, "xhi")?;
            }
            [a, b, "ylo", "yhi"] => {
                lo[1] = num(&lines, n, a, "ylo")?;
                hi[1] = num(&lines, n, b, "yhi")?;
            }
            [a, b, "zlo", "zhi"] => {
                lo[2] = num(&lines, n, a, "zlo")?;
                hi[2] = num(&lines, n, b, "zhi")?;
            }
            [a, b, c, "xy", "xz", "yz"] => {
                tilt = [
                    num(&lines, n, a, "xy")?,
                    num(&lines, n, b, "xz")?,
                    num(&lines, n, c, "yz")?,
                ];
            }
            [a, b, c, v @ ("avec" | "bvec" | "cvec")] => {
                let k = ["avec", "bvec", "cvec"]
                    .iter()
                    .position(|x| x == v)
                    .unwrap();
                general[k] = Some([
                    num(&lines, n, a, v)?,
                    num(&lines, n, b, v)?,
                    num(&lines, n, c, v)?,
                ]);
                general_line = n;
            }
            [a, b, c, "abc", "origin"] => {
                origin = Some([
                    num(&lines, n, a, "origin")?,
                    num(&lines, n, b, "origin")?,
                    num(&lines, n, c, "origin")?,
                ]);
                general_line = n;
            }
            [_, "bonds"]
            | [_, "angles"]
            | [_, "dihedrals"]
            | [_, "impropers"]
            | [_, "bond", "types"]
            | [_, "angle", "types"]
            | [_, "dihedral", "types"]
            | [_, "improper", "types"]
            | [_, "extra", ..]
            | [_, "ellipsoids"]
            | [_, "lines"]
            | [_, "triangles"]
            | [_, "bodies"] => {}
            _ => return Err(lines.err(n, format!("unrecognised header line {l:?}"))),
        }
    }
    let natoms =
        natoms.ok_or_else(|| Error::parse(path, 0, "missing the 'N atoms' header line"))?;
    // general triclinic (LAMMPS ≥ 2024 `write_data … triclinic/general`): rotated onto the
    // restricted cell exactly as a general-triclinic dump is
    let mut rotation = None;
    if general.iter().any(|g| g.is_some()) || origin.is_some() {
        let (Some(a), Some(b), Some(c)) = (general[0], general[1], general[2]) else {
            return Err(lines.err(
                general_line,
                "a general triclinic header needs all of avec, bvec, cvec and abc origin",
            ));
        };
        let o = origin.unwrap_or([0.0; 3]);
        let g = crate::lammps::dump::DumpBox::from_general(a, b, c, o, vec![])
            .map_err(|e| lines.err(general_line, e.to_string()))?;
        lo = g.lo;
        hi = g.hi;
        tilt = g.tilt;
        rotation = Some(g);
    }
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        if lo[a].is_nan() {
            return Err(Error::parse(
                path,
                0,
                format!("missing the '{name}lo {name}hi' header line"),
            ));
        }
        if hi[a] <= lo[a] {
            return Err(Error::parse(
                path,
                0,
                format!(
                    "{name}hi = {} is not above {name}lo = {}: not a box",
                    hi[a], lo[a]
                ),
            ));
        }
    }
    // a corrupt count must not reserve more rows than the text can hold
    let cap = natoms.min(text.len() / 8 + 1);
    let mut raw = RawData {
        lo,
        hi,
        tilt,
        atom_types: ntypes,
        ids: Vec::with_capacity(cap),
        types: Vec::with_capacity(cap),
        diameters: Vec::with_capacity(cap),
        densities: Vec::with_capacity(cap),
        positions: Vec::with_capacity(cap),
        images: None,
        velocities: None,
    };
    let mut have_atoms = false;
    let mut vel_by_id: Option<std::collections::HashMap<u64, [f64; 3]>> = None;
    while let Some((n, name, style)) = section.take() {
        let count = match name.as_str() {
            "Atoms" | "Velocities" => natoms,
            "Masses" | "Pair Coeffs" | "Atom Type Labels" => ntypes,
            "PairIJ Coeffs" => ntypes
                .checked_mul(ntypes.saturating_add(1))
                .map(|x| x / 2)
                .ok_or_else(|| lines.err(n, format!("{ntypes} atom types is not a count")))?,
            other => {
                return Err(lines.err(
                    n,
                    format!("section {other:?} is not used by atom_style sphere"),
                ));
            }
        };
        let mut rows = Vec::with_capacity(count.min(text.len() / 2 + 1));
        for k in 0..count {
            match lines.next_content() {
                Some((m, l)) if SECTIONS.iter().any(|s| l.starts_with(s)) => {
                    return Err(
                        lines.err(m, format!("section {name} ends after {k} of {count} lines"))
                    );
                }
                Some(row) => rows.push(row),
                None => {
                    return Err(lines.err(
                        n,
                        format!("file ends inside section {name}: {k} of {count} lines present"),
                    ))
                }
            }
        }
        match name.as_str() {
            "Atoms" => {
                if !style.is_empty() && style.split_whitespace().next() != Some("sphere") {
                    return Err(lines.err(
                        n,
                        format!(
                            "Atoms section is '# {style}', expected '# sphere' (atom_style sphere)"
                        ),
                    ));
                }
                have_atoms = true;
                parse_atoms(&lines, &rows, &mut raw)?;
            }
            "Velocities" => {
                let mut m = std::collections::HashMap::with_capacity(rows.len());
                for &(ln, l) in &rows {
                    let t: Vec<&str> = l.split_whitespace().collect();
                    if t.len() != 7 {
                        return Err(lines.err(
                            ln,
                            format!(
                                "Velocities line has {} columns, expected 7 (id vx vy vz wx wy wz)",
                                t.len()
                            ),
                        ));
                    }
                    let id = int::<u64>(&lines, ln, t[0], "atom id")?;
                    let v = [
                        num(&lines, ln, t[1], "vx")?,
                        num(&lines, ln, t[2], "vy")?,
                        num(&lines, ln, t[3], "vz")?,
                    ];
                    for (k, w) in t[4..7].iter().enumerate() {
                        num(&lines, ln, w, ["wx", "wy", "wz"][k])?;
                    }
                    if m.insert(id, v).is_some() {
                        return Err(lines.err(ln, format!("atom id {id} has two velocity lines")));
                    }
                }
                vel_by_id = Some(m);
            }
            _ => {}
        }
        // next section header
        if let Some((m, l)) = lines.next_content() {
            match SECTIONS.iter().find(|s| l.starts_with(**s)) {
                Some(s) => {
                    let raw_line = text.lines().nth(m as usize - 1).unwrap_or("");
                    let style = raw_line.find('#').map(|k| raw_line[k + 1..].trim().to_string()).unwrap_or_default();
                    section = Some((m, s.to_string(), style));
                }
                None => {
                    return Err(lines.err(
                        m,
                        format!("expected a section header after section {name}, found {l:?} (too many lines in {name}?)"),
                    ))
                }
            }
        }
    }
    if !have_atoms {
        return Err(Error::parse(path, 0, "no Atoms section"));
    }
    if let Some(g) = rotation {
        for p in &mut raw.positions {
            *p = g.rotate_point(*p);
        }
        if let Some(m) = vel_by_id.as_mut() {
            for v in m.values_mut() {
                *v = g.rotate_vector(*v);
            }
        }
    }
    if let Some(m) = vel_by_id {
        let mut v = Vec::with_capacity(natoms);
        for id in &raw.ids {
            v.push(*m.get(id).ok_or_else(|| {
                Error::parse(
                    path,
                    0,
                    format!("atom id {id} has no line in the Velocities section"),
                )
            })?);
        }
        raw.velocities = Some(v);
    }
    Ok(raw)
}

fn parse_atoms(lines: &Lines, rows: &[(u64, &str)], raw: &mut RawData) -> Result<()> {
    let mut images = Vec::new();
    let mut with_images = None;
    let mut seen: std::collections::HashMap<u64, u64> =
        std::collections::HashMap::with_capacity(rows.len());
    for &(ln, l) in rows {
        let t: Vec<&str> = l.split_whitespace().collect();
        let img = match t.len() {
            7 => false,
            10 => true,
            k => {
                return Err(lines.err(
                    ln,
                    format!(
                        "Atoms line has {k} columns, expected 7 (id type diameter density x y z) \
                         or 10 (with ix iy iz)"
                    ),
                ))
            }
        };
        if *with_images.get_or_insert(img) != img {
            return Err(lines.err(ln, "some Atoms lines have image flags and some do not"));
        }
        let id: u64 = int(lines, ln, t[0], "atom id")?;
        if let Some(first) = seen.insert(id, ln) {
            return Err(lines.err(
                ln,
                format!("atom id {id} appears twice in Atoms (also at line {first}); ids must be unique"),
            ));
        }
        raw.ids.push(id);
        raw.types.push(int(lines, ln, t[1], "atom type")?);
        let d = num(lines, ln, t[2], "diameter")?;
        if d <= 0.0 {
            return Err(lines.err(
                ln,
                format!("diameter {d} must be positive (point particles are not spheres)"),
            ));
        }
        raw.diameters.push(d);
        let rho = num(lines, ln, t[3], "density")?;
        if rho <= 0.0 {
            return Err(lines.err(ln, format!("density {rho} must be positive")));
        }
        raw.densities.push(rho);
        raw.positions.push([
            num(lines, ln, t[4], "x")?,
            num(lines, ln, t[5], "y")?,
            num(lines, ln, t[6], "z")?,
        ]);
        if img {
            images.push([
                int(lines, ln, t[7], "ix")?,
                int(lines, ln, t[8], "iy")?,
                int(lines, ln, t[9], "iz")?,
            ]);
        }
    }
    if with_images == Some(true) {
        raw.images = Some(images);
    }
    Ok(())
}

/// Writes `packing` as a data file (`atom_style sphere`), atomically. Positions are wrapped into
/// the cell with image flags that preserve the unwrapped trajectory; 2d packings get z = 0 and
/// `zlo zhi = −0.5 0.5`.
pub fn write_data<const D: usize>(path: &Path, packing: &Packing<D>, title: &str) -> Result<()> {
    packing.validate()?;
    let text = format_data(packing, title);
    write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// The text of a data file for `packing` (see [`write_data`]).
pub fn format_data<const D: usize>(packing: &Packing<D>, title: &str) -> String {
    let c = &packing.cell;
    let n = packing.len();
    let ntypes = packing.types.iter().copied().max().unwrap_or(1).max(1);
    let mut s = String::with_capacity(64 * n + 512);
    let title = title.replace('\n', " ");
    s.push_str(&format!("{title}\n\n{n} atoms\n{ntypes} atom types\n\n"));
    let axes = ["x", "y", "z"];
    for (a, name) in axes.iter().enumerate() {
        if a < D {
            push_f64(&mut s, c.lo()[a]);
            s.push(' ');
            push_f64(&mut s, c.hi()[a]);
        } else {
            s.push_str("-0.5 0.5");
        }
        s.push_str(&format!(" {name}lo {name}hi\n"));
    }
    let tilt = |i: usize, j: usize| if j < D { c.tilt(i, j) } else { 0.0 };
    for (k, (i, j)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
        if k > 0 {
            s.push(' ');
        }
        push_f64(&mut s, tilt(i, j));
    }
    s.push_str(" xy xz yz\n\nAtoms # sphere\n\n");
    for i in 0..n {
        let (w, im) = c.wrap(&packing.positions[i]);
        let prior = packing.images.as_ref().map(|v| v[i]).unwrap_or([0; D]);
        s.push_str(&format!("{} {} ", packing.ids[i], packing.types[i]));
        push_f64(&mut s, packing.diameters[i]);
        s.push(' ');
        push_f64(&mut s, packing.densities[i]);
        for a in 0..3 {
            s.push(' ');
            push_f64(&mut s, if a < D { w[a] } else { 0.0 });
        }
        for a in 0..3 {
            let v = if a < D { im[a] + prior[a] } else { 0 };
            s.push_str(&format!(" {v}"));
        }
        s.push('\n');
    }
    if let Some(v) = &packing.velocities {
        s.push_str("\nVelocities\n\n");
        for i in 0..n {
            s.push_str(&format!("{}", packing.ids[i]));
            for a in 0..3 {
                s.push(' ');
                push_f64(&mut s, if a < D { v[i][a] } else { 0.0 });
            }
            s.push_str(" 0 0 0\n");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packing::place_dilute;
    use rand::SeedableRng;

    fn sample3() -> Packing<3> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let d: Vec<f64> = (0..50).map(|k| 1.0 + (k % 7) as f64 * 0.31).collect();
        let (mut p, _) = place_dilute::<3, _>(&d, 0.1, &mut rng).unwrap();
        p.cell = Cell::new(
            Vector::<3>::new(-1.25, 0.5, 2.0),
            p.cell.lengths(),
            &[0.4, -0.3, 0.2],
        )
        .unwrap();
        p.velocities = Some(p.positions.iter().map(|r| r * 1e-3).collect());
        p
    }

    #[test]
    fn round_trip_3d_is_exact() {
        let p = sample3();
        let text = format_data(&p, "test");
        let AnyPacking::Three(q) = parse_data(Path::new("t.data"), &text, None).unwrap() else {
            panic!("read as 2d")
        };
        assert_eq!(q.cell, p.cell);
        assert_eq!(q.ids, p.ids);
        assert_eq!(q.diameters, p.diameters);
        assert_eq!(q.velocities, p.velocities);
        for i in 0..p.len() {
            let back = q
                .cell
                .unwrap(&q.positions[i], &q.images.as_ref().unwrap()[i]);
            assert!((back - p.positions[i]).norm() < 1e-12);
        }
        // a second round trip is bit for bit
        let text2 = format_data(&q, "test");
        let AnyPacking::Three(r) = parse_data(Path::new("t.data"), &text2, None).unwrap() else {
            panic!()
        };
        assert_eq!(r, q);
    }

    #[test]
    fn two_d_is_recognised_and_round_trips() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let d: Vec<f64> = (0..80).map(|k| 1.0 + (k % 5) as f64).collect();
        let (p, _) = place_dilute::<2, _>(&d, 0.2, &mut rng).unwrap();
        let text = format_data(&p, "2d");
        assert!(text.contains("-0.5 0.5 zlo zhi"));
        assert!(text.contains(" xy xz yz"));
        let AnyPacking::Two(q) = parse_data(Path::new("t.data"), &text, None).unwrap() else {
            panic!("2d not recognised")
        };
        assert_eq!(q.positions, p.positions);
        // forcing 3d reads the same file as a thin slab
        assert_eq!(
            parse_data(Path::new("t.data"), &text, Some(3))
                .unwrap()
                .dim(),
            3
        );
    }

    #[test]
    fn errors_name_file_and_line() {
        let good = format_data(&sample3(), "x");
        let cases: Vec<(String, &str)> = vec![
            (
                good.replacen("Atoms # sphere", "Atoms # atomic", 1),
                "sphere",
            ),
            (
                good.lines().take(20).collect::<Vec<_>>().join("\n"),
                "file ends inside",
            ),
            (good.replacen(" xlo xhi", " xlo", 1), "unrecognised header"),
            (
                good.replacen("50 atoms", "51 atoms", 1),
                "ends after 50 of 51",
            ),
            (
                good.replacen("50 atoms", "49 atoms", 1),
                "expected a section header",
            ),
        ];
        for (text, want) in cases {
            let e = parse_data(Path::new("bad.data"), &text, None)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("bad.data:"), "{e}");
            assert!(e.contains(want), "expected {want:?} in {e}");
        }
        let mut lines: Vec<String> = good.lines().map(String::from).collect();
        let k = lines.iter().position(|l| l.starts_with("Atoms")).unwrap() + 2;
        lines[k] = lines[k]
            .replacen(' ', " nan ", 1)
            .split_whitespace()
            .take(7)
            .collect::<Vec<_>>()
            .join(" ");
        let e = parse_data(Path::new("bad.data"), &lines.join("\n"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("bad.data:{}:", k + 1)), "{e}");
    }
}

#[cfg(test)]
mod hardening_tests {
    use super::*;

    const GOOD: &str = "title\n\n2 atoms\n1 atom types\n\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms # sphere\n\n1 1 1 1 0.5 0.5 0.5\n2 1 1 1 0.1 0.1 0.1\n";

    #[test]
    fn duplicate_ids_name_both_lines() {
        let e = parse_data(
            Path::new("d.data"),
            &GOOD.replace("2 1 1 1 0.1", "1 1 1 1 0.1"),
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("d.data:13: atom id 1 appears twice in Atoms (also at line 12)"),
            "{e}"
        );
    }

    #[test]
    fn absurd_counts_are_errors_not_allocations() {
        for (a, b) in [
            ("2 atoms", "18446744073709551615 atoms"),
            ("1 atom types", "18446744073709551615 atom types"),
        ] {
            let text = GOOD.replace(a, b) + "\nPairIJ Coeffs\n\n1 1\n";
            assert!(parse_data(Path::new("d.data"), &text, None).is_err());
        }
    }

    #[test]
    fn non_text_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bin.data");
        std::fs::write(&p, b"title\n\n\xff\xfe 2 atoms\n").unwrap();
        let e = read_data(&p, None).unwrap_err().to_string();
        assert!(e.contains("bin.data:3:") && e.contains("not text"), "{e}");
    }
}
