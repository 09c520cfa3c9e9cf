//! Tuning you can judge: the shadow observer, the quality figures of the active and
//! the shadow estimate, the table of gain versions, the sea's peak and the frequency responses.
//!
//! The shadow runs inside the TUI process: every tick row (the measurement Meas_k, the command
//! of tick k−1, the active observer's estimate Est_k and the truth) steps a second
//! [`Observer`] with the draft gains on exactly the inputs the active observer used. Nothing it
//! computes is published. When a tick is missing, or the shadow diverges, or the engineer
//! reverts, the shadow restarts from the active observer's state (η̂, ν̂, b̂, ξ̂ and the filtered
//! attitude, all carried by `Est`), and the screen says so.
//!
//! In replay (`dp tui --replay`) there is no observer process: the active observer also runs
//! here, on the logged rows, with the gains in use.

use dp_config::gains::ObserverGains;
use dp_model::Vec3;
use dp_model::observer::{Estimate, Observer};
use dp_model::sensors::Measurement;
use dp_model::tuning::{self, Figures, QualityWindow, Response, Running, Sample, SeaPeak};
use std::collections::VecDeque;

/// One tick as the observers see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRow {
    pub tick: u64,
    /// Simulated time (s).
    pub t: f64,
    pub meas: Measurement,
    /// The command τ_ctl of tick k−1 (body axes, N, N, N m); zero at tick 0.
    pub ctl_prev: Vec3,
    /// The active observer's estimate after its step of tick k, and the gain version it used
    /// (live runs; `None` in replay and in runs without an observer).
    pub active: Option<(Estimate, u64)>,
    /// The truth: N, E (m), ψ (rad) and the horizontal crane load (N, N, N m), if known.
    pub truth: Option<[f64; 6]>,
}

/// How the shadow started last, for the screen.
#[derive(Debug, Clone, PartialEq)]
pub struct Restart {
    pub tick: u64,
    pub why: String,
}

/// The figures of one gain version while it was in force.
#[derive(Debug, Clone, PartialEq)]
pub struct VersionRecord {
    pub version: u64,
    pub from_tick: u64,
    pub from_t: f64,
    pub to_t: f64,
    /// The gains' headline: ω_o, ω_c (if on the rule) per DOF.
    pub omega_o: [f64; 3],
    pub running: Running,
}

/// Length of the measured-position record the sea's peak is estimated from (s).
pub const SEA_RECORD_S: f64 = 600.0;
/// Welch segment length (s): 0.061 rad/s resolution.
pub const SEA_SEGMENT_S: f64 = 102.4;
/// The frequency-response chart's grid (rad/s).
pub const RESPONSE_FROM: f64 = 0.01;
pub const RESPONSE_TO: f64 = 3.0;
pub const RESPONSE_POINTS: usize = 160;

/// The shadow and everything judged from the rows.
#[derive(Debug, Clone)]
pub struct Tuning {
    /// The observer as the run sets it up (model, set-point, crane, initial bias), before its
    /// first step; `None` when the scenario has no observer or it is unknown.
    pub template: Option<Observer>,
    /// Observer step (s).
    pub dt: f64,
    /// The scenario's sea peak ω_p (rad/s), if it has waves.
    pub scenario_omega_p: Option<f64>,
    /// Replay: the active observer runs here too.
    pub local_active: Option<Observer>,
    pub replay: bool,
    pub shadow: Option<Observer>,
    /// The gains the shadow runs with (the last valid draft).
    pub shadow_gains: Option<ObserverGains>,
    pub last_tick: Option<u64>,
    /// The active estimate of the newest row.
    pub last_active: Option<Estimate>,
    pub active_version: u64,
    pub active_q: QualityWindow,
    pub shadow_q: QualityWindow,
    /// Index into [`tuning::WINDOWS_S`].
    pub window: usize,
    /// Figures over the chosen window, refreshed by [`Tuning::refresh`].
    pub active_fig: Option<Figures>,
    pub shadow_fig: Option<Figures>,
    pub versions: Vec<VersionRecord>,
    /// The last [`SEA_RECORD_S`] of the measured N, E, ψ.
    pub sea: [VecDeque<f64>; 3],
    pub peaks: [Option<SeaPeak>; 3],
    /// Responses of the gains in use and of the draft, and the k0 they were computed with.
    pub response_active: Vec<Response>,
    pub response_draft: Vec<Response>,
    pub k0: f64,
    pub restart: Option<Restart>,
    pub restarts: u64,
    /// The shadow's problem, if it could not run (no template, divergence).
    pub shadow_note: Option<String>,
    /// Rows seen.
    pub rows: u64,
    /// Tick rows whose shadow step was written (for tests and the screen).
    pub shadow_steps: u64,
    /// The tuning table changed since it was last written.
    pub versions_dirty: bool,
    /// ω_o of the gains in use as far as the TUI knows (for the version table).
    pub in_use_omega_o: [f64; 3],
}

impl Tuning {
    pub fn new(template: Option<Observer>, dt: f64, scenario_omega_p: Option<f64>, replay: bool) -> Self {
        let longest = tuning::WINDOWS_S[tuning::WINDOWS_S.len() - 1];
        let mut t = Self {
            local_active: if replay { template.clone() } else { None },
            shadow_gains: template.as_ref().map(|o| *o.gains()),
            template,
            dt,
            scenario_omega_p,
            replay,
            shadow: None,
            last_tick: None,
            last_active: None,
            active_version: 0,
            active_q: QualityWindow::new(dt, longest),
            shadow_q: QualityWindow::new(dt, longest),
            window: 0,
            active_fig: None,
            shadow_fig: None,
            versions: Vec::new(),
            sea: Default::default(),
            peaks: [None, None, None],
            response_active: Vec::new(),
            response_draft: Vec::new(),
            k0: 0.0,
            restart: None,
            restarts: 0,
            shadow_note: None,
            rows: 0,
            shadow_steps: 0,
            versions_dirty: false,
            in_use_omega_o: [f64::NAN; 3],
        };
        if t.template.is_none() {
            t.shadow_note = Some("no observer set-up known: no shadow".into());
        }
        t
    }

    /// Without a set-up (unit tests of other parts, a scenario without an observer).
    pub fn none() -> Self {
        Self::new(None, 0.1, None, false)
    }

    pub fn window_s(&self) -> f64 {
        tuning::WINDOWS_S[self.window]
    }

    /// A new draft (valid): the shadow runs with it from the next row, state kept.
    ///
    /// Here and below, a set whose switch codes the observer refuses (only an outside
    /// observer's acknowledgement can carry one) leaves an observer's gains as they were;
    /// the gain check has said why.
    pub fn set_draft(&mut self, gains: &ObserverGains) {
        self.shadow_gains = Some(*gains);
        if let Some(s) = self.shadow.as_mut() {
            let _ = s.set_gains(gains);
        }
        self.response_draft = self.response(gains);
    }

    /// The gains in use changed (acknowledged, or applied in replay).
    pub fn set_in_use(&mut self, gains: &ObserverGains) {
        self.in_use_omega_o = gains.omega_o;
        if let Some(a) = self.local_active.as_mut() {
            let _ = a.set_gains(gains);
        }
        self.response_active = self.response(gains);
    }

    /// Both responses, for the gains in use and the draft.
    pub fn responses(&mut self, in_use: &ObserverGains, draft: &ObserverGains) {
        self.response_active = self.response(in_use);
        self.response_draft = self.response(draft);
    }

    fn response(&self, gains: &ObserverGains) -> Vec<Response> {
        let Some(t) = &self.template else {
            return Vec::new();
        };
        let mut o = t.clone();
        let _ = o.set_gains(gains);
        let grid = tuning::log_grid(RESPONSE_FROM, RESPONSE_TO, RESPONSE_POINTS);
        tuning::frequency_response(&o.spec(), self.k0, &grid).unwrap_or_default()
    }

    /// Restarts the shadow from the active state `e` with the shadow's gains; its window starts
    /// over.
    pub fn restart_shadow(&mut self, tick: u64, e: &Estimate, why: String) {
        let Some(t) = &self.template else {
            return;
        };
        let mut o = t.clone();
        if let Some(g) = &self.shadow_gains {
            let _ = o.set_gains(g);
        }
        o.restore(e);
        self.shadow = Some(o);
        self.shadow_q.clear();
        self.shadow_note = None;
        self.restarts += 1;
        self.restart = Some(Restart { tick, why });
    }

    /// Reverting: the shadow takes the gains in use and the active observer's newest state.
    pub fn revert(&mut self, in_use: &ObserverGains) {
        self.shadow_gains = Some(*in_use);
        self.response_draft = self.response(in_use);
        if let (Some(e), Some(k)) = (self.last_active, self.last_tick) {
            self.restart_shadow(k, &e, "reverted: restarted from the active observer".into());
        }
    }

    /// One tick row. Returns the shadow's estimate of this tick (for the charts) and a note
    /// for the footer when the shadow restarted.
    pub fn row(&mut self, r: &TickRow) -> (Option<Estimate>, Option<Estimate>, Option<String>) {
        self.rows += 1;
        self.record_sea(r);
        let gap = self.last_tick.is_some_and(|k| r.tick != k + 1) || self.last_tick.is_none();
        let (active, mut note) = self.active_row(r, gap);
        let mut shadow_est = None;
        if self.template.is_some() {
            let (e, shadow_note) = self.shadow_row(r, active, gap);
            shadow_est = e;
            note = shadow_note.or(note);
        }
        self.last_tick = Some(r.tick);
        self.last_active = active;
        (active, shadow_est, note)
    }

    /// The measured pose into the sea-state record (the last [`SEA_RECORD_S`]).
    fn record_sea(&mut self, r: &TickRow) {
        for (buf, v) in self.sea.iter_mut().zip([r.meas.north, r.meas.east, r.meas.heading]) {
            buf.push_back(v);
            if buf.len() as f64 * self.dt > SEA_RECORD_S {
                buf.pop_front();
            }
        }
    }

    /// The active estimate of the row: from the observer process, or stepped here in replay;
    /// into the active quality window. A note when the local active observer diverged.
    fn active_row(&mut self, r: &TickRow, gap: bool) -> (Option<Estimate>, Option<String>) {
        let mut note = None;
        let (active, version) = match (&r.active, self.local_active.as_mut()) {
            (Some((e, v)), _) => (Some(*e), *v),
            (None, Some(a)) => match a.step(&r.meas, &r.ctl_prev, self.dt) {
                Ok(e) => (Some(e), self.active_version),
                Err(why) => {
                    note = Some(format!("the active observer diverged at tick {}: {why}", r.tick));
                    self.local_active = None;
                    (None, self.active_version)
                }
            },
            (None, None) => (None, self.active_version),
        };
        if let Some(e) = &active {
            self.k0 = e.k0;
            let s = sample(e, r);
            if gap && !self.replay && self.last_tick.is_some() {
                self.active_q.clear();
            }
            self.active_q.push(s);
            self.version_row(version, r, &s);
        }
        (active, note)
    }

    /// The shadow on the row: restarted from the active estimate on a gap (live), else stepped
    /// on the same inputs; into the shadow's quality window. Its estimate, and a note when it
    /// restarted or diverged.
    fn shadow_row(&mut self, r: &TickRow, active: Option<Estimate>, gap: bool) -> (Option<Estimate>, Option<String>) {
        let mut note = None;
        let restart_from = if !self.replay && (gap || self.shadow.is_none()) {
            active
        } else {
            None
        };
        if self.replay && self.last_tick.is_none() {
            // Replay starts both observers from the same set-up at the first row.
            let mut o = self.template.clone().expect("checked");
            if let Some(g) = &self.shadow_gains {
                let _ = o.set_gains(g);
            }
            self.shadow = Some(o);
        }
        let mut shadow_est = None;
        if let Some(e) = restart_from {
            let missing = self.last_tick.map(|k| (k + 1, r.tick));
            let why = match missing {
                Some((a, b)) if b > a => format!("ticks {a}–{} missing: restarted from the active observer", b - 1),
                Some(_) => "ticks out of order: restarted from the active observer".to_string(),
                None => "started from the active observer".to_string(),
            };
            if missing.is_some() {
                note = Some(format!("shadow at tick {}: {why}", r.tick));
            }
            self.restart_shadow(r.tick, &e, why);
            shadow_est = Some(e);
        } else if let Some(s) = self.shadow.as_mut() {
            match s.step(&r.meas, &r.ctl_prev, self.dt) {
                Ok(e) => shadow_est = Some(e),
                Err(why) => {
                    let why = format!("the shadow diverged ({why})");
                    self.shadow = None;
                    match active {
                        Some(a) if !self.replay => {
                            note = Some(format!("{why}: restarted from the active observer"));
                            self.restart_shadow(r.tick, &a, format!("{why}: restarted"));
                        }
                        _ => {
                            note = Some(why.clone());
                            self.shadow_note = Some(why);
                        }
                    }
                }
            }
        }
        if let Some(e) = &shadow_est {
            self.shadow_steps += 1;
            self.shadow_q.push(sample(e, r));
        }
        (shadow_est, note)
    }

    fn version_row(&mut self, version: u64, r: &TickRow, s: &Sample) {
        let new = self.versions.last().is_none_or(|v| v.version != version);
        if new {
            // The gains in use as last known; a row of a new version that comes before its
            // acknowledgement is corrected by [`Tuning::note_version_gains`].
            let omega_o = self.in_use_omega_o;
            self.versions.push(VersionRecord {
                version,
                from_tick: r.tick,
                from_t: r.t,
                to_t: r.t,
                omega_o,
                running: Running::default(),
            });
            self.active_version = version;
            self.versions_dirty = true;
        }
        let v = self.versions.last_mut().expect("pushed");
        v.to_t = r.t;
        v.running.push(s);
    }

    /// Sets the ω_o shown for the newest version (the gains the TUI knows it adopted).
    pub fn note_version_gains(&mut self, version: u64, omega_o: [f64; 3]) {
        if let Some(v) = self.versions.iter_mut().rev().find(|v| v.version == version) {
            v.omega_o = omega_o;
        }
    }

    /// Recomputes the windowed figures (cheap: a few thousand samples per DOF).
    pub fn refresh_figures(&mut self) {
        let w = self.window_s();
        self.active_fig = self.active_q.figures(w);
        self.shadow_fig = self.shadow_q.figures(w);
    }

    /// Recomputes the sea's peak per DOF from the record (a few ms).
    pub fn refresh_peaks(&mut self) {
        for i in 0..3 {
            let x: Vec<f64> = self.sea[i].iter().copied().collect();
            self.peaks[i] = tuning::sea_peak(&x, self.dt, SEA_SEGMENT_S);
        }
    }

    /// The draft ω_o the sea suggests: ω̂_p of every DOF whose peak is significant.
    pub fn suggestion(&self) -> [Option<f64>; 3] {
        std::array::from_fn(|i| self.peaks[i].as_ref().filter(|p| p.significant).map(|p| p.omega))
    }

    /// The version table as JSON (written to `<out>/tuning.json`).
    pub fn versions_json(&self) -> String {
        let num = |v: f64| {
            if v.is_finite() {
                format!("{v}")
            } else {
                "null".to_string()
            }
        };
        let arr = |a: Option<[f64; 3]>| match a {
            Some(a) => format!("[{}, {}, {}]", num(a[0]), num(a[1]), num(a[2])),
            None => "null".to_string(),
        };
        let mut s = String::from(
            "{\n  \"what\": \"gain versions of the active observer and their figures while in force (dp tui)\",\n  \"units\": \"error and innovation: m, m, rad (north, east, heading)\",\n  \"versions\": [\n",
        );
        for (i, v) in self.versions.iter().enumerate() {
            let r = &v.running;
            s.push_str(&format!(
                "    {{\"version\": {}, \"from_tick\": {}, \"from_t_s\": {}, \"to_t_s\": {}, \"omega_o\": {}, \"samples\": {}, \"mean_error\": {}, \"rmse\": {}, \"innovation_mean\": {}, \"innovation_std\": {}}}{}\n",
                v.version,
                v.from_tick,
                num(v.from_t),
                num(v.to_t),
                arr(Some(v.omega_o)),
                r.n,
                arr(r.mean_error()),
                arr(r.rmse()),
                arr(r.innovation_mean()),
                arr(r.innovation_std()),
                if i + 1 < self.versions.len() { "," } else { "" }
            ));
        }
        s.push_str("  ]\n}\n");
        s
    }
}

/// An estimate's pose and innovation beside the row's truth, for a quality window.
fn sample(e: &Estimate, r: &TickRow) -> Sample {
    Sample::new(
        [e.eta[0], e.eta[1], e.eta[2]],
        r.truth.map(|t| [t[0], t[1], t[2]]),
        [e.innovation[0], e.innovation[1], e.innovation[2]],
    )
}
