//! A JSON reader whose numbers come back to the bit, for the sweep's partial files.
//!
//! serde_json writes every `f64` in its shortest round-trip form, but without its
//! `float_roundtrip` feature it reads one back as `significand as f64` times or over a power of
//! ten, which can be a unit in the last place off (measured on the S-175 data files: 3560 of
//! 41127 numbers). That feature would fix the reading everywhere in the build — the vessel data
//! included, and so the bits of every simulation — so the partials are read here instead: the
//! text becomes a `serde_json::Value` with each number parsed by `str::parse::<f64>` (correctly
//! rounded, IEEE 754 round-to-nearest), and `serde_json::from_value` makes the types from it
//! without parsing again.

use serde_json::{Map, Number, Value};

/// Text that is not JSON: what was expected or found, and where.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} at byte {at}")]
pub struct JsonError {
    pub what: &'static str,
    /// Byte offset in the text.
    pub at: usize,
}

/// Parses JSON text with correctly rounded numbers. Errors give the byte offset.
pub fn parse(text: &str) -> Result<Value, JsonError> {
    let mut p = Parser {
        b: text.as_bytes(),
        i: 0,
    };
    let v = p.value(0)?;
    p.ws();
    if p.i != p.b.len() {
        return Err(p.err("trailing characters"));
    }
    Ok(v)
}

struct Parser<'a> {
    b: &'a [u8],
    i: usize,
}

/// Deeper nesting than any partial has is refused rather than overflowing the stack.
const MAX_DEPTH: usize = 128;

impl Parser<'_> {
    fn err(&self, what: &'static str) -> JsonError {
        JsonError { what, at: self.i }
    }

    fn ws(&mut self) {
        while self.i < self.b.len() && matches!(self.b[self.i], b' ' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        self.ws();
        if self.b.get(self.i) == Some(&c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    fn value(&mut self, depth: usize) -> Result<Value, JsonError> {
        if depth > MAX_DEPTH {
            return Err(self.err("nesting too deep"));
        }
        self.ws();
        match self.b.get(self.i) {
            None => Err(self.err("unexpected end")),
            Some(b'{') => {
                self.i += 1;
                let mut m = Map::new();
                if self.eat(b'}') {
                    return Ok(Value::Object(m));
                }
                loop {
                    self.ws();
                    let k = self.string()?;
                    if !self.eat(b':') {
                        return Err(self.err("expected `:`"));
                    }
                    let v = self.value(depth + 1)?;
                    m.insert(k, v);
                    if self.eat(b'}') {
                        return Ok(Value::Object(m));
                    }
                    if !self.eat(b',') {
                        return Err(self.err("expected `,` or `}`"));
                    }
                }
            }
            Some(b'[') => {
                self.i += 1;
                let mut a = Vec::new();
                if self.eat(b']') {
                    return Ok(Value::Array(a));
                }
                loop {
                    a.push(self.value(depth + 1)?);
                    if self.eat(b']') {
                        return Ok(Value::Array(a));
                    }
                    if !self.eat(b',') {
                        return Err(self.err("expected `,` or `]`"));
                    }
                }
            }
            Some(b'"') => self.string().map(Value::String),
            Some(b't') => self.word("true", Value::Bool(true)),
            Some(b'f') => self.word("false", Value::Bool(false)),
            Some(b'n') => self.word("null", Value::Null),
            Some(_) => self.number(),
        }
    }

    fn word(&mut self, w: &str, v: Value) -> Result<Value, JsonError> {
        if self.b[self.i..].starts_with(w.as_bytes()) {
            self.i += w.len();
            Ok(v)
        } else {
            Err(self.err("unexpected character"))
        }
    }

    fn number(&mut self) -> Result<Value, JsonError> {
        let start = self.i;
        let digits = |p: &mut Self| {
            let s = p.i;
            while p.i < p.b.len() && p.b[p.i].is_ascii_digit() {
                p.i += 1;
            }
            p.i > s
        };
        if self.b.get(self.i) == Some(&b'-') {
            self.i += 1;
        }
        if !digits(self) {
            return Err(self.err("expected a value"));
        }
        let mut float = false;
        if self.b.get(self.i) == Some(&b'.') {
            self.i += 1;
            float = true;
            if !digits(self) {
                return Err(self.err("expected digits after `.`"));
            }
        }
        if matches!(self.b.get(self.i), Some(b'e' | b'E')) {
            self.i += 1;
            float = true;
            if matches!(self.b.get(self.i), Some(b'+' | b'-')) {
                self.i += 1;
            }
            if !digits(self) {
                return Err(self.err("expected digits in the exponent"));
            }
        }
        // The slice is ASCII digits, signs, `.` and `e`: valid UTF-8.
        let tok = std::str::from_utf8(&self.b[start..self.i]).map_err(|_| self.err("bad number"))?;
        if !float {
            if let Ok(u) = tok.parse::<u64>() {
                return Ok(Value::Number(u.into()));
            }
            if let Ok(i) = tok.parse::<i64>() {
                return Ok(Value::Number(i.into()));
            }
        }
        let x: f64 = tok.parse().map_err(|_| self.err("bad number"))?;
        Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| self.err("number out of range"))
    }

    fn hex4(&mut self) -> Result<u32, JsonError> {
        let h = self
            .b
            .get(self.i..self.i + 4)
            .ok_or_else(|| self.err("short \\u escape"))?;
        let s = std::str::from_utf8(h).map_err(|_| self.err("bad \\u escape"))?;
        let v = u32::from_str_radix(s, 16).map_err(|_| self.err("bad \\u escape"))?;
        self.i += 4;
        Ok(v)
    }

    fn string(&mut self) -> Result<String, JsonError> {
        if self.b.get(self.i) != Some(&b'"') {
            return Err(self.err("expected a string"));
        }
        self.i += 1;
        let mut out: Vec<u8> = Vec::new();
        loop {
            let c = *self.b.get(self.i).ok_or_else(|| self.err("unterminated string"))?;
            self.i += 1;
            match c {
                b'"' => return String::from_utf8(out).map_err(|_| self.err("invalid UTF-8")),
                b'\\' => {
                    let e = *self.b.get(self.i).ok_or_else(|| self.err("unterminated string"))?;
                    self.i += 1;
                    let ch = match e {
                        b'"' => '"',
                        b'\\' => '\\',
                        b'/' => '/',
                        b'b' => '\u{8}',
                        b'f' => '\u{c}',
                        b'n' => '\n',
                        b'r' => '\r',
                        b't' => '\t',
                        b'u' => {
                            let hi = self.hex4()?;
                            let code = if (0xd800..0xdc00).contains(&hi) {
                                if !self.b[self.i..].starts_with(b"\\u") {
                                    return Err(self.err("lone surrogate"));
                                }
                                self.i += 2;
                                let lo = self.hex4()?;
                                if !(0xdc00..0xe000).contains(&lo) {
                                    return Err(self.err("bad surrogate pair"));
                                }
                                0x10000 + ((hi - 0xd800) << 10) + (lo - 0xdc00)
                            } else {
                                hi
                            };
                            char::from_u32(code).ok_or_else(|| self.err("bad \\u escape"))?
                        }
                        _ => return Err(self.err("bad escape")),
                    };
                    let mut buf = [0u8; 4];
                    out.extend_from_slice(ch.encode_utf8(&mut buf).as_bytes());
                }
                c if c < 0x20 => return Err(self.err("control character in a string")),
                c => out.push(c),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Doubles of every kind: hard decimal cases, extremes, subnormals and 20 000 random bit
    /// patterns (SplitMix64).
    fn doubles() -> Vec<f64> {
        let mut v = vec![
            0.1 + 0.2,
            1.0 / 3.0,
            5e-324,
            2.2250738585072014e-308,
            1.7976931348623157e308,
            -0.0,
            123456789012345680.0,
            9007199254740993.0,
            0.00010420321902319328,
        ];
        let mut z = 0x1234_5678_9abc_def0u64;
        while v.len() < 20_000 {
            z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            let f = f64::from_bits(x ^ (x >> 31));
            if f.is_finite() {
                v.push(f);
            }
        }
        v
    }

    #[test]
    fn every_double_serde_json_writes_comes_back_to_the_bit() {
        let xs = doubles();
        let text = serde_json::to_string(&xs).unwrap();
        let back: Vec<f64> = serde_json::from_value(parse(&text).unwrap()).unwrap();
        for (a, b) in xs.iter().zip(&back) {
            assert_eq!(a.to_bits(), b.to_bits(), "{a:e} came back as {b:e}");
        }
        // serde_json's own reader (as built here) does not always: the reason for this one.
        let lossy: Vec<f64> = serde_json::from_str(&text).unwrap();
        let off = xs
            .iter()
            .zip(&lossy)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert!(off > 100, "only {off} of {} off: is float_roundtrip on?", xs.len());
    }

    #[test]
    fn structure_strings_and_errors() {
        let text = r#" {"a": [1, -2, 18446744073709551615, 1.5e3, true, false, null],
            "s": "q\"\\\/\b\f\n\r\t\u00e9\ud83d\ude00", "o": {}, "e": []} "#;
        let v = parse(text).unwrap();
        assert_eq!(v, serde_json::from_str::<Value>(text).unwrap());
        assert_eq!(v["s"], "q\"\\/\u{8}\u{c}\n\r\té😀");
        assert_eq!(v["a"][2].as_u64(), Some(u64::MAX));
        for (bad, what) in [
            ("[1,]", "expected a value"),
            ("{\"a\" 1}", "expected `:`"),
            ("[1 2]", "expected `,` or `]`"),
            ("\"abc", "unterminated"),
            ("1.", "digits after"),
            ("1e", "exponent"),
            ("nul", "unexpected character"),
            ("[1] x", "trailing"),
            ("\"\\ud800\"", "lone surrogate"),
            ("1e999", "out of range"),
            ("", "unexpected end"),
        ] {
            let e = parse(bad).unwrap_err().to_string();
            assert!(e.contains(what) && e.contains("at byte"), "{bad}: {e}");
        }
        let deep = "[".repeat(200) + &"]".repeat(200);
        assert!(parse(&deep).unwrap_err().to_string().contains("too deep"));
    }
}
