//! Bit-exact conversions between payloads and the model's types (plain f64 copies), so the
//! pipeline's rows equal the in-process runner's rows byte for byte.

use crate::payload::*;
use crate::text::FixedText;
use dp_config::gains::{K5Form, ResolvedGains, Scaling, TipCorrection};
use dp_model::ballast::BallastOutput;
use dp_model::control::{Actuation, Command};
use dp_model::observer::Estimate;
use dp_model::plant::{Loads, MAX_UNITS, PlantOutput};
use dp_model::propulsion::UnitOutput;
use dp_model::sensors::Measurement;
use dp_model::{Vec3, Vec6};

fn a6(v: &Vec6) -> [f64; 6] {
    [v[0], v[1], v[2], v[3], v[4], v[5]]
}

fn a3(v: &Vec3) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

impl Truth {
    pub fn from_output(tick: u64, o: &PlantOutput, step_ns: u64) -> Self {
        let l = &o.loads;
        let mut units = [[0.0; 4]; MAX_UNITS];
        for (u, s) in units.iter_mut().zip(&o.units) {
            *u = [s.speed, s.thrust, s.engine_torque, s.fuel_index];
        }
        Self {
            tick,
            stamp_ns: 0,
            t: o.t,
            eta: a6(&o.eta),
            nu: a6(&o.nu),
            loads: [
                a6(&l.wind),
                a6(&l.wave1),
                a6(&l.wave2),
                a6(&l.current),
                a6(&l.crane),
                a6(&l.thrust),
                a6(&l.external),
                a6(&l.ballast),
            ],
            crane_horizontal: a3(&l.crane_horizontal),
            tension: o.tension,
            wire_length: o.wire_length,
            wire_unstretched: o.wire_unstretched,
            tension_demand: o.tension_demand,
            unit_demand: o.unit_demand,
            units,
            n_units: o.n_units as u64,
            ballast: [
                o.ballast.trim_t,
                o.ballast.heel_t,
                o.ballast.trim_rate_t_per_h,
                o.ballast.heel_rate_t_per_h,
                o.ballast.trim_target_t,
                o.ballast.heel_target_t,
            ],
            wind: [o.wind.0, o.wind.1],
            step_ns,
        }
    }

    pub fn to_output(&self) -> PlantOutput {
        let v6 = |a: &[f64; 6]| Vec6::from_column_slice(a);
        let mut units = [UnitOutput::default(); MAX_UNITS];
        for (u, s) in units.iter_mut().zip(&self.units) {
            *u = UnitOutput {
                speed: s[0],
                thrust: s[1],
                engine_torque: s[2],
                fuel_index: s[3],
            };
        }
        PlantOutput {
            t: self.t,
            eta: v6(&self.eta),
            nu: v6(&self.nu),
            loads: Loads {
                wind: v6(&self.loads[0]),
                wave1: v6(&self.loads[1]),
                wave2: v6(&self.loads[2]),
                current: v6(&self.loads[3]),
                crane: v6(&self.loads[4]),
                crane_horizontal: Vec3::from(self.crane_horizontal),
                thrust: v6(&self.loads[5]),
                external: v6(&self.loads[6]),
                ballast: v6(&self.loads[7]),
            },
            tension: self.tension,
            wire_length: self.wire_length,
            wire_unstretched: self.wire_unstretched,
            tension_demand: self.tension_demand,
            unit_demand: self.unit_demand,
            units,
            n_units: self.n_units as usize,
            ballast: BallastOutput {
                trim_t: self.ballast[0],
                heel_t: self.ballast[1],
                trim_rate_t_per_h: self.ballast[2],
                heel_rate_t_per_h: self.ballast[3],
                trim_target_t: self.ballast[4],
                heel_target_t: self.ballast[5],
            },
            wind: (self.wind[0], self.wind[1]),
        }
    }
}

impl Meas {
    pub fn from_measurement(tick: u64, m: &Measurement) -> Self {
        Self {
            tick,
            stamp_ns: 0,
            values: [
                m.north,
                m.east,
                m.heading,
                m.roll,
                m.pitch,
                m.tension,
                m.wind_speed,
                m.wind_from,
            ],
        }
    }

    pub fn to_measurement(&self) -> Measurement {
        let v = &self.values;
        Measurement {
            north: v[0],
            east: v[1],
            heading: v[2],
            roll: v[3],
            pitch: v[4],
            tension: v[5],
            wind_speed: v[6],
            wind_from: v[7],
        }
    }
}

impl Est {
    fn empty(tick: u64, status: EstStatus) -> Self {
        Self {
            tick,
            stamp_ns: 0,
            status,
            values: [0.0; EST_VALUES],
            gains_version: 0,
            step_ns: 0,
            fault: FixedText::default(),
        }
    }

    pub fn from_estimate(tick: u64, e: &Estimate, gains_version: u64, step_ns: u64) -> Self {
        let mut v = [0.0; EST_VALUES];
        v[0..3].copy_from_slice(e.eta.as_slice());
        v[3..6].copy_from_slice(e.nu.as_slice());
        v[6..9].copy_from_slice(e.bias.as_slice());
        v[9..12].copy_from_slice(e.crane.as_slice());
        v[12] = e.k0;
        v[13..16].copy_from_slice(e.innovation.as_slice());
        v[16..19].copy_from_slice(e.crane_at_setpoint.as_slice());
        v[19..25].copy_from_slice(e.xi.as_slice());
        v[25..27].copy_from_slice(&e.attitude);
        Self {
            values: v,
            gains_version,
            step_ns,
            ..Self::empty(tick, EstStatus::Valid)
        }
    }

    /// The run has no observer.
    pub fn absent(tick: u64) -> Self {
        Self::empty(tick, EstStatus::Absent)
    }

    /// The observer diverged: `why` is shown to the user.
    pub fn diverged(tick: u64, why: &str) -> Self {
        Self {
            fault: FixedText::new(why),
            ..Self::empty(tick, EstStatus::Diverged)
        }
    }

    /// The estimate, if the message carries a valid one.
    pub fn to_estimate(&self) -> Option<Estimate> {
        if self.status != EstStatus::Valid {
            return None;
        }
        let v = &self.values;
        let v3 = |i: usize| Vec3::new(v[i], v[i + 1], v[i + 2]);
        Some(Estimate {
            eta: v3(0),
            nu: v3(3),
            bias: v3(6),
            crane: v3(9),
            k0: v[12],
            innovation: v3(13),
            crane_at_setpoint: v3(16),
            xi: Vec6::from_column_slice(&v[19..25]),
            attitude: [v[25], v[26]],
        })
    }
}

impl Ctl {
    pub fn from_actuation(tick: u64, a: &Actuation) -> Self {
        let c = &a.command;
        Self {
            tick,
            stamp_ns: 0,
            tau: a3(&c.tau),
            feedforward: a3(&c.feedforward),
            integral: a3(&c.integral),
            demands: a.demands,
        }
    }

    pub fn to_actuation(&self) -> Actuation {
        Actuation {
            command: Command {
                tau: Vec3::from(self.tau),
                feedforward: Vec3::from(self.feedforward),
                integral: Vec3::from(self.integral),
            },
            demands: self.demands,
        }
    }
}

fn push3(out: &mut Vec<f64>, m: &[[f64; 3]]) {
    out.extend(m.iter().flatten());
}

fn take<const N: usize>(it: &mut impl Iterator<Item = f64>) -> [f64; N] {
    let mut a = [0.0; N];
    for v in a.iter_mut() {
        *v = it.next().unwrap_or(0.0);
    }
    a
}

fn take3x3(it: &mut impl Iterator<Item = f64>) -> [[f64; 3]; 3] {
    [take(it), take(it), take(it)]
}

impl GainUpdate {
    pub fn from_gains(version: u64, g: &ResolvedGains) -> Self {
        let mut v = Vec::with_capacity(GAIN_VALUES);
        v.extend(g.omega_o);
        v.extend(g.lambda);
        push3(&mut v, &g.k1);
        push3(&mut v, &g.k2);
        v.extend(g.t_b);
        push3(&mut v, &g.k3);
        push3(&mut v, &g.k4);
        push3(&mut v, &g.k5);
        push3(&mut v, &g.q);
        v.push(g.attitude_lowpass_s);
        debug_assert_eq!(v.len(), GAIN_VALUES);
        let mut values = [0.0; GAIN_VALUES];
        values.copy_from_slice(&v);
        Self {
            version,
            values,
            scaling: match g.scaling {
                Scaling::Literal => 0,
                Scaling::MassScaled => 1,
            },
            k5_form: match g.k5_form {
                K5Form::Additive => 0,
                K5Form::Relative => 1,
            },
            tip_correction: match g.tip_correction {
                TipCorrection::Rotation => 0,
                TipCorrection::Printed => 1,
                TipCorrection::None => 2,
            },
        }
    }

    /// The gain set, or why the message is not a valid one (unknown switch values).
    pub fn to_gains(&self) -> Result<ResolvedGains, UnknownCode> {
        let mut it = self.values.iter().copied();
        let omega_o = take(&mut it);
        let lambda = take(&mut it);
        let k1 = [
            take(&mut it),
            take(&mut it),
            take(&mut it),
            take(&mut it),
            take(&mut it),
            take(&mut it),
        ];
        let k2 = take3x3(&mut it);
        let t_b = take(&mut it);
        let k3 = take3x3(&mut it);
        let k4 = take3x3(&mut it);
        let k5 = take3x3(&mut it);
        let q = take3x3(&mut it);
        let [attitude_lowpass_s] = take(&mut it);
        Ok(ResolvedGains {
            omega_o,
            lambda,
            k1,
            k2,
            t_b,
            k3,
            k4,
            scaling: match self.scaling {
                0 => Scaling::Literal,
                1 => Scaling::MassScaled,
                x => {
                    return Err(UnknownCode {
                        what: "K3/K4 scaling",
                        code: x,
                    });
                }
            },
            k5,
            k5_form: match self.k5_form {
                0 => K5Form::Additive,
                1 => K5Form::Relative,
                x => {
                    return Err(UnknownCode {
                        what: "K5 form",
                        code: x,
                    });
                }
            },
            q,
            tip_correction: match self.tip_correction {
                0 => TipCorrection::Rotation,
                1 => TipCorrection::Printed,
                2 => TipCorrection::None,
                x => {
                    return Err(UnknownCode {
                        what: "tip-correction",
                        code: x,
                    });
                }
            },
            attitude_lowpass_s,
        })
    }
}

/// A switch of a gain update with a code the layout does not know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} code {code}")]
pub struct UnknownCode {
    pub what: &'static str,
    pub code: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn odd(k: usize) -> f64 {
        // Values with full mantissas, so a lossy copy would show.
        (k as f64 + 0.1).sqrt() * 1.0e3 / 7.0 - 0.3
    }

    #[test]
    fn truth_round_trips_bit_for_bit() {
        let mut o = PlantOutput {
            t: 12.3,
            eta: Vec6::from_fn(|i, _| odd(i)),
            nu: Vec6::from_fn(|i, _| odd(i + 6)),
            loads: Loads::default(),
            tension: odd(40),
            wire_length: odd(41),
            wire_unstretched: odd(42),
            tension_demand: odd(43),
            unit_demand: [0.0; MAX_UNITS],
            units: [UnitOutput::default(); MAX_UNITS],
            n_units: 5,
            ballast: BallastOutput {
                trim_t: odd(60),
                heel_t: odd(61),
                trim_rate_t_per_h: odd(62),
                heel_rate_t_per_h: odd(63),
                trim_target_t: odd(64),
                heel_target_t: odd(65),
            },
            wind: (odd(66), odd(67)),
        };
        o.loads.ballast = Vec6::from_fn(|i, _| odd(i + 70));
        o.loads.crane = Vec6::from_fn(|i, _| odd(i + 20));
        o.loads.crane_horizontal = Vec3::new(odd(30), odd(31), odd(32));
        o.units[2].thrust = odd(50);
        o.unit_demand[4] = odd(51);
        assert_eq!(Truth::from_output(7, &o, 0).to_output(), o);
    }

    #[test]
    fn estimate_command_and_gains_round_trip() {
        let e = Estimate {
            eta: Vec3::new(odd(1), odd(2), odd(3)),
            nu: Vec3::new(odd(4), odd(5), odd(6)),
            bias: Vec3::new(odd(7), odd(8), odd(9)),
            crane: Vec3::new(odd(10), odd(11), odd(12)),
            k0: odd(13),
            innovation: Vec3::new(odd(14), odd(15), odd(16)),
            crane_at_setpoint: Vec3::new(odd(17), odd(18), odd(19)),
            xi: Vec6::new(odd(20), odd(21), odd(22), odd(23), odd(24), odd(25)),
            attitude: [odd(26), odd(27)],
        };
        assert_eq!(Est::from_estimate(3, &e, 1, 0).to_estimate(), Some(e));
        assert_eq!(Est::absent(3).to_estimate(), None);
        let mut a = Actuation::default();
        a.command.tau = Vec3::new(odd(1), odd(2), odd(3));
        a.demands[1] = odd(9);
        assert_eq!(Ctl::from_actuation(1, &a).to_actuation(), a);
        let m = Measurement {
            north: odd(1),
            east: odd(2),
            heading: odd(3),
            roll: odd(4),
            pitch: odd(5),
            tension: odd(6),
            wind_speed: odd(7),
            wind_from: odd(8),
        };
        assert_eq!(Meas::from_measurement(0, &m).to_measurement(), m);
        let g = ResolvedGains {
            omega_o: [odd(1), 0.8, 0.8],
            lambda: [0.4; 3],
            k1: [[odd(2); 3]; 6],
            k2: [[odd(3); 3]; 3],
            t_b: [1000.0; 3],
            k3: [[odd(4); 3]; 3],
            k4: [[odd(5); 3]; 3],
            scaling: Scaling::MassScaled,
            k5: [[odd(6); 3]; 3],
            k5_form: K5Form::Relative,
            q: [[odd(7); 3]; 3],
            tip_correction: TipCorrection::Printed,
            attitude_lowpass_s: 10.0,
        };
        assert_eq!(GainUpdate::from_gains(4, &g).to_gains(), Ok(g));
    }
}
