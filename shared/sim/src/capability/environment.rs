//! The environment a capability study couples to the wind speed: DNV-ST-0111 Level 1 (wind speed
//! → significant wave height, wave period, current 0.75 m/s; wind, waves and current from one
//! direction) or a site table of (wind, Hs, Tp, current) rows. Between rows every figure is
//! interpolated linearly in the wind speed.

use super::CapabilityError;

/// One row of an environment table.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvRow {
    /// Mean wind speed at 10 m (m/s).
    pub wind_m_s: f64,
    /// Significant wave height Hs (m).
    pub hs_m: f64,
    /// JONSWAP peak period Tp (s).
    pub tp_s: f64,
    /// Current speed (m/s).
    pub current_m_s: f64,
}

/// The wind → sea state → current coupling of a study.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvTable {
    /// Where the rows come from (quoted in capability.md).
    pub source: String,
    pub rows: Vec<EnvRow>,
}

/// DNV-ST-0111 (edition July 2021) Level 1 current speed (m/s), collinear with wind and waves.
pub const LEVEL1_CURRENT_M_S: f64 = 0.75;

/// JONSWAP peak enhancement the study's waves use (DNV-RP-C205 §3.5.5, the standard's spectrum).
pub const GAMMA: f64 = 3.3;

/// Tz / Tp of a JONSWAP spectrum (DNV-RP-C205, 2019, §3.5.5.6):
/// 0.6673 + 0.05037 γ − 0.006230 γ² + 0.0003341 γ³ (0.7777 for γ = 3.3).
pub fn tz_over_tp(gamma: f64) -> f64 {
    0.6673 + 0.05037 * gamma - 0.006230 * gamma.powi(2) + 0.0003341 * gamma.powi(3)
}

/// DNV-ST-0111 Level 1 rows, Beaufort 0–11: 1-min mean wind speed at 10 m (m/s), Hs (m), zero
/// up-crossing period Tz (s). See docs/capability.md for the provenance of these figures.
const LEVEL1_BEAUFORT: [(f64, f64, f64); 12] = [
    (0.0, 0.0, 0.0),
    (1.5, 0.1, 3.5),
    (3.4, 0.4, 4.5),
    (5.4, 0.8, 5.5),
    (7.9, 1.3, 6.5),
    (10.7, 2.1, 7.5),
    (13.8, 3.1, 8.5),
    (17.1, 4.2, 9.0),
    (20.7, 5.7, 10.0),
    (24.4, 7.4, 10.5),
    (28.4, 9.5, 11.5),
    (32.6, 12.1, 12.0),
];

impl EnvTable {
    /// The DNV-ST-0111 Level 1 table with Tp = Tz / [`tz_over_tp`]`(3.3)`; the calm row takes
    /// the first row's period (its Hs is 0, so the period does not matter).
    pub fn dnv_level1() -> Self {
        let ratio = tz_over_tp(GAMMA);
        let first_tz = LEVEL1_BEAUFORT[1].2;
        let rows = LEVEL1_BEAUFORT
            .iter()
            .map(|&(w, hs, tz)| EnvRow {
                wind_m_s: w,
                hs_m: hs,
                tp_s: if tz > 0.0 { tz } else { first_tz } / ratio,
                current_m_s: LEVEL1_CURRENT_M_S,
            })
            .collect();
        Self {
            source:
                "DNV-ST-0111 (2021-07) Level 1, Beaufort 0-11, Tp = Tz / 0.7777 (JONSWAP gamma 3.3), current 0.75 m/s"
                    .into(),
            rows,
        }
    }

    /// A site table: rows of (wind m/s, Hs m, Tp s, current m/s), wind strictly increasing,
    /// every figure finite and ≥ 0 (Tp > 0). `key` names the table in errors.
    pub fn site(key: &str, rows: &[[f64; 4]]) -> Result<Self, CapabilityError> {
        let bad = |row: usize, why: String| CapabilityError::Input {
            key: format!("{key} row {}", row + 1),
            message: why,
        };
        if rows.len() < 2 {
            return Err(CapabilityError::Input {
                key: key.into(),
                message: format!("{} row(s); a table needs at least 2", rows.len()),
            });
        }
        for (i, r) in rows.iter().enumerate() {
            if r.iter().any(|v| !v.is_finite() || *v < 0.0) {
                return Err(bad(i, format!("{r:?}: every figure must be finite and >= 0")));
            }
            if r[2] <= 0.0 {
                return Err(bad(i, format!("Tp {} s must be > 0", r[2])));
            }
            if i > 0 && r[0] <= rows[i - 1][0] {
                return Err(bad(
                    i,
                    format!(
                        "wind {} m/s is not above the previous row's {} m/s; rows must be in increasing wind",
                        r[0],
                        rows[i - 1][0]
                    ),
                ));
            }
        }
        Ok(Self {
            source: format!("site table {key}"),
            rows: rows
                .iter()
                .map(|r| EnvRow {
                    wind_m_s: r[0],
                    hs_m: r[1],
                    tp_s: r[2],
                    current_m_s: r[3],
                })
                .collect(),
        })
    }

    /// Reads a site table file: CSV lines `wind_m_s,hs_m,tp_s,current_m_s`, an optional header
    /// line, `#` comments.
    pub fn read_site(path: &std::path::Path) -> Result<Self, CapabilityError> {
        let key = format!("--site-table {}", path.display());
        let text = std::fs::read_to_string(path).map_err(|e| CapabilityError::Input {
            key: key.clone(),
            message: e.to_string(),
        })?;
        let mut rows = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() || line.starts_with("wind") {
                continue;
            }
            let v: Result<Vec<f64>, _> = line.split(',').map(|s| s.trim().parse::<f64>()).collect();
            match v {
                Ok(v) if v.len() == 4 => rows.push([v[0], v[1], v[2], v[3]]),
                _ => {
                    return Err(CapabilityError::Input {
                        key: format!("{key} line {}", n + 1),
                        message: format!("`{line}`: expected four numbers wind_m_s,hs_m,tp_s,current_m_s"),
                    });
                }
            }
        }
        Self::site(&key, &rows)
    }

    /// The highest wind speed of the table (m/s): the top of the bisection.
    pub fn max_wind(&self) -> f64 {
        self.rows.last().map_or(0.0, |r| r.wind_m_s)
    }

    /// The environment at wind speed `wind` (m/s), linear between rows, clamped to the table.
    pub fn at(&self, wind: f64) -> EnvRow {
        let rows = &self.rows;
        let i = rows.partition_point(|r| r.wind_m_s <= wind).clamp(1, rows.len() - 1);
        let (a, b) = (rows[i - 1], rows[i]);
        let t = ((wind - a.wind_m_s) / (b.wind_m_s - a.wind_m_s)).clamp(0.0, 1.0);
        let lerp = |x: f64, y: f64| x + (y - x) * t;
        EnvRow {
            wind_m_s: wind,
            hs_m: lerp(a.hs_m, b.hs_m),
            tp_s: lerp(a.tp_s, b.tp_s),
            current_m_s: lerp(a.current_m_s, b.current_m_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level1_rows_interpolate_and_keep_the_current() {
        let t = EnvTable::dnv_level1();
        assert!((tz_over_tp(3.3) - 0.7777).abs() < 1e-4);
        let r = t.at(13.8);
        assert!((r.hs_m - 3.1).abs() < 1e-12 && (r.tp_s - 8.5 / tz_over_tp(3.3)).abs() < 1e-12);
        let mid = t.at(0.5 * (10.7 + 13.8));
        assert!((mid.hs_m - 2.6).abs() < 1e-12);
        assert_eq!(mid.current_m_s, 0.75);
        assert_eq!(t.at(0.0).hs_m, 0.0);
    }

    #[test]
    fn a_site_table_out_of_order_names_its_row() {
        let e = EnvTable::site(
            "--site-table s.csv",
            &[[0.0, 0.0, 5.0, 0.5], [10.0, 2.0, 7.0, 0.5], [8.0, 3.0, 8.0, 0.5]],
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("--site-table s.csv row 3") && e.contains("increasing wind"),
            "{e}"
        );
        let e = EnvTable::site("t", &[[0.0, 0.0, 0.0, 0.5], [10.0, 2.0, 7.0, 0.5]])
            .unwrap_err()
            .to_string();
        assert!(e.contains("t row 1") && e.contains("Tp"), "{e}");
    }
}
