//! The FMU's variables: one table gives the value references, names, types, causalities and
//! units. The shared library (`ffi`), the start-value file and `modelDescription.xml` are all
//! built from it, so the three cannot disagree.
//!
//! Value references are the variables' positions in the table (0-based); the table is laid out
//! in blocks whose first reference is a constant below (`V_*`). Matrices are row-major:
//! `gains.K1[i,j]` (1-based i, j) is `V_K1 + 3 (i − 1) + (j − 1)`.

use crate::FmuError;
use dp_config::data::{Blendermann, WindCoefficients};
use dp_config::gains::{K5Form, ObserverGains, Scaling, Switch, SwitchValue};
use dp_config::vessel::WindAreas;
use dp_model::observer::CraneGeometry;
use dp_model::wind::WindLoadModel;
use dp_model::{Mat3, Vec3};
use std::sync::OnceLock;

/// Dimension of a quantity as exponents of kg, m, s and rad. The radian is carried as a unit of
/// its own (FMI's `BaseUnit rad`), so the yaw inertia is kg m²/rad and the heading gains say
/// what they multiply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Dim {
    pub kg: i8,
    pub m: i8,
    pub s: i8,
    pub rad: i8,
}

impl Dim {
    pub const ONE: Dim = Dim::new(0, 0, 0, 0);
    pub const M: Dim = Dim::new(0, 1, 0, 0);
    pub const RAD: Dim = Dim::new(0, 0, 0, 1);
    pub const S: Dim = Dim::new(0, 0, 1, 0);
    pub const N: Dim = Dim::new(1, 1, -2, 0);
    pub const NM: Dim = Dim::new(1, 2, -2, 0);

    pub const fn new(kg: i8, m: i8, s: i8, rad: i8) -> Self {
        Self { kg, m, s, rad }
    }
    pub const fn mul(self, o: Dim) -> Dim {
        Dim::new(self.kg + o.kg, self.m + o.m, self.s + o.s, self.rad + o.rad)
    }
    pub const fn div(self, o: Dim) -> Dim {
        Dim::new(self.kg - o.kg, self.m - o.m, self.s - o.s, self.rad - o.rad)
    }

    /// The unit's name in Modelica/FMI unit syntax (`kg.m2/s`, `1/(s.rad)`); N, N.m and N/m by
    /// their usual names.
    pub fn name(&self) -> String {
        for (d, n) in [
            (Dim::N, "N"),
            (Dim::NM, "N.m"),
            (Dim::N.div(Dim::M), "N/m"),
            (Dim::ONE, "1"),
        ] {
            if *self == d {
                return n.to_string();
            }
        }
        let parts = [("kg", self.kg), ("m", self.m), ("s", self.s), ("rad", self.rad)];
        let factor = |n: &str, e: i8| if e == 1 { n.to_string() } else { format!("{n}{e}") };
        let num: Vec<String> = parts.iter().filter(|p| p.1 > 0).map(|p| factor(p.0, p.1)).collect();
        let den: Vec<String> = parts.iter().filter(|p| p.1 < 0).map(|p| factor(p.0, -p.1)).collect();
        let num = if num.is_empty() { "1".to_string() } else { num.join(".") };
        match den.len() {
            0 => num,
            1 => format!("{num}/{}", den[0]),
            _ => format!("{num}/({})", den.join(".")),
        }
    }
}

/// Position unit per DOF (surge, sway, yaw): m, m, rad.
pub const POS: [Dim; 3] = [Dim::M, Dim::M, Dim::RAD];
/// Generalised force unit per DOF: N, N, N m.
pub const FORCE: [Dim; 3] = [Dim::N, Dim::N, Dim::NM];

/// An FMI enumeration type: its name and items (name, value, description).
#[derive(Debug)]
pub struct EnumType {
    pub name: &'static str,
    pub items: &'static [(&'static str, i32, &'static str)],
}

pub static SCALING: EnumType = EnumType {
    name: "Scaling",
    items: &[
        ("literal", 1, "K3, K4 as given, in SI units"),
        ("mass_scaled", 2, "applied as diag(M) K3, diag(M) K4"),
    ],
};
pub static K5_FORM: EnumType = EnumType {
    name: "K5Form",
    items: &[
        ("additive", 1, "k_hat = k'(F_meas) + diag(K5 y_tilde) (eq. 42)"),
        ("relative", 2, "k_hat = k'(F_meas) (I + diag(K5 y_tilde))"),
    ],
};
pub static TIP_CORRECTION: EnumType = EnumType {
    name: "TipCorrection",
    items: &[
        (
            "rotation",
            1,
            "tip shift by rotating r_ct with roll and pitch (eq. 41 reading)",
        ),
        ("printed", 2, "eq. 41 with the sqrt(x_ct^2 + z_ct^2) reading"),
        ("none", 3, "no roll/pitch correction"),
    ],
};

impl EnumType {
    pub fn item(&self, value: i32) -> Option<&'static str> {
        self.items.iter().find(|i| i.1 == value).map(|i| i.0)
    }
    pub fn value(&self, name: &str) -> Option<i32> {
        self.items.iter().find(|i| i.0 == name).map(|i| i.1)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Type {
    Real,
    Enumeration(&'static EnumType),
    Boolean,
}

impl PartialEq for EnumType {
    fn eq(&self, o: &Self) -> bool {
        self.name == o.name
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set by the master at every communication point.
    Input,
    /// Computed by the FMU at every communication point.
    Output,
    /// Fixed parameter: settable until `fmi2ExitInitializationMode`.
    Parameter,
    /// Fixed when the FMU is packed (it decides the units of other parameters).
    Constant,
}

#[derive(Debug, Clone)]
pub struct Var {
    pub vr: u32,
    pub name: String,
    pub ty: Type,
    pub causality: Causality,
    pub unit: Dim,
    pub description: String,
}

// The table's blocks (first value reference of each).
pub const V_MEAS: usize = 0; // north, east, heading, roll, pitch, tension
pub const V_TAU: usize = 6;
pub const V_ETA: usize = 9;
pub const V_NU: usize = 12;
pub const V_BIAS: usize = 15;
pub const V_CRANE: usize = 18;
pub const V_K0: usize = 21;
pub const V_STEP: usize = 22;
pub const V_OMEGA: usize = 23;
pub const V_LAMBDA: usize = 26;
pub const V_K1: usize = 29;
pub const V_K2: usize = 47;
pub const V_TB: usize = 56;
pub const V_K3: usize = 59;
pub const V_K4: usize = 68;
pub const V_K5: usize = 77;
pub const V_Q: usize = 86;
pub const V_TIP_CORR: usize = 95;
pub const V_ATT: usize = 96;
pub const V_M: usize = 97;
pub const V_D: usize = 106;
pub const V_CRANE_ON: usize = 115;
pub const V_TIP: usize = 116;
pub const V_L0: usize = 119;
pub const V_ETA_REF: usize = 120;
pub const V_BIAS0: usize = 123;
pub const V_SCALING: usize = 126;
pub const V_K5_FORM: usize = 127;
pub const V_WIND: usize = 128; // wind speed, wind from (inputs)
pub const V_WIND_ON: usize = 130;
pub const V_WIND_MODEL: usize = 131; // WIND_MODEL's eleven figures
/// Number of variables.
pub const N_VARS: usize = 142;

/// The wind term's parameters (eq. 24, τ_wind by eq. 5): Blendermann's coefficients of the
/// ship type, the air density and the above-water areas, in this order from `V_WIND_MODEL`.
const WIND_MODEL: [(&str, Dim, &str); 11] = [
    ("wind.cd_t", Dim::ONE, "Blendermann transverse drag coefficient CDt"),
    (
        "wind.cd_l_af_bow",
        Dim::ONE,
        "Blendermann longitudinal coefficient CDl_AF, wind from ahead",
    ),
    (
        "wind.cd_l_af_stern",
        Dim::ONE,
        "Blendermann longitudinal coefficient CDl_AF, wind from astern",
    ),
    ("wind.delta", Dim::ONE, "Blendermann cross-force parameter delta"),
    ("wind.kappa", Dim::ONE, "Blendermann rolling-moment factor kappa"),
    ("wind.rho_air", Dim::new(1, -3, 0, 0), "Air density"),
    (
        "wind.frontal_area",
        Dim::new(0, 2, 0, 0),
        "Frontal projected area above the waterline A_Fw",
    ),
    (
        "wind.lateral_area",
        Dim::new(0, 2, 0, 0),
        "Lateral projected area above the waterline A_Lw",
    ),
    (
        "wind.centroid_height",
        Dim::M,
        "Height of the lateral area's centroid s_H",
    ),
    (
        "wind.centroid_x",
        Dim::M,
        "Longitudinal position of the lateral area's centroid s_L (forward +)",
    ),
    ("wind.length_overall", Dim::M, "Length over all L_oa"),
];

const DOF: [&str; 3] = ["surge", "sway", "yaw"];

struct Builder(Vec<Var>);

impl Builder {
    fn push(&mut self, name: String, ty: Type, causality: Causality, unit: Dim, description: String) {
        let vr = self.0.len() as u32;
        self.0.push(Var {
            vr,
            name,
            ty,
            causality,
            unit,
            description,
        });
    }
    fn real(&mut self, name: impl Into<String>, c: Causality, unit: Dim, d: impl Into<String>) {
        self.push(name.into(), Type::Real, c, unit, d.into());
    }
    fn at(&self, block: usize) {
        assert_eq!(self.0.len(), block, "variable table layout");
    }
    /// A 3-vector `name[1..3]`, one unit per entry.
    fn vec3(&mut self, block: usize, name: &str, c: Causality, units: [Dim; 3], d: &str) {
        self.at(block);
        for i in 0..3 {
            self.real(format!("{name}[{}]", i + 1), c, units[i], format!("{d}, {}", DOF[i]));
        }
    }
    /// A matrix `name[i,j]` (row-major), the unit of entry (i, j) from `unit`.
    fn matrix(&mut self, block: usize, name: &str, rows: usize, unit: impl Fn(usize, usize) -> Dim, d: &str) {
        self.at(block);
        for i in 0..rows {
            for j in 0..3 {
                self.real(
                    format!("{name}[{},{}]", i + 1, j + 1),
                    Causality::Parameter,
                    unit(i, j),
                    format!("{d}, row {}, column {}", i + 1, j + 1),
                );
            }
        }
    }
}

/// Units of K3 or K4 entry (i, j): `force / (pos · extra)` literal, divided by the unit of
/// M_ii when mass-scaled (the file's value is then multiplied by M_ii).
fn scaled_unit(scaling: Scaling, i: usize, j: usize, extra: Dim) -> Dim {
    let literal = FORCE[i].div(POS[j].mul(extra));
    match scaling {
        Scaling::Literal => literal,
        Scaling::MassScaled => literal.div(mass_unit(i, i)),
    }
}

/// M_ij = τ_i / ν̇_j: kg, kg m/rad, kg m²/rad.
pub fn mass_unit(i: usize, j: usize) -> Dim {
    FORCE[i].div(POS[j].div(Dim::S.mul(Dim::S)))
}

/// D_ij = τ_i / ν_j.
pub fn damping_unit(i: usize, j: usize) -> Dim {
    FORCE[i].div(POS[j].div(Dim::S))
}

/// The variable table for gains of the given K3/K4 scaling and K5 form (the two constants:
/// they decide the units of K3, K4 and K5).
pub fn build(scaling: Scaling, k5_form: K5Form) -> Vec<Var> {
    use Causality::*;
    let vel: [Dim; 3] = POS.map(|p| p.div(Dim::S));
    let mut b = Builder(Vec::with_capacity(N_VARS));
    b.at(V_MEAS);
    for (n, u, d) in [
        ("meas.north", Dim::M, "Measured position north (position fix)"),
        ("meas.east", Dim::M, "Measured position east (position fix)"),
        ("meas.heading", Dim::RAD, "Measured heading psi"),
        ("meas.roll", Dim::RAD, "Measured roll phi (tip correction)"),
        ("meas.pitch", Dim::RAD, "Measured pitch theta (tip correction)"),
        ("meas.tension", Dim::N, "Measured crane wire tension F_meas (eq. 33)"),
    ] {
        b.real(n, Input, u, d);
    }
    b.vec3(
        V_TAU,
        "tau_ctl",
        Input,
        FORCE,
        "DP command tau_ctl acting over the step (body axes)",
    );
    b.vec3(
        V_ETA,
        "eta_hat",
        Output,
        POS,
        "Low-frequency pose estimate (north, east, heading)",
    );
    b.vec3(V_NU, "nu_hat", Output, vel, "Low-frequency body velocity estimate");
    b.vec3(V_BIAS, "b_hat", Output, FORCE, "Bias estimate (earth frame)");
    b.vec3(
        V_CRANE,
        "crane_load",
        Output,
        FORCE,
        "Crane load on the vessel -tau_hat_crane (level frame, about the body origin)",
    );
    b.at(V_K0);
    b.real(
        "k0",
        Output,
        Dim::N.div(Dim::M),
        "Mooring stiffness k0 = F_meas / l0 (eq. 33)",
    );
    b.at(V_STEP);
    b.real(
        "observer_step",
        Parameter,
        Dim::S,
        "Observer step dt (forward Euler); the only communication step size accepted",
    );
    b.vec3(
        V_OMEGA,
        "gains.omega_o",
        Parameter,
        [Dim::RAD.div(Dim::S); 3],
        "Wave-filter frequency omega_o (eq. 58)",
    );
    b.vec3(
        V_LAMBDA,
        "gains.lambda",
        Parameter,
        [Dim::ONE; 3],
        "Wave-model relative damping lambda (eq. 58)",
    );
    b.matrix(
        V_K1,
        "gains.K1",
        6,
        |i, j| {
            if i < 3 {
                POS[i].div(POS[j])
            } else {
                POS[i - 3].div(POS[j].mul(Dim::S))
            }
        },
        "Wave-filter injection gain K1 (eq. 59)",
    );
    b.matrix(
        V_K2,
        "gains.K2",
        3,
        |i, j| POS[i].div(POS[j].mul(Dim::S)),
        "Position injection gain K2 (eq. 60)",
    );
    b.vec3(
        V_TB,
        "gains.T_b",
        Parameter,
        [Dim::S; 3],
        "Bias time constant T_b (eq. 39)",
    );
    let k3d = match scaling {
        Scaling::Literal => "Bias injection gain K3 (eq. 61), literal",
        Scaling::MassScaled => "Bias injection gain K3 (eq. 61), applied as diag(M) K3",
    };
    b.matrix(V_K3, "gains.K3", 3, |i, j| scaled_unit(scaling, i, j, Dim::S), k3d);
    let k4d = match scaling {
        Scaling::Literal => "Velocity injection gain K4 (eq. 62), literal",
        Scaling::MassScaled => "Velocity injection gain K4 (eq. 62), applied as diag(M) K4",
    };
    b.matrix(V_K4, "gains.K4", 3, |i, j| scaled_unit(scaling, i, j, Dim::ONE), k4d);
    b.matrix(
        V_K5,
        "gains.K5",
        3,
        |i, j| match k5_form {
            // diag(K5 ỹ) adds to k̂_ii = τ_i / pos_i.
            K5Form::Additive => FORCE[i].div(POS[i].mul(POS[j])),
            K5Form::Relative => Dim::ONE.div(POS[j]),
        },
        "Crane-stiffness injection gain K5 (eq. 63)",
    );
    b.matrix(
        V_Q,
        "gains.q",
        3,
        |i, j| POS[i].div(POS[j]),
        "Tip-shift weight q (eq. 64)",
    );
    b.at(V_TIP_CORR);
    b.push(
        "gains.tip_correction".into(),
        Type::Enumeration(&TIP_CORRECTION),
        Parameter,
        Dim::ONE,
        "Reading of eq. 41 (tip shift by roll and pitch)".into(),
    );
    b.at(V_ATT);
    b.real(
        "gains.attitude_lowpass",
        Parameter,
        Dim::S,
        "Time constant of the low-pass on measured roll and pitch before the tip correction (0: none)",
    );
    b.matrix(
        V_M,
        "model.M",
        3,
        mass_unit,
        "Observer inertia M = M_RB + M_A, surge-sway-yaw (eq. 35)",
    );
    b.matrix(
        V_D,
        "model.D",
        3,
        damping_unit,
        "Observer linear damping D, surge-sway-yaw (eq. 35)",
    );
    b.at(V_CRANE_ON);
    b.push(
        "crane.enabled".into(),
        Type::Boolean,
        Parameter,
        Dim::ONE,
        "With the crane term (false: the plain passive observer)".into(),
    );
    b.vec3(
        V_TIP,
        "crane.tip",
        Parameter,
        [Dim::M; 3],
        "Crane tip r_ct in body axes",
    );
    b.at(V_L0);
    b.real(
        "crane.l0",
        Parameter,
        Dim::M,
        "Wire length l0 at the start of the work (eq. 33)",
    );
    b.vec3(
        V_ETA_REF,
        "eta_ref",
        Parameter,
        POS,
        "Set-point eta_ref where the wires hang vertically (eq. 40)",
    );
    b.vec3(
        V_BIAS0,
        "b_hat_start",
        Parameter,
        FORCE,
        "Initial bias estimate (earth frame)",
    );
    b.at(V_SCALING);
    b.push(
        "gains.scaling".into(),
        Type::Enumeration(&SCALING),
        Constant,
        Dim::ONE,
        "K3/K4 scaling (fixed when packed: it decides the units of K3 and K4)".into(),
    );
    b.at(V_K5_FORM);
    b.push(
        "gains.k5_form".into(),
        Type::Enumeration(&K5_FORM),
        Constant,
        Dim::ONE,
        "Form of eq. 42 (fixed when packed: it decides the units of K5)".into(),
    );
    b.at(V_WIND);
    b.real(
        "meas.wind_speed",
        Input,
        Dim::M.div(Dim::S),
        "Measured wind speed (wind sensor)",
    );
    b.real(
        "meas.wind_from",
        Input,
        Dim::RAD,
        "Measured direction the wind comes from (compass, earth frame)",
    );
    b.at(V_WIND_ON);
    b.push(
        "wind.enabled".into(),
        Type::Boolean,
        Parameter,
        Dim::ONE,
        "With the wind load as a known input (eq. 24; false: the bias takes it)".into(),
    );
    b.at(V_WIND_MODEL);
    for (n, u, d) in WIND_MODEL {
        b.real(n, Parameter, u, d);
    }
    b.at(N_VARS);
    b.0
}

/// The variable table for the scaling and K5 form held in `values` (the constants).
pub fn table_for(values: &[f64]) -> &'static [Var] {
    static TABLES: OnceLock<[[Vec<Var>; 2]; 2]> = OnceLock::new();
    let t = TABLES.get_or_init(|| {
        [Scaling::Literal, Scaling::MassScaled].map(|s| [K5Form::Additive, K5Form::Relative].map(|k| build(s, k)))
    });
    let s = usize::from(values[V_SCALING] == 2.0);
    let k = usize::from(values[V_K5_FORM] == 2.0);
    &t[s][k]
}

/// Everything the observer is built from: the gains, its model and crane, the set-point, the
/// initial bias and the step.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    pub gains: ObserverGains,
    /// Inertia M (kg, kg m, kg m²) and damping D (N s/m, N s, N m s), surge-sway-yaw.
    pub m: Mat3,
    pub d: Mat3,
    pub crane: CraneGeometry,
    pub crane_enabled: bool,
    /// η_ref (m, m, rad).
    pub eta_ref: Vec3,
    /// Initial b̂ (N, N, N m, earth frame).
    pub bias0: Vec3,
    /// Observer step (s).
    pub step: f64,
    /// The wind term's model (eq. 24), when on.
    pub wind: Option<WindLoadModel>,
}

/// A switch's FMI enumeration value: its code plus one (FMI enumerations count from 1).
fn enum_code<E: SwitchValue>(v: Switch<E>) -> f64 {
    f64::from(v.code() + 1)
}

/// The switch of an FMI enumeration value (clamped to the enumeration: checked when set).
fn switch_of<E: SwitchValue>(v: f64) -> Switch<E> {
    Switch::new(E::ALL[(v as usize).clamp(1, E::ALL.len()) - 1])
}

impl Setup {
    /// The variables' values (inputs zero, outputs the state before the first step).
    pub fn to_values(&self) -> Vec<f64> {
        let mut v = vec![0.0; N_VARS];
        let g = &self.gains;
        let put3 = |v: &mut Vec<f64>, at: usize, x: [f64; 3]| v[at..at + 3].copy_from_slice(&x);
        let put_m = |v: &mut Vec<f64>, at: usize, m: &[[f64; 3]]| {
            for (i, row) in m.iter().enumerate() {
                v[at + 3 * i..at + 3 * i + 3].copy_from_slice(row);
            }
        };
        v[V_STEP] = self.step;
        put3(&mut v, V_OMEGA, g.omega_o);
        put3(&mut v, V_LAMBDA, g.lambda);
        put_m(&mut v, V_K1, &g.k1);
        put_m(&mut v, V_K2, &g.k2);
        put3(&mut v, V_TB, g.t_b);
        put_m(&mut v, V_K3, &g.k3);
        put_m(&mut v, V_K4, &g.k4);
        put_m(&mut v, V_K5, &g.k5);
        put_m(&mut v, V_Q, &g.q);
        v[V_TIP_CORR] = enum_code(g.tip_correction);
        v[V_ATT] = g.attitude_lowpass_s;
        let rows = |m: &Mat3| [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]);
        put_m(&mut v, V_M, &rows(&self.m));
        put_m(&mut v, V_D, &rows(&self.d));
        v[V_CRANE_ON] = f64::from(u8::from(self.crane_enabled));
        put3(&mut v, V_TIP, self.crane.tip.into());
        v[V_L0] = self.crane.l0;
        put3(&mut v, V_ETA_REF, self.eta_ref.into());
        put3(&mut v, V_BIAS0, self.bias0.into());
        put3(&mut v, V_BIAS, self.bias0.into());
        v[V_SCALING] = enum_code(g.scaling);
        v[V_K5_FORM] = enum_code(g.k5_form);
        if let Some(w) = &self.wind {
            v[V_WIND_ON] = 1.0;
            let (b, a) = (&w.coeff.blendermann, &w.areas);
            v[V_WIND_MODEL..V_WIND_MODEL + WIND_MODEL.len()].copy_from_slice(&[
                b.cd_t,
                b.cd_l_af_bow,
                b.cd_l_af_stern,
                b.delta,
                b.kappa,
                w.coeff.rho_air,
                a.frontal_area_m2,
                a.lateral_area_m2,
                a.centroid_height_m,
                a.centroid_x_m,
                a.length_overall_m,
            ]);
        }
        v
    }

    /// The set-up held in the variables' values (enumerations already checked when set).
    pub fn from_values(v: &[f64]) -> Setup {
        let get3 = |at: usize| [v[at], v[at + 1], v[at + 2]];
        let get_m = |at: usize| [0, 1, 2].map(|i| get3(at + 3 * i));
        let mut k1 = [[0.0; 3]; 6];
        for (i, row) in k1.iter_mut().enumerate() {
            *row = get3(V_K1 + 3 * i);
        }
        let m3 = |at: usize| Mat3::from_fn(|i, j| v[at + 3 * i + j]);
        Setup {
            gains: ObserverGains {
                omega_o: get3(V_OMEGA),
                lambda: get3(V_LAMBDA),
                k1,
                k2: get_m(V_K2),
                t_b: get3(V_TB),
                k3: get_m(V_K3),
                k4: get_m(V_K4),
                scaling: switch_of(v[V_SCALING]),
                k5: get_m(V_K5),
                k5_form: switch_of(v[V_K5_FORM]),
                q: get_m(V_Q),
                tip_correction: switch_of(v[V_TIP_CORR]),
                attitude_lowpass_s: v[V_ATT],
            },
            m: m3(V_M),
            d: m3(V_D),
            crane: CraneGeometry {
                tip: Vec3::from(get3(V_TIP)),
                l0: v[V_L0],
            },
            crane_enabled: v[V_CRANE_ON] != 0.0,
            eta_ref: Vec3::from(get3(V_ETA_REF)),
            bias0: Vec3::from(get3(V_BIAS0)),
            step: v[V_STEP],
            wind: (v[V_WIND_ON] != 0.0).then(|| wind_from_values(&v[V_WIND_MODEL..])),
        }
    }
}

/// The wind model held in the eleven values from `V_WIND_MODEL`.
fn wind_from_values(w: &[f64]) -> WindLoadModel {
    WindLoadModel {
        coeff: WindCoefficients {
            blendermann: Blendermann {
                cd_t: w[0],
                cd_l_af_bow: w[1],
                cd_l_af_stern: w[2],
                delta: w[3],
                kappa: w[4],
            },
            rho_air: w[5],
        },
        areas: WindAreas {
            blendermann_type: String::new(),
            frontal_area_m2: w[6],
            lateral_area_m2: w[7],
            centroid_height_m: w[8],
            centroid_x_m: w[9],
            length_overall_m: w[10],
        },
    }
}

/// A variable's value as text: reals in Rust's shortest round-trip form, enumerations by item
/// name, booleans as `true`/`false`.
pub fn value_text(var: &Var, v: f64) -> String {
    match var.ty {
        Type::Real => format!("{v}"),
        Type::Enumeration(e) => e.item(v as i32).unwrap_or("?").to_string(),
        Type::Boolean => (v != 0.0).to_string(),
    }
}

/// The start-value file (`resources/start_values.txt`): `name = value` for every parameter and
/// constant, read by the shared library when instantiated.
pub fn start_values_text(values: &[f64], header: &str) -> String {
    let mut s = String::new();
    for line in header.lines() {
        s.push_str("# ");
        s.push_str(line);
        s.push('\n');
    }
    for var in table_for(values) {
        if matches!(var.causality, Causality::Parameter | Causality::Constant) {
            s.push_str(&format!(
                "{} = {}\n",
                var.name,
                value_text(var, values[var.vr as usize])
            ));
        }
    }
    s
}

/// Parses a start-value file into the variables' values; `name` labels the errors
/// (`name:line: …`). Every parameter and constant must appear exactly once.
pub fn parse_start_values(text: &str, name: &str) -> Result<Vec<f64>, FmuError> {
    let mut v = vec![0.0; N_VARS];
    let mut seen = [false; N_VARS];
    // Names and types do not depend on the constants: any table reads the file.
    let table = build(Scaling::Literal, K5Form::Additive);
    for (n, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = format!("{name}:{}", n + 1);
        let (key, val) = line
            .split_once('=')
            .ok_or_else(|| FmuError(format!("{at}: expected `name = value`, got `{line}`")))?;
        let (key, val) = (key.trim(), val.trim());
        let var = table
            .iter()
            .find(|x| x.name == key)
            .ok_or_else(|| FmuError(format!("{at}: `{key}` is not a parameter of this FMU")))?;
        if !matches!(var.causality, Causality::Parameter | Causality::Constant) {
            return Err(FmuError(format!(
                "{at}: `{key}` is not a parameter (it is an input or output)"
            )));
        }
        let i = var.vr as usize;
        if seen[i] {
            return Err(FmuError(format!("{at}: `{key}` is given twice")));
        }
        seen[i] = true;
        v[i] = match var.ty {
            Type::Real => match val.parse::<f64>() {
                Ok(x) if x.is_finite() => x,
                _ => return Err(FmuError(format!("{at}: `{key}` = `{val}` is not a finite number"))),
            },
            Type::Enumeration(e) => match e.value(val) {
                Some(x) => f64::from(x),
                None => {
                    let items: Vec<&str> = e.items.iter().map(|i| i.0).collect();
                    return Err(FmuError(format!(
                        "{at}: `{key}` = `{val}`; valid: {}",
                        items.join(", ")
                    )));
                }
            },
            Type::Boolean => match val {
                "true" => 1.0,
                "false" => 0.0,
                _ => return Err(FmuError(format!("{at}: `{key}` = `{val}`; valid: true, false"))),
            },
        };
    }
    let missing: Vec<&str> = table
        .iter()
        .filter(|x| matches!(x.causality, Causality::Parameter | Causality::Constant) && !seen[x.vr as usize])
        .map(|x| x.name.as_str())
        .collect();
    if !missing.is_empty() {
        return Err(FmuError(format!("{name}: missing {}", missing.join(", "))));
    }
    v.copy_within(V_BIAS0..V_BIAS0 + 3, V_BIAS);
    Ok(v)
}

/// The FMU's model identifier (the shared library is `binaries/<platform>/dp_observer.so`).
pub const MODEL_IDENTIFIER: &str = "dp_observer";

/// The GUID: a 128-bit FNV-1a hash of the interface (value references, names, types,
/// causalities, units), so the shared library can check the model description it is run with
/// (start values may differ between packed FMUs; the interface may not).
pub fn guid() -> String {
    let mut text = String::new();
    for table in [
        build(Scaling::Literal, K5Form::Additive),
        build(Scaling::MassScaled, K5Form::Relative),
    ] {
        for v in &table {
            text.push_str(&format!(
                "{}|{}|{:?}|{:?}|{}\n",
                v.vr,
                v.name,
                v.ty,
                v.causality,
                v.unit.name()
            ));
        }
    }
    let fnv = |basis: u64| {
        text.bytes()
            .fold(basis, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
    };
    let (a, b) = (fnv(0xcbf2_9ce4_8422_2325), fnv(0x6c62_272e_07bb_0142));
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The `modelDescription.xml` (FMI 2.0 co-simulation) with `values` as start values.
/// `description` goes into the model's description attribute (e.g. which gain file).
pub fn model_description(values: &[f64], description: &str) -> String {
    let table = table_for(values);
    let mut units: Vec<Dim> = table.iter().filter(|v| v.ty == Type::Real).map(|v| v.unit).collect();
    units.sort_by_key(|d| d.name());
    units.dedup();
    let mut x = String::new();
    let mut w = |s: String| {
        x.push_str(&s);
        x.push('\n');
    };
    w(r#"<?xml version="1.0" encoding="UTF-8"?>"#.into());
    w(format!(
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_IDENTIFIER}" guid="{}" description="{}" author="crane-dp developers" version="{}" generationTool="crane-dp dp fmu {}" variableNamingConvention="structured" numberOfEventIndicators="0">"#,
        guid(),
        xml_escape(description),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    ));
    w(format!(
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="false" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
    ));
    w("  <UnitDefinitions>".into());
    for u in &units {
        let mut base = String::new();
        for (n, e) in [("kg", u.kg), ("m", u.m), ("s", u.s), ("rad", u.rad)] {
            if e != 0 {
                base.push_str(&format!(r#" {n}="{e}""#));
            }
        }
        w(format!(
            r#"    <Unit name="{}"><BaseUnit{base}/></Unit>"#,
            xml_escape(&u.name())
        ));
    }
    w("  </UnitDefinitions>".into());
    w("  <TypeDefinitions>".into());
    for e in [&SCALING, &K5_FORM, &TIP_CORRECTION] {
        w(format!(r#"    <SimpleType name="{}">"#, e.name));
        w("      <Enumeration>".into());
        for (n, v, d) in e.items {
            w(format!(
                r#"        <Item name="{n}" value="{v}" description="{}"/>"#,
                xml_escape(d)
            ));
        }
        w("      </Enumeration>".into());
        w("    </SimpleType>".into());
    }
    w("  </TypeDefinitions>".into());
    w("  <LogCategories>".into());
    for (n, d) in LOG_CATEGORIES {
        w(format!(r#"    <Category name="{n}" description="{d}"/>"#));
    }
    w("  </LogCategories>".into());
    w(format!(
        r#"  <DefaultExperiment startTime="0" stepSize="{}"/>"#,
        values[V_STEP]
    ));
    w("  <ModelVariables>".into());
    for v in table {
        let (causality, variability, initial) = match v.causality {
            Causality::Input => ("input", "continuous", ""),
            Causality::Output => ("output", "discrete", r#" initial="calculated""#),
            Causality::Parameter => ("parameter", "fixed", r#" initial="exact""#),
            Causality::Constant => ("local", "constant", r#" initial="exact""#),
        };
        w(format!(
            r#"    <!-- {} -->"#,
            v.vr + 1 // the index ModelStructure refers to
        ));
        w(format!(
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}"{initial}>"#,
            xml_escape(&v.name),
            v.vr,
            xml_escape(&v.description),
        ));
        let start = values[v.vr as usize];
        let start_attr = if v.causality == Causality::Output {
            String::new()
        } else {
            format!(r#" start="{}""#, value_text_xml(v, start))
        };
        w(match v.ty {
            Type::Real => format!(r#"      <Real unit="{}"{start_attr}/>"#, xml_escape(&v.unit.name())),
            Type::Enumeration(e) => format!(r#"      <Enumeration declaredType="{}"{start_attr}/>"#, e.name),
            Type::Boolean => format!("      <Boolean{start_attr}/>"),
        });
        w("    </ScalarVariable>".into());
    }
    w("  </ModelVariables>".into());
    w("  <ModelStructure>".into());
    w("    <Outputs>".into());
    // No direct feed-through: the outputs at a communication point are the state the last step
    // left, whatever the inputs are now.
    for v in table.iter().filter(|v| v.causality == Causality::Output) {
        w(format!(r#"      <Unknown index="{}" dependencies=""/>"#, v.vr + 1));
    }
    w("    </Outputs>".into());
    w("    <InitialUnknowns>".into());
    for v in table.iter().filter(|v| v.causality == Causality::Output) {
        w(format!(r#"      <Unknown index="{}"/>"#, v.vr + 1));
    }
    w("    </InitialUnknowns>".into());
    w("  </ModelStructure>".into());
    w("</fmiModelDescription>".into());
    x
}

fn value_text_xml(v: &Var, x: f64) -> String {
    match v.ty {
        Type::Enumeration(_) => format!("{}", x as i32),
        _ => value_text(v, x),
    }
}

/// Log categories (name, description). Errors and warnings are always reported; `logEvents`
/// messages only with debug logging on.
pub const LOG_CATEGORIES: [(&str, &str); 3] = [
    ("logStatusError", "Refused calls and failures (always reported)"),
    ("logStatusWarning", "Warnings (always reported)"),
    (
        "logEvents",
        "Instantiation, initialisation, termination (with debug logging on)",
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_names_follow_the_dimensions() {
        assert_eq!(mass_unit(0, 0).name(), "kg");
        assert_eq!(mass_unit(2, 2).name(), "kg.m2/rad");
        assert_eq!(mass_unit(0, 2).name(), "kg.m/rad");
        assert_eq!(damping_unit(0, 0).name(), "kg/s");
        assert_eq!(damping_unit(2, 2).name(), "kg.m2/(s.rad)");
        // Mass-scaled K3: N/(kg m s) = 1/s³ on the diagonal, in yaw too.
        assert_eq!(scaled_unit(Scaling::MassScaled, 0, 0, Dim::S).name(), "1/s3");
        assert_eq!(scaled_unit(Scaling::MassScaled, 2, 2, Dim::S).name(), "1/s3");
        assert_eq!(scaled_unit(Scaling::Literal, 0, 0, Dim::ONE).name(), "N/m");
        assert_eq!(scaled_unit(Scaling::Literal, 2, 2, Dim::ONE).name(), "kg.m2/(s2.rad)");
    }

    #[test]
    fn value_references_are_positions_and_names_unique() {
        for &s in Scaling::ALL {
            for &k in K5Form::ALL {
                let t = build(s, k);
                assert_eq!(t.len(), N_VARS);
                let mut names: Vec<&str> = t.iter().map(|v| v.name.as_str()).collect();
                names.sort_unstable();
                names.dedup();
                assert_eq!(names.len(), N_VARS);
                assert!(t.iter().enumerate().all(|(i, v)| v.vr as usize == i));
            }
        }
    }

    #[test]
    fn start_values_round_trip_exactly() {
        let setup = crate::test_setup();
        let v = setup.to_values();
        let text = start_values_text(&v, "test");
        let back = parse_start_values(&text, "start_values.txt").unwrap();
        assert_eq!(back, v);
        assert_eq!(Setup::from_values(&back), setup);
    }

    #[test]
    fn start_value_errors_name_the_line_and_key() {
        let v = crate::test_setup().to_values();
        let text = start_values_text(&v, "");
        let bad = text.replace("crane.l0 = 70", "crane.l0 = inf");
        let e = parse_start_values(&bad, "sv.txt").unwrap_err().to_string();
        assert!(
            e.starts_with("sv.txt:") && e.contains("`crane.l0` = `inf` is not a finite number"),
            "{e}"
        );
        let e = parse_start_values(
            &text.replace("gains.scaling = mass_scaled", "gains.scaling = big"),
            "sv.txt",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("valid: literal, mass_scaled"), "{e}");
        let dropped: String = text
            .lines()
            .filter(|l| !l.starts_with("model.D[2,3]"))
            .map(|l| format!("{l}\n"))
            .collect();
        let e = parse_start_values(&dropped, "sv.txt").unwrap_err().to_string();
        assert_eq!(e, "sv.txt: missing model.D[2,3]");
        let e = parse_start_values(&format!("{text}meas.north = 1\n"), "sv.txt")
            .unwrap_err()
            .to_string();
        assert!(e.contains("is not a parameter"), "{e}");
    }
}
