//! The observer gain file (`config/gains/*.toml`), eqs. 57–64, and the gain rule that turns the
//! design parameters (ω_o, λ, ζ_n, ω_c) into K1, K2 (Fossen & Strand 1999).

use crate::load::{Issues, Validate};
use serde::{Deserialize, Serialize};

pub type Mat3 = [[f64; 3]; 3];
pub type Mat63 = [[f64; 3]; 6];

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    #[serde(default)]
    pub description: String,
    pub wave_filter: WaveFilter,
    pub injection: Injection,
    pub bias: Bias,
    pub crane: CraneGains,
}

/// Wave model A_w (eq. 58): per DOF ξ̈ = −ω_o² ξ − 2 λ ω_o ξ̇.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WaveFilter {
    /// Wave-filter (notch) frequency ω_o per DOF (rad/s).
    pub omega_o_rad_s: [f64; 3],
    /// Relative damping λ of the wave model per DOF (-).
    pub lambda: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InjectionForm {
    /// K1 and K2 are given as matrices.
    Matrices,
    /// K1 and K2 follow from ζ_n and ω_c with the gain rule.
    Design,
}

/// Output-injection gains K1 (6×3, eq. 59) and K2 (3×3, eq. 60), or their design parameters.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Injection {
    pub form: InjectionForm,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k1: Option<Mat63>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k2: Option<Mat3>,
    /// Notch damping ζ_n per DOF (-), design form.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zeta_n: Option<[f64; 3]>,
    /// Filter cut-off ω_c per DOF (rad/s), design form.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega_c_rad_s: Option<[f64; 3]>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scaling {
    /// K3, K4 as printed, in SI units.
    Literal,
    /// K3' = diag(M) K3, K4' = diag(M) K4 (keeps K3/K4 and the passivity ordering).
    MassScaled,
}

/// The TOML spelling of each switch value (the serde names), the one mapping every writer and
/// display of a gain file uses; for the switches of [`ObserverGains`] also their wire codes
/// (the position in the list: 0, 1, …).
macro_rules! switch_names {
    ($t:ty: $($v:ident => $s:literal),*) => {
        impl $t {
            /// The value as written in a gain file.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(Self::$v => $s),*
                }
            }
        }
    };
    ($t:ty, $what:literal: $($v:ident => $s:literal),*) => {
        switch_names!($t: $($v => $s),*);
        impl SwitchValue for $t {
            const ALL: &'static [Self] = &[$(Self::$v),*];
            const WHAT: &'static str = $what;
            fn name(self) -> &'static str {
                self.as_str()
            }
        }
    };
}
switch_names!(InjectionForm: Matrices => "matrices", Design => "design");
switch_names!(Scaling, "K3/K4 scaling": Literal => "literal", MassScaled => "mass_scaled");
switch_names!(K5Form, "K5 form": Additive => "additive", Relative => "relative");
switch_names!(TipCorrection, "tip-correction": Rotation => "rotation", Printed => "printed", None => "none");

/// A switch of [`ObserverGains`]: its values in code order.
pub trait SwitchValue: Copy + PartialEq + 'static {
    /// Every value; a value's code is its index.
    const ALL: &'static [Self];
    /// What the switch is, for an error: `K5 form`.
    const WHAT: &'static str;
    /// The value as written in a gain file.
    fn name(self) -> &'static str;
}

/// A switch as [`ObserverGains`] holds it, from the gain file to the wire: the code of one
/// of `E`'s values (a `u32`, its index in [`SwitchValue::ALL`]). Made from a value it holds a
/// known code; bytes from another process may hold any, so it is read with [`Switch::get`]
/// and checked by [`ObserverGains::check`].
#[repr(transparent)]
pub struct Switch<E>(u32, std::marker::PhantomData<E>);

impl<E: SwitchValue> Switch<E> {
    pub fn new(value: E) -> Self {
        let code = E::ALL.iter().position(|v| *v == value).unwrap_or(0);
        Self(code as u32, std::marker::PhantomData)
    }

    /// The value, or why the code is none of `E`'s.
    pub fn get(self) -> Result<E, UnknownCode> {
        E::ALL.get(self.0 as usize).copied().ok_or(UnknownCode {
            what: E::WHAT,
            code: self.0,
        })
    }

    /// The code as sent.
    pub fn code(self) -> u32 {
        self.0
    }

    /// The value as written in a gain file (`unknown` for an unknown code).
    pub fn name(self) -> &'static str {
        self.get().map_or("unknown", E::name)
    }

    /// The next value in code order (`forward`) or the one before, wrapping: how a view
    /// steps through the switch's values.
    pub fn step(self, forward: bool) -> Self {
        let n = E::ALL.len() as u32;
        let i = self.0.min(n - 1);
        Self(
            if forward { (i + 1) % n } else { (i + n - 1) % n },
            std::marker::PhantomData,
        )
    }
}

impl<E> Clone for Switch<E> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<E> Copy for Switch<E> {}
impl<E> PartialEq for Switch<E> {
    fn eq(&self, other: &Self) -> bool {
        self.0 == other.0
    }
}
impl<E> Eq for Switch<E> {}
impl<E: SwitchValue + std::fmt::Debug> std::fmt::Debug for Switch<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.get() {
            Ok(v) => v.fmt(f),
            Err(e) => write!(f, "{e}"),
        }
    }
}
impl<E: SwitchValue> From<E> for Switch<E> {
    fn from(value: E) -> Self {
        Self::new(value)
    }
}

/// A switch code that is none of its switch's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} code {code}")]
pub struct UnknownCode {
    pub what: &'static str,
    pub code: u32,
}

/// Bias model (eq. 39) and its injection gains K3 (eq. 61), K4 (eq. 62).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Bias {
    /// Bias time constants T_b per DOF (s).
    pub time_constants_s: [f64; 3],
    pub k3: Mat3,
    pub k4: Mat3,
    pub scaling: Scaling,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum K5Form {
    /// k̂ = k′(F_meas) + diag(K5 ỹ) (eq. 42 read as matrix + diagonal).
    Additive,
    /// k̂ = k′(F_meas) (I + diag(K5 ỹ)).
    Relative,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TipCorrection {
    /// Tip offset by rotation: R_nb(φ, θ, ψ) r_ct − R_z(ψ) r_ct (horizontal part, body axes).
    Rotation,
    /// Eq. 41 with the printed √(x_ct² + z_ct²) reading (the printed √(x² + y²) gives −20 m).
    Printed,
    /// No pitch/roll correction (η̂′ = η̂).
    None,
}

/// Crane-force model (eqs. 40–42): K5 (eq. 63) and q (eq. 64).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CraneGains {
    pub k5: Mat3,
    pub k5_form: K5Form,
    pub q: Mat3,
    pub tip_correction: TipCorrection,
    /// Time constant of the first-order low-pass on the measured roll and pitch before the tip
    /// correction (s): the wave-frequency attitude is filtered out of the force estimate.
    pub attitude_lowpass_s: f64,
}

/// K1, K2 from the design parameters (Fossen & Strand 1999, the passive observer's gain rule):
/// K1 = [diag(−2(ζ_n − λ) ω_c/ω_o); diag(2 ω_o (ζ_n − λ))], K2 = diag(ω_c).
pub fn injection_from_design(
    omega_o: [f64; 3],
    lambda: [f64; 3],
    zeta_n: [f64; 3],
    omega_c: [f64; 3],
) -> (Mat63, Mat3) {
    let mut k1 = [[0.0; 3]; 6];
    let mut k2 = [[0.0; 3]; 3];
    for i in 0..3 {
        k1[i][i] = -2.0 * (zeta_n[i] - lambda[i]) * omega_c[i] / omega_o[i];
        k1[i + 3][i] = 2.0 * omega_o[i] * (zeta_n[i] - lambda[i]);
        k2[i][i] = omega_c[i];
    }
    (k1, k2)
}

/// The observer's gains (eqs. 57–64) with K1, K2 as matrices, whatever form the file used:
/// the one gains type, from the gain file through the TUI and the wire (`dp.v2.GainUpdate`
/// carries it as it is, hence `#[repr(C)]`) to the observer's matrices, checked by
/// [`ObserverGains::check`]. The fields follow the gain file's sections.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct ObserverGains {
    /// Wave-filter frequency ω_o per DOF (rad/s), `wave_filter.omega_o_rad_s`.
    pub omega_o: [f64; 3],
    /// Relative damping λ of the wave model (-), `wave_filter.lambda`.
    pub lambda: [f64; 3],
    /// Output injection K1 (6×3, eq. 59).
    pub k1: Mat63,
    /// Output injection K2 (3×3, eq. 60).
    pub k2: Mat3,
    /// Bias time constants T_b (s), `bias.time_constants_s`.
    pub t_b: [f64; 3],
    /// Bias injection K3 (eq. 61) and K4 (eq. 62).
    pub k3: Mat3,
    pub k4: Mat3,
    pub scaling: Switch<Scaling>,
    /// Crane-force injection K5 (eq. 63).
    pub k5: Mat3,
    pub k5_form: Switch<K5Form>,
    /// Tip-shift weight q (eq. 64).
    pub q: Mat3,
    pub tip_correction: Switch<TipCorrection>,
    /// Attitude low-pass time constant (s), `crane.attitude_lowpass_s`.
    pub attitude_lowpass_s: f64,
}

impl Gains {
    /// K1, K2 as matrices. Call after validation (the design form has all its parameters then).
    pub fn resolve(&self) -> ObserverGains {
        let wf = &self.wave_filter;
        let (k1, k2) = match self.injection.form {
            InjectionForm::Matrices => (
                self.injection.k1.unwrap_or([[0.0; 3]; 6]),
                self.injection.k2.unwrap_or([[0.0; 3]; 3]),
            ),
            InjectionForm::Design => injection_from_design(
                wf.omega_o_rad_s,
                wf.lambda,
                self.injection.zeta_n.unwrap_or([0.0; 3]),
                self.injection.omega_c_rad_s.unwrap_or([0.0; 3]),
            ),
        };
        ObserverGains {
            omega_o: wf.omega_o_rad_s,
            lambda: wf.lambda,
            k1,
            k2,
            t_b: self.bias.time_constants_s,
            k3: self.bias.k3,
            k4: self.bias.k4,
            scaling: self.bias.scaling.into(),
            k5: self.crane.k5,
            k5_form: self.crane.k5_form.into(),
            q: self.crane.q,
            tip_correction: self.crane.tip_correction.into(),
            attitude_lowpass_s: self.crane.attitude_lowpass_s,
        }
    }

    /// Warnings (not errors) about the passivity ordering 1/T_b ≪ K3/K4 < ω_o < ω_c per DOF.
    pub fn passivity_warnings(&self) -> Vec<String> {
        self.resolve().passivity_warnings()
    }

    /// The gain file's form (the design parameters: ζ_n, ω_c, ζ_n > λ), then the one check of
    /// the set it resolves to ([`ObserverGains::check`]): how the TUI checks a set it edits in
    /// the design form.
    pub fn check(&self) -> GainCheck {
        let mut form = Issues::default();
        self.validate_form(&mut form);
        let mut c = self.resolve().check();
        let form = form.list.into_iter().map(|i| format!("{}: {}", i.key, i.message));
        c.errors.splice(0..0, form);
        c
    }
}

/// What [`ObserverGains::check`] found: errors refuse the set, warnings are only shown.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GainCheck {
    /// `key: message` of the gain file's validation, then the passivity violations
    /// (`surge: passivity needs …`).
    pub errors: Vec<String>,
    pub warnings: Vec<String>,
}

impl GainCheck {
    pub fn is_ok(&self) -> bool {
        self.errors.is_empty()
    }

    /// The warnings if the set passes, else every error.
    pub fn into_result(self) -> Result<Vec<String>, GainIssues> {
        if self.errors.is_empty() {
            Ok(self.warnings)
        } else {
            Err(GainIssues(self.errors))
        }
    }
}

/// Why a gain set is refused: every error of [`ObserverGains::check`], joined with "; ".
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", .0.join("; "))]
pub struct GainIssues(pub Vec<String>);

/// What [`ObserverGains::passivity`] found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Passivity {
    /// Broken links of 1/T_b < K3/K4 < ω_o < ω_c (a live update with one is refused).
    pub violations: Vec<String>,
    /// 1/T_b not ≪ K3/K4 (a factor of 10).
    pub warnings: Vec<String>,
}

impl ObserverGains {
    /// The one check of a gain set sent to a running observer — by the TUI before it applies
    /// or saves, and by the observer process on every update: the switch codes, every value's
    /// rule ([`ObserverGains::validate_values`], also what a gain file's values are checked
    /// with) and the passivity ordering ([`ObserverGains::passivity`]), whose broken links
    /// refuse the set and whose "≪" is only a warning.
    pub fn check(&self) -> GainCheck {
        let codes = [
            self.scaling.get().err(),
            self.k5_form.get().err(),
            self.tip_correction.get().err(),
        ];
        let mut is = Issues::default();
        self.validate_values(&mut is);
        let p = self.passivity();
        GainCheck {
            errors: codes
                .into_iter()
                .flatten()
                .map(|e| e.to_string())
                .chain(is.list.into_iter().map(|i| format!("{}: {}", i.key, i.message)))
                .chain(p.violations)
                .collect(),
            warnings: p.warnings,
        }
    }

    /// Every value's rule — finite, in range, the signs K3/K4 need — keyed as the gain file
    /// spells it (`bias.time_constants_s[1]`): the one place a gain value is validated, for a
    /// gain file (through [`Gains::resolve`]) and for a set sent to a running observer alike.
    pub fn validate_values(&self, is: &mut Issues) {
        for i in 0..3 {
            is.range(
                &format!("wave_filter.omega_o_rad_s[{i}]"),
                self.omega_o[i],
                0.05,
                5.0,
                "0.05 to 5 rad/s",
            );
            is.range(&format!("wave_filter.lambda[{i}]"), self.lambda[i], 0.0, 2.0, "0 to 2");
        }
        is.matrix_finite("injection.k1", &self.k1);
        is.matrix_finite("injection.k2", &self.k2);
        for i in 0..3 {
            is.positive(&format!("bias.time_constants_s[{i}]"), self.t_b[i], "T_b > 0 s");
        }
        is.matrix_finite("bias.k3", &self.k3);
        is.matrix_finite("bias.k4", &self.k4);
        for i in 0..3 {
            if self.k4[i][i].is_finite() && self.k4[i][i] <= 0.0 {
                is.push(
                    format!("bias.k4[{i}][{i}]"),
                    format!("{} must be > 0 (K4 enters K3/K4)", self.k4[i][i]),
                );
            }
            is.non_negative(&format!("bias.k3[{i}][{i}]"), self.k3[i][i], ">= 0");
        }
        is.matrix_finite("crane.k5", &self.k5);
        is.matrix_finite("crane.q", &self.q);
        is.range(
            "crane.attitude_lowpass_s",
            self.attitude_lowpass_s,
            0.0,
            600.0,
            "0 to 600 s (0: no filter)",
        );
        for i in 0..3 {
            is.range(&format!("crane.q[{i}][{i}]"), self.q[i][i], 0.0, 10.0, "0 to 10");
        }
    }

    /// The gain set as TOML (a valid gain file), as the run's `metrics.json` logs every adopted
    /// change.
    pub fn to_toml(&self, description: &str) -> String {
        let text = match self.to_gain_file(description) {
            Ok(f) => toml::to_string(&f).map_err(|e| e.to_string()),
            Err(e) => Err(e.to_string()),
        };
        text.unwrap_or_else(|e| format!("# gains not serialisable: {e}\n"))
    }

    /// The gain set as a gain file with K1, K2 as matrices (the inverse of [`Gains::resolve`]),
    /// so that it reads like `config/gains/*.toml`; an unknown switch code has no file form.
    pub fn to_gain_file(&self, description: &str) -> Result<Gains, UnknownCode> {
        Ok(Gains {
            description: description.to_string(),
            wave_filter: WaveFilter {
                omega_o_rad_s: self.omega_o,
                lambda: self.lambda,
            },
            injection: Injection {
                form: InjectionForm::Matrices,
                k1: Some(self.k1),
                k2: Some(self.k2),
                zeta_n: None,
                omega_c_rad_s: None,
            },
            bias: Bias {
                time_constants_s: self.t_b,
                k3: self.k3,
                k4: self.k4,
                scaling: self.scaling.get()?,
            },
            crane: CraneGains {
                k5: self.k5,
                k5_form: self.k5_form.get()?,
                q: self.q,
                tip_correction: self.tip_correction.get()?,
                attitude_lowpass_s: self.attitude_lowpass_s,
            },
        })
    }

    /// The passivity rule, the one place it is written (Fossen & Strand 1999): in each DOF
    /// 1/T_b < K3/K4 < ω_o < ω_c, ω_c read off K2's diagonal — a broken link of that chain is a
    /// violation; and 1/T_b ≪ K3/K4, checked as a factor of 10 — a warning.
    ///
    /// What follows from it is the caller's: a gain file (`dp simulate`, `dp run`, …) is
    /// loaded with both as warnings, so non-passive sets can be studied offline; a set sent to
    /// a running observer (the TUI, and the observer process itself on every update) is
    /// refused on a violation.
    pub fn passivity(&self) -> Passivity {
        const DOF: [&str; 3] = ["surge", "sway", "yaw"];
        const NAMES: [&str; 4] = ["1/T_b", "K3/K4", "ω_o", "ω_c"];
        let mut p = Passivity::default();
        for i in 0..3 {
            let inv_tb = 1.0 / self.t_b[i];
            let ratio = self.k3[i][i] / self.k4[i][i];
            let chain = [inv_tb, ratio, self.omega_o[i], self.k2[i][i]];
            // Written so that NaN fails too.
            let broken = (0..3).find(|&k| chain[k].partial_cmp(&chain[k + 1]) != Some(std::cmp::Ordering::Less));
            if let Some(k) = broken {
                p.violations.push(format!(
                    "{}: passivity needs 1/T_b < K3/K4 < ω_o < ω_c, but {} = {} is not below {} = {}",
                    DOF[i],
                    NAMES[k],
                    chain[k],
                    NAMES[k + 1],
                    chain[k + 1]
                ));
            } else if 10.0 * inv_tb >= ratio {
                p.warnings.push(format!(
                    "{}: 1/T_b = {inv_tb} is not much smaller than K3/K4 = {ratio} (passivity wants 1/T_b << K3/K4)",
                    DOF[i]
                ));
            }
        }
        p
    }

    /// The non-zero lower blocks of A_w = [[0, I], [−Ω², −2ΛΩ]] (eq. 58), per DOF:
    /// (−ω_o², −2λω_o) in (rad/s)² and rad/s. Every estimator's wave filter uses these.
    pub fn wave_filter_rates(&self) -> ([f64; 3], [f64; 3]) {
        (
            std::array::from_fn(|i| -self.omega_o[i] * self.omega_o[i]),
            std::array::from_fn(|i| -2.0 * self.lambda[i] * self.omega_o[i]),
        )
    }

    /// Every finding of [`Self::passivity`] as a warning (how gain files are loaded).
    pub fn passivity_warnings(&self) -> Vec<String> {
        let p = self.passivity();
        p.violations.into_iter().chain(p.warnings).collect()
    }

    pub fn all_values(&self) -> impl Iterator<Item = f64> + '_ {
        let m3 = |m: &Mat3| m.iter().flatten().copied().collect::<Vec<_>>();
        self.omega_o
            .iter()
            .chain(&self.lambda)
            .chain(self.k1.iter().flatten())
            .chain(&self.t_b)
            .chain(std::iter::once(&self.attitude_lowpass_s))
            .copied()
            .chain(m3(&self.k2))
            .chain(m3(&self.k3))
            .chain(m3(&self.k4))
            .chain(m3(&self.k5))
            .chain(m3(&self.q))
    }
}

impl Validate for Gains {
    /// The file's form (which injection keys go with which form, the design parameters), then
    /// the values of the set it resolves to ([`ObserverGains::validate_values`]).
    fn validate(&self, is: &mut Issues) {
        self.validate_form(is);
        self.resolve().validate_values(is);
    }
}

impl Gains {
    /// What only the file form has: the injection form's keys and the design parameters
    /// (ζ_n, ω_c and ζ_n > λ).
    fn validate_form(&self, is: &mut Issues) {
        let wf = &self.wave_filter;
        let inj = &self.injection;
        match inj.form {
            InjectionForm::Matrices => {
                if inj.k1.is_none() {
                    is.push("injection", "form = \"matrices\" needs k1 (6 rows of 3)");
                }
                if inj.k2.is_none() {
                    is.push("injection", "form = \"matrices\" needs k2 (3 rows of 3)");
                }
                if inj.zeta_n.is_some() || inj.omega_c_rad_s.is_some() {
                    is.push(
                        "injection.form",
                        "zeta_n / omega_c_rad_s are only used with form = \"design\"; remove them or switch the form",
                    );
                }
            }
            InjectionForm::Design => {
                match (&inj.zeta_n, &inj.omega_c_rad_s) {
                    (Some(z), Some(c)) => {
                        for i in 0..3 {
                            is.range(&format!("injection.zeta_n[{i}]"), z[i], 0.0, 5.0, "0 to 5");
                            is.range(
                                &format!("injection.omega_c_rad_s[{i}]"),
                                c[i],
                                0.01,
                                20.0,
                                "0.01 to 20 rad/s",
                            );
                            if z[i].is_finite() && wf.lambda[i].is_finite() && z[i] <= wf.lambda[i] {
                                is.push(
                                    format!("injection.zeta_n[{i}]"),
                                    format!(
                                        "zeta_n = {} must exceed lambda = {} (otherwise there is no notch)",
                                        z[i], wf.lambda[i]
                                    ),
                                );
                            }
                        }
                    }
                    _ => is.push(
                        "injection",
                        "form = \"design\" needs zeta_n and omega_c_rad_s (3 values each)",
                    ),
                }
                if inj.k1.is_some() || inj.k2.is_some() {
                    is.push(
                        "injection.form",
                        "k1 / k2 are only used with form = \"matrices\"; remove them or switch the form",
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn the_one_check_passes_a_gain_file_and_says_why_it_refuses_a_bad_set() {
        let g = gain_file("default.toml").resolve();
        assert_eq!(g.check().into_result().map(|_| ()), Ok(()));
        let refused = |g: ObserverGains| g.check().into_result().unwrap_err().to_string();
        let mut bad = g;
        bad.t_b[1] = 0.0;
        assert!(refused(bad).contains("bias.time_constants_s[1]"), "{}", refused(bad));
        let mut nan = g;
        nan.lambda[2] = f64::NAN;
        assert!(refused(nan).contains("wave_filter.lambda[2]"), "{}", refused(nan));
        // An unknown switch code, as bytes from another process may carry it.
        let mut code = g;
        code.k5_form = Switch(9, std::marker::PhantomData);
        assert_eq!(refused(code), "unknown K5 form code 9");
        // What the TUI and the observer process refuse: a broken passivity ordering.
        let mut fast = g;
        fast.k2[0][0] = 0.5 * g.omega_o[0];
        assert!(refused(fast).starts_with("surge: passivity needs"), "{}", refused(fast));
    }

    #[test]
    fn the_toml_form_reads_back_as_the_same_gains() {
        let g = gain_file("default.toml").resolve();
        let back: Gains = toml::from_str(&g.to_toml("adopted at tick 10")).unwrap();
        assert_eq!(back.resolve(), g);
    }

    #[test]
    fn a_switch_holds_its_value_as_its_index() {
        for (i, t) in TipCorrection::ALL.iter().enumerate() {
            assert_eq!(Switch::new(*t).code(), i as u32);
            assert_eq!(Switch::new(*t).get(), Ok(*t));
        }
        assert_eq!(std::mem::size_of::<Switch<Scaling>>(), 4);
    }

    fn gain_file(name: &str) -> Gains {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../config/gains")
            .join(name);
        crate::load::load_validated(&p).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn paper_k1_k2_are_the_gain_rule_at_the_paper_design_point() {
        // Eqs. 59-60 equal K1, K2 of the rule at ω_o 0.8, λ 0.4, ζ_n 0.8, ω_c 1.0 rad/s.
        let (k1, k2) = injection_from_design([0.8; 3], [0.4; 3], [0.8; 3], [1.0; 3]);
        let g = gain_file("paper.toml").resolve();
        for i in 0..6 {
            for j in 0..3 {
                assert!((g.k1[i][j] - k1[i][j]).abs() < 1e-12, "K1[{i}][{j}]");
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                assert!((g.k2[i][j] - k2[i][j]).abs() < 1e-12, "K2[{i}][{j}]");
            }
        }
    }

    #[test]
    fn paper_gains_satisfy_the_passivity_ordering() {
        assert!(gain_file("paper.toml").passivity_warnings().is_empty());
        let mut g = gain_file("paper.toml");
        // K3/K4 = 0.1 in surge: 1/T_b = 0.02 is below it but not 10 times below: a warning.
        g.bias.time_constants_s = [50.0, 1000.0, 1000.0];
        let w = g.passivity_warnings();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("surge"), "{w:?}");
        assert!(
            g.resolve().passivity().violations.is_empty(),
            "1/T_b not << K3/K4 is a warning only"
        );
        // 1/T_b = 0.2 above K3/K4 = 0.1 breaks the chain.
        g.bias.time_constants_s = [5.0, 1000.0, 1000.0];
        assert_eq!(g.resolve().passivity().violations.len(), 1);
        // ω_o above ω_c breaks the chain: a violation.
        let mut g = gain_file("paper.toml").resolve();
        g.k2[2][2] = 0.5 * g.omega_o[2];
        let p = g.passivity();
        assert_eq!(p.violations.len(), 1, "{p:?}");
        assert!(
            p.violations[0].starts_with("yaw: passivity needs") && p.violations[0].contains("is not below ω_c"),
            "{p:?}"
        );
    }

    #[test]
    fn the_design_form_file_resolves_to_the_default_matrices() {
        let (a, b) = (
            gain_file("design_form.toml").resolve(),
            gain_file("default.toml").resolve(),
        );
        let close = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(p, q)| (p - q).abs() <= 1e-12);
        assert!(close(a.k1.as_flattened(), b.k1.as_flattened()) && close(a.k2.as_flattened(), b.k2.as_flattened()));
        assert_eq!((a.k3, a.k4, a.q, a.scaling), (b.k3, b.k4, b.q, b.scaling));
    }

    #[test]
    fn every_gain_file_in_the_repository_is_valid() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/gains");
        for f in std::fs::read_dir(dir).unwrap() {
            let p = f.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                crate::load::load_validated::<Gains>(&p).unwrap_or_else(|e| panic!("{e}"));
            }
        }
    }
}
