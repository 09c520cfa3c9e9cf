//! Reading a TOML file into a typed configuration, with errors located by line, column and key.

use crate::error::{ConfigError, ConfigErrors};
use crate::locate::{locate_key, position_of};
use serde::de::DeserializeOwned;
use std::path::Path;

/// A problem found by a validation pass: the dotted key and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub struct Issue {
    pub key: String,
    pub message: String,
}

/// Collects validation issues under a key prefix.
#[derive(Debug, Default)]
pub struct Issues {
    pub list: Vec<Issue>,
}

impl Issues {
    pub fn push(&mut self, key: impl Into<String>, message: impl Into<String>) {
        self.list.push(Issue {
            key: key.into(),
            message: message.into(),
        });
    }

    /// A value that must be finite.
    pub fn finite(&mut self, key: &str, v: f64) -> bool {
        self.finite_in(key, v, "any finite number")
    }

    fn finite_in(&mut self, key: &str, v: f64, what: &str) -> bool {
        if v.is_finite() {
            true
        } else {
            self.push(key, format!("must be a finite number (got {v}); valid: {what}"));
            false
        }
    }

    /// A finite value inside `[lo, hi]`; `what` says what would be valid, with units.
    pub fn range(&mut self, key: &str, v: f64, lo: f64, hi: f64, what: &str) {
        if self.finite_in(key, v, what) && !(lo..=hi).contains(&v) {
            self.push(key, format!("{v} is out of range; valid: {what}"));
        }
    }

    /// A finite value strictly greater than zero.
    pub fn positive(&mut self, key: &str, v: f64, what: &str) {
        if self.finite_in(key, v, what) && v <= 0.0 {
            self.push(key, format!("{v} must be > 0; valid: {what}"));
        }
    }

    /// A finite value greater than or equal to zero.
    pub fn non_negative(&mut self, key: &str, v: f64, what: &str) {
        if self.finite_in(key, v, what) && v < 0.0 {
            self.push(key, format!("{v} must be >= 0; valid: {what}"));
        }
    }

    pub fn all_finite(&mut self, key: &str, values: &[f64]) {
        for (i, v) in values.iter().enumerate() {
            self.finite(&format!("{key}[{i}]"), *v);
        }
    }

    pub fn matrix_finite<const C: usize>(&mut self, key: &str, rows: &[[f64; C]]) {
        for (i, row) in rows.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                self.finite(&format!("{key}[{i}][{j}]"), *v);
            }
        }
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Turns the issues into located errors against the file's text.
    pub fn into_errors(self, file: &Path, src: &str) -> ConfigErrors {
        ConfigErrors(
            self.list
                .into_iter()
                .map(|i| {
                    ConfigError::new(file, i.message)
                        .at(locate_key(src, &i.key))
                        .with_key(i.key)
                })
                .collect(),
        )
    }
}

/// A configuration type that can check its own values after parsing.
pub trait Validate {
    fn validate(&self, issues: &mut Issues);
}

/// Reads a file to a string, naming the file when that fails. A path of the embedded
/// configuration tree (`<built-in>/...`, see [`crate::embedded`]) reads the compiled-in text.
pub fn read_text(path: &Path) -> Result<String, ConfigError> {
    if let Some(text) = crate::embedded::config_text(path) {
        return text
            .map(str::to_string)
            .map_err(|e| ConfigError::new(path, e.to_string()));
    }
    std::fs::read_to_string(path).map_err(|e| ConfigError::new(path, format!("cannot read the file: {e}")))
}

/// Parses TOML text into `T` (unknown keys, wrong types and missing keys are errors that
/// carry the key path and position).
pub fn parse_toml<T: DeserializeOwned>(path: &Path, src: &str) -> Result<T, ConfigError> {
    let de = toml::Deserializer::parse(src).map_err(|e| toml_error(path, src, &e, ""))?;
    serde_path_to_error::deserialize::<_, T>(de).map_err(|e| {
        let key = e.path().to_string();
        let key = if key == "." { String::new() } else { key };
        toml_error(path, src, e.inner(), &key)
    })
}

fn toml_error(path: &Path, src: &str, e: &toml::de::Error, key: &str) -> ConfigError {
    let position = e
        .span()
        .map(|s| position_of(src, s.start))
        .or_else(|| (!key.is_empty()).then(|| locate_key(src, key)).flatten());
    ConfigError::new(path, e.message().trim().to_string())
        .with_key(key)
        .at(position)
}

/// Parses and validates the TOML text of `path`.
pub fn parse_validated<T: DeserializeOwned + Validate>(path: &Path, src: &str) -> Result<T, ConfigErrors> {
    let value: T = parse_toml(path, src)?;
    let mut issues = Issues::default();
    value.validate(&mut issues);
    if issues.is_empty() {
        Ok(value)
    } else {
        Err(issues.into_errors(path, src))
    }
}

/// Reads, parses and validates a TOML file.
pub fn load_validated<T: DeserializeOwned + Validate>(path: &Path) -> Result<T, ConfigErrors> {
    let src = read_text(path)?;
    parse_validated(path, &src)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        x: f64,
    }
    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        #[allow(dead_code)]
        a: f64,
        #[allow(dead_code)]
        inner: Inner,
    }
    impl Validate for Outer {
        fn validate(&self, issues: &mut Issues) {
            issues.positive("inner.x", self.inner.x, "> 0 m");
        }
    }

    #[test]
    fn unknown_key_names_key_line_and_column() {
        let src = "a = 1.0\n[inner]\nx = 2.0\ny = 3.0\n";
        let e = parse_toml::<Outer>(Path::new("f.toml"), src).unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("f.toml:4:1: key `inner"), "{s}");
        assert!(s.contains("unknown field `y`"), "{s}");
    }

    #[test]
    fn wrong_type_is_located() {
        let src = "a = 1.0\n[inner]\nx = \"two\"\n";
        let e = parse_toml::<Outer>(Path::new("f.toml"), src).unwrap_err();
        assert_eq!(e.position.map(|p| p.line), Some(3), "{e}");
        assert_eq!(e.key.as_deref(), Some("inner.x"), "{e}");
    }

    #[test]
    fn missing_key_is_named() {
        let src = "a = 1.0\n[inner]\n";
        let e = parse_toml::<Outer>(Path::new("f.toml"), src).unwrap_err();
        assert!(e.to_string().contains("missing field `x`"), "{e}");
    }

    #[test]
    fn validation_error_points_at_value() {
        let src = "a = 1.0\n[inner]\nx = -2.0\n";
        let e = parse_validated::<Outer>(Path::new("f.toml"), src).unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("f.toml:3:5: key `inner.x`: -2 must be > 0"), "{s}");
    }
}
