//! Number formatting shared by the state (edit buffers, messages) and the view.

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// A gain or other value with up to 6 significant digits: `0.64`, `1000`, `-1.1`, `2.6e7`.
pub fn num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..6).contains(&mag) {
        let decimals = (5 - mag).max(0) as usize;
        trim_zeros(&format!("{v:.decimals$}")).to_string()
    } else {
        let s = format!("{v:.3e}");
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{exp}", trim_zeros(mantissa))
    }
}

/// A value with a fixed number of decimals, for chart axes.
pub fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    // "-0.0" reads as a sign error on an axis.
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// A duration in ns as `812ns`, `12.3µs`, `1.25ms`, `2.01s` (3 significant digits).
pub fn ns(v: u64) -> String {
    let f = v as f64;
    let (value, unit) = if v < 1_000 {
        return format!("{v}ns");
    } else if v < 1_000_000 {
        (f / 1e3, "µs")
    } else if v < 1_000_000_000 {
        (f / 1e6, "ms")
    } else {
        (f / 1e9, "s")
    };
    let decimals = if value < 10.0 {
        2
    } else if value < 100.0 {
        1
    } else {
        0
    };
    format!("{value:.decimals$}{unit}")
}

/// A power-of-two bucket edge in ns, short enough for a bar label: `512n`, `16µ`, `2m`, `1s`.
pub fn ns_short(v: u64) -> String {
    if v < 1_000 {
        format!("{v}n")
    } else if v < 1_000_000 {
        format!("{}µ", v / 1_000)
    } else if v < 1_000_000_000 {
        format!("{}m", v / 1_000_000)
    } else {
        format!("{}s", v / 1_000_000_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_like_the_gain_files() {
        assert_eq!(num(0.64), "0.64");
        assert_eq!(num(1000.0), "1000");
        assert_eq!(num(-1.1), "-1.1");
        assert_eq!(num(0.001), "0.001");
        assert_eq!(num(1.0e-4), "1e-4");
        assert_eq!(num(2.6e7), "2.6e7");
        assert_eq!(num(0.8 * 1.1), "0.88");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(0.0), "0");
    }

    #[test]
    fn durations_have_three_digits_and_a_unit() {
        assert_eq!(ns(812), "812ns");
        assert_eq!(ns(12_345), "12.3µs");
        assert_eq!(ns(1_250_000), "1.25ms");
        assert_eq!(ns(2_010_000_000), "2.01s");
        assert_eq!(ns_short(16_384), "16µ");
        assert_eq!(fixed(-0.0001, 2), "0.00");
    }
}
