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
//! what LAMMPS requires for `dimension 2`. The reader recognises 2d (unless told) by the rule it
//! shares with dumps ([`crate::lammps::atoms::detect_dimension`]), and converts the box through
//! [`crate::cell::LammpsBounds`].
//! The tilt line is always written, even for an orthogonal box, so that `fix deform` may tilt it.

use std::collections::HashMap;
use std::fs;
use std::io::Write;
use std::path::Path;

use crate::cell::LammpsBounds;
use crate::error::{Error, Result};
use crate::lammps::atoms::{self, Atoms3, AtomsError};
use crate::lammps::general::GeneralBox;
use crate::output::{push_f64, write_atomic};
use crate::packing::{AnyPacking, Packing};

/// What a data file holds before it is given a dimension: its box as LAMMPS bounds, and the
/// atoms with the line each came from.
#[derive(Clone, Debug)]
struct RawData {
    bounds: LammpsBounds,
    atoms: Atoms3,
    /// Line of each atom's row in the Atoms section.
    lines: Vec<u64>,
}

/// Reads a data file. `dim` forces 2 or 3; `None` detects it by the rule shared with dumps
/// ([`atoms::detect_dimension`]: z bounds ±0.5 or every z = 0, and no z tilts).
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
    let dim = atoms::choose_dimension(dim, || atoms::detect_dimension(&raw.bounds, &raw.atoms))?;
    Ok(match dim {
        2 => AnyPacking::Two(into_packing::<2>(path, raw)?),
        _ => AnyPacking::Three(into_packing::<3>(path, raw)?),
    })
}

fn into_packing<const D: usize>(path: &Path, raw: RawData) -> Result<Packing<D>> {
    let lines = raw.lines;
    atoms::into_packing::<D>(&raw.bounds, raw.atoms).map_err(|AtomsError { row, message }| {
        Error::parse(
            path,
            row.and_then(|i| lines.get(i).copied()).unwrap_or(0),
            message,
        )
    })
}

struct Lines<'a> {
    path: &'a Path,
    text: &'a str,
    it: std::iter::Peekable<std::iter::Enumerate<std::str::Lines<'a>>>,
}

impl<'a> Lines<'a> {
    fn new(path: &'a Path, text: &'a str) -> Self {
        Lines {
            path,
            text,
            it: text.lines().enumerate().peekable(),
        }
    }
    /// Next line as written, and its 1-based number.
    fn next_raw(&mut self) -> Option<(u64, &'a str)> {
        self.it.next().map(|(i, l)| (i as u64 + 1, l))
    }
    /// Next line with its comment removed, and its 1-based number.
    fn next(&mut self) -> Option<(u64, &'a str)> {
        self.next_raw().map(|(n, l)| (n, strip_comment(l).trim()))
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

fn num3(lines: &Lines, line: u64, toks: &[&str], what: [&str; 3]) -> Result<[f64; 3]> {
    Ok([
        num(lines, line, toks[0], what[0])?,
        num(lines, line, toks[1], what[1])?,
        num(lines, line, toks[2], what[2])?,
    ])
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

/// A section header: its line, name and the style after `#` (`Atoms # sphere`).
struct Section {
    line: u64,
    name: &'static str,
    style: String,
}

/// The section `raw_line` opens, if it opens one.
fn section_at(line: u64, raw_line: &str) -> Option<Section> {
    let l = strip_comment(raw_line).trim();
    let name = SECTIONS.iter().find(|s| l.starts_with(**s))?;
    let style = raw_line
        .find('#')
        .map(|k| raw_line[k + 1..].trim().to_string())
        .unwrap_or_default();
    Some(Section { line, name, style })
}

/// The header: counts, the box (restricted, or general triclinic as written), and the first
/// section.
struct Header {
    natoms: usize,
    ntypes: usize,
    lo: [f64; 3],
    hi: [f64; 3],
    tilt: [f64; 3],
    general: [Option<[f64; 3]>; 3],
    origin: Option<[f64; 3]>,
    general_line: u64,
    first: Option<Section>,
}

fn parse_header(lines: &mut Lines) -> Result<Header> {
    let mut h = Header {
        natoms: 0,
        ntypes: 1,
        lo: [f64::NAN; 3],
        hi: [f64::NAN; 3],
        tilt: [0.0; 3],
        general: [None; 3],
        origin: None,
        general_line: 0,
        first: None,
    };
    let mut natoms = None;
    while let Some((n, raw_line)) = lines.next_raw() {
        let l = strip_comment(raw_line).trim();
        if l.is_empty() {
            continue;
        }
        if let Some(s) = section_at(n, raw_line) {
            h.first = Some(s);
            break;
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            [v, "atoms"] => natoms = Some(int(lines, n, v, "atom count")?),
            [v, "atom", "types"] => h.ntypes = int(lines, n, v, "atom type count")?,
            [a, b, lo @ ("xlo" | "ylo" | "zlo"), hi @ ("xhi" | "yhi" | "zhi")]
                if lo[..1] == hi[..1] =>
            {
                let k = ["x", "y", "z"]
                    .iter()
                    .position(|x| lo.starts_with(x))
                    .unwrap();
                h.lo[k] = num(lines, n, a, lo)?;
                h.hi[k] = num(lines, n, b, hi)?;
            }
            [_, _, _, "xy", "xz", "yz"] => h.tilt = num3(lines, n, &t, ["xy", "xz", "yz"])?,
            [_, _, _, v @ ("avec" | "bvec" | "cvec")] => {
                let k = ["avec", "bvec", "cvec"]
                    .iter()
                    .position(|x| x == v)
                    .unwrap();
                h.general[k] = Some(num3(lines, n, &t, [v; 3])?);
                h.general_line = n;
            }
            [_, _, _, "abc", "origin"] => {
                h.origin = Some(num3(lines, n, &t, ["origin"; 3])?);
                h.general_line = n;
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
    h.natoms =
        natoms.ok_or_else(|| Error::parse(lines.path, 0, "missing the 'N atoms' header line"))?;
    Ok(h)
}

impl Header {
    /// The restricted box, and the general-triclinic rotation when the file used one (LAMMPS
    /// ≥ 2024 `write_data … triclinic/general`: rotated onto the restricted cell exactly as a
    /// general-triclinic dump is).
    fn bounds(&self, lines: &Lines) -> Result<(LammpsBounds, Option<GeneralBox>)> {
        let mut b = LammpsBounds {
            lo: self.lo,
            hi: self.hi,
            tilt: self.tilt,
        };
        let mut rotation = None;
        if self.general.iter().any(|g| g.is_some()) || self.origin.is_some() {
            let [Some(a), Some(bv), Some(c)] = self.general else {
                return Err(lines.err(
                    self.general_line,
                    "a general triclinic header needs all of avec, bvec, cvec and abc origin",
                ));
            };
            let (g, gb) = GeneralBox::new(a, bv, c, self.origin.unwrap_or([0.0; 3]))
                .map_err(|e| lines.err(self.general_line, e.to_string()))?;
            b = gb;
            rotation = Some(g);
        }
        for (a, name) in ["x", "y", "z"].iter().enumerate() {
            if b.lo[a].is_nan() {
                return Err(lines.err(0, format!("missing the '{name}lo {name}hi' header line")));
            }
            if b.hi[a] <= b.lo[a] {
                return Err(lines.err(
                    0,
                    format!(
                        "{name}hi = {} is not above {name}lo = {}: not a box",
                        b.hi[a], b.lo[a]
                    ),
                ));
            }
        }
        Ok((b, rotation))
    }
}

/// Rows a section holds.
fn section_rows(lines: &Lines, s: &Section, natoms: usize, ntypes: usize) -> Result<usize> {
    match s.name {
        "Atoms" | "Velocities" => Ok(natoms),
        "Masses" | "Pair Coeffs" | "Atom Type Labels" => Ok(ntypes),
        "PairIJ Coeffs" => ntypes
            .checked_mul(ntypes.saturating_add(1))
            .map(|x| x / 2)
            .ok_or_else(|| lines.err(s.line, format!("{ntypes} atom types is not a count"))),
        other => Err(lines.err(
            s.line,
            format!("section {other:?} is not used by atom_style sphere"),
        )),
    }
}

/// The `count` content lines of section `s`, refusing a section that ends early.
fn take_rows<'a>(lines: &mut Lines<'a>, s: &Section, count: usize) -> Result<Vec<(u64, &'a str)>> {
    let mut rows = Vec::with_capacity(count.min(lines.text.len() / 2 + 1));
    for k in 0..count {
        match lines.next_content() {
            Some((m, l)) if SECTIONS.iter().any(|h| l.starts_with(h)) => {
                return Err(lines.err(
                    m,
                    format!("section {} ends after {k} of {count} lines", s.name),
                ));
            }
            Some(row) => rows.push(row),
            None => {
                return Err(lines.err(
                    s.line,
                    format!(
                        "file ends inside section {}: {k} of {count} lines present",
                        s.name
                    ),
                ))
            }
        }
    }
    Ok(rows)
}

/// The section after section `name`, or `None` at the end of the file.
fn next_section(lines: &mut Lines, name: &str) -> Result<Option<Section>> {
    let Some((m, l)) = lines.next_content() else {
        return Ok(None);
    };
    let raw_line = lines.text.lines().nth(m as usize - 1).unwrap_or("");
    section_at(m, raw_line).map(Some).ok_or_else(|| {
        lines.err(
            m,
            format!(
                "expected a section header after section {name}, found {l:?} (too many lines \
                 in {name}?)"
            ),
        )
    })
}

fn parse_raw(path: &Path, text: &str) -> Result<RawData> {
    let mut lines = Lines::new(path, text);
    if lines.next().is_none() {
        return Err(Error::parse(
            path,
            1,
            "empty file: a LAMMPS data file starts with a title line",
        ));
    }
    let header = parse_header(&mut lines)?;
    let (bounds, rotation) = header.bounds(&lines)?;
    // a corrupt count must not reserve more rows than the text can hold
    let cap = header.natoms.min(text.len() / 8 + 1);
    let mut raw = RawData {
        bounds,
        atoms: Atoms3 {
            ids: Vec::with_capacity(cap),
            types: Vec::with_capacity(cap),
            diameters: Vec::with_capacity(cap),
            densities: Vec::with_capacity(cap),
            positions: Vec::with_capacity(cap),
            images: None,
            velocities: None,
            has_z: true,
        },
        lines: Vec::with_capacity(cap),
    };
    let mut have_atoms = false;
    let mut velocities = None;
    let mut section = header.first;
    while let Some(s) = section.take() {
        let count = section_rows(&lines, &s, header.natoms, header.ntypes)?;
        let rows = take_rows(&mut lines, &s, count)?;
        match s.name {
            "Atoms" => {
                if !s.style.is_empty() && s.style.split_whitespace().next() != Some("sphere") {
                    return Err(lines.err(
                        s.line,
                        format!(
                            "Atoms section is '# {}', expected '# sphere' (atom_style sphere)",
                            s.style
                        ),
                    ));
                }
                have_atoms = true;
                parse_atoms(&lines, &rows, &mut raw)?;
            }
            "Velocities" => velocities = Some(parse_velocities(&lines, &rows)?),
            _ => {}
        }
        section = next_section(&mut lines, s.name)?;
    }
    if !have_atoms {
        return Err(Error::parse(path, 0, "no Atoms section"));
    }
    if let Some(g) = rotation {
        for p in &mut raw.atoms.positions {
            *p = g.rotate_point(*p);
        }
        if let Some(m) = velocities.as_mut() {
            for v in m.values_mut() {
                *v = g.rotate_vector(*v);
            }
        }
    }
    if let Some(m) = velocities {
        raw.atoms.velocities = Some(velocities_by_row(path, &raw.atoms.ids, &m)?);
    }
    Ok(raw)
}

/// The Velocities section by atom id (`id vx vy vz wx wy wz`; the angular velocities are
/// checked and dropped: frictionless spheres do not rotate).
fn parse_velocities(lines: &Lines, rows: &[(u64, &str)]) -> Result<HashMap<u64, [f64; 3]>> {
    let mut m = HashMap::with_capacity(rows.len());
    for &(ln, l) in rows {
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
        let id = int::<u64>(lines, ln, t[0], "atom id")?;
        let v = num3(lines, ln, &t[1..4], ["vx", "vy", "vz"])?;
        num3(lines, ln, &t[4..7], ["wx", "wy", "wz"])?;
        if m.insert(id, v).is_some() {
            return Err(lines.err(ln, format!("atom id {id} has two velocity lines")));
        }
    }
    Ok(m)
}

/// Velocities in the order of the Atoms section; every atom needs one.
fn velocities_by_row(
    path: &Path,
    ids: &[u64],
    by_id: &HashMap<u64, [f64; 3]>,
) -> Result<Vec<[f64; 3]>> {
    ids.iter()
        .map(|id| {
            by_id.get(id).copied().ok_or_else(|| {
                Error::parse(
                    path,
                    0,
                    format!("atom id {id} has no line in the Velocities section"),
                )
            })
        })
        .collect()
}

fn parse_atoms(lines: &Lines, rows: &[(u64, &str)], raw: &mut RawData) -> Result<()> {
    let mut images = Vec::new();
    let mut with_images = None;
    let mut seen: HashMap<u64, u64> = HashMap::with_capacity(rows.len());
    let atoms = &mut raw.atoms;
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
        atoms.ids.push(id);
        atoms.types.push(int(lines, ln, t[1], "atom type")?);
        let d = num(lines, ln, t[2], "diameter")?;
        if d <= 0.0 {
            return Err(lines.err(
                ln,
                format!("diameter {d} must be positive (point particles are not spheres)"),
            ));
        }
        atoms.diameters.push(d);
        let rho = num(lines, ln, t[3], "density")?;
        if rho <= 0.0 {
            return Err(lines.err(ln, format!("density {rho} must be positive")));
        }
        atoms.densities.push(rho);
        atoms
            .positions
            .push(num3(lines, ln, &t[4..7], ["x", "y", "z"])?);
        raw.lines.push(ln);
        if img {
            images.push([
                int(lines, ln, t[7], "ix")?,
                int(lines, ln, t[8], "iy")?,
                int(lines, ln, t[9], "iz")?,
            ]);
        }
    }
    if with_images == Some(true) {
        atoms.images = Some(images);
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
    let b = c.to_lammps();
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        push_f64(&mut s, b.lo[a]);
        s.push(' ');
        push_f64(&mut s, b.hi[a]);
        s.push_str(&format!(" {name}lo {name}hi\n"));
    }
    for k in 0..3 {
        if k > 0 {
            s.push(' ');
        }
        push_f64(&mut s, b.tilt[k]);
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
    use crate::cell::{Cell, Vector};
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
