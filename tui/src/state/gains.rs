//! The gain editor's model: a gain set as the observer takes it (K1…K5, q as matrices) together
//! with the design parameters K1, K2 may follow (ζ_n, ω_c and the gain rule), the table rows
//! that show it, stepping, and the checks a gain set must pass before it is sent or saved.

use dp_config::gains::{Gains, Injection, InjectionForm, Mat3, ObserverGains, UnknownCode, injection_from_design};

/// The design parameters of K1, K2 (Fossen & Strand 1999 gain rule, per DOF).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Design {
    /// Notch damping ζ_n (-).
    pub zeta_n: [f64; 3],
    /// Filter cut-off ω_c (rad/s).
    pub omega_c: [f64; 3],
}

/// A complete gain set.
#[derive(Debug, Clone, PartialEq)]
pub struct GainSet {
    pub gains: ObserverGains,
    /// `Some`: K1, K2 follow the gain rule from these parameters (the file form "design");
    /// `None`: K1, K2 are matrices in their own right.
    pub design: Option<Design>,
}

/// Rows of the gain table. Each row shows one vector (per DOF), one matrix row or one switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    OmegaO,
    Lambda,
    ZetaN,
    OmegaC,
    InjectionForm,
    K1(usize),
    K2(usize),
    Tb,
    K3(usize),
    K4(usize),
    Scaling,
    K5(usize),
    K5Form,
    Q(usize),
    Tip,
    AttitudeLowpass,
}

/// The table's rows, top to bottom.
pub const ROWS: [Field; 31] = [
    Field::OmegaO,
    Field::Lambda,
    Field::ZetaN,
    Field::OmegaC,
    Field::InjectionForm,
    Field::K1(0),
    Field::K1(1),
    Field::K1(2),
    Field::K1(3),
    Field::K1(4),
    Field::K1(5),
    Field::K2(0),
    Field::K2(1),
    Field::K2(2),
    Field::Tb,
    Field::K3(0),
    Field::K3(1),
    Field::K3(2),
    Field::K4(0),
    Field::K4(1),
    Field::K4(2),
    Field::Scaling,
    Field::K5(0),
    Field::K5(1),
    Field::K5(2),
    Field::K5Form,
    Field::Q(0),
    Field::Q(1),
    Field::Q(2),
    Field::Tip,
    Field::AttitudeLowpass,
];

/// What a cell holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CellValue {
    Number(f64),
    Switch(&'static str),
    /// A design parameter the matrices do not follow.
    Missing,
}

impl Field {
    pub fn label(self) -> String {
        match self {
            Field::OmegaO => "ω_o wave filter (rad/s)".into(),
            Field::Lambda => "λ wave damping".into(),
            Field::ZetaN => "ζ_n notch damping".into(),
            Field::OmegaC => "ω_c cut-off (rad/s)".into(),
            Field::InjectionForm => "K1, K2 from".into(),
            Field::K1(r) => format!("K1 row {}", r + 1),
            Field::K2(r) => format!("K2 row {}", r + 1),
            Field::Tb => "T_b bias (s)".into(),
            Field::K3(r) => format!("K3 row {}", r + 1),
            Field::K4(r) => format!("K4 row {}", r + 1),
            Field::Scaling => "K3, K4 scaling".into(),
            Field::K5(r) => format!("K5 row {}", r + 1),
            Field::K5Form => "K5 form".into(),
            Field::Q(r) => format!("q row {}", r + 1),
            Field::Tip => "tip correction".into(),
            Field::AttitudeLowpass => "attitude low-pass (s)".into(),
        }
    }

    /// Number of value columns (3 per DOF or matrix column, 1 for a scalar or a switch).
    pub fn columns(self) -> usize {
        match self {
            Field::InjectionForm | Field::Scaling | Field::K5Form | Field::Tip | Field::AttitudeLowpass => 1,
            _ => 3,
        }
    }

    pub fn is_switch(self) -> bool {
        matches!(self, Field::InjectionForm | Field::Scaling | Field::K5Form | Field::Tip)
    }
}

/// Relative tolerance for "K1, K2 follow the gain rule".
const RULE_TOLERANCE: f64 = 1e-9;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= RULE_TOLERANCE * a.abs().max(b.abs()).max(1e-12)
}

/// `v` rounded to 6 significant digits, so that steps give 0.88, not 0.8800000000000001.
pub fn round_sig(v: f64) -> f64 {
    format!("{v:.5e}").parse().unwrap_or(v)
}

fn max_abs(values: impl IntoIterator<Item = f64>) -> f64 {
    values
        .into_iter()
        .fold(0.0, |m, v| if v.is_finite() { m.max(v.abs()) } else { m })
}

fn mat_values(m: &Mat3) -> impl Iterator<Item = f64> + '_ {
    m.iter().flatten().copied()
}

/// Problems of a gain set: errors refuse it, warnings are only shown ([`ObserverGains::check`]).
pub use dp_config::gains::GainCheck as Check;

impl GainSet {
    /// The gain set a (validated) gain file describes, in the file's form.
    pub fn from_file(g: &Gains) -> Self {
        let design = match g.injection.form {
            InjectionForm::Design => Some(Design {
                zeta_n: g.injection.zeta_n.unwrap_or([0.0; 3]),
                omega_c: g.injection.omega_c_rad_s.unwrap_or([0.0; 3]),
            }),
            InjectionForm::Matrices => None,
        };
        Self {
            gains: g.resolve(),
            design,
        }
    }

    /// A gain set received as matrices (e.g. from a GainAck).
    pub fn from_resolved(gains: ObserverGains) -> Self {
        Self { gains, design: None }
    }

    /// The design parameters: the ones in use, else those the matrices follow exactly.
    pub fn shown_design(&self) -> Option<Design> {
        self.design.or_else(|| {
            let d = self.design_from_matrices();
            let (k1, k2) = injection_from_design(self.gains.omega_o, self.gains.lambda, d.zeta_n, d.omega_c);
            let g = &self.gains;
            let same = k1
                .iter()
                .flatten()
                .zip(g.k1.iter().flatten())
                .all(|(a, b)| close(*a, *b))
                && k2
                    .iter()
                    .flatten()
                    .zip(g.k2.iter().flatten())
                    .all(|(a, b)| close(*a, *b));
            same.then_some(d)
        })
    }

    /// ζ_n, ω_c read off K1, K2 (exact when they follow the rule), with usable fall-backs.
    fn design_from_matrices(&self) -> Design {
        let g = &self.gains;
        let mut d = Design {
            zeta_n: [0.0; 3],
            omega_c: [0.0; 3],
        };
        for i in 0..3 {
            let wc = g.k2[i][i];
            d.omega_c[i] = if wc.is_finite() && wc > 0.0 { wc } else { 1.0 };
            let z = g.lambda[i] + g.k1[i + 3][i] / (2.0 * g.omega_o[i]);
            d.zeta_n[i] = if z.is_finite() && z > g.lambda[i] {
                z
            } else {
                g.lambda[i] + 0.4
            };
        }
        d
    }

    fn apply_rule(&mut self) {
        if let Some(d) = self.design {
            let (k1, k2) = injection_from_design(self.gains.omega_o, self.gains.lambda, d.zeta_n, d.omega_c);
            self.gains.k1 = k1;
            self.gains.k2 = k2;
        }
    }

    pub fn value(&self, field: Field, col: usize) -> CellValue {
        let g = &self.gains;
        let n = CellValue::Number;
        match field {
            Field::OmegaO => n(g.omega_o[col]),
            Field::Lambda => n(g.lambda[col]),
            Field::ZetaN => self.shown_design().map_or(CellValue::Missing, |d| n(d.zeta_n[col])),
            Field::OmegaC => self.shown_design().map_or(CellValue::Missing, |d| n(d.omega_c[col])),
            Field::InjectionForm => CellValue::Switch(if self.design.is_some() {
                "design rule"
            } else {
                "matrices"
            }),
            Field::K1(r) => n(g.k1[r][col]),
            Field::K2(r) => n(g.k2[r][col]),
            Field::Tb => n(g.t_b[col]),
            Field::K3(r) => n(g.k3[r][col]),
            Field::K4(r) => n(g.k4[r][col]),
            Field::Scaling => CellValue::Switch(g.scaling.name()),
            Field::K5(r) => n(g.k5[r][col]),
            Field::K5Form => CellValue::Switch(g.k5_form.name()),
            Field::Q(r) => n(g.q[r][col]),
            Field::Tip => CellValue::Switch(g.tip_correction.name()),
            Field::AttitudeLowpass => n(g.attitude_lowpass_s),
        }
    }

    /// The number in a numeric cell (a missing design parameter reads as its fall-back).
    pub fn number(&self, field: Field, col: usize) -> Option<f64> {
        match (self.value(field, col), field) {
            (CellValue::Number(v), _) => Some(v),
            (CellValue::Missing, Field::ZetaN) => Some(self.design_from_matrices().zeta_n[col]),
            (CellValue::Missing, Field::OmegaC) => Some(self.design_from_matrices().omega_c[col]),
            _ => None,
        }
    }

    /// Sets a numeric cell. Editing ζ_n or ω_c switches K1, K2 to the gain rule; editing K1 or
    /// K2 switches them to matrices; editing ω_o or λ under the rule recomputes K1, K2.
    pub fn set(&mut self, field: Field, col: usize, v: f64) {
        let g = &mut self.gains;
        match field {
            Field::OmegaO => g.omega_o[col] = v,
            Field::Lambda => g.lambda[col] = v,
            Field::ZetaN | Field::OmegaC => {
                let mut d = self.design.unwrap_or_else(|| self.design_from_matrices());
                if field == Field::ZetaN {
                    d.zeta_n[col] = v;
                } else {
                    d.omega_c[col] = v;
                }
                self.design = Some(d);
            }
            Field::K1(r) => {
                self.design = None;
                g.k1[r][col] = v;
            }
            Field::K2(r) => {
                self.design = None;
                g.k2[r][col] = v;
            }
            Field::Tb => g.t_b[col] = v,
            Field::K3(r) => g.k3[r][col] = v,
            Field::K4(r) => g.k4[r][col] = v,
            Field::K5(r) => g.k5[r][col] = v,
            Field::Q(r) => g.q[r][col] = v,
            Field::AttitudeLowpass => g.attitude_lowpass_s = v,
            Field::InjectionForm | Field::Scaling | Field::K5Form | Field::Tip => return,
        }
        self.apply_rule();
    }

    /// Turns a switch to its next (`forward`) or previous setting.
    pub fn cycle(&mut self, field: Field, forward: bool) {
        let g = &mut self.gains;
        match field {
            Field::InjectionForm => {
                if self.design.is_some() {
                    self.design = None;
                } else {
                    self.design = Some(self.design_from_matrices());
                    self.apply_rule();
                }
            }
            Field::Scaling => g.scaling = g.scaling.step(forward),
            Field::K5Form => g.k5_form = g.k5_form.step(forward),
            Field::Tip => g.tip_correction = g.tip_correction.step(forward),
            _ => {}
        }
    }

    /// The magnitude a step of a zero entry is taken from: the largest entry of its group.
    fn scale(&self, field: Field) -> f64 {
        let g = &self.gains;
        let s = match field {
            Field::OmegaO => max_abs(g.omega_o),
            Field::Lambda => max_abs(g.lambda),
            Field::ZetaN | Field::OmegaC => 1.0,
            Field::K1(_) => max_abs(g.k1.iter().flatten().copied()),
            Field::K2(_) => max_abs(mat_values(&g.k2)),
            Field::Tb => max_abs(g.t_b),
            Field::K3(_) => max_abs(mat_values(&g.k3)),
            Field::K4(_) => max_abs(mat_values(&g.k4)),
            Field::K5(_) => max_abs(mat_values(&g.k5)),
            Field::Q(_) => max_abs(mat_values(&g.q)),
            Field::AttitudeLowpass => g.attitude_lowpass_s.abs(),
            _ => 1.0,
        };
        if s > 0.0 { s } else { 1.0 }
    }

    /// Steps a numeric cell by `fraction` of its magnitude (of its group's for a zero entry),
    /// up or down; a switch cycles instead.
    pub fn step(&mut self, field: Field, col: usize, fraction: f64, up: bool) {
        if field.is_switch() {
            self.cycle(field, up);
            return;
        }
        let Some(v) = self.number(field, col) else {
            return;
        };
        let base = if v != 0.0 && v.is_finite() {
            v.abs()
        } else {
            self.scale(field)
        };
        let delta = if up { fraction * base } else { -fraction * base };
        self.set(field, col, round_sig(v + delta));
    }

    /// The gain file this set is written as (the form follows `design`); a switch with an
    /// unknown code (from another process's acknowledgement) has no file form.
    pub fn to_file(&self, description: &str) -> Result<Gains, UnknownCode> {
        let mut file = self.gains.to_gain_file(description)?;
        if let Some(d) = self.design {
            file.injection = Injection {
                form: InjectionForm::Design,
                k1: None,
                k2: None,
                zeta_n: Some(d.zeta_n),
                omega_c_rad_s: Some(d.omega_c),
            };
        }
        Ok(file)
    }

    /// The one gain check ([`ObserverGains::check`]): what a running observer refuses is
    /// refused here before it is sent. Edited in the design form, the file form's own rules
    /// come first ([`Gains::check`]: ζ_n, ω_c and ζ_n > λ).
    pub fn check(&self) -> Check {
        match self.design.and_then(|_| self.to_file("").ok()) {
            Some(file) => file.check(),
            None => self.gains.check(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub fn default_file() -> Gains {
        dp_config::ScenarioBundle::load_gains(&crate::tests_support::gains_path("default.toml")).unwrap()
    }

    #[test]
    fn the_default_file_follows_the_gain_rule_and_passes() {
        let s = GainSet::from_file(&default_file());
        assert_eq!(s.design, None);
        let d = s.shown_design().expect("default.toml follows the rule");
        assert!((d.zeta_n[0] - 0.8).abs() < 1e-12 && (d.omega_c[2] - 1.0).abs() < 1e-12);
        assert_eq!(s.check(), Check::default());
        assert_eq!(s.value(Field::InjectionForm, 0), CellValue::Switch("matrices"));
    }

    #[test]
    fn editing_a_design_parameter_switches_to_the_rule() {
        let mut s = GainSet::from_file(&default_file());
        s.step(Field::OmegaC, 0, 0.1, true);
        assert_eq!(s.value(Field::OmegaC, 0), CellValue::Number(1.1));
        assert!(s.design.is_some());
        assert!((s.gains.k2[0][0] - 1.1).abs() < 1e-12);
        assert!((s.gains.k1[0][0] + 2.0 * 0.4 * 1.1 / 0.8).abs() < 1e-12);
        // ω_o under the rule recomputes K1.
        s.set(Field::OmegaO, 1, 0.5);
        assert!((s.gains.k1[4][1] - 2.0 * 0.5 * 0.4).abs() < 1e-12);
    }

    #[test]
    fn editing_a_matrix_leaves_the_rule() {
        let mut s = GainSet::from_file(&default_file());
        s.cycle(Field::InjectionForm, true);
        assert!(s.design.is_some());
        s.set(Field::K1(0), 1, 0.3);
        assert_eq!(s.design, None);
        assert_eq!(s.value(Field::ZetaN, 0), CellValue::Missing);
        assert_eq!(s.number(Field::ZetaN, 0), Some(0.8));
    }

    #[test]
    fn zero_entries_step_by_their_matrix_scale_and_steps_round() {
        let mut s = GainSet::from_file(&default_file());
        s.step(Field::K3(0), 1, 0.1, true);
        assert_eq!(s.gains.k3[0][1], 0.01);
        s.step(Field::Lambda, 0, 0.01, false);
        assert_eq!(s.gains.lambda[0], 0.396);
        s.step(Field::Tip, 0, 0.1, false);
        assert_eq!(s.gains.tip_correction, dp_config::gains::TipCorrection::None.into());
    }

    #[test]
    fn passivity_ordering_and_ranges_are_errors() {
        let mut s = GainSet::from_file(&default_file());
        s.set(Field::K2(0), 0, 0.7);
        let c = s.check();
        assert_eq!(c.errors.len(), 1, "{c:?}");
        assert!(c.errors[0].starts_with("surge: passivity needs"), "{c:?}");
        assert!(c.errors[0].contains("ω_o = 0.8 is not below ω_c = 0.7"), "{c:?}");
        let mut s = GainSet::from_file(&default_file());
        s.set(Field::OmegaO, 2, 9.0);
        let c = s.check();
        assert!(
            c.errors.iter().any(|e| e.starts_with("wave_filter.omega_o_rad_s[2]")),
            "{c:?}"
        );
        let mut s = GainSet::from_file(&default_file());
        s.set(Field::Tb, 1, 50.0);
        let c = s.check();
        assert!(c.is_ok());
        assert_eq!(c.warnings.len(), 1, "{c:?}");
    }

    #[test]
    fn the_file_form_follows_the_design_switch() {
        let mut s = GainSet::from_file(&default_file());
        let f = s.to_file("x").unwrap();
        assert_eq!(f.injection.form, InjectionForm::Matrices);
        assert_eq!(f.resolve(), s.gains);
        s.cycle(Field::InjectionForm, true);
        let f = s.to_file("x").unwrap();
        assert_eq!(f.injection.form, InjectionForm::Design);
        assert_eq!(f.resolve(), s.gains);
        assert_eq!(GainSet::from_file(&f), s);
    }
}
