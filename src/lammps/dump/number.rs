//! Numbers in atom rows: integers by a SWAR digit loop, floats correctly rounded — Clinger's
//! exact path for short decimals, fast-float2 for the rest.

#[inline(always)]
pub(super) fn is_ws(b: u8) -> bool {
    b == b' ' || b == b'\t' || b == b'\r'
}

/// Eight bytes from `b[i]` as a little-endian word (zero-padded past the end: NUL is not a
/// digit).
#[inline(always)]
fn load8(b: &[u8], i: usize) -> u64 {
    if i + 8 <= b.len() {
        u64::from_le_bytes(b[i..i + 8].try_into().unwrap())
    } else {
        let mut w = [0u8; 8];
        let k = b.len().saturating_sub(i);
        w[..k].copy_from_slice(&b[i..i + k]);
        u64::from_le_bytes(w)
    }
}

/// Leading ASCII digits of `b[i..]` (up to 8) and their value, without a branch per digit:
/// bytes are compared to '0'..'9' all at once and combined by the usual multiply-and-shift.
#[inline(always)]
fn digits8(b: &[u8], i: usize) -> (u64, usize) {
    let y = load8(b, i) ^ ZEROS;
    let len = (non_digits(y).trailing_zeros() / 8) as usize;
    (digits_value(y, len), len)
}

/// Eight ASCII zeros: a word XOR this holds digit values in its digit bytes.
const ZEROS: u64 = 0x3030_3030_3030_3030;

/// Eight bytes from `b[i]`, less [`ZEROS`], without a bounds check.
///
/// SAFETY: `i + 8 <= b.len()`.
#[inline(always)]
unsafe fn word_at(b: &[u8], i: usize) -> u64 {
    u64::from_le((b.as_ptr().add(i) as *const u64).read_unaligned()) ^ ZEROS
}

/// All leading digits of `b[i..]`: `(value, count, end)`; the value wraps past 19 digits
/// (callers check the count).
#[inline(always)]
fn digits(b: &[u8], mut i: usize) -> (u64, u32, usize) {
    let (mut m, mut len) = digits8(b, i);
    let mut nd = len as u32;
    i += len;
    while len == 8 {
        let (v, l) = digits8(b, i);
        len = l;
        if l == 0 {
            break;
        }
        m = m.wrapping_mul(POW10U[l]).wrapping_add(v);
        nd += l as u32;
        i += l;
    }
    (m, nd, i)
}

/// Powers of ten that fit a `u64` (a mantissa of up to 19 digits is gathered exactly).
const POW10U: [u64; 20] = {
    let mut t = [1u64; 20];
    let mut k = 1;
    while k < 20 {
        t[k] = t[k - 1] * 10;
        k += 1;
    }
    t
};

/// An integer at the start of `t`: `(value, bytes used)`; `None` on overflow or no digits.
#[inline(always)]
pub(super) fn parse_int(t: &[u8]) -> Option<(i64, usize)> {
    let mut p = 0;
    let neg = match t.first() {
        Some(b'-') => {
            p = 1;
            true
        }
        Some(b'+') => {
            p = 1;
            false
        }
        _ => false,
    };
    let (m, nd, e) = digits(t, p);
    if nd == 0 {
        return None;
    }
    if nd > 18 {
        // slow, exact path for the longest ids
        let s = std::str::from_utf8(&t[..e]).ok()?;
        return s.parse::<i64>().ok().map(|v| (v, e));
    }
    let v = m as i64;
    Some((if neg { -v } else { v }, e))
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A float starting at `b[p]`: `(value, end)`. Short decimals (what `%g` and `%.16g` write)
/// take Clinger's exact path — an integer mantissa below 2⁵³ times or over an exact power of
/// ten is one correctly rounded operation — and everything else goes to fast-float2. `None`
/// when no number starts here. (The row loop composes [`fixed_point`] and [`general_float`]
/// in this order itself, to skip the checks the fixed-point form makes needless; the tests
/// check the two through this function.)
#[cfg(test)]
fn parse_float_at(b: &[u8], p: usize) -> Option<(f64, usize)> {
    if p + FIXED_AHEAD <= b.len() {
        if let Some(r) = fixed_point(b, p) {
            return Some(r);
        }
    }
    general_float(b, p)
}

/// Bytes [`fixed_point`] and [`short_int`] may look at from a token's start.
pub(super) const FIXED_AHEAD: usize = 26;

/// A mask with the high bit set in every byte of `y` (ASCII less [`ZEROS`]) that is not a
/// digit (no carries cross bytes).
#[inline(always)]
fn non_digits(y: u64) -> u64 {
    (y | ((y & 0x7f7f_7f7f_7f7f_7f7f) + 0x7676_7676_7676_7676)) & 0x8080_8080_8080_8080
}

/// The value of the first `len` (0..=8) digit bytes of `y` (ASCII minus '0').
#[inline(always)]
fn digits_value(y: u64, len: usize) -> u64 {
    // left-align the digits: the bytes shifted in are zero digits at the front
    let mut v = if len == 0 {
        0
    } else {
        y << (64 - 8 * len as u32)
    };
    v = (v.wrapping_mul(10) + (v >> 8)) & 0x00ff_00ff_00ff_00ff;
    v = (v.wrapping_mul(100) + (v >> 16)) & 0x0000_ffff_0000_ffff;
    (v.wrapping_mul(10000) + (v >> 32)) & 0xffff_ffff
}

/// The fixed-point form `[-]d…d.d…d` that `%g` and `%.16g` write for coordinates (at most
/// seven integer and fifteen fraction digits, no exponent), read with two or three word
/// loads and no loop; `None` for every other form (the general path reads those). Needs
/// [`FIXED_AHEAD`] bytes from `p`.
#[inline(always)]
pub(super) fn fixed_point(b: &[u8], p: usize) -> Option<(f64, usize)> {
    // SAFETY (all loads): the caller guarantees FIXED_AHEAD bytes from p; the furthest load
    // ends at p + 1 + 8 + 1 + 16 = p + 26
    let word = |i: usize| unsafe { word_at(b, i) };
    let neg = unsafe { *b.get_unchecked(p) } == b'-';
    let i = p + neg as usize;
    let y = word(i);
    let li = (non_digits(y).trailing_zeros() / 8) as usize;
    // the byte after the integer digits must be the point ('.' ^ '0' = 0x1e)
    if li == 8 || (y >> (8 * li)) & 0xff != 0x1e {
        return None;
    }
    let j = i + li + 1;
    let f0 = word(j);
    let n0 = non_digits(f0);
    let (f, lf) = if n0 != 0 {
        let l = (n0.trailing_zeros() / 8) as usize;
        (digits_value(f0, l), l)
    } else {
        let f1 = word(j + 8);
        let n1 = non_digits(f1);
        if n1 == 0 {
            return None;
        }
        let l = (n1.trailing_zeros() / 8) as usize;
        (digits_value(f0, 8) * POW10U[l] + digits_value(f1, l), 8 + l)
    };
    let e = j + lf;
    // an exponent or anything else glued on: the general path decides
    if li + lf == 0 || li + lf > 19 || unsafe { *b.get_unchecked(e) } > b' ' {
        return None;
    }
    let m = digits_value(y, li) * POW10U[lf] + f;
    let v = if m <= 1 << 53 {
        m as f64 / POW10[lf]
    } else {
        wide_mantissa(m, -(lf as i32))?
    };
    Some((if neg { -v } else { v }, e))
}

/// A token of one to seven digits (ids, types, counts), read with one word load: `(value,
/// end)`, or `None` for every other form (signs, longer numbers, `%g`-written integers:
/// [`parse_int`] reads those). Needs [`FIXED_AHEAD`] bytes from `p`.
#[inline(always)]
pub(super) fn short_int(b: &[u8], p: usize) -> Option<(i64, usize)> {
    // SAFETY: the caller guarantees FIXED_AHEAD ≥ 8 bytes from p
    let y = unsafe { word_at(b, p) };
    let len = (non_digits(y).trailing_zeros() / 8) as usize;
    // the byte after the digits (restored from y) must end the token
    if len == 0 || len == 8 || ((y >> (8 * len)) & 0xff) ^ 0x30 > u64::from(b' ') {
        return None;
    }
    Some((digits_value(y, len) as i64, p + len))
}

/// A float in every form (signs, exponents, long mantissas): the general path.
#[inline(always)]
pub(super) fn general_float(b: &[u8], p: usize) -> Option<(f64, usize)> {
    let n = b.len();
    let mut i = p;
    let neg = b[i] == b'-';
    if neg || b[i] == b'+' {
        i += 1;
    }
    let (mut m, mut nd, e1) = digits(b, i);
    i = e1;
    let mut frac = 0i32;
    if i < n && b[i] == b'.' {
        let (f, fd, e2) = digits(b, i + 1);
        if fd > 0 {
            if fd as usize >= POW10U.len() || nd + fd > 19 {
                return slow_float(b, p);
            }
            m = m.wrapping_mul(POW10U[fd as usize]).wrapping_add(f);
            nd += fd;
            frac = fd as i32;
        }
        i = e2;
    }
    if nd == 0 || nd > 19 {
        return slow_float(b, p);
    }
    let mut e: i32 = 0;
    if i < n && (b[i] | 0x20) == b'e' {
        let mut j = i + 1;
        let eneg = j < n && b[j] == b'-';
        if j < n && (b[j] == b'-' || b[j] == b'+') {
            j += 1;
        }
        let s = j;
        while j < n && b[j].is_ascii_digit() && j - s < 6 {
            e = e * 10 + (b[j] - b'0') as i32;
            j += 1;
        }
        if j == s || (j < n && b[j].is_ascii_digit()) {
            return slow_float(b, p);
        }
        if eneg {
            e = -e;
        }
        i = j;
    }
    let exp = e - frac;
    if !(-22..=22).contains(&exp) {
        return slow_float(b, p);
    }
    let v = if m <= 1 << 53 {
        if exp < 0 {
            m as f64 / POW10[(-exp) as usize]
        } else {
            m as f64 * POW10[exp as usize]
        }
    } else {
        match wide_mantissa(m, exp) {
            Some(v) => v,
            None => return slow_float(b, p),
        }
    };
    Some((if neg { -v } else { v }, i))
}

/// `m · 10^exp` correctly rounded for a mantissa above 2⁵³ (17–19 digits, as `%.17g` and the
/// shortest round-trip form often write) and `|exp| ≤ 22`, or `None` when this cannot be
/// decided cheaply.
///
/// The value is formed as an unevaluated sum `hi + lo` of two doubles, good to about 2⁻¹⁰⁴
/// relative: `m = mh + ml` splits exactly (`ml` is the rounding error of `m as f64`, at most
/// 2¹⁰), the product or quotient by the exact `10^|exp|` keeps its error term exactly (an FMA
/// gives the product's error and the division's remainder), and only the small terms round.
/// Rounding `hi + lo` then gives the correctly rounded value unless `hi + lo` lies within the
/// error bound of a midpoint between two doubles; those rare inputs go to fast-float2.
#[inline(never)]
fn wide_mantissa(m: u64, exp: i32) -> Option<f64> {
    // the two fused multiply-adds are a libm call each unless the CPU's own FMA is enabled
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has FMA
        return unsafe { wide_mantissa_fma(m, exp) };
    }
    wide_mantissa_body(m, exp)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn wide_mantissa_fma(m: u64, exp: i32) -> Option<f64> {
    wide_mantissa_body(m, exp)
}

#[inline(always)]
fn wide_mantissa_body(m: u64, exp: i32) -> Option<f64> {
    let mh = m as f64;
    // |ml| ≤ 2¹⁰ (half an ulp of a value below 2⁶⁴): exact in f64; mh < 2⁶⁴ since m < 10¹⁹
    let ml = m.wrapping_sub(mh as u64) as i64 as f64;
    // `lo` is off by at most `slack` (the roundings of the small terms)
    let (hi, lo, slack) = if exp < 0 {
        let pw = POW10[(-exp) as usize];
        let q = mh / pw;
        // exact: the remainder of a correctly rounded quotient is a double
        let r = (-q).mul_add(pw, mh);
        let lo = (r + ml) / pw;
        (q, lo, lo.abs())
    } else {
        let pw = POW10[exp as usize];
        let h = mh * pw;
        // exact: the rounding error of the product
        let e = mh.mul_add(pw, -h);
        let t = ml * pw;
        (h, e + t, e.abs() + t.abs())
    };
    let s = hi + lo;
    // exact error of the rounded sum (Knuth's two-sum)
    let bb = s - hi;
    let err = (hi - (s - bb)) + (lo - bb);
    let ulp = f64::from_bits(s.to_bits() + 1) - s;
    // distance to the nearest midpoint; below a power of two the spacing halves
    let half = if s.to_bits() & ((1 << 52) - 1) == 0 && err < 0.0 {
        ulp / 4.0
    } else {
        ulp / 2.0
    };
    let bound = slack * 2f64.powi(-50) + s * 2f64.powi(-100);
    (half - err.abs() > bound).then_some(s)
}

#[cold]
fn slow_float(b: &[u8], p: usize) -> Option<(f64, usize)> {
    match fast_float2::parse_partial::<f64, _>(&b[p..]) {
        Ok((v, k)) if k > 0 => Some((v, p + k)),
        _ => None,
    }
}

#[inline(always)]
pub(super) fn ends_token(b: &[u8], i: usize) -> bool {
    i == b.len() || b[i] <= b' '
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn short_ints_take_only_what_they_can_read_whole() {
        let pad = " 7.25 8.5 -42.123456789012345 99\n";
        for (t, want) in [
            ("0", Some(0)),
            ("7", Some(7)),
            ("1234567", Some(1_234_567)),
            ("0012", Some(12)),
            ("12345678", None),
            ("-5", None),
            ("+5", None),
            ("5x", None),
            ("5.0", None),
            ("1e+06", None),
            ("", None),
        ] {
            let b = format!("{t}{pad}").into_bytes();
            assert_eq!(short_int(&b, 0), want.map(|v| (v, t.len())), "{t:?}");
        }
        for end in ["\n", "\t", "\r\n"] {
            let b = format!("42{end}{pad}").into_bytes();
            assert_eq!(short_int(&b, 0), Some((42, 2)), "{end:?}");
        }
    }

    #[test]
    fn fast_floats_are_exactly_the_correctly_rounded_values() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut cases: Vec<String> = vec![
            "0",
            "-0",
            "1",
            "1.",
            ".5",
            "-.5",
            "+3.25",
            "13.4364",
            "1e5",
            "1E-5",
            "2.5e+300",
            "4.9e-324",
            "1.7976931348623157e308",
            "123456789012345678901234",
            "0.30000000000000004",
            "9007199254740993",
            "1e22",
            "1e23",
            "-2.2250738585072014e-308",
            "00000000000000000001.5",
            // the fixed-point path's edges: digit counts around its word sizes, a mantissa
            // past 19 digits, an exponent or a sign it leaves to the general path
            "1234567.123456789012345",
            "1234567.12345678",
            "12345678.5",
            "123456789.25",
            "0.1234567890123456",
            "0.123456789012345",
            "108.0589435426793",
            "-9.007199254740993",
            "9.999999999999999",
            "5.",
            "-0.",
            "-.0",
            "1.5e3",
            "-2.5E-3",
            "+7.5",
        ]
        .into_iter()
        .map(String::from)
        .collect();
        for _ in 0..20000 {
            let x: f64 =
                f64::from_bits(rng.random::<u64>() >> 2) * if rng.random() { 1.0 } else { -1.0 };
            if x.is_finite() {
                cases.push(format!("{x}"));
                cases.push(format!("{x:e}"));
                cases.push(format!("{:.6}", x));
            }
            let y: f64 = rng.random_range(-1000.0..1000.0);
            cases.push(format!("{y:.5}"));
            cases.push(format!("{:.15e}", y));
            cases.push(format!("{}", (y * 1e4).round() / 1e4));
        }
        for y in [0.5f64, 12.25, 108.0589435426793] {
            for k in 0..17 {
                cases.push(format!("{:.*}", k, y + 1e-9));
                cases.push(format!("{:.*}", k, -y * 1e5));
            }
        }
        for _ in 0..20000 {
            let y: f64 = rng.random_range(-120.0..120.0);
            cases.push(format!("{y:.14}"));
            cases.push(format!("{y:.13}"));
            cases.push(format!("{y}"));
        }
        // each value at the end of the text, and with a row's worth of text after it (the
        // fixed-point path needs that much ahead)
        for c in &cases {
            let want: f64 = c.parse().unwrap();
            for tail in ["\n", " 7.25 8.5 -42.123456789012345 99\n"] {
                let b = format!("{c}{tail}").into_bytes();
                let (v, e) = parse_float_at(&b, 0).unwrap();
                assert_eq!(v.to_bits(), want.to_bits(), "{c}");
                assert_eq!(e, c.len(), "{c}");
            }
        }
        for bad in ["x", "-", ".", "e5", "", "1.5x", "-.", "1..5", "12.5.3"] {
            for tail in ["\n", " 7.25 8.5 -42.123456789012345 99\n"] {
                let b = format!("{bad}{tail}").into_bytes();
                assert!(
                    parse_float_at(&b, 0).map_or(true, |(_, e)| !ends_token(&b, e) || e == 0),
                    "{bad}"
                );
            }
        }
    }

    /// The exact decimal digits of `x` and the power of ten of the first one.
    fn exact_digits(x: f64) -> (Vec<u8>, i32) {
        let s = format!("{x:.80e}");
        let (mant, e) = s.split_once('e').unwrap();
        let d = mant.bytes().filter(u8::is_ascii_digit).map(|b| b - b'0');
        (d.collect(), e.parse().unwrap())
    }

    /// The exact decimal digits of the midpoint between `x` and the next double up, and the
    /// power of ten of the first digit.
    fn midpoint_digits(x: f64) -> Option<(Vec<u8>, i32)> {
        let (a, ea) = exact_digits(x);
        let (b, eb) = exact_digits(f64::from_bits(x.to_bits() + 1));
        if ea != eb {
            return None;
        }
        // a + b, with a carry digit in front and a zero behind so that halving is exact
        let mut sum = vec![0u8; a.len() + 2];
        let mut carry = 0;
        for i in (0..a.len()).rev() {
            let v = a[i] + b[i] + carry;
            sum[i + 1] = v % 10;
            carry = v / 10;
        }
        sum[0] = carry;
        let mut rem = 0;
        let mut half: Vec<u8> = sum
            .iter()
            .map(|&d| {
                let v = rem * 10 + d;
                rem = v % 2;
                v / 2
            })
            .collect();
        let mut e = ea + 1;
        while half[0] == 0 {
            half.remove(0);
            e -= 1;
        }
        Some((half, e))
    }

    #[test]
    fn long_mantissas_near_midpoints_round_correctly() {
        // 16–19-digit decimals within one unit of their last digit of the midpoint between
        // two doubles, and exact midpoints: where the two-double value must round right or
        // hand over to fast-float2
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut checked = 0;
        let mut ties = 0;
        let mut cases: Vec<(u64, i32)> = Vec::new();
        for _ in 0..5000 {
            let x: f64 = rng.random_range(1e-3..1e3);
            let Some((mid, e)) = midpoint_digits(x) else {
                continue;
            };
            for k in 16..=19usize {
                let m: u64 = mid[..k].iter().fold(0, |m, &d| m * 10 + d as u64);
                let exp = e - (k as i32 - 1);
                cases.extend([(m - 1, exp), (m, exp), (m + 1, exp)]);
            }
        }
        // exact midpoints above 2^53: odd multiples of half an ulp
        for j in 0..2000u64 {
            for top in [54u32, 58, 62] {
                let ulp = 1u64 << (top - 52);
                let m = (1u64 << top) + j * 7919 * ulp + ulp / 2;
                cases.extend([(m, 0), (m - 1, 0), (m + 1, 0)]);
                ties += 1;
            }
        }
        for (m, exp) in cases {
            for t in [format!("{m}e{exp}"), format!("-{m}e{exp}")] {
                let want: f64 = t.parse().unwrap();
                let mut b = t.as_bytes().to_vec();
                b.push(b'\n');
                let (v, end) = parse_float_at(&b, 0).unwrap();
                assert_eq!(v.to_bits(), want.to_bits(), "{t}");
                assert_eq!(end, t.len());
                checked += 1;
            }
        }
        assert!(checked > 100_000 && ties == 6000, "{checked}");
    }

    #[test]
    fn integers_in_full_range() {
        for v in [
            0i64,
            1,
            -1,
            7,
            12345678,
            123456789,
            -987654321012,
            i64::MAX,
            i64::MIN + 1,
        ] {
            let s = v.to_string();
            assert_eq!(parse_int(s.as_bytes()), Some((v, s.len())), "{s}");
        }
        assert_eq!(parse_int(b"9223372036854775808"), None);
        assert_eq!(parse_int(b"12a"), Some((12, 2)));
    }
}
