//! Live observer gains: checking a [`GainUpdate`] with the gain file's own validation, and the
//! readable TOML form the run's `metrics.json` logs for every adopted change.

use dp_config::gains::{GainIssues, ResolvedGains};
use dp_msgs::GainUpdate;

/// The gain set as TOML (a valid gain file).
pub fn to_toml(g: &ResolvedGains, description: &str) -> String {
    toml::to_string(&g.to_gain_file(description)).unwrap_or_else(|e| format!("# gains not serialisable: {e}\n"))
}

/// Why the observer refuses a gain update.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GainRefusal {
    /// Switch codes the update's layout does not know.
    #[error(transparent)]
    Codes(#[from] dp_msgs::convert::UnknownCode),
    /// A value that is not a number (the payload's own check, before the gain check).
    #[error("gain set version {version} holds a non-finite value ({value})")]
    NonFinite { version: u64, value: f64 },
    /// What the one gain check ([`dp_config::gains::Gains::check`]) refuses.
    #[error("{0}")]
    Gains(#[from] GainIssues),
}

/// The gain set of an update, or why it is refused: unknown switch codes, non-finite values,
/// and what the one gain check refuses (the gain file's validation and the passivity ordering:
/// what the TUI refuses before it sends).
pub fn check_update(u: &GainUpdate) -> Result<ResolvedGains, GainRefusal> {
    let g = u.to_gains()?;
    if let Some(v) = u.values.iter().find(|v| !v.is_finite()) {
        return Err(GainRefusal::NonFinite {
            version: u.version,
            value: *v,
        });
    }
    g.to_gain_file("").check().into_result()?;
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> ResolvedGains {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/gains/default.toml");
        dp_config::ScenarioBundle::load_gains(&path).unwrap().resolve()
    }

    #[test]
    fn valid_updates_pass_and_bad_ones_say_why() {
        let g = gains();
        let u = GainUpdate::from_gains(2, &g);
        assert_eq!(check_update(&u), Ok(g.clone()));
        let mut bad = g.clone();
        bad.t_b[1] = 0.0;
        let e = check_update(&GainUpdate::from_gains(3, &bad)).unwrap_err().to_string();
        assert!(e.contains("bias.time_constants_s[1]"), "{e}");
        let mut nan = GainUpdate::from_gains(4, &g);
        nan.values[5] = f64::NAN;
        assert!(check_update(&nan).unwrap_err().to_string().contains("non-finite"));
        let mut code = GainUpdate::from_gains(5, &g);
        code.k5_form = 9;
        assert!(check_update(&code).is_err());
        // The observer process refuses what the TUI refuses: a broken passivity ordering.
        let mut fast = g.clone();
        fast.k2[0][0] = 0.5 * g.omega_o[0];
        let e = check_update(&GainUpdate::from_gains(6, &fast)).unwrap_err().to_string();
        assert!(e.starts_with("surge: passivity needs"), "{e}");
    }

    #[test]
    fn toml_form_reads_back_as_the_same_gains() {
        let g = gains();
        let text = to_toml(&g, "adopted at tick 10");
        let back: dp_config::gains::Gains = toml::from_str(&text).unwrap();
        assert_eq!(back.resolve(), g);
    }
}
