//! Column series of a run for metrics, plots and reports, filled from tick records as they
//! are written (or read back from a `timeseries.csv`).

use crate::record::TickRecord;
use std::path::Path;

type Column = fn(&mut Series) -> &mut Vec<f64>;

/// The signals the evaluation needs, one value per control tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    pub t: Vec<f64>,
    /// True pose north, east (m), heading (rad), roll, pitch (rad).
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub psi: Vec<f64>,
    pub phi: Vec<f64>,
    pub theta: Vec<f64>,
    /// Measured position and tension.
    pub meas_x: Vec<f64>,
    pub meas_y: Vec<f64>,
    pub meas_psi: Vec<f64>,
    pub meas_tension: Vec<f64>,
    /// Estimated pose (empty when the run had no observer).
    pub est_x: Vec<f64>,
    pub est_y: Vec<f64>,
    pub est_psi: Vec<f64>,
    /// True horizontal crane load on the vessel (level frame, N, N, N m).
    pub crane_fx: Vec<f64>,
    pub crane_fy: Vec<f64>,
    pub crane_mz: Vec<f64>,
    /// Estimated horizontal crane load (same frame).
    pub est_crane_fx: Vec<f64>,
    pub est_crane_fy: Vec<f64>,
    pub est_crane_mz: Vec<f64>,
    /// Wire tension (N), its demand (N) and the wire length (m).
    pub tension: Vec<f64>,
    pub tension_demand: Vec<f64>,
    pub wire_length: Vec<f64>,
    /// Control command (body axes, N, N, N m) and total delivered thrust.
    pub ctl_fx: Vec<f64>,
    pub ctl_fy: Vec<f64>,
    pub ctl_mz: Vec<f64>,
    pub thr_fx: Vec<f64>,
    pub thr_fy: Vec<f64>,
    pub thr_mz: Vec<f64>,
    /// Environmental loads in body axes, surge/sway force (N) and yaw moment (N m): wind,
    /// first- and second-order waves, current.
    pub wind_fx: Vec<f64>,
    pub wind_fy: Vec<f64>,
    pub wind_mz: Vec<f64>,
    pub wave1_fx: Vec<f64>,
    pub wave1_fy: Vec<f64>,
    pub wave1_mz: Vec<f64>,
    pub wave2_fx: Vec<f64>,
    pub wave2_fy: Vec<f64>,
    pub wave2_mz: Vec<f64>,
    pub current_fx: Vec<f64>,
    pub current_fy: Vec<f64>,
    pub current_mz: Vec<f64>,
    /// Ballast water moved forward by the levelling system (t).
    pub ballast_trim_t: Vec<f64>,
    /// Set-point (north, east, heading) and the load profile's times: ramp-up start and end,
    /// ramp-down start and end (s). Filled in by the recorder from the run's info.
    pub setpoint: [f64; 3],
    pub profile: [f64; 4],
}

impl Series {
    pub fn push(&mut self, r: &TickRecord) {
        let tr = &r.truth;
        self.t.push(tr.t);
        self.x.push(tr.eta[0]);
        self.y.push(tr.eta[1]);
        self.psi.push(tr.eta[5]);
        self.phi.push(tr.eta[3]);
        self.theta.push(tr.eta[4]);
        self.meas_x.push(r.meas.north);
        self.meas_y.push(r.meas.east);
        self.meas_psi.push(r.meas.heading);
        self.meas_tension.push(r.meas.tension);
        if let Some(e) = &r.est {
            self.est_x.push(e.eta[0]);
            self.est_y.push(e.eta[1]);
            self.est_psi.push(e.eta[2]);
            self.est_crane_fx.push(e.crane[0]);
            self.est_crane_fy.push(e.crane[1]);
            self.est_crane_mz.push(e.crane[2]);
        }
        self.crane_fx.push(tr.loads.crane_horizontal[0]);
        self.crane_fy.push(tr.loads.crane_horizontal[1]);
        self.crane_mz.push(tr.loads.crane_horizontal[2]);
        self.tension.push(tr.tension);
        self.tension_demand.push(tr.tension_demand);
        self.wire_length.push(tr.wire_length);
        self.ctl_fx.push(r.act.command.tau[0]);
        self.ctl_fy.push(r.act.command.tau[1]);
        self.ctl_mz.push(r.act.command.tau[2]);
        self.thr_fx.push(tr.loads.thrust[0]);
        self.thr_fy.push(tr.loads.thrust[1]);
        self.thr_mz.push(tr.loads.thrust[5]);
        let l = &tr.loads;
        for (v, load) in [
            (&mut self.wind_fx, l.wind[0]),
            (&mut self.wind_fy, l.wind[1]),
            (&mut self.wind_mz, l.wind[5]),
            (&mut self.wave1_fx, l.wave1[0]),
            (&mut self.wave1_fy, l.wave1[1]),
            (&mut self.wave1_mz, l.wave1[5]),
            (&mut self.wave2_fx, l.wave2[0]),
            (&mut self.wave2_fy, l.wave2[1]),
            (&mut self.wave2_mz, l.wave2[5]),
            (&mut self.current_fx, l.current[0]),
            (&mut self.current_fy, l.current[1]),
            (&mut self.current_mz, l.current[5]),
            (&mut self.ballast_trim_t, tr.ballast.trim_t),
        ] {
            v.push(load);
        }
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    pub fn has_estimate(&self) -> bool {
        !self.est_x.is_empty() && self.est_x.len() == self.t.len()
    }

    /// Control step (s), from the first two samples.
    pub fn dt(&self) -> f64 {
        if self.t.len() >= 2 { self.t[1] - self.t[0] } else { 0.0 }
    }

    /// Reads the series back from a `timeseries.csv` written by [`crate::record::RowWriter`].
    pub fn read_csv(path: &Path) -> Result<Self, String> {
        let mut rd = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let head: Vec<String> = rd
            .headers()
            .map_err(|e| format!("{}: {e}", path.display()))?
            .iter()
            .map(str::to_string)
            .collect();
        let idx = |name: &str| head.iter().position(|h| h == name);
        let mut s = Series::default();
        let cols: Vec<(&str, Column)> = vec![
            ("t", |s| &mut s.t),
            ("x", |s| &mut s.x),
            ("y", |s| &mut s.y),
            ("psi", |s| &mut s.psi),
            ("phi", |s| &mut s.phi),
            ("theta", |s| &mut s.theta),
            ("meas_x", |s| &mut s.meas_x),
            ("meas_y", |s| &mut s.meas_y),
            ("meas_psi", |s| &mut s.meas_psi),
            ("meas_tension", |s| &mut s.meas_tension),
            ("est_x", |s| &mut s.est_x),
            ("est_y", |s| &mut s.est_y),
            ("est_psi", |s| &mut s.est_psi),
            ("crane_fx", |s| &mut s.crane_fx),
            ("crane_fy", |s| &mut s.crane_fy),
            ("crane_mz", |s| &mut s.crane_mz),
            ("est_crane_fx", |s| &mut s.est_crane_fx),
            ("est_crane_fy", |s| &mut s.est_crane_fy),
            ("est_crane_mz", |s| &mut s.est_crane_mz),
            ("tension", |s| &mut s.tension),
            ("tension_demand", |s| &mut s.tension_demand),
            ("wire_length", |s| &mut s.wire_length),
            ("ctl_fx", |s| &mut s.ctl_fx),
            ("ctl_fy", |s| &mut s.ctl_fy),
            ("ctl_mz", |s| &mut s.ctl_mz),
            ("thr_fx", |s| &mut s.thr_fx),
            ("thr_fy", |s| &mut s.thr_fy),
            ("thr_mz", |s| &mut s.thr_mz),
            ("wind_fx", |s| &mut s.wind_fx),
            ("wind_fy", |s| &mut s.wind_fy),
            ("wind_mz", |s| &mut s.wind_mz),
            ("wave1_fx", |s| &mut s.wave1_fx),
            ("wave1_fy", |s| &mut s.wave1_fy),
            ("wave1_mz", |s| &mut s.wave1_mz),
            ("wave2_fx", |s| &mut s.wave2_fx),
            ("wave2_fy", |s| &mut s.wave2_fy),
            ("wave2_mz", |s| &mut s.wave2_mz),
            ("current_fx", |s| &mut s.current_fx),
            ("current_fy", |s| &mut s.current_fy),
            ("current_mz", |s| &mut s.current_mz),
            ("ballast_trim_t", |s| &mut s.ballast_trim_t),
        ];
        let found: Vec<(usize, Column)> = cols.iter().filter_map(|(n, f)| idx(n).map(|i| (i, *f))).collect();
        for (line, rec) in rd.records().enumerate() {
            let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
            for (i, f) in &found {
                let cell = rec.get(*i).unwrap_or("");
                if cell.is_empty() {
                    continue;
                }
                let v: f64 = cell.parse().map_err(|_| {
                    format!(
                        "{}:{}: column `{}`: `{cell}` is not a number",
                        path.display(),
                        line + 2,
                        head[*i]
                    )
                })?;
                f(&mut s).push(v);
            }
        }
        Ok(s)
    }
}
