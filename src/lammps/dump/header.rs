//! The `ITEM:` lines of a dump frame and the box lines, parsed with nom (numbers with
//! fast-float2, which is both faster and stricter than nom's own float parser).

use nom::branch::alt;
use nom::bytes::complete::{tag, take_till1};
use nom::character::complete::{space0, space1};
use nom::combinator::{all_consuming, eof, map, value};
use nom::multi::many0;
use nom::sequence::{preceded, terminated};
use nom::{IResult, Parser};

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

/// An `ITEM:` line's kind and its words, or the text of an unknown item.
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
