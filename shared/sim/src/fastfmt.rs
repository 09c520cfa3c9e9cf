//! f64 to text, byte for byte what `format!("{}", x)` (Rust's `Display` for f64) writes, about
//! four times faster: the shortest round-trip digits come from Ryū (`ryu` crate), laid out the
//! way `Display` lays them out — never an exponent, no trailing `.0` on integers, `-0` for
//! negative zero, `NaN`, `inf`, `-inf`.
//!
//! Ryū and core's Grisu/Dragon both give the shortest decimal that parses back to `x` and, of
//! those, the closest to `x`; they differ only when two candidates are exactly as close (`x`'s
//! exact value ends in a 5 one digit past the shortest form): Ryū rounds that tie to even, core
//! up (2⁻²⁵ = 2.98023223876953125e-8: Ryū `…312`, `Display` `…313`). A tie needs `x`'s exact
//! decimal significand to have at most 18 digits, one more than the shortest form; those
//! numbers (found from the bits, see [`exact_significand`]) are written by `core::fmt` itself.
//!
//! Ryū's own layout differs from `Display` in two more ways, both undone here: it appends `.0`
//! to integers (`100.0`), and outside 1e-5 ≤ |x| < 1e16 it writes an exponent (`1e-7`,
//! `1.5e16`). Between those, and for every fractional number in that range, its text is
//! `Display`'s.

/// Appends `Display`'s text of `x` to `out` without `core::fmt` and without allocating (once
/// `out` has the capacity).
#[inline]
pub fn push_f64(out: &mut String, x: f64) {
    if !x.is_finite() {
        out.push_str(if x.is_nan() {
            "NaN"
        } else if x > 0.0 {
            "inf"
        } else {
            "-inf"
        });
        return;
    }
    let mut buf = ryu::Buffer::new();
    let s = buf.format_finite(x);
    if let Some(exact) = exact_significand(x)
        && digits(exact) > significant_digits(s.as_bytes())
    {
        // A possible tie between two shortest forms: core's choice, by core.
        use std::fmt::Write as _;
        let _ = write!(out, "{x}");
        return;
    }
    let a = x.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        // Plain decimal (Ryū's choice by the same bounds): `Display` is the same text without
        // a trailing ".0".
        out.push_str(s.strip_suffix(".0").unwrap_or(s));
        return;
    }
    // d[.ddd]e±N: the digits and the decimal exponent of the first digit. All of it ASCII, so
    // every cut below is at a character boundary.
    let (mant, exp) = s.split_once('e').expect("ryu writes an exponent outside [1e-5, 1e16)");
    let exp: i32 = exp.parse().expect("ryu writes a decimal exponent");
    let mant = match mant.strip_prefix('-') {
        Some(m) => {
            out.push('-');
            m
        }
        None => mant,
    };
    let (first, rest) = mant.split_at(1);
    let rest = rest.strip_prefix('.').unwrap_or(rest);
    if exp < 0 {
        // 0.000ddd: −exp − 1 zeros after the point, then every digit.
        out.push_str("0.");
        for _ in 0..(-exp - 1) {
            out.push('0');
        }
        out.push_str(first);
        out.push_str(rest);
    } else {
        // ddd000: the digits, then zeros up to exp + 1 integer digits. Ryū uses an exponent
        // only from 1e16 on, where every f64 is an integer, so the digits never reach past the
        // point.
        out.push_str(first);
        out.push_str(rest);
        for _ in (1 + rest.len())..(exp as usize + 1) {
            out.push('0');
        }
    }
}

/// The decimal significand of `x`'s exact value (its digits without the point and without
/// trailing zeros) when it is below 10¹⁸, else `None`. With x = m 2^k, m odd: for k < 0 it is
/// m 5^(−k) (x = m 5^(−k) / 10^(−k); odd, so no trailing zero), for k ≥ 0 it is m 2^k (no
/// factor 5, so no trailing zero). Most numbers of a run have k < −26 and are answered from
/// the exponent alone (5²⁷ > 10¹⁸).
#[inline]
fn exact_significand(x: f64) -> Option<u64> {
    const LIMIT: u128 = 1_000_000_000_000_000_000;
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, k) = if biased == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), biased - 1075)
    };
    if m == 0 {
        return None;
    }
    let tz = m.trailing_zeros();
    let (m, k) = ((m >> tz) as u128, k + tz as i32);
    let s = if k >= 0 {
        if k >= 64 {
            return None;
        }
        m << k
    } else {
        if -k > 26 {
            return None;
        }
        m * 5u128.pow((-k) as u32)
    };
    (s < LIMIT).then_some(s as u64)
}

/// Number of decimal digits of `n` (1 for 0).
#[inline]
fn digits(n: u64) -> usize {
    n.checked_ilog10().map_or(1, |d| d as usize + 1)
}

/// Significant digits of Ryū's text: its mantissa's digits without leading and trailing zeros.
fn significant_digits(s: &[u8]) -> usize {
    let mant = s.split(|&b| b == b'e').next().unwrap_or(s);
    let first = mant.iter().position(|b| (b'1'..=b'9').contains(b));
    let last = mant.iter().rposition(|b| (b'1'..=b'9').contains(b));
    match (first, last) {
        (Some(f), Some(l)) => mant[f..=l].iter().filter(|b| b.is_ascii_digit()).count(),
        _ => 1,
    }
}

#[cfg(test)]
mod tests {
    use super::push_f64;

    fn check(x: f64) {
        let mut s = String::new();
        push_f64(&mut s, x);
        assert_eq!(s, format!("{x}"), "bits {:#018x}", x.to_bits());
    }

    #[test]
    fn special_values_and_the_layout_boundaries() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            f64::from_bits(1),
            f64::from_bits(0x000f_ffff_ffff_ffff),
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            1e-5,
            9.999_999_999_999_999e-6,
            1e-7,
            1.5e-7,
            1e15,
            9.999_999_999_999_998e15,
            1e16,
            1.5e16,
            123_456_789_012_345_680.0,
            1e22,
            1e23,
            1e300,
            -1e-300,
            0.1,
            0.3,
            2.0f64.powi(53),
            2.0f64.powi(53) + 2.0,
            2.0f64.powi(-1074),
            4.9e6,
            -0.000_123,
            // Ties between two shortest forms (Ryū rounds them to even, `Display` up).
            2.0f64.powi(-25),
            f64::from_bits(4_822_312_706_657_357_780),
        ] {
            check(x);
        }
    }

    #[test]
    fn every_power_of_two_and_ten_and_their_neighbours() {
        for e in -1074..=1023 {
            let x = 2.0f64.powi(e);
            for b in [x.to_bits().wrapping_sub(1), x.to_bits(), x.to_bits() + 1] {
                check(f64::from_bits(b));
                check(-f64::from_bits(b));
            }
        }
        for e in -325..=308 {
            let x: f64 = format!("1e{e}").parse().unwrap();
            for b in [x.to_bits().saturating_sub(1), x.to_bits(), x.to_bits() + 1] {
                check(f64::from_bits(b));
            }
        }
    }

    #[test]
    fn integers_and_short_decimals() {
        for i in -100_000i64..=100_000 {
            check(i as f64);
            check(i as f64 / 1000.0);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(100_000))]

        /// Any bit pattern: every exponent, subnormals, NaNs, infinities.
        #[test]
        fn any_bits_give_display_text(b in proptest::prelude::any::<u64>()) {
            let x = f64::from_bits(b);
            let mut s = String::new();
            push_f64(&mut s, x);
            proptest::prop_assert_eq!(s, format!("{}", x));
        }

        /// Short binary fractions and large integers, where ties between two shortest forms
        /// live (exact significands of at most 18 digits).
        #[test]
        fn tie_prone_numbers_give_display_text(m in 1u64..(1 << 53), k in -30i32..70, neg in proptest::bool::ANY) {
            let x = m as f64 * 2f64.powi(k) * if neg { -1.0 } else { 1.0 };
            let mut s = String::new();
            push_f64(&mut s, x);
            proptest::prop_assert_eq!(s, format!("{}", x));
        }

        /// Magnitudes a run produces (1e-12 to 1e9, mostly with 15–17 significant digits).
        #[test]
        fn run_magnitudes_give_display_text(m in -1.0f64..1.0, e in -12i32..10) {
            let x = m * 10f64.powi(e);
            let mut s = String::new();
            push_f64(&mut s, x);
            proptest::prop_assert_eq!(s, format!("{}", x));
        }
    }
}
