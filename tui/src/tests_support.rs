//! Helpers shared by the unit tests: paths of the project's files and deterministic fake data.

use crate::state::latency::{new_histogram, serialize};
use crate::state::{App, Setup};
use crate::update::{Action, update};
use dp_msgs::{FixedText, GainAck, GainUpdate, LatencySource, ProcessState, Role, Status, Telemetry};
use std::path::PathBuf;

pub fn gains_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../config/gains")
        .join(name)
}

/// An app on `config/gains/default.toml`, nothing received yet. Paths are shown relative, so
/// the snapshots do not depend on where the checkout lives.
pub fn app() -> App {
    let gains = dp_config::ScenarioBundle::load_gains(&gains_path("default.toml")).unwrap();
    App::new(Setup {
        run_name: "tui-demo".into(),
        attached: false,
        out_dir: Some("out/tui-demo".into()),
        launcher_pid: Some(4099),
        gains_file: "config/gains/default.toml".into(),
        save_to: "config/gains/default.toml".into(),
        gains,
        window_s: 120.0,
        latency_window_ms: 10_000,
        tuning: crate::state::tuning::Tuning::none(),
        replay: None,
    })
}

/// A smooth, deterministic run: 10 Hz telemetry for `seconds` of simulated time.
pub fn telemetry(seconds: f64) -> Vec<Telemetry> {
    let n = (seconds * 10.0) as u64;
    (0..=n)
        .map(|k| {
            let t = k as f64 * 0.1;
            let s = (t / 20.0).sin();
            let c = (t / 35.0).cos();
            let wave = (t * 0.8).sin() * 0.05;
            let ramp = (t / 120.0).min(1.0);
            Telemetry {
                tick: k,
                t,
                truth: [0.4 * s, -0.3 * c, 0.002 * s],
                meas: [0.4 * s + wave, -0.3 * c - wave, 0.002 * s + 0.0005 * wave],
                est: [0.38 * s, -0.29 * c, 0.0019 * s],
                crane: [-1.2e5 * ramp, 2.5e5 * ramp, -8.0e6 * ramp],
                est_crane: [-1.1e5 * ramp + 4e3 * s, 2.4e5 * ramp, -7.6e6 * ramp],
                tension: 4.9e6 * ramp,
                wire_length: 40.0,
                speed: 10.0,
                overruns: 0,
                gains_version: 0,
                has_estimate: 1,
            }
        })
        .collect()
}

fn histogram_bytes(values: impl Iterator<Item = u64>) -> Vec<u8> {
    let mut h = new_histogram();
    for v in values {
        h.saturating_record(v);
    }
    serialize(&h)
}

/// Fills an app as a paced run would after `seconds`: telemetry, status, latency.
pub fn filled_app(seconds: f64) -> App {
    let mut app = app();
    for m in telemetry(seconds) {
        update(&mut app, Action::Telemetry(m));
    }
    for (i, role) in Role::PIPELINE.iter().enumerate() {
        let status = Status {
            role: *role,
            pid: 4100 + i as u32,
            state: ProcessState::Running,
            tick: (seconds * 10.0) as u64,
            overruns: 0,
            message: FixedText::new(""),
        };
        update(
            &mut app,
            Action::Status {
                at_ms: 9_000,
                status: Box::new(status),
            },
        );
    }
    // Ten one-second intervals per source: a deterministic spread around a typical value.
    let typical = [
        (LatencySource::ObserverStep, 9_000u64),
        (LatencySource::EndToEnd, 310_000),
        (LatencySource::PlantTick, 120_000),
        (LatencySource::TruthChannel, 70_000),
        (LatencySource::MeasChannel, 65_000),
        (LatencySource::EstChannel, 80_000),
        (LatencySource::CtlChannel, 75_000),
    ];
    for second in 0..10u64 {
        for (source, base) in typical {
            let values =
                (0..100u64).map(move |k| base + base * ((k * 37 + second * 11) % 100) / 60 + (k / 99) * base * 8);
            update(
                &mut app,
                Action::Latency {
                    at_ms: second * 1000,
                    source,
                    tick: (second + 1) * 100,
                    bytes: histogram_bytes(values),
                },
            );
        }
    }
    update(&mut app, Action::Tick { now_ms: 10_000 });
    app
}

/// A GainAck for `version` adopted at `tick` (gains as in `g`).
pub fn ack(version: u64, tick: u64, accepted: bool, g: &dp_config::gains::ObserverGains) -> GainAck {
    GainAck {
        version,
        tick,
        accepted: accepted as u32,
        message: FixedText::new(if accepted { "adopted" } else { "K4 must be > 0" }),
        gains: GainUpdate { version, gains: *g },
    }
}

/// The observer set-up of the shadow tests: M, D of the S-175 data set's low-frequency model, no crane.
pub fn s175_observer(g: &dp_config::gains::ObserverGains) -> dp_model::observer::Observer {
    use dp_model::{Mat3, Vec3};
    let m = Mat3::new(2.6415e7, 0.0, 0.0, 0.0, 3.9720e7, 1.2129e7, 0.0, 1.2129e7, 7.6400e10);
    let d = Mat3::from_diagonal(&Vec3::new(4.759e5, 3.588e5, 3.442e9));
    dp_model::observer::Observer::new(g, m, d, Vec3::zeros(), None).unwrap()
}

/// `seconds` of 10 Hz tick rows: a slow drift, a wave at 0.8 rad/s (and a smaller one at 0.63)
/// and a deterministic small noise; the truth is the drift. With `active`, each row carries that
/// observer's estimate, as from the observer process; without, none (a replay).
pub fn tick_rows(
    seconds: f64,
    mut active: Option<&mut dp_model::observer::Observer>,
) -> Vec<crate::state::tuning::TickRow> {
    use dp_model::Vec3;
    let n = (seconds * 10.0) as u64;
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.1;
            let truth = [
                0.5 * (t / 40.0).sin(),
                -0.3 * (t / 55.0).cos(),
                0.003 * (t / 70.0).sin(),
            ];
            let wave = 0.08 * (0.8 * t).sin() + 0.03 * (0.63 * t).cos();
            let noise = 0.01 * ((k * 7919 % 101) as f64 / 50.0 - 1.0);
            let meas = dp_model::sensors::Measurement {
                north: truth[0] + wave + noise,
                east: truth[1] + 0.5 * wave - noise,
                heading: truth[2] + 0.001 * wave,
                roll: 0.0,
                pitch: 0.0,
                tension: 0.0,
                ..Default::default()
            };
            // The command of tick k−1 (zero at tick 0), a slow surge push.
            let ctl = if k == 0 {
                Vec3::zeros()
            } else {
                Vec3::new(1.0e4 * ((t - 0.1) / 30.0).sin(), 0.0, 0.0)
            };
            let est = active.as_deref_mut().map(|o| (o.step(&meas, &ctl, 0.1).unwrap(), 0));
            crate::state::tuning::TickRow {
                tick: k,
                t,
                meas,
                ctl_prev: ctl,
                active: est,
                truth: Some([truth[0], truth[1], truth[2], 0.0, 0.0, 0.0]),
            }
        })
        .collect()
}

/// An app with a shadow observer ([`s175_observer`]) that has seen `seconds` of
/// [`tick_rows`] from an "active" observer stepped here.
pub fn tuned_app(seconds: f64) -> App {
    let mut app = filled_app(seconds);
    let g = app.editor.in_use.gains;
    let mut active = s175_observer(&g);
    app.tuning = crate::state::tuning::Tuning::new(Some(active.clone()), 0.1, Some(0.8), false);
    app.tuning.set_in_use(&g);
    app.tuning.set_draft(&g);
    let rows = tick_rows(seconds, Some(&mut active));
    update(&mut app, Action::Rows(rows));
    app.tuning.refresh_figures();
    app.tuning.refresh_peaks();
    app
}
