//! The `ITEM:` lines of a dump frame and the box lines, parsed with nom (numbers with
//! fast-float2, which is both faster and stricter than nom's own float parser).

use nom::branch::alt;
use nom::bytes::complete::{tag, take_till1};
use nom::character::complete::{space0, space1};
use nom::combinator::{all_consuming, eof, map, value};
use nom::multi::many0;
use nom::sequence::{preceded, terminated};
use nom::{IResult, Parser};

use super::bounds::DumpBox;
use super::source::Stream;
use crate::error::{Error, Result};

/// The sections LAMMPS writes in a frame's header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Item {
    Units,
    Time,
    Timestep,
    NumberOfAtoms,
    BoxBounds,
    Atoms,
}

impl Item {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Item::Units => "ITEM: UNITS",
            Item::Time => "ITEM: TIME",
            Item::Timestep => "ITEM: TIMESTEP",
            Item::NumberOfAtoms => "ITEM: NUMBER OF ATOMS",
            Item::BoxBounds => "ITEM: BOX BOUNDS",
            Item::Atoms => "ITEM: ATOMS",
        }
    }
}

fn is_space(b: u8) -> bool {
    b == b' ' || b == b'\t' || b == b'\r'
}

/// Whitespace-separated words.
pub(crate) fn words(i: &[u8]) -> IResult<&[u8], Vec<&[u8]>> {
    terminated(
        many0(preceded(space0, take_till1(is_space))),
        (space0, nom::character::complete::multispace0),
    )
    .parse(i)
}

/// A section and its words, or the text of an `ITEM:` line of another kind.
pub(crate) type ItemLine<'a> = std::result::Result<(Item, Vec<&'a [u8]>), String>;

/// `ITEM: <name>[ words…]`; `Err(text)` for an `ITEM:` line of another kind.
pub(crate) fn item(line: &[u8]) -> Option<ItemLine<'_>> {
    let body = match (tag::<_, _, nom::error::Error<&[u8]>>("ITEM:"), space0).parse(line) {
        Ok((rest, _)) => rest,
        Err(_) => return None,
    };
    let name = alt((
        value(Item::Units, tag("UNITS")),
        value(Item::Timestep, tag("TIMESTEP")),
        value(Item::Time, tag("TIME")),
        value(Item::NumberOfAtoms, tag("NUMBER OF ATOMS")),
        value(Item::BoxBounds, tag("BOX BOUNDS")),
        value(Item::Atoms, tag("ATOMS")),
    ));
    let mut parser = (
        name,
        alt((map(eof, |_| Vec::new()), preceded(space1, words))),
    );
    match parser.parse(body) {
        Ok((rest, (it, w))) if rest.iter().all(|&b| is_space(b)) => Some(Ok((it, w))),
        _ => Some(Err(String::from_utf8_lossy(body).trim().to_string())),
    }
}

/// A float (fast-float2), which must end at whitespace or the end of the line.
pub(crate) fn float(i: &[u8]) -> IResult<&[u8], f64> {
    match fast_float2::parse_partial::<f64, _>(i) {
        Ok((v, n)) if n > 0 && (n == i.len() || is_space(i[n])) => Ok((&i[n..], v)),
        _ => Err(nom::Err::Error(nom::error::Error::new(
            i,
            nom::error::ErrorKind::Float,
        ))),
    }
}

/// A line of floats.
pub(crate) fn floats(line: &[u8]) -> Option<Vec<f64>> {
    all_consuming(terminated(many0(preceded(space0, float)), space0))
        .parse(line)
        .ok()
        .map(|(_, v)| v)
}

/// A line holding one unsigned integer (a `%g`-style `1e+06` is accepted when exact).
pub(crate) fn count(line: &[u8]) -> Option<u64> {
    let t = trim(line);
    if t.is_empty() {
        return None;
    }
    if t.iter().all(|b| b.is_ascii_digit()) {
        return std::str::from_utf8(t).ok()?.parse().ok();
    }
    let t = t.strip_prefix(b"+").unwrap_or(t);
    if t.iter().all(|b| b.is_ascii_digit()) && !t.is_empty() {
        return std::str::from_utf8(t).ok()?.parse().ok();
    }
    let v: f64 = fast_float2::parse(t).ok()?;
    (v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v < 9.007199254740992e15).then_some(v as u64)
}

pub(crate) fn trim(l: &[u8]) -> &[u8] {
    let s = l.iter().position(|&b| !is_space(b)).unwrap_or(l.len());
    let e = l.iter().rposition(|&b| !is_space(b)).map_or(s, |k| k + 1);
    &l[s..e.max(s)]
}

/// A parsed frame header.
pub(super) struct Header {
    pub(super) units: Option<String>,
    pub(super) time: Option<f64>,
    pub(super) timestep: u64,
    pub(super) natoms: u64,
    pub(super) bbox: DumpBox,
    pub(super) columns: Vec<String>,
    pub(super) atoms_line: u64,
}

/// Bytes as text for a message (at most 80 characters).
pub(super) fn text(b: &[u8]) -> String {
    let s = String::from_utf8_lossy(b);
    let s = s.trim();
    if s.chars().count() > 80 {
        format!("{}…", s.chars().take(80).collect::<String>())
    } else {
        s.to_string()
    }
}

/// What a frame header has shown so far.
#[derive(Default)]
struct Partial {
    units: Option<String>,
    time: Option<f64>,
    timestep: Option<u64>,
    natoms: Option<u64>,
    bbox: Option<DumpBox>,
    /// Sections in the order read.
    seen: Vec<Item>,
    /// Line of the frame's first `ITEM:`.
    first_line: u64,
}

fn io_error(s: &Stream, e: std::io::Error) -> Error {
    Error::parse(&s.path, s.chunks.line, e.to_string())
}

/// Reads a frame header; `None` at a clean end of the stream.
pub(super) fn read_header(s: &mut Stream) -> Result<Option<Header>> {
    let mut h = Partial::default();
    loop {
        let Some((item, words, line_no)) = next_item(s, &h)? else {
            return Ok(None);
        };
        h.enter(s, item, line_no)?;
        match item {
            Item::Units | Item::Time | Item::Timestep | Item::NumberOfAtoms => {
                h.read_value(s, item, line_no, &words)?
            }
            Item::BoxBounds => h.bbox = Some(read_box(s, line_no, &words)?),
            Item::Atoms => return h.finish(s, line_no, words).map(Some),
        }
    }
}

/// The next `ITEM:` line with its words and line number (blank lines before a frame are
/// skipped); `None` at a clean end of the stream.
fn next_item(s: &mut Stream, h: &Partial) -> Result<Option<(Item, Vec<String>, u64)>> {
    loop {
        let line_no = s.chunks.line;
        let Some((a, b)) = s.chunks.next_line().map_err(|e| io_error(s, e))? else {
            if h.seen.is_empty() {
                return Ok(None);
            }
            return Err(Error::parse(
                &s.path,
                line_no,
                format!(
                    "the file ends inside a frame header (started at line {}); expected {}",
                    h.first_line,
                    expected_next(&h.seen)
                ),
            ));
        };
        let line = &s.chunks.data()[a..b];
        if trim(line).is_empty() && h.seen.is_empty() {
            continue;
        }
        return match item(line) {
            None => Err(Error::parse(
                &s.path,
                line_no,
                format!(
                    "expected {}, found {:?}",
                    expected_next(&h.seen),
                    text(line)
                ),
            )),
            Some(Err(other)) => Err(unknown_section(&s.path, line_no, &other, &h.seen)),
            Some(Ok((it, w))) => Ok(Some((it, w.iter().map(|w| text(w)).collect(), line_no))),
        };
    }
}

fn unknown_section(path: &std::path::Path, line_no: u64, other: &str, seen: &[Item]) -> Error {
    let hint = if other.starts_with("ENTRIES") || other.starts_with("NUMBER OF ENTRIES") {
        " (this is a dump local, which holds no atoms)"
    } else {
        ""
    };
    Error::parse(
        path,
        line_no,
        format!(
            "unknown section {:?}{hint}; expected {}",
            format!("ITEM: {}", text(other.as_bytes())),
            expected_next(seen)
        ),
    )
}

impl Partial {
    /// Records section `item` at `line_no`, refusing one that appears twice.
    fn enter(&mut self, s: &Stream, item: Item, line_no: u64) -> Result<()> {
        if self.seen.is_empty() {
            self.first_line = line_no;
        }
        if self.seen.contains(&item) {
            return Err(Error::parse(
                &s.path,
                line_no,
                format!(
                    "{} appears twice in the frame that starts at line {}; expected {}",
                    item.name(),
                    self.first_line,
                    expected_next(&self.seen)
                ),
            ));
        }
        self.seen.push(item);
        Ok(())
    }

    /// The one-line value of `UNITS`, `TIME`, `TIMESTEP` or `NUMBER OF ATOMS`.
    fn read_value(
        &mut self,
        s: &mut Stream,
        item: Item,
        line_no: u64,
        words: &[String],
    ) -> Result<()> {
        if !words.is_empty() {
            return Err(Error::parse(
                &s.path,
                line_no,
                format!(
                    "unexpected words after {}: {}",
                    item.name(),
                    words.join(" ")
                ),
            ));
        }
        let vl = s.chunks.line;
        let Some((a, b)) = s.chunks.next_line().map_err(|e| io_error(s, e))? else {
            return Err(Error::parse(
                &s.path,
                vl,
                format!("the file ends after {}; expected its value", item.name()),
            ));
        };
        let v = &s.chunks.data()[a..b];
        let bad = |what: &str| {
            Error::parse(
                &s.path,
                vl,
                format!("{}: expected {what}, found {:?}", item.name(), text(v)),
            )
        };
        match item {
            Item::Units => {
                let w = trim(v);
                if w.is_empty() || w.iter().any(|b| b.is_ascii_whitespace()) {
                    return Err(bad("one unit style (lj, real, metal, si …)"));
                }
                self.units = Some(text(w));
            }
            Item::Time => {
                let t = floats(v)
                    .filter(|t| t.len() == 1)
                    .ok_or_else(|| bad("a number"))?[0];
                if !t.is_finite() {
                    return Err(bad("a finite time"));
                }
                self.time = Some(t);
            }
            Item::Timestep => {
                self.timestep = Some(count(v).ok_or_else(|| bad("a non-negative integer"))?)
            }
            _ => {
                self.natoms =
                    Some(count(v).ok_or_else(|| bad("a non-negative integer atom count"))?)
            }
        }
        Ok(())
    }

    /// The header, at `ITEM: ATOMS` with its column names: every section it needs must have
    /// come before, and each column name once.
    fn finish(self, s: &Stream, line_no: u64, words: Vec<String>) -> Result<Header> {
        for (req, name) in [
            (self.timestep.is_some(), Item::Timestep),
            (self.natoms.is_some(), Item::NumberOfAtoms),
            (self.bbox.is_some(), Item::BoxBounds),
        ] {
            if !req {
                return Err(Error::parse(
                    &s.path,
                    line_no,
                    format!(
                        "missing section {} before ITEM: ATOMS (frame starts at line {})",
                        name.name(),
                        self.first_line
                    ),
                ));
            }
        }
        for (k, w) in words.iter().enumerate() {
            if words[..k].contains(w) {
                return Err(Error::parse(
                    &s.path,
                    line_no,
                    format!(
                        "column {w} appears twice in ITEM: ATOMS; give each column its own name \
                         (dump_modify colname)"
                    ),
                ));
            }
        }
        let natoms = self.natoms.unwrap_or(0);
        if words.is_empty() && natoms > 0 {
            return Err(Error::parse(
                &s.path,
                line_no,
                "ITEM: ATOMS names no columns; expected e.g. `ITEM: ATOMS id type x y z`",
            ));
        }
        Ok(Header {
            units: self.units,
            time: self.time,
            timestep: self.timestep.unwrap_or(0),
            natoms,
            bbox: self.bbox.unwrap(),
            columns: words,
            atoms_line: line_no,
        })
    }
}

fn expected_next(seen: &[Item]) -> String {
    if seen.is_empty() {
        return "ITEM: TIMESTEP (or ITEM: UNITS / ITEM: TIME) to start a frame".into();
    }
    let missing: Vec<&str> = [Item::Timestep, Item::NumberOfAtoms, Item::BoxBounds]
        .iter()
        .filter(|i| !seen.contains(i))
        .map(|i| i.name())
        .collect();
    if missing.is_empty() {
        "ITEM: ATOMS".into()
    } else {
        missing.join(", ")
    }
}

fn read_box(s: &mut Stream, line_no: u64, words: &[String]) -> Result<DumpBox> {
    let w: Vec<&str> = words.iter().map(|s| s.as_str()).collect();
    let (style, flags): (usize, &[&str]) = match w.as_slice() {
        ["abc", "origin", rest @ ..] => (4, rest),
        ["xy", "xz", "yz", rest @ ..] => (3, rest),
        rest => (2, rest),
    };
    // only the plain form predates boundary flags; `xy xz yz` and `abc origin` always carry them
    let pre2009 = flags.is_empty() && style == 2;
    if !pre2009 && flags.len() != 3 {
        return Err(Error::parse(
            &s.path,
            line_no,
            format!(
                "ITEM: BOX BOUNDS has {} boundary flags ({}); expected three, e.g. `pp pp pp`",
                flags.len(),
                flags.join(" ")
            ),
        ));
    }
    for f in flags {
        let ok = f.len() == 2 && f.bytes().all(|b| matches!(b, b'p' | b'f' | b's' | b'm'));
        if !ok {
            return Err(Error::parse(
                &s.path,
                line_no,
                format!(
                    "boundary flag {f:?} in ITEM: BOX BOUNDS is not one of p f s m pairs (e.g. \
                     pp, fs)"
                ),
            ));
        }
    }
    let mut rows = Vec::with_capacity(3);
    for k in 0..3 {
        let ln = s.chunks.line;
        let Some((a, b)) = s
            .chunks
            .next_line()
            .map_err(|e| Error::parse(&s.path, ln, e.to_string()))?
        else {
            return Err(Error::parse(
                &s.path,
                ln,
                format!("the file ends after {k} of the 3 BOX BOUNDS lines"),
            ));
        };
        let line = &s.chunks.data()[a..b];
        let want = if pre2009 { 0 } else { style };
        let what = match style {
            4 => "4 numbers (edge vector and origin component)",
            3 => "3 numbers (lo_bound hi_bound tilt)",
            _ => "2 numbers (lo hi)",
        };
        let v = floats(line).ok_or_else(|| {
            Error::parse(
                &s.path,
                ln,
                format!("box line: expected {what}, found {:?}", text(line)),
            )
        })?;
        if (want != 0 && v.len() != want) || (want == 0 && !(2..=3).contains(&v.len())) {
            return Err(Error::parse(
                &s.path,
                ln,
                format!(
                    "box line has {} numbers, expected {what}: {:?}",
                    v.len(),
                    text(line)
                ),
            ));
        }
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            return Err(Error::parse(
                &s.path,
                ln,
                format!("box line holds {x}, expected finite numbers"),
            ));
        }
        rows.push((ln, v));
    }
    let flags: Vec<String> = flags.iter().map(|s| s.to_string()).collect();
    let geo = |e: Error| Error::parse(&s.path, rows[0].0, format!("ITEM: BOX BOUNDS: {e}"));
    let col = |k: usize| [rows[0].1[k], rows[1].1[k], rows[2].1[k]];
    if style == 4 {
        let r = |i: usize| [rows[i].1[0], rows[i].1[1], rows[i].1[2]];
        return DumpBox::from_general(r(0), r(1), r(2), col(3), flags).map_err(geo);
    }
    let tilted = style == 3 || rows.iter().all(|r| r.1.len() == 3);
    let want = if tilted { 3 } else { 2 };
    if rows.iter().any(|r| r.1.len() != want) {
        return Err(Error::parse(
            &s.path,
            line_no,
            "box lines mix 2 and 3 numbers; expected lo hi (orthogonal) or lo hi tilt \
             (triclinic) on every line",
        ));
    }
    if tilted {
        DumpBox::from_bounding(col(0), col(1), col(2), flags).map_err(geo)
    } else {
        DumpBox::orthogonal(col(0), col(1), flags).map_err(geo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items() {
        let (it, w) = item(b"ITEM: BOX BOUNDS xy xz yz pp pp pp  ")
            .unwrap()
            .unwrap();
        assert_eq!(it, Item::BoxBounds);
        assert_eq!(w.len(), 6);
        assert_eq!(item(b"ITEM: TIMESTEP").unwrap().unwrap().0, Item::Timestep);
        assert_eq!(item(b"ITEM: TIME").unwrap().unwrap().0, Item::Time);
        let (it, w) = item(b"ITEM: ATOMS id type x y z\r").unwrap().unwrap();
        assert_eq!((it, w.len()), (Item::Atoms, 5));
        assert!(item(b"ITEM: ENTRIES c_1").unwrap().is_err());
        assert!(item(b"ITEM: ATOMSX").unwrap().is_err());
        assert!(item(b"1 2 3").is_none());
    }

    #[test]
    fn numbers() {
        assert_eq!(floats(b" -1.5e+00 2 3.25 "), Some(vec![-1.5, 2.0, 3.25]));
        assert_eq!(floats(b"1 2x"), None);
        assert_eq!(floats(b""), Some(vec![]));
        assert_eq!(count(b" 1000 "), Some(1000));
        assert_eq!(count(b"1e+06"), Some(1_000_000));
        assert_eq!(count(b"-3"), None);
        assert_eq!(count(b"2.5"), None);
    }
}
