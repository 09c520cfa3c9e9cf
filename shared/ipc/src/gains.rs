//! Live observer gains: checking a [`GainUpdate`] with the gain file's own validation, and the
//! readable TOML form the run's `metrics.json` logs for every adopted change.

use dp_config::gains::{Bias, CraneGains, Gains, Injection, InjectionForm, ResolvedGains, WaveFilter};
use dp_config::{Issues, Validate};
use dp_msgs::GainUpdate;

/// The gain set as a gain file (K1, K2 as matrices), so that it reads like `config/gains/*.toml`.
pub fn as_gain_file(g: &ResolvedGains, description: &str) -> Gains {
    Gains {
        description: description.to_string(),
        wave_filter: WaveFilter {
            omega_o_rad_s: g.omega_o,
            lambda: g.lambda,
        },
        injection: Injection {
            form: InjectionForm::Matrices,
            k1: Some(g.k1),
            k2: Some(g.k2),
            zeta_n: None,
            omega_c_rad_s: None,
        },
        bias: Bias {
            time_constants_s: g.t_b,
            k3: g.k3,
            k4: g.k4,
            scaling: g.scaling,
        },
        crane: CraneGains {
            k5: g.k5,
            k5_form: g.k5_form,
            q: g.q,
            tip_correction: g.tip_correction,
            attitude_lowpass_s: g.attitude_lowpass_s,
        },
    }
}

/// The gain set as TOML (a valid gain file).
pub fn to_toml(g: &ResolvedGains, description: &str) -> String {
    toml::to_string(&as_gain_file(g, description)).unwrap_or_else(|e| format!("# gains not serialisable: {e}\n"))
}

/// The gain set of an update, or why it is refused: unknown switch codes, non-finite values,
/// T_b <= 0 and everything else the gain-file validation checks.
pub fn check_update(u: &GainUpdate) -> Result<ResolvedGains, String> {
    let g = u.to_gains()?;
    if let Some(v) = u.values.iter().find(|v| !v.is_finite()) {
        return Err(format!("gain set version {} holds a non-finite value ({v})", u.version));
    }
    let mut issues = Issues::default();
    as_gain_file(&g, "").validate(&mut issues);
    if !issues.is_empty() {
        let list: Vec<String> = issues
            .list
            .iter()
            .map(|i| format!("{}: {}", i.key, i.message))
            .collect();
        return Err(list.join("; "));
    }
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> ResolvedGains {
        let path = dp_config::data::workspace_root().join("config/gains/default.toml");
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
    }

    #[test]
    fn toml_form_reads_back_as_the_same_gains() {
        let g = gains();
        let text = to_toml(&g, "adopted at tick 10");
        let back: Gains = toml::from_str(&text).unwrap();
        assert_eq!(back.resolve(), g);
    }
}
