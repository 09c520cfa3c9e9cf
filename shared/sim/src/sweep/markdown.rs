//! The Markdown of a sweep: `sweep.md` of one scenario and `summary.md` of several.

use super::{Aggregate, SweepResult, metric_values};
use crate::report::{MISSING, PAPER_TABLE_I, PAPER_TABLE_II, PaperRow, sci, times_ten};
use std::fmt::Write as _;

/// "mean ± std" and the worst value in units of 10^exponent, four decimals.
fn in_row(a: &Aggregate, exponent: i32) -> (String, String) {
    let f = |v: f64| {
        let s = format!("{:.4}", v / 10f64.powi(exponent));
        if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
            "0.0000".to_string()
        } else {
            s
        }
    };
    (format!("{} ± {}", f(a.mean), f(a.std)), f(a.worst))
}

pub(super) fn paper_row(rows: &[PaperRow], scenario: &str) -> Option<PaperRow> {
    rows.iter().find(|p| p.scenario == scenario).copied()
}

/// The exponent of the paper's row for the scenario, or a fitting one for other scenarios.
fn exponent_for(rows: &[PaperRow], scenario: &str, default: i32) -> i32 {
    paper_row(rows, scenario).map_or(default, |p| p.exponent)
}

const POSITION_KEYS: [&str; 3] = ["position.x", "position.y", "position.psi"];
const CRANE_KEYS: [&str; 3] = ["crane.fx", "crane.fy", "crane.mz"];

/// Table I or II of a set of sweeps: per scenario, mean ± std, worst and the paper's value of
/// each signed mean, in the paper's row multiplier.
fn paper_table(r: &mut String, title: &str, cols: [&str; 3], keys: [&str; 3], rows: &[PaperRow], all: &[&SweepResult]) {
    let default = if keys[0].starts_with("crane") { 4 } else { -3 };
    let _ = writeln!(r, "### {title}\n");
    let _ = write!(r, "| Case | n |");
    for c in cols {
        let _ = write!(r, " {c} mean ± std | worst | paper |");
    }
    let _ = writeln!(r, "\n|---|---:|{}", "---:|---:|---:|".repeat(3));
    for s in all {
        let paper = paper_row(rows, &s.scenario);
        let e = exponent_for(rows, &s.scenario, default);
        let case = paper.map_or(format!("`{}`", s.scenario), |p| p.case.to_string());
        let n = s.stats.get(&format!("{}.signed_mean", keys[0])).map_or(0, |a| a.n);
        let _ = write!(r, "| {case} ({}) | {n} |", times_ten(e));
        for (k, key) in keys.iter().enumerate() {
            match s.stats.get(&format!("{key}.signed_mean")) {
                Some(a) => {
                    let (ms, w) = in_row(a, e);
                    let _ = write!(r, " {ms} | {w} |");
                }
                None => {
                    let _ = write!(r, " {MISSING} | {MISSING} |");
                }
            }
            let _ = write!(
                r,
                " {} |",
                paper.map_or(MISSING.to_string(), |p| format!("{:.4}", p.values[k]))
            );
        }
        r.push('\n');
    }
    r.push('\n');
}

/// Tables I and II against the paper with the seeds' means: the informative cells and the
/// counts (`crate::agreement`).
fn agreement_table(r: &mut String, all: &[&SweepResult]) {
    let mean = |s: &SweepResult, key: &str| s.stats.get(&format!("{key}.signed_mean")).map(|a| (a.mean, a.std));
    let rows: Vec<crate::agreement::OurRow> = all
        .iter()
        .filter_map(|s| {
            let mut values = [[f64::NAN; 3]; 2];
            let mut std = [[f64::NAN; 3]; 2];
            for (t, keys) in [POSITION_KEYS, CRANE_KEYS].iter().enumerate() {
                for (k, key) in keys.iter().enumerate() {
                    (values[t][k], std[t][k]) = mean(s, key)?;
                }
            }
            Some(crate::agreement::OurRow {
                scenario: &s.scenario,
                what: format!("the mean over {} seeds", s.seeds.len()),
                values,
                std: Some(std),
            })
        })
        .collect();
    let _ = writeln!(r, "### Agreement with the paper\n");
    let seeds: Vec<(&str, u64)> = all
        .iter()
        .map(|s| (s.scenario.as_str(), s.seeds.first().copied().unwrap_or(0)))
        .collect();
    if let Some(note) = crate::agreement::shared_seed_note(&seeds) {
        let _ = writeln!(
            r,
            "{}",
            note.replace("Every row uses seed", "Every row's seeds start at seed")
        );
    }
    r.push_str(&crate::agreement::agreement_markdown(&rows).0);
}

fn mean_std(a: Option<&Aggregate>) -> String {
    a.map_or(MISSING.to_string(), |a| format!("{} ± {}", sci(a.mean), sci(a.std)))
}

/// RMSE (mean ± std over the seeds) of position and crane load per scenario.
fn rmse_table(r: &mut String, all: &[&SweepResult]) {
    let _ = writeln!(r, "### RMSE (mean ± std over the seeds)\n");
    let _ = writeln!(
        r,
        "| Case | N [m] | E [m] | ψ [rad] | surge [N] | sway [N] | yaw [N m] | worst N [m] | worst surge [N] |"
    );
    let _ = writeln!(r, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for s in all {
        let _ = write!(r, "| `{}` |", s.scenario);
        for key in POSITION_KEYS.iter().chain(&CRANE_KEYS) {
            let _ = write!(r, " {} |", mean_std(s.stats.get(&format!("{key}.rmse"))));
        }
        for key in ["position.x.rmse", "crane.fx.rmse"] {
            let _ = write!(
                r,
                " {} |",
                s.stats.get(key).map_or(MISSING.to_string(), |a| format!(
                    "{} (seed {})",
                    sci(a.worst),
                    a.worst_seed
                ))
            );
        }
        r.push('\n');
    }
    r.push('\n');
}

fn header(r: &mut String, s: &SweepResult) {
    let first = s.seeds.first().copied().unwrap_or(0);
    let last = s.seeds.last().copied().unwrap_or(0);
    let _ = writeln!(r, "| | |\n|---|---|");
    let _ = writeln!(r, "| Scenario file | `{}` |", s.scenario_file);
    let _ = writeln!(r, "| Seeds | {} ({first}–{last}) |", s.seeds.len());
    let _ = writeln!(r, "| Simulated time per run | {:.1} s |", s.duration_s);
    if s.vary.is_empty() {
        let _ = writeln!(r, "| Varied | nothing (seeds only) |");
    } else {
        let v: Vec<String> = s
            .vary
            .iter()
            .map(|v| format!("`{}` ∈ [{}, {}]", v.key, v.lo, v.hi))
            .collect();
        let _ = writeln!(r, "| Varied (uniform per run) | {} |", v.join(", "));
    }
    let inc = if s.incomplete.is_empty() {
        "none".to_string()
    } else {
        s.incomplete.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
    };
    let _ = writeln!(r, "| Incomplete runs (left out) | {inc} |");
    let _ = writeln!(r, "| Wall time | in timing.json (not deterministic) |\n");
}

/// The Markdown report of one scenario's sweep: Tables I/II quantities, RMSEs, every metric,
/// and the runs.
pub fn markdown(s: &SweepResult, plot: Option<&str>) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# Sweep `{}`: {} seeds\n", s.scenario, s.seeds.len());
    header(&mut r, s);
    let _ = writeln!(
        r,
        "ē is eq. 67, the signed mean (1/t_end)∫(estimate − truth) dt. Mean ± sample standard deviation over \
         the seeds; worst = the value of largest magnitude. Tables I and II in the paper's row multiplier.\n"
    );
    paper_table(
        &mut r,
        "Table I quantities: ē of the position",
        ["ē_x [m]", "ē_y [m]", "ē_ψ [rad]"],
        POSITION_KEYS,
        &PAPER_TABLE_I,
        &[s],
    );
    paper_table(
        &mut r,
        "Table II quantities: ē of the crane load",
        ["ē_fx [N]", "ē_fy [N]", "ē_fψ [N m]"],
        CRANE_KEYS,
        &PAPER_TABLE_II,
        &[s],
    );
    rmse_table(&mut r, &[s]);
    if let Some(p) = plot {
        let _ = writeln!(r, "![spread over the seeds]({p})\n");
    }
    let _ = writeln!(r, "### Every metric of metrics.json\n");
    let _ = writeln!(r, "| metric | n | mean | std | worst | worst seed | min | max |");
    let _ = writeln!(r, "|---|---:|---:|---:|---:|---:|---:|---:|");
    for (k, a) in &s.stats {
        let _ = writeln!(
            r,
            "| `{k}` | {} | {} | {} | {} | {} | {} | {} |",
            a.n,
            sci(a.mean),
            sci(a.std),
            sci(a.worst),
            a.worst_seed,
            sci(a.min),
            sci(a.max)
        );
    }
    let _ = writeln!(r, "\n### Runs\n");
    let _ = write!(r, "| seed |");
    for v in &s.vary {
        let _ = write!(r, " `{}` |", v.key);
    }
    let _ = writeln!(
        r,
        " ē_x [m] | ē_y [m] | ē_ψ [rad] | ē_fx [N] | ē_fy [N] | ē_mz [N m] | RMSE N [m] | RMSE surge [N] | status |"
    );
    let _ = writeln!(r, "|---:|{}{}---|", "---:|".repeat(s.vary.len()), "---:|".repeat(8));
    for run in &s.runs {
        let m = metric_values(&run.metrics.evaluation);
        let _ = write!(r, "| {} |", run.seed);
        for v in &s.vary {
            let _ = write!(
                r,
                " {} |",
                run.values.get(&v.key).map_or(MISSING.to_string(), |x| sci(*x))
            );
        }
        for key in POSITION_KEYS.iter().chain(&CRANE_KEYS) {
            let _ = write!(
                r,
                " {} |",
                m.get(&format!("{key}.signed_mean"))
                    .map_or(MISSING.to_string(), |x| sci(*x))
            );
        }
        for key in ["position.x.rmse", "crane.fx.rmse"] {
            let _ = write!(r, " {} |", m.get(key).map_or(MISSING.to_string(), |x| sci(*x)));
        }
        let status = match (&run.metrics.error, run.metrics.complete) {
            (None, true) => "complete".to_string(),
            (None, false) => "incomplete".to_string(),
            (Some(e), _) => format!("error: {}", e.replace('|', "\\|")),
        };
        let _ = writeln!(r, " {status} |");
    }
    r
}

/// The combined tables of several sweeps (docs/sweep.md).
pub fn summary_markdown(all: &[&SweepResult], plot: Option<&str>) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# Monte Carlo over {} scenario(s)\n", all.len());
    let _ = writeln!(r, "| Scenario | seeds | s per run | varied | incomplete |");
    let _ = writeln!(r, "|---|---:|---:|---|---|");
    for s in all {
        let varied = if s.vary.is_empty() {
            "—".to_string()
        } else {
            s.vary
                .iter()
                .map(|v| format!("`{}`", v.spec()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            r,
            "| `{}` | {} ({}–{}) | {:.0} | {varied} | {} |",
            s.scenario,
            s.seeds.len(),
            s.seeds.first().unwrap_or(&0),
            s.seeds.last().unwrap_or(&0),
            s.duration_s,
            s.incomplete.len(),
        );
    }
    let _ = writeln!(r, "\nWall time, jobs and machine: timing.json (not deterministic).\n");
    let _ = writeln!(
        r,
        "ē is eq. 67, the signed mean (1/t_end)∫(estimate − truth) dt. Each cell: mean ± sample standard \
         deviation over the seeds, then the worst (largest magnitude) value, then the paper's value, all in the \
         row's multiplier (units m, m, rad and N, N, N m).\n"
    );
    paper_table(
        &mut r,
        "Table I quantities: ē of the position",
        ["ē_x", "ē_y", "ē_ψ"],
        POSITION_KEYS,
        &PAPER_TABLE_I,
        all,
    );
    paper_table(
        &mut r,
        "Table II quantities: ē of the crane load",
        ["ē_fx", "ē_fy", "ē_fψ"],
        CRANE_KEYS,
        &PAPER_TABLE_II,
        all,
    );
    agreement_table(&mut r, all);
    rmse_table(&mut r, all);
    if let Some(p) = plot {
        let _ = writeln!(r, "![spread over the seeds]({p})\n");
    }
    r
}

/// Paper scenarios first (in the paper's order), then the others by name.
pub fn sort_paper_order(all: &mut [SweepResult]) {
    all.sort_by_key(|s| {
        (
            PAPER_TABLE_I
                .iter()
                .position(|p| p.scenario == s.scenario)
                .unwrap_or(usize::MAX),
            s.scenario.clone(),
        )
    });
}
