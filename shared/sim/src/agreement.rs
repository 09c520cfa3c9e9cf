//! How our Tables I and II compare with the paper's: which cells can carry information, and
//! the counts of agreement (docs/reproduction.md, "The measure").
//!
//! - **Independent cells.** ē_fψ is −R_ct ē_fy with R_ct = 115 m in the paper and in the model
//!   (the yaw crane moment is the sway force at the tip's arm), so the ē_fψ column is shown but
//!   not counted: 35 of the 42 cells are independent.
//! - **The paper's own scatter.** The paper's sea-state-2 and high-noise rows differ only by the
//!   tension noise, which the paper calls insignificant: their difference is the run-to-run
//!   scatter of one run. Per column, σ = |SS2 − high noise| / √2 (the difference of two
//!   independent runs has √2 times the standard deviation of one).
//! - **Informative cells.** A cell is informative when the paper's value stands clear of that
//!   scatter far enough for a within-2× comparison to test the model and not the seed: its ±2σ
//!   band lies inside [v/2, 2v], i.e. |v| ≥ 4σ. The rule was set before any of our figures was
//!   compared with it.
//! - **Agreement.** Our value (one run's, or the mean over the seeds of a sweep) has the
//!   paper's sign and lies within a factor 3 (or 2) of it.

use std::fmt::Write as _;

/// A cell without a value.
const MISSING: &str = "—";

/// One row of the paper's Table I or II: the values as printed, in units of `10^exponent`
/// (Table I: m, m, rad; Table II: N, N, N m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Our scenario name (`RunInfo.scenario`) for this case.
    pub scenario: &'static str,
    /// The case as the paper names it.
    pub case: &'static str,
    /// The row's multiplier is 10^exponent.
    pub exponent: i32,
    pub values: [f64; 3],
}

impl PaperRow {
    /// The values in SI units.
    pub fn si(&self) -> [f64; 3] {
        self.values.map(|v| v * 10f64.powi(self.exponent))
    }
}

const fn row(scenario: &'static str, case: &'static str, exponent: i32, values: [f64; 3]) -> PaperRow {
    PaperRow {
        scenario,
        case,
        exponent,
        values,
    }
}

/// The paper's Table I, integrated error of the position estimate: ē_x (m), ē_y (m), ē_ψ (rad).
pub const PAPER_TABLE_I: [PaperRow; 7] = [
    row("sea_state_0", "Sea State 0", -3, [0.1174, -0.0117, -0.0002]),
    row("sea_state_2", "Sea State 2", -3, [-0.1079, -3.3436, 0.2169]),
    row("high_load", "High Load", -3, [0.9829, -3.0466, -0.0527]),
    row("low_load", "Low Load", -3, [-0.7234, -3.8001, -0.0658]),
    row("high_noise", "High Noise", -3, [-0.2719, -3.7896, -0.0663]),
    row("uncertainty", "Uncertainty", -3, [-0.5393, -7.6165, -0.1303]),
    row("current", "With Current", -2, [-3.4018, -2.5481, -0.0122]),
];

/// The paper's Table II, integrated error of the crane-force estimate: ē_fx (N), ē_fy (N),
/// ē_fψ (N m).
pub const PAPER_TABLE_II: [PaperRow; 7] = [
    row("sea_state_0", "Sea State 0", 4, [0.0028, 0.0001, -0.0072]),
    row("sea_state_2", "Sea State 2", 4, [0.0002, 0.0306, -3.5198]),
    row("high_load", "High Load", 4, [0.0229, 0.0106, -1.2195]),
    row("low_load", "Low Load", 4, [0.0175, -0.0009, 0.0985]),
    row("high_noise", "High Noise", 4, [0.0284, 0.0012, -0.1337]),
    row("uncertainty", "Uncertainty", 4, [0.0280, -0.0104, 1.1982]),
    row("current", "With Current", 4, [0.0935, 0.0202, -2.3182]),
];

/// ē_fψ (Table II, column 3) is −115 × ē_fy: shown, not counted.
pub const DEPENDENT: (usize, usize) = (1, 2);
/// R_ct (m): ē_fψ = −R_CT ē_fy.
pub const R_CT: f64 = 115.0;
/// The informative threshold in units of the paper's scatter σ.
pub const INFORMATIVE_SIGMAS: f64 = 4.0;

/// The paper's run-to-run scatter σ per column of Tables I and II (SI units): |SS2 − high
/// noise| / √2.
pub fn paper_scatter() -> [[f64; 3]; 2] {
    let pick = |rows: &[PaperRow], s: &str| rows.iter().find(|p| p.scenario == s).expect("paper row").si();
    let mut out = [[0.0; 3]; 2];
    for (t, rows) in [&PAPER_TABLE_I[..], &PAPER_TABLE_II[..]].into_iter().enumerate() {
        let (a, b) = (pick(rows, "sea_state_2"), pick(rows, "high_noise"));
        for k in 0..3 {
            out[t][k] = (a[k] - b[k]).abs() / std::f64::consts::SQRT_2;
        }
    }
    out
}

/// Is cell (table `t` 0/1, `scenario`, column `k`) informative: independent, and the paper's
/// value at least [`INFORMATIVE_SIGMAS`] σ from zero?
pub fn informative(t: usize, scenario: &str, k: usize) -> bool {
    if (t, k) == DEPENDENT {
        return false;
    }
    let rows = if t == 0 {
        &PAPER_TABLE_I[..]
    } else {
        &PAPER_TABLE_II[..]
    };
    rows.iter()
        .find(|p| p.scenario == scenario)
        .is_some_and(|p| p.si()[k].abs() >= INFORMATIVE_SIGMAS * paper_scatter()[t][k])
}

/// The seven cells whose information was first argued by hand: ē_y of the five sea-state-2
/// cases and of the current case, and the current case's ē_x. Every one is also informative by
/// the 4σ rule; they are counted apart so both readings can be compared.
pub fn core_cell(t: usize, scenario: &str, k: usize) -> bool {
    const SS2: [&str; 5] = ["sea_state_2", "high_load", "low_load", "high_noise", "uncertainty"];
    t == 0 && ((k == 1 && (SS2.contains(&scenario) || scenario == "current")) || (k == 0 && scenario == "current"))
}

/// `ours` has the sign of `paper` and lies within a factor `f` of it.
pub fn within(ours: f64, paper: f64, f: f64) -> bool {
    ours * paper > 0.0 && ours.abs() <= f * paper.abs() && ours.abs() >= paper.abs() / f
}

/// The counts of one comparison.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Independent cells compared, and those within 3× with the paper's sign.
    pub cells: usize,
    pub within_3: usize,
    /// Informative cells compared, and those within 2× and 3× with the paper's sign.
    pub informative: usize,
    pub informative_2: usize,
    pub informative_3: usize,
    /// The seven [`core_cell`]s compared, and those within 2× and 3×.
    pub core: usize,
    pub core_2: usize,
    pub core_3: usize,
}

/// One scenario's values to compare: ē of Tables I and II (SI units), with the standard
/// deviation over the seeds when there are several.
pub struct OurRow<'a> {
    pub scenario: &'a str,
    /// "seed 1" or "20 seeds": what the values are.
    pub what: String,
    pub values: [[f64; 3]; 2],
    pub std: Option<[[f64; 3]; 2]>,
}

/// The comparison table (Markdown) and its counts, for the paper's scenarios among `rows`.
pub fn agreement_markdown(rows: &[OurRow]) -> (String, Counts) {
    let sigma = paper_scatter();
    let mut r = String::new();
    let _ = writeln!(
        r,
        "Each cell: ours / paper (ours: {}). **i** marks an informative cell (the paper's value at least \
         {INFORMATIVE_SIGMAS}σ from zero, σ its own run-to-run scatter from the SS2 / high-noise pair: \
         σ = {}); ✓₂ / ✓₃ our value has the paper's sign and lies within 2× / 3× of it. ē_fψ = −{R_CT} × ē_fy \
         (shown, not counted).\n",
        rows.first().map_or("—", |r| r.what.as_str()),
        scatter_text(&sigma)
    );
    let _ = writeln!(r, "| Case | ē_x | ē_y | ē_ψ | ē_fx | ē_fy | ē_fψ |");
    let _ = writeln!(r, "|---|---:|---:|---:|---:|---:|---:|");
    let mut c = Counts::default();
    for row in rows {
        let papers = [PAPER_TABLE_I, PAPER_TABLE_II].map(|t| t.into_iter().find(|p| p.scenario == row.scenario));
        let [Some(p1), Some(p2)] = papers else {
            continue;
        };
        let _ = write!(r, "| {} |", p1.case);
        for (t, paper) in [p1.si(), p2.si()].into_iter().enumerate() {
            for k in 0..3 {
                let (ours, p) = (row.values[t][k], paper[k]);
                if !ours.is_finite() {
                    let _ = write!(r, " {MISSING} |");
                    continue;
                }
                let ratio = format!("{:.2}×", ours / p);
                if (t, k) == DEPENDENT {
                    let _ = write!(r, " {ratio} (= −{R_CT} ē_fy) |");
                    continue;
                }
                let info = informative(t, row.scenario, k);
                let (w2, w3) = (within(ours, p, 2.0), within(ours, p, 3.0));
                c.cells += 1;
                c.within_3 += usize::from(w3);
                if info {
                    c.informative += 1;
                    c.informative_2 += usize::from(w2);
                    c.informative_3 += usize::from(w3);
                }
                if core_cell(t, row.scenario, k) {
                    c.core += 1;
                    c.core_2 += usize::from(w2);
                    c.core_3 += usize::from(w3);
                }
                let mark = if w2 {
                    " ✓₂"
                } else if w3 {
                    " ✓₃"
                } else {
                    ""
                };
                let _ = write!(r, " {ratio}{mark}{} |", if info { " **i**" } else { "" });
            }
        }
        r.push('\n');
    }
    let _ = writeln!(
        r,
        "\n**Informative cells with the paper's sign: {} of {} within 2×, {} of {} within 3×.** \
         The seven core cells (ē_y of the sea-state-2 cases and the current case, the current case's ē_x): \
         {} of {} within 2×, {} of {} within 3×. All independent cells: {} of {} within 3×.\n",
        c.informative_2,
        c.informative,
        c.informative_3,
        c.informative,
        c.core_2,
        c.core,
        c.core_3,
        c.core,
        c.within_3,
        c.cells
    );
    (r, c)
}

fn scatter_text(s: &[[f64; 3]; 2]) -> String {
    let names = [["ē_x", "ē_y", "ē_ψ"], ["ē_fx", "ē_fy", "ē_fψ"]];
    let mut parts = Vec::new();
    for t in 0..2 {
        for k in 0..3 {
            if (t, k) != DEPENDENT {
                parts.push(format!("{} {:.3e}", names[t][k], s[t][k]));
            }
        }
    }
    parts.join(", ")
}

/// The note for paper rows that share a seed: their differences are the scenarios' own.
pub fn shared_seed_note(seeds: &[(&str, u64)]) -> Option<String> {
    let paper: Vec<&(&str, u64)> = seeds
        .iter()
        .filter(|(s, _)| PAPER_TABLE_I.iter().any(|p| p.scenario == *s))
        .collect();
    let first = paper.first()?;
    if paper.len() < 2 || paper.iter().any(|(_, s)| s != &first.1) {
        return None;
    }
    Some(format!(
        "Every row uses seed {} (common random numbers): the same waves, wind and sensor noise, so two rows differ \
         only by what their scenarios change. Sea state 2 and high noise differ only by the tension noise, hence \
         their near-identical position errors.\n",
        first.1
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scatter_is_the_paper_pair_difference_over_root_two() {
        // By hand from the printed tables: ē_x |−0.1079 − (−0.2719)| e-3 / √2 = 0.11597e-3 m,
        // ē_y |−3.3436 − (−3.7896)| e-3 / √2 = 0.31537e-3 m, ē_fy |306 − 12| / √2 = 207.89 N.
        let s = paper_scatter();
        assert!((s[0][0] / 0.11597e-3 - 1.0).abs() < 1e-4, "{}", s[0][0]);
        assert!((s[0][1] / 0.31537e-3 - 1.0).abs() < 1e-4, "{}", s[0][1]);
        assert!((s[1][1] / 207.89 - 1.0).abs() < 1e-4, "{}", s[1][1]);
    }

    #[test]
    fn the_informative_cells_follow_the_four_sigma_rule() {
        // ē_y of the five sea-state-2 rows is 9.7–24 σ: informative; SS0's ē_y (0.04 σ) is not.
        for s in [
            "sea_state_2",
            "high_load",
            "low_load",
            "high_noise",
            "uncertainty",
            "current",
        ] {
            assert!(informative(0, s, 1), "{s} ē_y");
        }
        assert!(!informative(0, "sea_state_0", 1));
        // The current row's ē_x (293 σ) is; SS2's ē_x (0.93 σ) and ē_fx (0.01 σ) are not.
        assert!(informative(0, "current", 0));
        assert!(!informative(0, "sea_state_2", 0));
        // The seven core cells are all informative.
        for s in [
            "sea_state_0",
            "sea_state_2",
            "high_load",
            "low_load",
            "high_noise",
            "uncertainty",
            "current",
        ] {
            for t in 0..2 {
                for k in 0..3 {
                    assert!(!core_cell(t, s, k) || informative(t, s, k), "{s} {t} {k}");
                }
            }
        }
        assert!(!informative(1, "sea_state_2", 0));
        // ē_fψ never counts.
        for s in ["sea_state_2", "current"] {
            assert!(!informative(1, s, 2));
        }
        // And ē_fψ is −115 ē_fy in the paper's own table to its printed precision (ē_fy to
        // 1 N: ±0.5 N × 115 m = ±57.5 N m).
        for p in PAPER_TABLE_II {
            let v = p.si();
            assert!(
                (v[2] + R_CT * v[1]).abs() <= 60.0,
                "{}: {} vs {}",
                p.case,
                v[2],
                -R_CT * v[1]
            );
        }
    }

    #[test]
    fn within_needs_the_sign_and_the_factor() {
        assert!(within(2.0, 1.0, 2.0) && within(-0.5, -1.0, 2.0));
        assert!(!within(2.1, 1.0, 2.0) && within(2.1, 1.0, 3.0));
        assert!(!within(-1.0, 1.0, 3.0) && !within(0.0, 1.0, 3.0));
    }
}
