//! The vessel file (`config/vessels/*.toml`): which hydrodynamic data set to read, the wind
//! areas, the crane and winch, and the propulsion layout with its allocation matrix.

use crate::load::{Issues, Validate};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Vessel {
    pub name: String,
    /// File names inside the data directory.
    pub data: DataFiles,
    /// Radiation model: the Cummins form with fluid memory, or fixed added mass (Assumption 1).
    pub hydrodynamics: Hydrodynamics,
    pub wind: WindAreas,
    pub crane: Crane,
    pub propulsion: Propulsion,
    /// The observer's own 3-DOF model, instead of the one derived from the data set.
    #[serde(default)]
    pub observer_model: Option<ObserverModel>,
    /// The ballast levelling system (none without this section).
    #[serde(default)]
    pub ballast: Option<Ballast>,
    /// Hull particulars the data set does not carry (none: no deck-edge check).
    #[serde(default)]
    pub hull: Option<Hull>,
}

/// Hull particulars beyond the data set's. With them a run stops when the deck edge immerses
/// (heel or trim past it): there the linear hydrostatics of eq. 1 no longer describe the vessel.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Hull {
    /// Moulded depth D, keel to the deck edge (m).
    pub depth_m: f64,
}

/// Ballast levelling: water pumped between a fore and an aft tank (trim) and between a port and
/// a starboard tank (heel), commanded by feed-forward from the hook load plus feedback on the
/// measured trim and heel.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Ballast {
    /// Longitudinal distance between the centres of the fore and the aft trim tank (m).
    pub trim_lever_m: f64,
    /// Transverse distance between the centres of the port and the starboard heel tank (m).
    pub heel_lever_m: f64,
    /// Largest mass that can be moved forward or aft of the starting distribution (t): the
    /// tank limits of the trim pair.
    pub trim_limit_t: f64,
    /// The same for the heel pair (t).
    pub heel_limit_t: f64,
    /// Pump capacity between the trim tanks (t/h).
    pub trim_pump_t_per_h: f64,
    /// Pump capacity between the heel tanks (t/h).
    pub heel_pump_t_per_h: f64,
    /// Time constant of the pump and valve response to the commanded transfer (s).
    pub pump_time_constant_s: f64,
    /// Time constant of the inclinometer's low-pass that the feedback acts on (s).
    pub inclinometer_time_constant_s: f64,
    /// Time constant with which the feedback removes a measured trim or heel (s).
    pub feedback_time_constant_s: f64,
}

/// A surge-sway-yaw inertia and damping for the observer (eq. 35), e.g. from sea trials.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverModel {
    /// M = M_RB + M_A, 3×3 (kg, kg m, kg m²); symmetric positive definite.
    pub mass: [[f64; 3]; 3],
    /// D, 3×3 (N s/m, N s, N m s); its symmetric part positive semi-definite.
    pub damping: [[f64; 3]; 3],
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DataFiles {
    pub hydro: String,
    pub force_rao: String,
    pub wave_drift: String,
    pub wind_coefficients: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Hydrodynamics {
    /// Beyond the paper: the Cummins form. M = M_RB + A(∞), D = B(∞) + B_v acting on ν, fluid
    /// memory μ from the data set's state-space fits, and the current through quadratic hull
    /// drag (ITTC 1957, Hoerner cross-flow) and the Munk term on ν_r.
    FluidMemory,
    /// The paper's eq. 1 (Assumption 1): (M_RB + M_A) ν̇ + C(ν_r) ν_r + D_s ν_r = τ, with
    /// M_A = A(ω_i) and D_s = B(ω_i) + B_v at one fixed frequency per DOF (docs/model.md §2),
    /// no fluid memory and no quadratic drag: the current enters through D_s ν_r and C(ν_r) ν_r.
    #[serde(alias = "fixed_added_mass")]
    PaperEq1,
}

impl Hydrodynamics {
    /// The name used in the vessel file and in report headers.
    pub fn name(self) -> &'static str {
        match self {
            Hydrodynamics::FluidMemory => "fluid_memory",
            Hydrodynamics::PaperEq1 => "paper_eq1",
        }
    }

    /// One line for report headers: which plant model a run used.
    pub fn describe(self) -> &'static str {
        match self {
            Hydrodynamics::FluidMemory => {
                "fluid_memory (beyond the paper: Cummins form, A(inf), fluid memory, quadratic current drag)"
            }
            Hydrodynamics::PaperEq1 => {
                "paper_eq1 (the paper's eq. 1: constant added mass, linear damping D_s on nu_r, no fluid memory)"
            }
        }
    }
}

/// Above-water areas for the Blendermann (1994) wind coefficients (eq. 5).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WindAreas {
    /// Ship type in `wind_coefficients.json` (`blendermann94`), e.g. "Container ship, loaded".
    pub blendermann_type: String,
    /// Frontal projected area A_Fw (m²).
    pub frontal_area_m2: f64,
    /// Lateral projected area A_Lw (m²).
    pub lateral_area_m2: f64,
    /// Height of the lateral area's centroid above the waterline s_H (m).
    pub centroid_height_m: f64,
    /// Longitudinal position of the lateral area's centroid from midships s_L (m, forward +).
    pub centroid_x_m: f64,
    /// Length over all L_oa (m).
    pub length_overall_m: f64,
}

/// Crane geometry (eqs. 50–52), wires (eq. 7) and hydraulic winch (eqs. 8–10).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Crane {
    /// Crane base in body axes (m).
    pub base_m: [f64; 3],
    /// Slew angle α (rad); 0 points the boom aft.
    pub slew_rad: f64,
    /// Boom elevation β above the horizontal (rad).
    pub elevation_rad: f64,
    /// Boom length (m).
    pub boom_m: f64,
    /// Wire length l_ini at the start, tip to platform (m).
    pub wire_length_m: f64,
    /// Wire stiffness k_wires (N/m).
    pub wire_stiffness_n_per_m: f64,
    /// Wire damping D (N s/m).
    pub wire_damping_n_s_per_m: f64,
    /// Crane rating: the largest hoist load a scenario may ask for (t).
    pub rated_load_t: f64,
    pub winch: Winch,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Winch {
    /// Drum radius r (m), eq. 9.
    pub drum_radius_m: f64,
    /// Drum, gear and motor inertia referred to the drum (kg m²).
    pub drum_inertia_kg_m2: f64,
    /// Viscous friction of the drum (N m s/rad).
    pub drum_friction_n_m_s: f64,
    /// Hydraulic efficiency η_hyd (-), eq. 8.
    pub efficiency: f64,
    /// Constant pressure difference Δp (Pa), eq. 8.
    pub pressure_pa: f64,
    /// Unit of the displacement command Q (m³ per revolution per unit of Q), so that the
    /// paper's K_hp, K_hi apply as printed.
    pub displacement_unit_m3: f64,
    /// Proportional gain K_hp of the torque PI (eq. 10), in Q units per N m.
    pub kp: f64,
    /// Integral gain K_hi of the torque PI (eq. 10), in Q units per N m s.
    pub ki: f64,
    /// Line speed at which the winch hauls in a slack wire before it controls tension (m/s):
    /// slack take-up, as winches do before a lift (an assumption: the paper gives none).
    #[serde(default = "default_take_up")]
    pub take_up_speed_m_s: f64,
}

fn default_take_up() -> f64 {
    0.02
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ThrusterKind {
    /// Main propeller: thrust along body x.
    Propeller,
    /// Tunnel thruster: thrust along body y.
    Tunnel,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Thruster {
    pub name: String,
    pub kind: ThrusterKind,
    /// Position in body axes (m).
    pub position_m: [f64; 3],
}

/// Linear open-water fit K_T = k_ta J + k_tb, K_Q = k_qa J + k_qb (eqs. 13, 15).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Propeller {
    pub diameter_m: f64,
    pub k_ta: f64,
    pub k_tb: f64,
    pub k_qa: f64,
    pub k_qb: f64,
    /// Relative rotative efficiency η_R (-).
    pub relative_rotative_efficiency: f64,
    /// Wake fraction w: V_A = (1 − w) × inflow speed (-).
    pub wake_fraction: f64,
}

/// Mean-value diesel engine (eq. 11), gearbox and shaft (eqs. 16–17), speed governor.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Engine {
    pub rated_power_kw: f64,
    pub rated_speed_rpm: f64,
    pub cylinders: u32,
    /// 4 for a four-stroke engine (k_e = 2 revolutions per cycle), 2 for a two-stroke.
    pub strokes: u32,
    /// Engine efficiency η_e (-).
    pub efficiency: f64,
    /// Lower heating value of the fuel (J/kg).
    pub lower_heating_value_j_per_kg: f64,
    /// Gearbox ratio i_gb = n_engine / n_propeller (-).
    pub gear_ratio: f64,
    /// Transmission efficiency η_trm (-).
    pub transmission_efficiency: f64,
    /// Total inertia I_tot referred to the propeller shaft (kg m²).
    pub inertia_kg_m2: f64,
    /// Governor proportional gain (fuel index per unit speed error, both per unit of rated).
    pub governor_kp: f64,
    /// Governor integral gain (fuel index per unit speed error second, 1/s).
    pub governor_ki: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Propulsion {
    /// Sea water density ρ (kg/m³).
    pub water_density_kg_m3: f64,
    /// Pure time delay between a thrust demand and the propulsion's reaction (s).
    pub delay_s: f64,
    pub propeller: Propeller,
    pub engine: Engine,
    pub thrusters: Vec<Thruster>,
    /// Allocation matrix B_TA (eq. 53): one row per thruster, columns (X, Y, N).
    pub allocation: Vec<[f64; 3]>,
}

impl Vessel {
    /// The crane tip in body axes (m): base + boom rotated by slew α (0 = aft) and elevation β.
    pub fn crane_tip_m(&self) -> [f64; 3] {
        let c = &self.crane;
        let horiz = c.boom_m * c.elevation_rad.cos();
        [
            c.base_m[0] - horiz * c.slew_rad.cos(),
            c.base_m[1] - horiz * c.slew_rad.sin(),
            c.base_m[2] - c.boom_m * c.elevation_rad.sin(),
        ]
    }
}

impl Validate for Vessel {
    fn validate(&self, is: &mut Issues) {
        let w = &self.wind;
        is.positive("wind.frontal_area_m2", w.frontal_area_m2, "> 0 m²");
        is.positive("wind.lateral_area_m2", w.lateral_area_m2, "> 0 m²");
        is.finite("wind.centroid_height_m", w.centroid_height_m);
        is.finite("wind.centroid_x_m", w.centroid_x_m);
        is.positive("wind.length_overall_m", w.length_overall_m, "> 0 m");
        let c = &self.crane;
        is.all_finite("crane.base_m", &c.base_m);
        is.finite("crane.slew_rad", c.slew_rad);
        is.range("crane.elevation_rad", c.elevation_rad, 0.0, 1.5, "0 to 1.5 rad");
        is.positive("crane.boom_m", c.boom_m, "> 0 m");
        is.positive("crane.wire_length_m", c.wire_length_m, "> 0 m");
        is.positive("crane.wire_stiffness_n_per_m", c.wire_stiffness_n_per_m, "> 0 N/m");
        is.non_negative("crane.wire_damping_n_s_per_m", c.wire_damping_n_s_per_m, ">= 0 N s/m");
        is.positive("crane.rated_load_t", c.rated_load_t, "> 0 t");
        let h = &c.winch;
        is.positive("crane.winch.drum_radius_m", h.drum_radius_m, "> 0 m");
        is.positive("crane.winch.drum_inertia_kg_m2", h.drum_inertia_kg_m2, "> 0 kg m²");
        is.non_negative("crane.winch.drum_friction_n_m_s", h.drum_friction_n_m_s, ">= 0 N m s");
        is.range("crane.winch.efficiency", h.efficiency, 0.01, 1.0, "0.01 to 1");
        is.positive("crane.winch.pressure_pa", h.pressure_pa, "> 0 Pa");
        is.positive("crane.winch.displacement_unit_m3", h.displacement_unit_m3, "> 0 m³");
        is.positive("crane.winch.kp", h.kp, "> 0");
        is.non_negative("crane.winch.ki", h.ki, ">= 0");
        is.positive("crane.winch.take_up_speed_m_s", h.take_up_speed_m_s, "> 0 m/s");
        let p = &self.propulsion;
        is.range(
            "propulsion.water_density_kg_m3",
            p.water_density_kg_m3,
            900.0,
            1100.0,
            "900 to 1100 kg/m³",
        );
        is.range("propulsion.delay_s", p.delay_s, 0.0, 30.0, "0 to 30 s");
        let pr = &p.propeller;
        is.positive("propulsion.propeller.diameter_m", pr.diameter_m, "> 0 m");
        is.positive("propulsion.propeller.k_tb", pr.k_tb, "> 0 (K_T at J = 0)");
        is.positive("propulsion.propeller.k_qb", pr.k_qb, "> 0 (K_Q at J = 0)");
        is.finite("propulsion.propeller.k_ta", pr.k_ta);
        is.finite("propulsion.propeller.k_qa", pr.k_qa);
        is.range(
            "propulsion.propeller.relative_rotative_efficiency",
            pr.relative_rotative_efficiency,
            0.5,
            1.5,
            "0.5 to 1.5",
        );
        is.range(
            "propulsion.propeller.wake_fraction",
            pr.wake_fraction,
            0.0,
            0.9,
            "0 to 0.9",
        );
        let e = &p.engine;
        is.positive("propulsion.engine.rated_power_kw", e.rated_power_kw, "> 0 kW");
        is.positive("propulsion.engine.rated_speed_rpm", e.rated_speed_rpm, "> 0 rpm");
        if e.cylinders == 0 {
            is.push("propulsion.engine.cylinders", "must be >= 1");
        }
        if e.strokes != 2 && e.strokes != 4 {
            is.push(
                "propulsion.engine.strokes",
                format!("{} is not valid; valid: 2 or 4", e.strokes),
            );
        }
        is.range("propulsion.engine.efficiency", e.efficiency, 0.05, 0.7, "0.05 to 0.7");
        is.positive(
            "propulsion.engine.lower_heating_value_j_per_kg",
            e.lower_heating_value_j_per_kg,
            "> 0 J/kg",
        );
        is.positive("propulsion.engine.gear_ratio", e.gear_ratio, "> 0");
        is.range(
            "propulsion.engine.transmission_efficiency",
            e.transmission_efficiency,
            0.5,
            1.0,
            "0.5 to 1",
        );
        is.positive("propulsion.engine.inertia_kg_m2", e.inertia_kg_m2, "> 0 kg m²");
        is.non_negative("propulsion.engine.governor_kp", e.governor_kp, ">= 0");
        is.non_negative("propulsion.engine.governor_ki", e.governor_ki, ">= 0");
        if p.thrusters.is_empty() {
            is.push("propulsion.thrusters", "at least one thruster is needed");
        }
        for (i, t) in p.thrusters.iter().enumerate() {
            is.all_finite(&format!("propulsion.thrusters[{i}].position_m"), &t.position_m);
        }
        if p.allocation.len() != p.thrusters.len() {
            is.push(
                "propulsion.allocation",
                format!(
                    "has {} rows but there are {} thrusters; valid: one row [X, Y, N] per thruster, in the same order",
                    p.allocation.len(),
                    p.thrusters.len()
                ),
            );
        }
        is.matrix_finite("propulsion.allocation", &p.allocation);
        if let Some(h) = &self.hull {
            is.positive("hull.depth_m", h.depth_m, "> 0 m (more than the data set's draught)");
        }
        if let Some(b) = &self.ballast {
            is.positive("ballast.trim_lever_m", b.trim_lever_m, "> 0 m");
            is.positive("ballast.heel_lever_m", b.heel_lever_m, "> 0 m");
            is.non_negative("ballast.trim_limit_t", b.trim_limit_t, ">= 0 t");
            is.non_negative("ballast.heel_limit_t", b.heel_limit_t, ">= 0 t");
            is.non_negative("ballast.trim_pump_t_per_h", b.trim_pump_t_per_h, ">= 0 t/h");
            is.non_negative("ballast.heel_pump_t_per_h", b.heel_pump_t_per_h, ">= 0 t/h");
            is.range(
                "ballast.pump_time_constant_s",
                b.pump_time_constant_s,
                0.1,
                3600.0,
                "0.1 to 3600 s",
            );
            is.range(
                "ballast.inclinometer_time_constant_s",
                b.inclinometer_time_constant_s,
                0.1,
                3600.0,
                "0.1 to 3600 s",
            );
            is.range(
                "ballast.feedback_time_constant_s",
                b.feedback_time_constant_s,
                1.0,
                1.0e5,
                "1 to 1e5 s",
            );
        }
        if let Some(m) = &self.observer_model {
            check_model_matrix(is, "observer_model.mass", &m.mass, true);
            check_model_matrix(is, "observer_model.damping", &m.damping, false);
        }
    }
}

/// A 3×3 model matrix: finite; the mass symmetric positive definite, the damping's symmetric
/// part positive semi-definite. `key` names the matrix in the messages.
pub fn check_model_matrix(is: &mut Issues, key: &str, m: &[[f64; 3]; 3], mass: bool) {
    let before = is.list.len();
    is.matrix_finite(key, m);
    if is.list.len() > before {
        return;
    }
    let a = nalgebra::Matrix3::from_fn(|i, j| m[i][j]);
    let sym = (a + a.transpose()) * 0.5;
    if mass {
        let asym = (a - a.transpose()).abs().max();
        if asym > 1e-9 * a.abs().max() {
            is.push(
                key,
                format!(
                    "is not symmetric (largest |M - Mᵀ| entry {asym:.3e}); valid: a symmetric positive definite matrix"
                ),
            );
            return;
        }
        if sym.cholesky().is_none() {
            let eig = sym.symmetric_eigenvalues();
            is.push(key, format!("is not positive definite (eigenvalues {:.3e}, {:.3e}, {:.3e}); valid: a symmetric positive definite matrix", eig[0], eig[1], eig[2]));
        }
    } else {
        let eig = sym.symmetric_eigenvalues();
        let min = eig.iter().copied().fold(f64::INFINITY, f64::min);
        if min < -1e-9 * sym.abs().max() {
            is.push(
                key,
                format!("has a negative eigenvalue {min:.3e} (it would feed energy in); valid: positive semi-definite"),
            );
        }
    }
}
