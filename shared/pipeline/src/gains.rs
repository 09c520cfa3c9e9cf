//! Live observer gains: checking a [`GainUpdate`] with the gain file's own validation, and the
//! readable TOML form the run's `metrics.json` logs for every adopted change.

use dp_config::gains::ResolvedGains;
use dp_config::{Issues, Validate};
use dp_msgs::GainUpdate;

/// The gain set as TOML (a valid gain file).
pub fn to_toml(g: &ResolvedGains, description: &str) -> String {
    toml::to_string(&g.to_gain_file(description)).unwrap_or_else(|e| format!("# gains not serialisable: {e}\n"))
}

/// The gain set of an update, or why it is refused: unknown switch codes, non-finite values,
/// T_b <= 0 and everything else the gain-file validation checks, and a violation of the
/// passivity ordering ([`ResolvedGains::passivity`]: the same rule the TUI applies).
pub fn check_update(u: &GainUpdate) -> Result<ResolvedGains, String> {
    let g = u.to_gains()?;
    if let Some(v) = u.values.iter().find(|v| !v.is_finite()) {
        return Err(format!("gain set version {} holds a non-finite value ({v})", u.version));
    }
    let mut issues = Issues::default();
    g.to_gain_file("").validate(&mut issues);
    if !issues.is_empty() {
        let list: Vec<String> = issues
            .list
            .iter()
            .map(|i| format!("{}: {}", i.key, i.message))
            .collect();
        return Err(list.join("; "));
    }
    let p = g.passivity();
    if !p.violations.is_empty() {
        return Err(p.violations.join("; "));
    }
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
        let e = check_update(&GainUpdate::from_gains(3, &bad)).unwrap_err();
        assert!(e.contains("bias.time_constants_s[1]"), "{e}");
        let mut nan = GainUpdate::from_gains(4, &g);
        nan.values[5] = f64::NAN;
        assert!(check_update(&nan).unwrap_err().contains("non-finite"));
        let mut code = GainUpdate::from_gains(5, &g);
        code.k5_form = 9;
        assert!(check_update(&code).is_err());
        // The observer process refuses what the TUI refuses: a broken passivity ordering.
        let mut fast = g.clone();
        fast.k2[0][0] = 0.5 * g.omega_o[0];
        let e = check_update(&GainUpdate::from_gains(6, &fast)).unwrap_err();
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
