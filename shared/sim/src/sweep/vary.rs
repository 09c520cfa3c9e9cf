//! `--vary key=lo..hi` (docs/sweep.md) sets a scenario key (dotted TOML path, `[i]` for an
//! array element) to a value drawn uniformly from [lo, hi] for each run, from the run's seed and
//! the key's position in the list (SplitMix64; deterministic and independent of the number of
//! jobs and of the sharding). The value is written into the scenario's own text (toml_edit keeps
//! every other line as it was) and the text is parsed and validated again with `dp_config`, so
//! a bad key or value is the same located error as in a scenario file, prefixed with the
//! `--vary` it came from. Both ends of every range are checked before any run starts.

use super::SweepError;
use dp_config::ScenarioBundle;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use toml_edit::{DocumentMut, Item, Table, Value};

/// One `--vary key=lo..hi`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vary {
    pub key: String,
    pub lo: f64,
    pub hi: f64,
}

impl Vary {
    /// Parses `key=lo..hi` (lo ≤ hi, both finite).
    pub fn parse(spec: &str) -> Result<Self, SweepError> {
        let (key, range) = spec.split_once('=').ok_or_else(|| {
            SweepError::Input(format!(
                "--vary `{spec}`: expected key=lo..hi, e.g. crane.max_load_t=250..1000"
            ))
        })?;
        let key = key.trim();
        if key.is_empty() {
            return Err(SweepError::Input(format!(
                "--vary `{spec}`: the key is empty; expected key=lo..hi"
            )));
        }
        let bad = || {
            SweepError::Input(format!(
                "--vary `{spec}`: key `{key}`: the range `{range}` is not lo..hi with two finite numbers, e.g. 0.2..0.5"
            ))
        };
        let (lo, hi) = range.split_once("..").ok_or_else(bad)?;
        let (lo, hi): (f64, f64) = (
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        );
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(bad());
        }
        if lo > hi {
            return Err(SweepError::Input(format!(
                "--vary `{spec}`: key `{key}`: the range {lo}..{hi} is empty (lo > hi)"
            )));
        }
        if key == "seed" {
            return Err(SweepError::Input(format!(
                "--vary `{spec}`: key `seed`: the sweep sets the seed itself (--seeds, --first-seed)"
            )));
        }
        Ok(Self {
            key: key.to_string(),
            lo,
            hi,
        })
    }

    /// `key=lo..hi` as `--vary` takes it.
    pub fn spec(&self) -> String {
        format!("{}={}..{}", self.key, self.lo, self.hi)
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a well-mixed 64-bit hash of a 64-bit input.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The uniform draw in [0, 1) of `--vary` number `index` for the run with `seed`.
pub fn draw(seed: u64, index: usize) -> f64 {
    let h = splitmix64(splitmix64(seed) ^ splitmix64(0x5eed_0000 + index as u64));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// One path segment: a key and an optional array index.
fn segments(key: &str) -> Result<Vec<(&str, Option<usize>)>, SweepError> {
    key.split('.')
        .map(|s| {
            let s = s.trim();
            match s.split_once('[') {
                None if !s.is_empty() => Ok((s, None)),
                Some((name, rest)) if !name.is_empty() && rest.ends_with(']') => rest[..rest.len() - 1]
                    .parse()
                    .map(|i| (name, Some(i)))
                    .map_err(|_| SweepError::Input(format!("`{s}` has a bad array index"))),
                _ => Err(SweepError::Input(format!("`{s}` is not a key"))),
            }
        })
        .collect()
}

/// Writes `value` at the dotted `key` of the TOML document (creating missing tables), as an
/// integer if `integer`.
fn set_value(doc: &mut DocumentMut, key: &str, value: f64, integer: bool) -> Result<(), SweepError> {
    let segs = segments(key)?;
    let (last, parents) = segs.split_last().ok_or(SweepError::Input("empty key".into()))?;
    let mut table: &mut dyn toml_edit::TableLike = doc.as_table_mut();
    let mut path = String::new();
    for (name, index) in parents {
        if !path.is_empty() {
            path.push('.');
        }
        path.push_str(name);
        if index.is_some() {
            return Err(SweepError::Input(format!(
                "`{path}`: array elements can only be the last part of the key"
            )));
        }
        if table.get(name).is_none() {
            let mut t = Table::new();
            t.set_implicit(true);
            table.insert(name, Item::Table(t));
        }
        table = table
            .get_mut(name)
            .and_then(Item::as_table_like_mut)
            .ok_or_else(|| SweepError::Input(format!("`{path}` is a value, not a table")))?;
    }
    let (name, index) = last;
    let new = || {
        if integer {
            Value::from(value.round() as i64)
        } else {
            Value::from(value)
        }
    };
    let replace = |v: &mut Value| {
        let decor = v.decor().clone();
        *v = new();
        *v.decor_mut() = decor;
    };
    match (table.get_mut(name), index) {
        (Some(item), None) => match item.as_value_mut() {
            Some(v) if !v.is_array() && !v.is_inline_table() => replace(v),
            _ => {
                return Err(SweepError::Input(format!(
                    "`{key}` is not a number (it is a table or an array)"
                )));
            }
        },
        (Some(item), Some(i)) => {
            let a = item
                .as_value_mut()
                .and_then(Value::as_array_mut)
                .ok_or_else(|| SweepError::Input(format!("`{name}` is not an array")))?;
            let n = a.len();
            let v = a
                .get_mut(*i)
                .ok_or_else(|| SweepError::Input(format!("`{name}` has {n} elements; index {i} is out of range")))?;
            replace(v);
        }
        (None, None) => {
            table.insert(name, Item::Value(new()));
        }
        (None, Some(_)) => {
            return Err(SweepError::Input(format!(
                "`{name}` is not in the scenario: give the whole array in the file"
            )));
        }
    }
    Ok(())
}

/// A scenario ready to sweep: its text, the parsed base bundle and the checked `--vary` list.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub path: PathBuf,
    pub src: String,
    pub base: ScenarioBundle,
    pub vary: Vec<Vary>,
    /// Which varied keys are integers in the scenario's types (drawn as whole numbers).
    pub integer: Vec<bool>,
    /// A gain file that replaces the scenario's own in every run (`dp sweep --gains`).
    pub gains: Option<(PathBuf, dp_config::gains::Gains)>,
    /// A radiation model that replaces the scenario's in every run (`dp sweep --plant`).
    pub plant: Option<dp_config::vessel::Hydrodynamics>,
}

/// Is `key` an integer in the scenario's types (defaults included)?
fn is_integer(scenario: &dp_config::Scenario, key: &str) -> bool {
    let Ok(mut v) = serde_json::to_value(scenario) else {
        return false;
    };
    let Ok(segs) = segments(key) else {
        return false;
    };
    for (name, index) in segs {
        let Some(next) = v.get(name) else {
            return false;
        };
        v = match index {
            Some(i) => match next.get(i) {
                Some(x) => x.clone(),
                None => return false,
            },
            None => next.clone(),
        };
    }
    v.is_u64() || v.is_i64()
}

impl Prepared {
    /// Reads the scenario and checks every `--vary` at both ends of its range.
    pub fn new(path: &Path, vary: Vec<Vary>) -> Result<Self, SweepError> {
        let src = dp_config::load::read_text(path).map_err(|e| SweepError::Input(e.to_string()))?;
        let base = ScenarioBundle::from_source(path, &src).map_err(|e| SweepError::Input(e.to_string()))?;
        let mut seen = std::collections::BTreeSet::new();
        for v in &vary {
            if !seen.insert(v.key.clone()) {
                return Err(SweepError::Input(format!(
                    "--vary `{}`: key `{}` is varied twice",
                    v.spec(),
                    v.key
                )));
            }
        }
        let integer = vary.iter().map(|v| is_integer(&base.scenario, &v.key)).collect();
        let p = Self {
            path: path.to_path_buf(),
            src,
            base,
            vary,
            integer,
            gains: None,
            plant: None,
        };
        let ends: Vec<[f64; 2]> = p
            .vary
            .iter()
            .zip(&p.integer)
            .map(|(v, int)| {
                if *int {
                    [v.lo.ceil(), v.hi.floor().max(v.lo.ceil())]
                } else {
                    [v.lo, v.hi]
                }
            })
            .collect();
        for i in 0..ends.len() {
            for end in ends[i] {
                let mut values: Vec<f64> = ends.iter().map(|e| e[0]).collect();
                values[i] = end;
                p.bundle_with(&values)?;
            }
        }
        Ok(p)
    }

    /// The bundle with the varied keys set to `values` (in `--vary` order).
    /// Every run uses the gain file at `path` instead of the scenario's own.
    pub fn with_gains(mut self, path: &Path) -> Result<Self, SweepError> {
        let g = ScenarioBundle::load_gains(path).map_err(|e| SweepError::Input(e.to_string()))?;
        self.base.gains = g.clone();
        self.base.gains_path = path.to_path_buf();
        self.gains = Some((path.to_path_buf(), g));
        Ok(self)
    }

    /// Every run uses the radiation model `h` instead of the scenario's (`dp sweep --plant`).
    pub fn with_plant(mut self, h: dp_config::vessel::Hydrodynamics) -> Self {
        self.base.vessel.hydrodynamics = h;
        self.plant = Some(h);
        self
    }

    /// The bundle with the varied keys set to `values` (in `--vary` order), the `--gains`
    /// file and the `--plant` model, if any.
    pub fn bundle_with(&self, values: &[f64]) -> Result<ScenarioBundle, SweepError> {
        let mut b = self.bundle_varied(values)?;
        if let Some((path, g)) = &self.gains {
            b.gains = g.clone();
            b.gains_path = path.clone();
        }
        if let Some(h) = self.plant {
            b.vessel.hydrodynamics = h;
        }
        Ok(b)
    }

    fn bundle_varied(&self, values: &[f64]) -> Result<ScenarioBundle, SweepError> {
        if self.vary.is_empty() {
            return Ok(self.base.clone());
        }
        let mut doc: DocumentMut = self
            .src
            .parse()
            .map_err(|e| SweepError::Input(format!("{}: {e}", self.path.display())))?;
        for ((v, x), int) in self.vary.iter().zip(values).zip(&self.integer) {
            set_value(&mut doc, &v.key, *x, *int)
                .map_err(|e| SweepError::Input(format!("--vary `{}`: key `{}`: {e}", v.spec(), v.key)))?;
        }
        let text = doc.to_string();
        ScenarioBundle::from_source(&self.path, &text).map_err(|e| {
            let keys: Vec<String> = self
                .vary
                .iter()
                .zip(values)
                .map(|(v, x)| format!("key `{}` = {x}", v.key))
                .collect();
            SweepError::Input(format!("--vary with {}: {e}", keys.join(", ")))
        })
    }

    /// The varied values of the run with `seed`: uniform in [lo, hi], or uniform over the whole
    /// numbers in it for an integer key.
    pub fn values(&self, seed: u64) -> Vec<f64> {
        self.vary
            .iter()
            .zip(&self.integer)
            .enumerate()
            .map(|(i, (v, int))| {
                let u = draw(seed, i);
                if *int {
                    let (lo, hi) = (v.lo.ceil(), v.hi.floor().max(v.lo.ceil()));
                    (lo + (u * (hi - lo + 1.0)).floor()).min(hi)
                } else {
                    v.lo + u * (v.hi - v.lo)
                }
            })
            .collect()
    }
}
