//! One expectation of a case and its verdict.
//!
//! An expectation is one line of text: `[OVER] PATH OP BOUND`, e.g. `position.y.rmse <= 0.02`,
//! `max dp.max_offset_loading[0] < 0.5`, `complete == true`,
//! `mean crane.fx.signed_mean within 0 +- 300`. `OVER` is `each` (every seed, the default),
//! `mean`, `max` or `min` over the seeds; `PATH` a path of `metrics.json` (units as there: m,
//! rad, N, N m, s); `OP` one of `<`, `<=`, `>`, `>=`, `==`, `!=`, `within` (with a bound
//! `VALUE +- TOLERANCE`, or `VALUE ± TOLERANCE`, inclusive).

use crate::metrics::{CraneStats, DpPerformance, ErrorStats, Evaluation, Peaks, PositionStats, Tracking};
use crate::outcome::{Metrics, RunMetrics, WallClock};
use serde_json::Value;
use std::collections::BTreeMap;

/// Over which seeds an expectation is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Over {
    Each,
    Mean,
    Max,
    Min,
}

impl Over {
    pub fn name(self) -> &'static str {
        match self {
            Over::Each => "each",
            Over::Mean => "mean",
            Over::Max => "max",
            Over::Min => "min",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    Within,
}

impl Op {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "<" => Op::Lt,
            "<=" => Op::Le,
            ">" => Op::Gt,
            ">=" => Op::Ge,
            "==" => Op::Eq,
            "!=" => Op::Ne,
            "within" => Op::Within,
            _ => return None,
        })
    }

    pub fn symbol(self) -> &'static str {
        match self {
            Op::Lt => "<",
            Op::Le => "<=",
            Op::Gt => ">",
            Op::Ge => ">=",
            Op::Eq => "==",
            Op::Ne => "!=",
            Op::Within => "within",
        }
    }
}

/// The type of a metrics path's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Number,
    Bool,
    Text,
}

/// What an expectation compares with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    Number(f64),
    Bool(bool),
    /// `value ± tolerance`, inclusive.
    Within {
        value: f64,
        tolerance: f64,
    },
}

impl std::fmt::Display for Bound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Bound::Number(x) => write!(f, "{x}"),
            Bound::Bool(b) => write!(f, "{b}"),
            Bound::Within { value, tolerance } => write!(f, "{value} ± {tolerance}"),
        }
    }
}

/// One checked expectation of a case.
#[derive(Debug, Clone, PartialEq)]
pub struct Expectation {
    /// As written in the suite.
    pub text: String,
    pub over: Over,
    pub path: String,
    pub op: Op,
    pub bound: Bound,
}

/// The verdict of an expectation for one seed (`seed` given) or over all seeds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Verdict {
    pub expectation: String,
    pub path: String,
    /// The seed (`each`), or none for an aggregate.
    pub seed: Option<u64>,
    /// `seed 3`, or `mean of 3 seeds`.
    pub over: String,
    /// The value compared, as text (`missing` when the run has none).
    pub value: String,
    /// `<= 0.02`, `within 0 ± 300`.
    pub bound: String,
    pub pass: bool,
}

/// Every path of `metrics.json` an expectation may name, with its type: the paths of a run whose
/// optional parts (position, crane estimate, settling time, …) are all present.
pub fn schema() -> BTreeMap<String, Kind> {
    let e = ErrorStats {
        signed_mean: 0.0,
        rmse: 0.0,
        max_abs: 0.0,
        lag_s: 0.0,
    };
    let sample = Metrics {
        run: RunMetrics {
            scenario: String::new(),
            seed: 0,
            t_end: 0.0,
            steps: 0,
            complete: true,
            last_tick: Some(0),
            error: Some(String::new()),
            evaluation: Evaluation {
                position: Some(PositionStats { x: e, y: e, psi: e }),
                crane: Some(CraneStats { fx: e, fy: e, mz: e }),
                crane_tracking: Some(Tracking {
                    window_s: 0.0,
                    fx_rmse: 0.0,
                    fy_rmse: 0.0,
                    mz_rmse: 0.0,
                }),
                peaks: Peaks {
                    x_m: 0.0,
                    y_m: 0.0,
                    psi_rad: 0.0,
                    crane_fx_n: 0.0,
                    crane_fy_n: 0.0,
                    crane_mz_n_m: 0.0,
                    tension_n: 0.0,
                },
                dp: DpPerformance {
                    max_offset_loading: [0.0; 3],
                    settle_after_loading_s: Some(0.0),
                    mean_abs_thrust: [0.0; 3],
                    max_thrust_n: 0.0,
                },
            },
            gain_changes: Vec::new(),
            gain_versions: Vec::new(),
            fallbacks: Vec::new(),
        },
        wall_clock: WallClock {
            runner: String::new(),
            seconds: 0.0,
            realtime_factor: 0.0,
            overruns: 0,
            memory: Vec::new(),
        },
    };
    let v = serde_json::to_value(&sample).expect("metrics serialise");
    super::leaves(&v, &[])
        .into_iter()
        .map(|(k, v)| {
            let kind = match v {
                Value::Bool(_) => Kind::Bool,
                Value::String(_) => Kind::Text,
                _ => Kind::Number,
            };
            (k, kind)
        })
        .collect()
}

/// Paths like `path` (same last part, or one letter off), for an unknown path's message.
fn suggestions(path: &str, schema: &BTreeMap<String, Kind>) -> Vec<String> {
    let last = |p: &str| p.rsplit('.').next().unwrap_or(p).to_string();
    let mine = last(path);
    schema
        .keys()
        .filter(|k| last(k) == mine || k.ends_with(&format!(".{path}")) || near(k, path))
        .take(4)
        .cloned()
        .collect()
}

/// One insertion, deletion or substitution apart.
fn near(a: &str, b: &str) -> bool {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    if a.len().abs_diff(b.len()) > 1 {
        return false;
    }
    let p = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let s = a[p..]
        .iter()
        .rev()
        .zip(b[p..].iter().rev())
        .take_while(|(x, y)| x == y)
        .count();
    a.len().max(b.len()) - p - s <= 1 && a != b
}

impl Expectation {
    /// Parses and checks one expectation against the metrics paths; the error says what is wrong
    /// (the caller locates it in the suite).
    pub fn parse(text: &str, schema: &BTreeMap<String, Kind>) -> Result<Self, String> {
        let spaced = text.replace('±', " +- ");
        let mut words: Vec<&str> = spaced.split_whitespace().collect();
        let over = match words.first().copied() {
            Some("each") => Some(Over::Each),
            Some("mean") => Some(Over::Mean),
            Some("max") => Some(Over::Max),
            Some("min") => Some(Over::Min),
            _ => None,
        };
        if over.is_some() {
            words.remove(0);
        }
        let over = over.unwrap_or(Over::Each);
        let form = "expected `[each|mean|max|min] PATH OP BOUND`, e.g. `position.y.rmse <= 0.02` or \
                    `mean crane.fx.signed_mean within 0 +- 300`";
        if words.len() < 3 {
            return Err(format!("`{text}`: {form}"));
        }
        let path = words[0].to_string();
        let op = Op::parse(words[1]).ok_or_else(|| {
            format!(
                "`{text}`: unknown operator `{}` (valid: <, <=, >, >=, ==, !=, within)",
                words[1]
            )
        })?;
        let kind = *schema.get(&path).ok_or_else(|| {
            let near = suggestions(&path, schema);
            let hint = if near.is_empty() {
                String::new()
            } else {
                format!(
                    "; did you mean {}?",
                    near.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
                )
            };
            format!("`{text}`: unknown metrics path `{path}`{hint} (`dp check --list-paths` lists them)")
        })?;
        let bound = parse_bound(text, &path, kind, op, &words[2..])?;
        if kind == Kind::Bool && over != Over::Each {
            return Err(format!(
                "`{text}`: `{path}` is a boolean: it has no {} over seeds (leave out `{}`)",
                over.name(),
                over.name()
            ));
        }
        Ok(Self {
            text: text.to_string(),
            over,
            path,
            op,
            bound,
        })
    }

    /// The bound as the verdict lines show it: `<= 0.02`, `within 0 ± 300`.
    pub fn bound_text(&self) -> String {
        format!("{} {}", self.op.symbol(), self.bound)
    }

    /// Does `value` satisfy the expectation? (`None`: the run has no such value.)
    fn holds(&self, value: &Value) -> bool {
        match (self.bound, value) {
            (Bound::Bool(b), Value::Bool(v)) => match self.op {
                Op::Eq => *v == b,
                Op::Ne => *v != b,
                _ => false,
            },
            (Bound::Number(b), Value::Number(n)) => {
                let Some(v) = n.as_f64() else { return false };
                match self.op {
                    Op::Lt => v < b,
                    Op::Le => v <= b,
                    Op::Gt => v > b,
                    Op::Ge => v >= b,
                    Op::Eq => v == b,
                    Op::Ne => v != b,
                    Op::Within => false,
                }
            }
            (Bound::Within { value: c, tolerance }, Value::Number(n)) => {
                n.as_f64().is_some_and(|v| (v - c).abs() <= tolerance)
            }
            _ => false,
        }
    }

    /// The verdicts over the runs of a case, `(seed, metrics.json)` in seed order (a run without
    /// a `metrics.json` has none): one per seed for `each`, one for an aggregate.
    pub fn judge(&self, runs: &[(u64, Option<&Value>)]) -> Vec<Verdict> {
        let value_of = |m: Option<&Value>| m.and_then(|m| super::lookup(m, &self.path)).cloned();
        let verdict = |seed, over: String, v: Option<Value>| {
            let pass = v.as_ref().is_some_and(|v| self.holds(v));
            Verdict {
                expectation: self.text.clone(),
                path: self.path.clone(),
                seed,
                over,
                value: match &v {
                    None | Some(Value::Null) => "missing".to_string(),
                    Some(v) => v.to_string(),
                },
                bound: self.bound_text(),
                pass,
            }
        };
        if self.over == Over::Each {
            return runs
                .iter()
                .map(|(seed, m)| verdict(Some(*seed), format!("seed {seed}"), value_of(*m)))
                .collect();
        }
        let label = format!(
            "{} of {} seed{}",
            self.over.name(),
            runs.len(),
            if runs.len() == 1 { "" } else { "s" }
        );
        let values: Option<Vec<(u64, f64)>> = runs
            .iter()
            .map(|(seed, m)| value_of(*m).and_then(|v| v.as_f64()).map(|v| (*seed, v)))
            .collect();
        let Some(values) = values else {
            let missing: Vec<String> = runs
                .iter()
                .filter(|(_, m)| value_of(*m).and_then(|v| v.as_f64()).is_none())
                .map(|(s, _)| s.to_string())
                .collect();
            let mut v = verdict(None, label, None);
            v.value = format!("missing for seed {}", missing.join(", "));
            return vec![v];
        };
        let agg = crate::sweep::aggregate(&values).map(|a| match self.over {
            Over::Mean => a.mean,
            Over::Max => a.max,
            _ => a.min,
        });
        vec![verdict(
            None,
            label,
            agg.and_then(serde_json::Number::from_f64).map(Value::Number),
        )]
    }
}

/// The bound words of an expectation, checked against the path's type.
fn parse_bound(text: &str, path: &str, kind: Kind, op: Op, words: &[&str]) -> Result<Bound, String> {
    let number = |w: &str, what: &str| -> Result<f64, String> {
        match w.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ if w == "true" || w == "false" => Err(format!(
                "`{text}`: the {what} `{w}` is a boolean, but `{path}` is a number: give a number"
            )),
            _ => Err(format!("`{text}`: the {what} `{w}` is not a finite number")),
        }
    };
    match kind {
        Kind::Text => Err(format!(
            "`{text}`: `{path}` is text; expectations compare numbers and booleans"
        )),
        Kind::Bool => {
            if !matches!(op, Op::Eq | Op::Ne) {
                return Err(format!(
                    "`{text}`: `{path}` is a boolean: only == and != apply (e.g. `{path} == true`)"
                ));
            }
            match words {
                ["true"] => Ok(Bound::Bool(true)),
                ["false"] => Ok(Bound::Bool(false)),
                [w] => Err(format!(
                    "`{text}`: the bound `{w}` has the wrong type: `{path}` is a boolean, so the bound is true or false"
                )),
                _ => Err(format!("`{text}`: one bound after `{}`: true or false", op.symbol())),
            }
        }
        Kind::Number if op == Op::Within => match words {
            [v, "+-", t] => {
                let (value, tolerance) = (number(v, "value")?, number(t, "tolerance")?);
                if tolerance < 0.0 {
                    return Err(format!("`{text}`: the tolerance {tolerance} is negative"));
                }
                Ok(Bound::Within { value, tolerance })
            }
            _ => Err(format!(
                "`{text}`: `within` takes `VALUE +- TOLERANCE`, e.g. `within 0 +- 300`"
            )),
        },
        Kind::Number => match words {
            [w] => number(w, "bound").map(Bound::Number),
            _ => Err(format!("`{text}`: one bound after `{}`", op.symbol())),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn parse(s: &str) -> Result<Expectation, String> {
        Expectation::parse(s, &schema())
    }

    #[test]
    fn the_schema_has_the_figures_of_metrics_json() {
        let s = schema();
        assert_eq!(s.get("position.y.rmse"), Some(&Kind::Number));
        assert_eq!(s.get("dp.max_offset_loading[0]"), Some(&Kind::Number));
        assert_eq!(s.get("complete"), Some(&Kind::Bool));
        assert_eq!(s.get("wall_clock.overruns"), Some(&Kind::Number));
        assert_eq!(s.get("scenario"), Some(&Kind::Text));
    }

    #[test]
    fn expectations_parse_and_judge() {
        let e = parse("position.y.rmse <= 0.02").unwrap();
        let a = json!({"position": {"y": {"rmse": 0.01}}});
        let b = json!({"position": {"y": {"rmse": 0.03}}});
        let v = e.judge(&[(1, Some(&a)), (2, Some(&b))]);
        assert_eq!((v[0].pass, v[1].pass), (true, false));
        assert_eq!(v[1].value, "0.03");
        assert_eq!(v[1].over, "seed 2");
        let m = parse("mean position.y.rmse within 0.02 ± 0.0005").unwrap();
        let v = m.judge(&[(1, Some(&a)), (2, Some(&b))]);
        assert_eq!(v.len(), 1);
        assert!(v[0].pass, "{v:?}");
        assert_eq!(v[0].bound, "within 0.02 ± 0.0005");
        let mx = parse("max position.y.rmse < 0.03").unwrap();
        assert!(!mx.judge(&[(1, Some(&a)), (2, Some(&b))])[0].pass);
        let c = parse("complete == true").unwrap();
        assert!(c.judge(&[(1, Some(&json!({"complete": true})))])[0].pass);
        assert!(!c.judge(&[(1, None)])[0].pass);
    }

    #[test]
    fn bad_expectations_say_why() {
        let e = parse("position.y.rmsee <= 0.02").unwrap_err();
        assert!(
            e.contains("unknown metrics path `position.y.rmsee`") && e.contains("`position.y.rmse`"),
            "{e}"
        );
        let e = parse("overruns == 0").unwrap_err();
        assert!(e.contains("wall_clock.overruns"), "{e}");
        let e = parse("complete == 1").unwrap_err();
        assert!(e.contains("wrong type") && e.contains("boolean"), "{e}");
        let e = parse("position.y.rmse <= true").unwrap_err();
        assert!(e.contains("is a boolean, but `position.y.rmse` is a number"), "{e}");
        assert!(parse("complete <= true").unwrap_err().contains("only == and !="));
        assert!(parse("position.y.rmse ~ 1").unwrap_err().contains("unknown operator"));
        assert!(parse("mean complete == true").unwrap_err().contains("boolean"));
        assert!(
            parse("position.y.rmse within 1")
                .unwrap_err()
                .contains("VALUE +- TOLERANCE")
        );
    }
}
