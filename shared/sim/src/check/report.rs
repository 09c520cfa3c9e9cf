//! The verdicts of a suite as the terminal, JUnit XML, JSON and markdown show them.
//!
//! JUnit: one `<testsuite>` per case and one `<testcase>` per verdict (an expectation for one
//! seed or over the seeds, and each run's golden comparison), with the attributes the JUnit
//! schema requires (`name`, `tests`, `failures`, `errors`, `skipped`, `time`, `timestamp`,
//! `hostname`, `id`, `package`; `classname` and `time` on a test case) and a `<failure>` whose
//! `message` holds the value and the bound.

use super::expect::Verdict;
use serde::Serialize;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::PathBuf;

/// One run of a case.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub seed: u64,
    /// The run's output folder (timeseries.csv, metrics.json, report.md).
    pub dir: PathBuf,
    /// `in-process` or `dp run`.
    pub runner: String,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
    /// Why the run gave no complete result, if it did not.
    pub error: Option<String>,
    /// Its `metrics.json`.
    pub metrics: Option<Value>,
}

/// The golden comparison of one run.
#[derive(Debug, Clone, Serialize)]
pub struct GoldenVerdict {
    pub seed: u64,
    pub pass: bool,
    pub message: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct CaseReport {
    pub name: String,
    pub scenario: String,
    pub mode: String,
    /// 1-based line of the case in the suite.
    pub line: usize,
    pub runs: Vec<RunReport>,
    pub verdicts: Vec<Verdict>,
    pub golden: Vec<GoldenVerdict>,
}

impl CaseReport {
    pub fn failures(&self) -> usize {
        self.verdicts.iter().filter(|v| !v.pass).count() + self.golden.iter().filter(|g| !g.pass).count()
    }

    pub fn tests(&self) -> usize {
        self.verdicts.len() + self.golden.len()
    }

    /// Wall-clock seconds of the runs a verdict stands on.
    fn seconds_of(&self, seed: Option<u64>) -> f64 {
        self.runs
            .iter()
            .filter(|r| seed.is_none_or(|s| s == r.seed))
            .map(|r| r.seconds)
            .sum()
    }
}

/// A whole suite's result.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub suite: String,
    pub file: String,
    pub dp_version: String,
    /// UTC start, ISO 8601 without zone (`2026-12-24T14:30:00`), as JUnit wants it.
    pub timestamp: String,
    pub hostname: String,
    /// Wall-clock seconds of the whole check.
    pub seconds: f64,
    /// Where the golden records are (and whether this run wrote them).
    pub golden_file: Option<String>,
    pub blessed: bool,
    pub cases: Vec<CaseReport>,
}

impl Report {
    pub fn failures(&self) -> usize {
        self.cases.iter().map(CaseReport::failures).sum()
    }

    pub fn tests(&self) -> usize {
        self.cases.iter().map(CaseReport::tests).sum()
    }

    /// One line per verdict: case, seed or aggregate, path, value, bound, PASS/FAIL.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        for c in &self.cases {
            for v in &c.verdicts {
                out.push(
                    format!(
                        "{} {:<16} {:<16} {:<34} {:>22} {:<22} {}",
                        if v.pass { "PASS" } else { "FAIL" },
                        c.name,
                        v.over,
                        v.path,
                        v.value,
                        v.bound,
                        if v.pass { "" } else { "<-" }
                    )
                    .trim_end()
                    .to_string(),
                );
            }
            for g in &c.golden {
                out.push(format!(
                    "{} {:<16} {:<16} golden: {}",
                    if g.pass { "PASS" } else { "FAIL" },
                    c.name,
                    format!("seed {}", g.seed),
                    g.message
                ));
            }
        }
        out
    }

    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
    }

    pub fn junit(&self) -> String {
        let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let _ = writeln!(
            x,
            "<testsuites name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" time=\"{:.3}\">",
            esc(&self.suite),
            self.tests(),
            self.failures(),
            self.seconds
        );
        for (id, c) in self.cases.iter().enumerate() {
            let time: f64 = c.runs.iter().map(|r| r.seconds).sum();
            let _ = writeln!(
                x,
                "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"0\" time=\"{time:.3}\" \
                 timestamp=\"{}\" hostname=\"{}\" id=\"{id}\" package=\"{}\">",
                esc(&c.name),
                c.tests(),
                c.failures(),
                esc(&self.timestamp),
                esc(&self.hostname),
                esc(&self.suite)
            );
            let _ = writeln!(
                x,
                "    <properties>\n      <property name=\"scenario\" value=\"{}\"/>\n      \
                 <property name=\"mode\" value=\"{}\"/>\n    </properties>",
                esc(&c.scenario),
                esc(&c.mode)
            );
            let class = esc(&format!("{}.{}", self.suite, c.name));
            for v in &c.verdicts {
                let name = format!("{}: {}", v.over, v.expectation);
                let failure = (!v.pass).then(|| {
                    format!(
                        "value {} is not {} ({} in case {}, {})",
                        v.value, v.bound, v.path, c.name, v.over
                    )
                });
                testcase(
                    &mut x,
                    &class,
                    &name,
                    c.seconds_of(v.seed),
                    failure.as_deref(),
                    "expectation",
                );
            }
            for g in &c.golden {
                let name = format!("seed {}: golden", g.seed);
                let failure = (!g.pass).then_some(g.message.as_str());
                testcase(&mut x, &class, &name, c.seconds_of(Some(g.seed)), failure, "golden");
            }
            let out: String = c
                .runs
                .iter()
                .map(|r| format!("seed {}: {} {}\n", r.seed, r.runner, r.dir.display()))
                .collect();
            let err: String = c
                .runs
                .iter()
                .filter_map(|r| r.error.as_ref().map(|e| format!("seed {}: {e}\n", r.seed)))
                .collect();
            let _ = writeln!(
                x,
                "    <system-out>{}</system-out>\n    <system-err>{}</system-err>\n  </testsuite>",
                esc(&out),
                esc(&err)
            );
        }
        x.push_str("</testsuites>\n");
        x
    }

    pub fn markdown(&self) -> String {
        let mut m = format!(
            "# dp check {}\n\n{} of {} checks passed in {:.1} s ({}, dp {}).\n\n",
            self.file,
            self.tests() - self.failures(),
            self.tests(),
            self.seconds,
            self.timestamp,
            self.dp_version
        );
        if let Some(g) = &self.golden_file {
            let _ = writeln!(
                m,
                "Golden records: `{g}`{}.\n",
                if self.blessed { " (written by this run)" } else { "" }
            );
        }
        m.push_str("| case | over | expectation | value | bound | result |\n|---|---|---|---|---|---|\n");
        for c in &self.cases {
            for v in &c.verdicts {
                let _ = writeln!(
                    m,
                    "| {} | {} | `{}` | {} | {} | {} |",
                    c.name,
                    v.over,
                    v.expectation,
                    v.value,
                    v.bound,
                    if v.pass { "pass" } else { "**FAIL**" }
                );
            }
            for g in &c.golden {
                let _ = writeln!(
                    m,
                    "| {} | seed {} | golden | {} | | {} |",
                    c.name,
                    g.seed,
                    g.message.replace('|', "\\|"),
                    if g.pass { "pass" } else { "**FAIL**" }
                );
            }
        }
        m
    }
}

fn testcase(x: &mut String, class: &str, name: &str, time: f64, failure: Option<&str>, kind: &str) {
    let _ = write!(
        x,
        "    <testcase name=\"{}\" classname=\"{class}\" time=\"{time:.3}\"",
        esc(name)
    );
    match failure {
        None => x.push_str("/>\n"),
        Some(f) => {
            let _ = writeln!(
                x,
                ">\n      <failure message=\"{}\" type=\"{kind}\">{}</failure>\n    </testcase>",
                esc(f),
                esc(f)
            );
        }
    }
}

/// XML attribute and text escaping (and no control characters, which XML 1.0 forbids).
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            '\n' => o.push_str("&#10;"),
            '\t' | '\r' => o.push(' '),
            c if (c as u32) < 0x20 => {}
            c => o.push(c),
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn junit_escapes_and_counts() {
        let v = Verdict {
            expectation: "position.y.rmse <= 0.02".into(),
            path: "position.y.rmse".into(),
            seed: Some(3),
            over: "seed 3".into(),
            value: "0.031".into(),
            bound: "<= 0.02".into(),
            pass: false,
        };
        let r = Report {
            suite: "s<1>".into(),
            file: "s.toml".into(),
            dp_version: "0".into(),
            timestamp: "2026-12-24T00:00:00".into(),
            hostname: "h".into(),
            seconds: 1.0,
            golden_file: None,
            blessed: false,
            cases: vec![CaseReport {
                name: "a".into(),
                scenario: "sea_state_2".into(),
                mode: "lockstep".into(),
                line: 1,
                runs: vec![],
                verdicts: vec![v],
                golden: vec![],
            }],
        };
        let x = r.junit();
        assert!(x.contains("name=\"s&lt;1&gt;\" tests=\"1\" failures=\"1\""), "{x}");
        assert!(
            x.contains("message=\"value 0.031 is not &lt;= 0.02 (position.y.rmse in case a, seed 3)\""),
            "{x}"
        );
        assert!(r.lines()[0].starts_with("FAIL a"), "{:?}", r.lines());
    }
}
