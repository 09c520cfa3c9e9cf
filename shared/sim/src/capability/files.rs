//! A study's files: the partials of a sharded study, and capability.json, capability.md and the
//! polar (capability.png, capability.svg) of a whole or merged one.

use super::{CapabilityError, KEYS, Partial, StudyResult};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The files of `dir` whose names start with `prefix` and end with `suffix`, in name order.
pub(super) fn files_named(dir: &Path, prefix: &str, suffix: &str) -> Result<Vec<PathBuf>, CapabilityError> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| CapabilityError::file(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|f| {
            f.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(prefix) && n.ends_with(suffix))
        })
        .collect();
    found.sort();
    Ok(found)
}

/// Writes `dir/shard-I-of-N.json` (through a temporary file, renamed), after checking that the
/// text reads back to exactly the partial (numbers to the bit: the sweep's exact reader).
pub fn write_partial(p: &Partial, dir: &Path) -> Result<PathBuf, CapabilityError> {
    std::fs::create_dir_all(dir).map_err(|e| CapabilityError::file(dir, e))?;
    let path = dir.join(p.shard.file_name());
    let text = serde_json::to_string_pretty(p).map_err(|e| CapabilityError::file(&path, e))? + "\n";
    if from_text(&text).map_err(|e| CapabilityError::file(&path, e))? != *p {
        return Err(CapabilityError::file(
            &path,
            "the partial does not read back to the same values",
        ));
    }
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).map_err(|e| CapabilityError::file(&tmp, e))?;
    std::fs::rename(&tmp, &path).map_err(|e| CapabilityError::file(&path, e))?;
    Ok(path)
}

fn from_text(text: &str) -> Result<Partial, String> {
    let v = crate::sweep::exact_json::parse(text).map_err(|e| e.to_string())?;
    serde_json::from_value(v).map_err(|e| e.to_string())
}

/// Reads the partials named: files, or every `shard-*-of-*.json` of a directory.
pub fn read_partials(paths: &[PathBuf]) -> Result<Vec<(String, Partial)>, CapabilityError> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let found = files_named(p, "shard-", ".json")?;
            if found.is_empty() {
                return Err(CapabilityError::file(
                    p,
                    "no shard-*-of-*.json partial in this directory",
                ));
            }
            files.extend(found);
        } else {
            files.push(p.clone());
        }
    }
    files
        .into_iter()
        .map(|f| {
            let text = std::fs::read_to_string(&f).map_err(|e| CapabilityError::file(&f, e))?;
            let p =
                from_text(&text).map_err(|e| CapabilityError::file(&f, format!("not a capability partial: {e}")))?;
            Ok((f.display().to_string(), p))
        })
        .collect()
}

/// Writes capability.json, capability.md and (unless `no_plots`) capability.png and .svg into
/// `dir`; returns the files written.
pub fn write_outputs(r: &StudyResult, dir: &Path, no_plots: bool) -> Result<Vec<PathBuf>, CapabilityError> {
    std::fs::create_dir_all(dir).map_err(|e| CapabilityError::file(dir, e))?;
    let json = dir.join("capability.json");
    std::fs::write(
        &json,
        serde_json::to_string_pretty(r).map_err(|e| CapabilityError::file(&json, e))? + "\n",
    )
    .map_err(|e| CapabilityError::file(&json, e))?;
    let md = dir.join("capability.md");
    std::fs::write(&md, markdown(r)).map_err(|e| CapabilityError::file(&md, e))?;
    let mut out = vec![json, md];
    if !no_plots {
        out.extend(super::plots::polar(r, dir)?);
        out.extend(super::plots::footprints(r, dir)?);
    }
    Ok(out)
}

fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    v.map_or("—".into(), |x| format!("{x:.1} {unit}"))
}

/// capability.md: the set-up, then per case and direction the static and time-domain limits,
/// the criterion that limited and the margins at the limit.
pub fn markdown(r: &StudyResult) -> String {
    let id = &r.identity;
    let s = &id.spec;
    let c = &s.criteria;
    let t = &s.timeline;
    let mut m = String::new();
    let _ = writeln!(m, "# DP capability: `{}`\n", id.scenario);
    let _ = writeln!(
        m,
        "`{}` (dp {}; scenario sha256 `{}`)\n",
        id.command,
        id.dp_version,
        &id.sha256[..16]
    );
    let _ = writeln!(
        m,
        "- Environment: {}; wind, waves and current from one direction (relative to the heading: 0° from ahead, 90° from starboard).",
        s.env.source
    );
    let _ = writeln!(
        m,
        "- Runs: {} s each, load hoisted over 0–{} s and held, criteria from {} s; failure cases lose their unit at {} s, the DP re-allocates {} s later.",
        t.duration_s, t.ramp_s, t.settle_s, t.failure_at_s, t.detection_delay_s
    );
    let _ = writeln!(
        m,
        "- Seeds {:?}; bisection on the wind speed to {} m/s (held = every seed within every criterion).",
        s.seeds, s.tolerance_m_s
    );
    let _ = writeln!(
        m,
        "- Criteria: footprint {} m, heading {}°, mean utilisation {}, peak demand {} of the bollard thrust, crane force estimate error {} kN.\n",
        c.footprint_m, c.heading_deg, c.utilisation_mean, c.utilisation_peak, c.crane_error_kn
    );
    let _ = writeln!(
        m,
        "Margins at the limit are 1 − value / limit, worst seed, in the order {}.\n",
        KEYS.join(", ")
    );
    let cases: Vec<&str> = {
        let mut v: Vec<&str> = Vec::new();
        for cell in &r.cells {
            if !v.contains(&cell.case.as_str()) {
                v.push(&cell.case);
            }
        }
        v
    };
    for case in cases {
        let _ = writeln!(m, "## {case}\n");
        let _ = writeln!(
            m,
            "| direction [°] | static [m/s] | static limit by | time domain [m/s] | limited by | at [m/s] | exceeded at [s] | margins | runs |"
        );
        let _ = writeln!(m, "|---:|---:|---|---:|---|---:|---:|---|---:|");
        for cell in r.cells.iter().filter(|x| x.case == case) {
            let st = r
                .statics
                .iter()
                .find(|x| x.case == case && x.direction_deg == cell.direction_deg);
            let margins = cell.margins.map_or("—".into(), |v| {
                v.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(", ")
            });
            let _ = writeln!(
                m,
                "| {} | {} | {} | {:.2} | {} | {} | {} | {} | {} |",
                cell.direction_deg,
                st.map_or("—".into(), |x| format!("{:.2}", x.limit_m_s)),
                st.map_or("—", |x| x.limiting_unit.as_str()),
                cell.limit_m_s,
                cell.limited_by,
                cell.failed_at_m_s.map_or("—".into(), |v| format!("{v:.2}")),
                fmt_opt(cell.exceeded_at_s, "s"),
                margins,
                cell.runs.len()
            );
        }
        let _ = writeln!(m);
    }
    m
}
