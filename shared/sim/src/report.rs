//! Markdown reports: one per run (`report.md` next to `metrics.json`) and a combined one for a
//! set of runs with the paper's Tables I and II (integrated error, eq. 67) beside our values.

use crate::metrics::{CraneStats, ErrorStats, PositionStats};
use crate::outcome::{Metrics, RunInfo};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub use crate::agreement::{PAPER_TABLE_I, PAPER_TABLE_II, PaperRow};

/// Placeholder for a value we do not have.
pub const MISSING: &str = "—";

/// A number in at most four significant digits, in scientific notation (`1.234e-3`) outside
/// [0.01, 10⁴).
pub fn sci(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-2..1e4).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 5) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// A value in units of 10^exponent with four decimals, as the paper prints its tables.
fn mantissa(v: f64, exponent: i32) -> String {
    let m = v / 10f64.powi(exponent);
    let s = format!("{m:.4}");
    // No "-0.0000".
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        "0.0000".into()
    } else {
        s
    }
}

/// "×10⁻³" and the like.
pub fn times_ten(exponent: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let digits: String = exponent
        .unsigned_abs()
        .to_string()
        .chars()
        .map(|c| SUP[c as usize - '0' as usize])
        .collect();
    format!("×10{}{digits}", if exponent < 0 { "⁻" } else { "" })
}

fn seconds(v: f64) -> String {
    format!("{v:.2}")
}

/// Markdown-safe table cell text.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn stats_row(out: &mut String, name: &str, unit: &str, e: &ErrorStats, extra: &[f64]) {
    let _ = write!(
        out,
        "| {name} | {unit} | {} | {} | {} | {} |",
        sci(e.signed_mean),
        sci(e.rmse),
        sci(e.max_abs),
        seconds(e.lag_s)
    );
    for v in extra {
        let _ = write!(out, " {} |", sci(*v));
    }
    out.push('\n');
}

/// The path of a plot relative to the report's folder `out`, with forward slashes.
fn relative(p: &Path, out: &Path) -> String {
    let rel = p
        .strip_prefix(out)
        .map(Path::to_path_buf)
        .unwrap_or_else(|_| p.to_path_buf());
    rel.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

/// The Markdown report of one run. `plots` are the files written by
/// [`crate::plots::write_run_plots`]; they are linked relative to `out` (the run's folder).
/// How a run's figures were computed from its ticks (bounded memory: [`crate::metrics`],
/// [`crate::series`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Method {
    /// Ticks averaged into each sample of the lag's cross-correlation (1: every tick).
    pub lag_ticks_per_sample: usize,
    /// Ticks per min/max bucket of the plots (1: every tick).
    pub plot_ticks_per_bucket: usize,
}

impl Method {
    /// One sentence for the report.
    pub fn describe(&self, dt: f64) -> String {
        let lag = match self.lag_ticks_per_sample.max(1) {
            1 => "over every tick".to_string(),
            k => format!("over means of {k} ticks (resolution {:.1} s)", k as f64 * dt),
        };
        let plots = match self.plot_ticks_per_bucket.max(1) {
            1 => "every tick".to_string(),
            k => format!("the smallest and largest value of each {k} ticks (so every peak shows)"),
        };
        format!(
            "Computed as the run went, in constant memory: means, RMSE, maxima and the 30 s moving \
             averages over every tick; the lag {lag}. The plots show {plots}."
        )
    }
}

pub fn run_report(info: &RunInfo, m: &Metrics, plots: &[PathBuf], out: &Path, method: &Method) -> String {
    let mut r = String::new();
    let ev = &m.evaluation;
    let _ = writeln!(r, "# Run `{}`\n", info.scenario);
    if !info.description.is_empty() {
        let _ = writeln!(r, "{}\n", info.description);
    }
    let status = match (&m.error, m.complete) {
        (None, true) => "complete".to_string(),
        (None, false) => "**incomplete** (stopped before the requested length)".to_string(),
        (Some(e), _) => format!("**incomplete**: {}", cell(e)),
    };
    let _ = writeln!(r, "| | |\n|---|---|");
    let _ = writeln!(r, "| Seed | {} |", m.seed);
    let _ = writeln!(
        r,
        "| Simulated time | {:.1} s of {:.1} s requested |",
        m.t_end, info.duration_s
    );
    let _ = writeln!(
        r,
        "| Control ticks | {} of {} (control {} Hz, plant {} Hz) |",
        m.steps,
        info.ticks(),
        info.control_hz,
        info.plant_hz
    );
    if let Some(t) = m.last_tick {
        let _ = writeln!(r, "| Last tick | {t} |");
    }
    let _ = writeln!(r, "| Status | {status} |");
    let _ = writeln!(r, "| Vessel file | `{}` |", cell(&info.vessel_file));
    let _ = writeln!(r, "| Plant | {} |", cell(&info.plant));
    let _ = writeln!(
        r,
        "| Ballast levelling | {} |",
        if info.ballast {
            "on (beyond the paper)"
        } else {
            "off (as in the paper)"
        }
    );
    let _ = writeln!(r, "| Gains file | `{}` |", cell(&info.gains_file));
    r.push('\n');

    let p = &ev.peaks;
    let _ = writeln!(r, "## Position estimate\n");
    match &ev.position {
        Some(ps) => {
            let _ = writeln!(
                r,
                "Error e = estimate − truth. ē is eq. 67, the signed mean (1/t_end)∫e dt; lag is the \
                 estimate's delay behind the truth by cross-correlation. {}\n",
                method.describe(1.0 / info.control_hz)
            );
            let _ = writeln!(
                r,
                "| | unit | ē (eq. 67) | RMSE | max \\|e\\| | lag (s) | truth peak \\|·\\| |"
            );
            let _ = writeln!(r, "|---|---|---:|---:|---:|---:|---:|");
            stats_row(&mut r, "N", "m", &ps.x, &[p.x_m]);
            stats_row(&mut r, "E", "m", &ps.y, &[p.y_m]);
            stats_row(&mut r, "ψ", "rad", &ps.psi, &[p.psi_rad]);
        }
        None => {
            let _ = writeln!(
                r,
                "No observer in this run: no estimate to evaluate. Truth peaks: |N| {} m, |E| {} m, |ψ| {} rad.",
                sci(p.x_m),
                sci(p.y_m),
                sci(p.psi_rad)
            );
        }
    }
    r.push('\n');

    let _ = writeln!(r, "## Horizontal crane load\n");
    match &ev.crane {
        Some(cs) => {
            let (w, tr) = match &ev.crane_tracking {
                Some(t) => (format!("{} s", t.window_s), [t.fx_rmse, t.fy_rmse, t.mz_rmse]),
                None => ("moving-average".into(), [f64::NAN; 3]),
            };
            let _ = writeln!(
                r,
                "Level frame. The tracking column is the RMSE between the {w} centred moving averages of \
                 estimate and truth.\n"
            );
            let _ = writeln!(
                r,
                "| | unit | ē (eq. 67) | RMSE | max \\|e\\| | lag (s) | {w} MA tracking RMSE | truth peak \\|·\\| |"
            );
            let _ = writeln!(r, "|---|---|---:|---:|---:|---:|---:|---:|");
            stats_row(&mut r, "surge", "N", &cs.fx, &[tr[0], p.crane_fx_n]);
            stats_row(&mut r, "sway", "N", &cs.fy, &[tr[1], p.crane_fy_n]);
            stats_row(&mut r, "yaw", "N m", &cs.mz, &[tr[2], p.crane_mz_n_m]);
        }
        None => {
            let _ = writeln!(
                r,
                "No observer in this run: no estimate to evaluate. Truth peaks: |surge| {} N, |sway| {} N, \
                 |yaw| {} N m.",
                sci(p.crane_fx_n),
                sci(p.crane_fy_n),
                sci(p.crane_mz_n_m)
            );
        }
    }
    let _ = writeln!(r, "\nPeak wire tension: {} N.\n", sci(p.tension_n));
    dp_performance_table(&mut r, &[(info, m)]);

    if !m.gain_changes.is_empty() {
        let _ = writeln!(r, "## Gain changes\n");
        let _ = writeln!(r, "| first tick | version |\n|---:|---:|");
        for g in &m.gain_changes {
            let _ = writeln!(r, "| {} | {} |", g.tick, g.version);
        }
        r.push('\n');
    }

    if !plots.is_empty() {
        let _ = writeln!(r, "## Plots\n");
        let rel: Vec<String> = plots.iter().map(|p| relative(p, out)).collect();
        for png in rel.iter().filter(|p| p.ends_with(".png")) {
            let stem = png.trim_end_matches(".png");
            let name = stem.rsplit('/').next().unwrap_or(stem).replace('_', " ");
            let svg = format!("{stem}.svg");
            let _ = write!(r, "![{name}]({png})");
            if rel.contains(&svg) {
                let _ = write!(r, "\n\n[{name} (SVG)]({svg})");
            }
            r.push_str("\n\n");
        }
        let shown =
            |p: &String| p.ends_with(".png") || (p.ends_with(".svg") && rel.contains(&p.replace(".svg", ".png")));
        for other in rel.iter().filter(|p| !shown(p)) {
            let _ = writeln!(r, "- [{other}]({other})\n");
        }
    }

    let w = &m.wall_clock;
    let _ = writeln!(
        r,
        "_Wall clock: runner `{}`, {:.2} s, {:.1}× real time{}._",
        w.runner,
        w.seconds,
        w.realtime_factor,
        if w.overruns > 0 {
            format!(", {} overruns", w.overruns)
        } else {
            String::new()
        }
    );
    r
}

/// DP performance (holding the vessel under the crane load) of one or more runs.
fn dp_performance_table(r: &mut String, runs: &[(&RunInfo, &Metrics)]) {
    let _ = writeln!(r, "## Station keeping\n");
    let _ = writeln!(
        r,
        "Largest offset from the set-point while the load ramps up; time after the end of loading until the \
         horizontal offset stays within {} m for the hold at full load; delivered thrust.\n",
        crate::metrics::SETTLE_BAND_M
    );
    let _ = writeln!(
        r,
        "| Scenario | max N offset loading [m] | max E offset loading [m] | max ψ offset loading [rad] | settling [s] | mean \\|X\\| [N] | mean \\|Y\\| [N] | mean \\|N\\| [N m] | max thrust [N] |"
    );
    let _ = writeln!(r, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (i, m) in runs {
        let d = &m.evaluation.dp;
        let settle = d
            .settle_after_loading_s
            .map_or_else(|| "not within the hold".to_string(), seconds);
        let _ = writeln!(
            r,
            "| `{}` | {} | {} | {} | {settle} | {} | {} | {} | {} |",
            cell(&i.scenario),
            sci(d.max_offset_loading[0]),
            sci(d.max_offset_loading[1]),
            sci(d.max_offset_loading[2]),
            sci(d.mean_abs_thrust[0]),
            sci(d.mean_abs_thrust[1]),
            sci(d.mean_abs_thrust[2]),
            sci(d.max_thrust_n)
        );
    }
    r.push('\n');
}

fn position_means(m: &Metrics) -> Option<[f64; 3]> {
    m.evaluation
        .position
        .map(|p: PositionStats| [p.x.signed_mean, p.y.signed_mean, p.psi.signed_mean])
}

fn crane_means(m: &Metrics) -> Option<[f64; 3]> {
    m.evaluation
        .crane
        .map(|c: CraneStats| [c.fx.signed_mean, c.fy.signed_mean, c.mz.signed_mean])
}

fn paper_table(
    r: &mut String,
    heading: &str,
    columns: [&str; 3],
    rows: &[PaperRow],
    runs: &[(RunInfo, Metrics)],
    ours: fn(&Metrics) -> Option<[f64; 3]>,
) {
    let _ = writeln!(r, "## {heading}\n");
    let _ = writeln!(r, "| Case | {} | {} | {} |", columns[0], columns[1], columns[2]);
    let _ = writeln!(r, "|---|---:|---:|---:|");
    for p in rows {
        let mine = runs
            .iter()
            .find(|(i, _)| i.scenario == p.scenario)
            .and_then(|(_, m)| ours(m));
        let _ = write!(r, "| {} ({}) |", p.case, times_ten(p.exponent));
        for (k, paper) in p.values.iter().enumerate() {
            let o = mine.map_or_else(|| MISSING.to_string(), |v| mantissa(v[k], p.exponent));
            let _ = write!(r, " {o} / {paper:.4} |");
        }
        r.push('\n');
    }
    r.push('\n');
}

/// The comparison with the paper of single runs: the informative cells and the counts
/// (`crate::agreement`).
fn agreement_section(r: &mut String, runs: &[(RunInfo, Metrics)]) {
    let mut sorted: Vec<&(RunInfo, Metrics)> = runs.iter().collect();
    sorted.sort_by_key(|(i, _)| PAPER_TABLE_I.iter().position(|p| p.scenario == i.scenario));
    let rows: Vec<crate::agreement::OurRow> = sorted
        .iter()
        .filter_map(|(i, m)| {
            Some(crate::agreement::OurRow {
                scenario: &i.scenario,
                what: format!("one run each, seed {}", i.seed),
                values: [position_means(m)?, crane_means(m)?],
                std: None,
            })
        })
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        r,
        "## Agreement with the paper
"
    );
    let seeds: Vec<(&str, u64)> = sorted.iter().map(|(i, _)| (i.scenario.as_str(), i.seed)).collect();
    if let Some(note) = crate::agreement::shared_seed_note(&seeds) {
        let _ = writeln!(r, "{note}");
    }
    r.push_str(&crate::agreement::agreement_markdown(&rows).0);
}

/// The combined report of a set of runs: the paper's Tables I and II with our values, the
/// scenarios the paper does not have, and RMSE and lag of every run with links to their
/// reports (`<scenario>/report.md`, relative to the combined report's folder).
pub fn combined_report(runs: &[(RunInfo, Metrics)]) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# Combined report: integrated estimation errors against the paper\n");
    let _ = writeln!(
        r,
        "{} run(s). ē is eq. 67, the signed mean (1/t_end)∫(estimate − truth) dt, in which oscillating \
         errors cancel. Each cell of Tables I and II is **ours / paper**, both in the row's multiplier \
         (units m, m, rad and N, N, N m). {MISSING} marks a case without a run (or without an observer).\n",
        runs.len()
    );
    paper_table(
        &mut r,
        "Table I: integrated error of position estimation",
        ["ē_x [m]", "ē_y [m]", "ē_ψ [rad]"],
        &PAPER_TABLE_I,
        runs,
        position_means,
    );
    paper_table(
        &mut r,
        "Table II: integrated error of force estimation",
        ["ē_fx [N]", "ē_fy [N]", "ē_fψ [N m]"],
        &PAPER_TABLE_II,
        runs,
        crane_means,
    );

    agreement_section(&mut r, runs);

    let known = |s: &str| PAPER_TABLE_I.iter().any(|p| p.scenario == s);
    let others: Vec<&(RunInfo, Metrics)> = runs.iter().filter(|(i, _)| !known(&i.scenario)).collect();
    if !others.is_empty() {
        let _ = writeln!(r, "## Scenarios not in the paper\n");
        let _ = writeln!(
            r,
            "| Scenario | ē_x [m] | ē_y [m] | ē_ψ [rad] | ē_fx [N] | ē_fy [N] | ē_fψ [N m] |"
        );
        let _ = writeln!(r, "|---|---:|---:|---:|---:|---:|---:|");
        for (i, m) in &others {
            let _ = write!(r, "| `{}` |", cell(&i.scenario));
            for v in [position_means(m), crane_means(m)] {
                for k in 0..3 {
                    let _ = write!(r, " {} |", v.map_or_else(|| MISSING.to_string(), |v| sci(v[k])));
                }
            }
            r.push('\n');
        }
        r.push('\n');
    }

    {
        let mut sorted: Vec<(&RunInfo, &Metrics)> = runs.iter().map(|(i, m)| (i, m)).collect();
        sorted.sort_by_key(|(i, _)| {
            PAPER_TABLE_I
                .iter()
                .position(|p| p.scenario == i.scenario)
                .unwrap_or(usize::MAX)
        });
        dp_performance_table(&mut r, &sorted);
    }

    let _ = writeln!(r, "## RMSE and lag per scenario\n");
    let _ = writeln!(
        r,
        "Each cell: RMSE · lag of the estimate behind the truth (s). Crane load in the level frame.\n"
    );
    let _ = writeln!(
        r,
        "| Scenario | seed | status | N [m] | E [m] | ψ [rad] | surge [N] | sway [N] | yaw [N m] | report |"
    );
    let _ = writeln!(r, "|---|---:|---|---:|---:|---:|---:|---:|---:|---|");
    let order = |i: &RunInfo| {
        PAPER_TABLE_I
            .iter()
            .position(|p| p.scenario == i.scenario)
            .unwrap_or(usize::MAX)
    };
    let mut sorted: Vec<&(RunInfo, Metrics)> = runs.iter().collect();
    sorted.sort_by_key(|(i, _)| order(i));
    let rl = |e: &ErrorStats| format!("{} · {}", sci(e.rmse), seconds(e.lag_s));
    for (i, m) in sorted {
        let status = match (&m.error, m.complete) {
            (None, true) => "complete",
            (None, false) => "incomplete",
            (Some(_), _) => "error",
        };
        let _ = write!(r, "| `{}` | {} | {status} |", cell(&i.scenario), m.seed);
        match &m.evaluation.position {
            Some(p) => {
                let _ = write!(r, " {} | {} | {} |", rl(&p.x), rl(&p.y), rl(&p.psi));
            }
            None => {
                let _ = write!(r, " {MISSING} | {MISSING} | {MISSING} |");
            }
        }
        match &m.evaluation.crane {
            Some(c) => {
                let _ = write!(r, " {} | {} | {} |", rl(&c.fx), rl(&c.fy), rl(&c.mz));
            }
            None => {
                let _ = write!(r, " {MISSING} | {MISSING} | {MISSING} |");
            }
        }
        let _ = writeln!(r, " [report]({}/report.md) |", i.scenario);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{Evaluation, Peaks, Tracking};
    use crate::outcome::{RunMetrics, WallClock};

    fn es(signed_mean: f64, rmse: f64, max_abs: f64, lag_s: f64) -> ErrorStats {
        ErrorStats {
            signed_mean,
            rmse,
            max_abs,
            lag_s,
        }
    }

    fn run(scenario: &str, pos: [f64; 3], crane: [f64; 3], observer: bool) -> (RunInfo, Metrics) {
        let info = RunInfo {
            scenario: scenario.into(),
            description: format!("synthetic {scenario}"),
            seed: 7,
            duration_s: 100.0,
            vessel_file: "config/vessels/s175.toml".into(),
            plant: "paper_eq1".into(),
            ballast: false,
            gains_file: "config/gains/default.toml".into(),
            control_hz: 10.0,
            plant_hz: 100.0,
            setpoint: [0.0; 3],
            profile: [50.0, 800.0, 1000.0, 1750.0],
        };
        let evaluation = Evaluation {
            position: observer.then(|| PositionStats {
                x: es(pos[0], 0.0123, 0.0456, 0.48),
                y: es(pos[1], 0.0234, 0.0567, 1.88),
                psi: es(pos[2], 1.5e-4, 6.0e-4, 1.97),
            }),
            crane: observer.then(|| CraneStats {
                fx: es(crane[0], 812.5, 2400.0, 3.25),
                fy: es(crane[1], 64.25, 300.0, 4.5),
                mz: es(crane[2], 2.5e5, 9.0e5, 5.75),
            }),
            crane_tracking: observer.then_some(Tracking {
                window_s: 30.0,
                fx_rmse: 123.4,
                fy_rmse: 12.34,
                mz_rmse: 4.321e4,
            }),
            peaks: Peaks {
                x_m: 0.12,
                y_m: 0.1,
                psi_rad: 6e-3,
                crane_fx_n: 2.5e4,
                crane_fy_n: 3.1e3,
                crane_mz_n_m: 1.9e6,
                tension_n: 4.9e6,
            },
            dp: crate::metrics::DpPerformance {
                max_offset_loading: [0.7, 0.05, 2e-3],
                settle_after_loading_s: Some(42.0),
                mean_abs_thrust: [1e4, 2e4, 3e5],
                max_thrust_n: 5e4,
            },
        };
        let m = Metrics {
            run: RunMetrics {
                scenario: scenario.into(),
                seed: 7,
                t_end: 99.9,
                steps: 1000,
                complete: true,
                last_tick: Some(999),
                error: None,
                evaluation,
                gain_changes: Vec::new(),
                gain_versions: Vec::new(),
                fallbacks: Vec::new(),
            },
            wall_clock: WallClock {
                runner: "simulate".into(),
                seconds: 1.5,
                realtime_factor: 66.6,
                overruns: 0,
                memory: Vec::new(),
            },
        };
        (info, m)
    }

    #[test]
    fn combined_report_has_both_tables_ours_papers_and_missing_rows() {
        let runs = vec![
            run("sea_state_2", [-1.234e-4, -3.0e-3, 2.0e-4], [5.0, 300.0, -3.0e4], true),
            run("current", [-3.0e-2, -2.0e-2, -1.0e-4], [900.0, 200.0, -2.0e4], true),
            run("my_custom_case", [1.5e-3, 0.0, 0.0], [42.0, 0.0, 0.0], true),
        ];
        let r = combined_report(&runs);
        assert!(r.contains("Table I"), "{r}");
        assert!(r.contains("Table II"), "{r}");
        // Ours / paper, in the row's multiplier.
        assert!(
            r.contains("| Sea State 2 (×10⁻³) | -0.1234 / -0.1079 | -3.0000 / -3.3436 | 0.2000 / 0.2169 |"),
            "{r}"
        );
        assert!(r.contains("| With Current (×10⁻²) | -3.0000 / -3.4018 |"), "{r}");
        assert!(
            r.contains("| Sea State 2 (×10⁴) | 0.0005 / 0.0002 | 0.0300 / 0.0306 | -3.0000 / -3.5198 |"),
            "{r}"
        );
        // A row without a run.
        assert!(
            r.contains(&format!(
                "| Sea State 0 (×10⁻³) | {MISSING} / 0.1174 | {MISSING} / -0.0117 |"
            )),
            "{r}"
        );
        assert!(r.contains(&format!("| High Load (×10⁴) | {MISSING} / 0.0229 |")), "{r}");
        // The scenario the paper does not have, with our values.
        assert!(r.contains("Scenarios not in the paper"), "{r}");
        assert!(r.contains("| `my_custom_case` | 1.500e-3 |"), "{r}");
        // RMSE, lag and links.
        assert!(r.contains("[report](sea_state_2/report.md)"), "{r}");
        assert!(r.contains("[report](current/report.md)"), "{r}");
        assert!(r.contains("0.01230 · 0.48"), "{r}");
        assert!(r.contains("812.5 · 3.25"), "{r}");
        // Paper rows come first in the RMSE table.
        assert!(r.find("`sea_state_2` | 7").unwrap() < r.find("`current` | 7").unwrap());
    }

    #[test]
    fn combined_report_without_observer_shows_missing() {
        let runs = vec![run("low_load", [0.0; 3], [0.0; 3], false)];
        let r = combined_report(&runs);
        assert!(
            r.contains(&format!("| Low Load (×10⁻³) | {MISSING} / -0.7234 |")),
            "{r}"
        );
        assert!(!r.contains("Scenarios not in the paper"));
    }

    #[test]
    fn run_report_contains_the_metric_values_and_plots() {
        let (info, m) = run("sea_state_2", [-1.234e-4, -3.0e-3, 2.0e-4], [5.0, 300.0, -3.0e4], true);
        let out = Path::new("/tmp/runs/sea_state_2");
        let plots: Vec<PathBuf> = ["position.png", "position.svg", "crane_load.png", "crane_load.svg"]
            .iter()
            .map(|f| out.join("plots").join(f))
            .collect();
        let r = run_report(&info, &m, &plots, out, &Method::default());
        assert!(r.starts_with("# Run `sea_state_2`"), "{r}");
        assert!(r.contains("synthetic sea_state_2"));
        assert!(r.contains("| Seed | 7 |"));
        assert!(r.contains("99.9 s of 100.0 s"));
        assert!(r.contains("1000 of 1000"));
        assert!(r.contains("| Status | complete |"));
        assert!(r.contains("config/vessels/s175.toml") && r.contains("config/gains/default.toml"));
        assert!(r.contains("## Position estimate") && r.contains("## Horizontal crane load"));
        assert!(
            r.contains("| N | m | -1.234e-4 | 0.01230 | 0.04560 | 0.48 | 0.1200 |"),
            "{r}"
        );
        assert!(
            r.contains("| ψ | rad | 2.000e-4 | 1.500e-4 | 6.000e-4 | 1.97 | 6.000e-3 |"),
            "{r}"
        );
        assert!(
            r.contains("| surge | N | 5.000 | 812.5 | 2400 | 3.25 | 123.4 | 2.500e4 |"),
            "{r}"
        );
        assert!(
            r.contains("| yaw | N m | -3.000e4 | 2.500e5 | 9.000e5 | 5.75 | 4.321e4 | 1.900e6 |"),
            "{r}"
        );
        assert!(r.contains("30 s MA tracking RMSE"));
        assert!(r.contains("![position](plots/position.png)"), "{r}");
        assert!(r.contains("(plots/crane_load.svg)"), "{r}");
        assert!(r.contains("runner `simulate`, 1.50 s, 66.6× real time"), "{r}");
    }

    #[test]
    fn run_report_of_a_failed_run_without_observer() {
        let (info, mut m) = run("x", [0.0; 3], [0.0; 3], false);
        m.complete = false;
        m.error = Some("plant diverged | at t=3".into());
        let r = run_report(&info, &m, &[], Path::new("/tmp/x"), &Method::default());
        assert!(r.contains("**incomplete**: plant diverged \\| at t=3"), "{r}");
        assert!(r.contains("No observer in this run"));
        assert!(!r.contains("## Plots"));
    }

    #[test]
    fn number_formats() {
        assert_eq!(sci(1.234e-3), "1.234e-3");
        assert_eq!(sci(0.0), "0");
        assert_eq!(sci(12.3456), "12.35");
        assert_eq!(sci(-2.5e7), "-2.500e7");
        assert_eq!(mantissa(-1e-9, -3), "0.0000");
        assert_eq!(times_ten(-3), "×10⁻³");
        assert_eq!(times_ten(4), "×10⁴");
        assert_eq!(times_ten(-12), "×10⁻¹²");
        let si = PAPER_TABLE_I[6].si();
        assert!((si[0] + 3.4018e-2).abs() < 1e-12);
        assert_eq!(PAPER_TABLE_II.map(|p| p.scenario), PAPER_TABLE_I.map(|p| p.scenario));
    }
}
