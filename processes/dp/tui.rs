//! `dp tui`: the tuning terminal. Starts a paced pipeline (`dp run … --mode paced`) and shows it
//! live, or attaches to a running one by its run name.

use anyhow::{Context, Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_tui::app::Session;
use dp_tui::pipeline::{Launch, Pipeline};
use dp_tui::state::{App, Setup};
use dp_tui::view::Theme;
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    after_help = "Keys: q quits, ? shows every key. Tab or 1/2/3 switch between the main screen, \
the gain editor and the latency histograms.\n\nExamples:\n  dp tui                                      # sea state 2 at real time\n  \
dp tui config/scenarios/sea_state_2.toml --speed 10\n  dp run config/scenarios/sea_state_2.toml --mode paced --name lab & \
dp tui --attach lab --gains config/gains/default.toml"
)]
pub struct Args {
    /// Scenario to run in a paced pipeline: a file or a built-in name (default: sea_state_2). With
    /// --attach it only names the gain file the editor starts from.
    scenario: Option<PathBuf>,
    /// Attach to the running pipeline of this run name (`dp run --name RUN`) instead of
    /// starting one; quitting leaves it running.
    #[arg(long, value_name = "RUN")]
    attach: Option<String>,
    /// Simulated seconds per wall-clock second of the pipeline it starts (`[` and `]` change it live).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Output directory of the pipeline it starts (default: out/<run name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    data_dir: Option<PathBuf>,
    /// Simulated run length in seconds (default: the scenario's).
    #[arg(long)]
    duration: Option<f64>,
    /// Seed of the random streams (default: the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Run name of the pipeline it starts (default: tui-<unique>); selects its iceoryx2 prefix.
    #[arg(long)]
    name: Option<String>,
    /// Gain file (or built-in name) the editor starts from (default: the scenario's gain file).
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Where `s` saves the gains (default: the gain file itself, or ./NAME.toml for a built-in
    /// one; comments are kept).
    #[arg(long)]
    save_gains: Option<PathBuf>,
    /// Redraws per second (the screen is redrawn at this fixed rate, not per message).
    #[arg(long, default_value_t = 25.0)]
    fps: f64,
    /// Chart window in simulated seconds (`w` cycles 30/60/120/300/600).
    #[arg(long, default_value_t = 120.0)]
    window: f64,
    /// Sliding window of the latency panes in wall-clock seconds.
    #[arg(long, default_value_t = 10.0)]
    latency_window: f64,
    /// Tune on a logged run instead of a live one: a run directory (its timeseries.csv) or a
    /// CSV with the columns `dp observe` reads (plus, if present, the truth x, y, psi,
    /// crane_fx, crane_fy, crane_mz). The scenario sets up the observers (default sea_state_2);
    /// --speed is the playback speed.
    #[arg(long, value_name = "RUN_DIR_OR_CSV", conflicts_with = "attach")]
    replay: Option<PathBuf>,
    /// With --attach: reach the run on another host over Zenoh at this endpoint, e.g.
    /// quic/vessel:7448 (repeatable; added to the config file's). The run's host serves it with
    /// `dp run … --name RUN --tui-listen …`.
    #[arg(long, value_name = "ENDPOINT", requires = "zenoh_config")]
    zenoh_connect: Vec<String>,
    /// With --attach: the Zenoh config file (Zenoh's JSON5) with this laptop's credentials
    /// (client certificate and/or user/password: `dp-bridge certs DIR` writes connect.json5).
    #[arg(long, value_name = "FILE", requires = "attach")]
    zenoh_config: Option<PathBuf>,
}

/// The observer of the scenario's run (`dp_model::stages`: its model, mass and damping scaling,
/// set-point, crane and initial bias), with `gains`; and the step (s). `None` when the scenario
/// has no observer.
fn observer_setup(
    bundle: &ScenarioBundle,
    gains: &dp_config::gains::Gains,
    data_dir: Option<&std::path::Path>,
) -> Result<Option<(dp_model::observer::Observer, f64)>> {
    use dp_model::stages::{Design, ObserverStage};
    let dir = dp_config::data::DataDir::resolve(data_dir).map_err(|e| anyhow!("{e}"))?;
    let data = dp_model::plant::VesselData::load(&dir, &bundle.vessel).map_err(|e| anyhow!("{e}"))?;
    let mut b = bundle.clone();
    b.gains = gains.clone();
    let design = Design::new(&b, &data, b.scenario.seed).map_err(|e| anyhow!(e))?;
    let stage = ObserverStage::build(&b, &design).map_err(|e| anyhow!(e))?;
    Ok(stage.map(|st| (st.observer, design.control_dt)))
}

/// The rows of a logged run: `dp observe`'s input columns, and the truth where the log has it.
fn replay_rows(path: &std::path::Path) -> Result<(PathBuf, Vec<dp_tui::state::tuning::TickRow>, Option<f64>)> {
    let input = dp_sim::observe::read_input(path, false).map_err(|e| anyhow!(e))?;
    let dt = dp_sim::observe::infer_dt(&input.rows);
    // The truth columns, by line (CSV or Parquet: `open_timeseries`).
    let (rows, name) = dp_sim::columnar::open_timeseries(path).map_err(|e| anyhow!("cannot open: {e}"))?;
    let file = PathBuf::from(name);
    let mut rd = csv::ReaderBuilder::new().flexible(true).from_reader(rows);
    let head: Vec<String> = rd.headers()?.iter().map(|h| h.trim().to_string()).collect();
    let cols: Vec<Option<usize>> = ["x", "y", "psi", "crane_fx", "crane_fy", "crane_mz"]
        .iter()
        .map(|c| head.iter().position(|h| h == c))
        .collect();
    let mut truth = std::collections::HashMap::new();
    if cols[..3].iter().all(Option::is_some) {
        for rec in rd.records() {
            let rec = rec.with_context(|| format!("{}", file.display()))?;
            let line = rec.position().map_or(0, |p| p.line());
            let get = |c: Option<usize>| c.and_then(|i| rec.get(i)).and_then(|v| v.trim().parse::<f64>().ok());
            let v: Vec<Option<f64>> = cols.iter().map(|c| get(*c)).collect();
            if let (Some(x), Some(y), Some(psi)) = (v[0], v[1], v[2]) {
                truth.insert(
                    line,
                    [
                        x,
                        y,
                        psi,
                        v[3].unwrap_or(f64::NAN),
                        v[4].unwrap_or(f64::NAN),
                        v[5].unwrap_or(f64::NAN),
                    ],
                );
            }
        }
    }
    let mut prev = dp_model::Vec3::zeros();
    let rows = input
        .rows
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let row = dp_tui::state::tuning::TickRow {
                tick: k as u64,
                t: r.t,
                meas: r.meas,
                ctl_prev: prev,
                active: None,
                truth: truth.get(&r.line).copied(),
            };
            prev = r.ctl;
            row
        })
        .collect();
    Ok((file, rows, dt))
}

pub fn run(a: Args) -> Result<()> {
    if !std::io::stdout().is_terminal() {
        bail!("dp tui needs a terminal (stdout is not one); use `dp run` for a run without a screen");
    }
    if !(a.fps.is_finite() && (5.0..=60.0).contains(&a.fps)) {
        bail!("--fps must be between 5 and 60 (got {})", a.fps);
    }
    if !(a.window.is_finite() && a.window > 0.0 && a.window <= dp_tui::state::charts::MAX_WINDOW_S) {
        bail!("--window must be in (0, 600] s (got {})", a.window);
    }
    if !(a.latency_window.is_finite() && a.latency_window >= 1.0) {
        bail!("--latency-window must be at least 1 s (got {})", a.latency_window);
    }
    let scenario = match (&a.scenario, &a.attach) {
        (Some(s), _) => Some(dp_config::embedded::resolve_scenario(Some(s))?),
        (None, None) => Some(dp_config::embedded::resolve_scenario(None)?),
        (None, Some(_)) => None,
    };
    let bundle = scenario
        .as_deref()
        .map(|s| ScenarioBundle::load(s).map_err(|e| anyhow!("{e}")))
        .transpose()?;
    let gains_file = match (&a.gains, &bundle) {
        (Some(g), _) => dp_config::embedded::resolve_gains(g)?,
        (None, Some(b)) => b.gains_path.clone(),
        (None, None) => bail!("--attach needs the scenario or --gains to know which gain file the run uses"),
    };
    let gains = ScenarioBundle::load_gains(&gains_file).map_err(|e| anyhow!("{e}"))?;
    // Shown on the gains tab, and the default target of `s`: say exactly which file it is.
    let gains_file = std::fs::canonicalize(&gains_file).unwrap_or(gains_file);
    // A built-in gain file cannot be written: `s` saves a copy in the current folder instead.
    let save_to = a.save_gains.clone().unwrap_or_else(|| {
        if dp_config::embedded::is_builtin_config(&gains_file) {
            PathBuf::from(gains_file.file_name().unwrap_or("gains.toml".as_ref()))
        } else {
            gains_file.clone()
        }
    });

    let omega_p = bundle
        .as_ref()
        .and_then(|b| b.scenario.environment.waves.as_ref())
        .map(|w| w.omega_p_rad_s);
    let setup = bundle
        .as_ref()
        .map(|b| observer_setup(b, &gains, a.data_dir.as_deref()))
        .transpose()?
        .flatten();
    if let Some(path) = &a.replay {
        if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= dp_tui::update::MAX_SPEED) {
            bail!(
                "--speed must be a number in (0, {}] (got {})",
                dp_tui::update::MAX_SPEED,
                a.speed
            );
        }
        let (file, rows, dt) = replay_rows(path)?;
        let Some((observer, control_dt)) = setup else {
            bail!("--replay needs a scenario with an observer (observer.enabled = true)");
        };
        let dt = dt.unwrap_or(control_dt);
        let tuning = dp_tui::state::tuning::Tuning::new(Some(observer), dt, omega_p, true);
        let mut app = App::new(Setup {
            run_name: "replay".into(),
            attached: true,
            out_dir: a.out.clone(),
            launcher_pid: None,
            gains_file,
            save_to,
            gains,
            window_s: a.window,
            latency_window_ms: (a.latency_window * 1000.0) as u64,
            tuning,
            replay: Some(dp_tui::state::Replay::new(file.display().to_string(), rows, a.speed)),
        });
        app.sim.speed = a.speed;
        return dp_tui::app::run(Session {
            app,
            theme: Theme::from_env(),
            fps: a.fps,
            pipeline: None,
            target: None,
        });
    }
    let tuning = match setup {
        Some((o, dt)) => dp_tui::state::tuning::Tuning::new(Some(o), dt, omega_p, false),
        None => dp_tui::state::tuning::Tuning::none(),
    };

    let mut remote = None;
    let (run_name, pipeline, out_dir) = match &a.attach {
        Some(name) => {
            dp_transport::RunIpc::for_run(name)?;
            if let Some(file) = &a.zenoh_config {
                remote = Some(crate::remote::TuiLink::start(name, file, &a.zenoh_connect)?);
            }
            (name.clone(), None, a.out.clone())
        }
        None => {
            dp_transport::pacer::check_speed("--speed", a.speed).map_err(|e| anyhow!(e))?;
            let name = a
                .name
                .clone()
                .unwrap_or_else(|| format!("tui-{}", dp_transport::RunIpc::unique_name()));
            dp_transport::RunIpc::for_run(&name)?;
            let out = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&name));
            let launch = Launch {
                exe: std::env::current_exe().context("finding the dp executable")?,
                scenario: scenario.clone().expect("a scenario without --attach"),
                name: name.clone(),
                out: out.clone(),
                speed: a.speed,
                duration: a.duration,
                seed: a.seed,
                data_dir: a.data_dir.clone(),
                // The observer starts from the gains the editor starts from.
                gains: a.gains.is_some().then(|| gains_file.clone()),
            };
            (name, Some(Pipeline::spawn(&launch)?), Some(out))
        }
    };
    let mut app = App::new(Setup {
        run_name,
        attached: a.attach.is_some(),
        out_dir,
        launcher_pid: pipeline.as_ref().map(Pipeline::pid),
        gains_file,
        save_to,
        gains,
        window_s: a.window,
        latency_window_ms: (a.latency_window * 1000.0) as u64,
        tuning,
        replay: None,
    });
    let (link, target) = match remote {
        Some((link, target)) => {
            app.link = Some(dp_tui::state::LinkState {
                up: true,
                text: format!("over Zenoh ({})", a.zenoh_connect.join(", ")),
            });
            (Some(link), Some(target))
        }
        None => (None, None),
    };
    let r = dp_tui::app::run(Session {
        app,
        theme: Theme::from_env(),
        fps: a.fps,
        pipeline,
        target,
    });
    // After the TUI's own node is closed: the bridge, then the private domain.
    drop(link);
    r
}
