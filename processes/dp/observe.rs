//! `dp observe`: the observer over recorded measurements.

use anyhow::{Result, anyhow, bail};
use dp_config::data::DataDir;
use dp_config::{ScenarioBundle, Vessel};
use dp_model::Vec3;
use dp_model::control::{Actuation, Command};
use dp_model::observer::Observer;
use dp_model::vessel::VesselModel;
use dp_msgs::{Ctl, Limits, Meas, PayloadIssue};
use dp_sim::observe::{InputRow, infer_dt, read_input_checked, run as run_observer};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Measurements: columns t, meas_x, meas_y, meas_psi, meas_tension, ctl_fx, ctl_fy, ctl_mz
    /// (optionally meas_phi, meas_theta, and the wind sensor's meas_wind_speed, meas_wind_from),
    /// e.g. a `dp simulate` timeseries.csv.
    #[arg(long)]
    input: PathBuf,
    /// Observer gain file (TOML) or a built-in name (default, paper, …). Required unless
    /// --scenario names one.
    #[arg(long, required_unless_present = "scenario")]
    gains: Option<PathBuf>,
    /// Vessel file (TOML) for the observer's model and the crane geometry (default: the
    /// scenario's, else the built-in S-175 vessel).
    #[arg(long)]
    vessel: Option<PathBuf>,
    /// Take gains, vessel, set-point, model scaling and initial bias from a scenario, as
    /// `dp simulate` does (explicit options still override the gains and vessel).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Output CSV of the estimates.
    #[arg(long)]
    out: PathBuf,
    /// Set-point η_ref where the wires hang vertically: north (m), east (m), heading (rad).
    #[arg(long, value_delimiter = ',', num_args = 3, allow_negative_numbers = true)]
    setpoint: Option<Vec<f64>>,
    /// Initial bias estimate (earth frame: N, N, N m).
    #[arg(long, value_delimiter = ',', num_args = 3, allow_negative_numbers = true)]
    initial_bias: Option<Vec<f64>>,
    /// Observer step rate (Hz); default inferred from the time column.
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Skip rows that are not usable (reported with their line numbers) instead of stopping.
    #[arg(long)]
    skip_bad_rows: bool,
    /// Leave out the observer's wind term (eq. 24) even when the input has the wind sensor's
    /// columns meas_wind_speed, meas_wind_from.
    #[arg(long)]
    no_wind_load: bool,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    data_dir: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let bundle = match &a.scenario {
        Some(s) => {
            let s = dp_config::embedded::resolve_scenario(Some(s))?;
            Some(ScenarioBundle::load(&s).map_err(|e| anyhow!("{e}"))?)
        }
        None => None,
    };
    let vessel_path = match (&a.vessel, &bundle) {
        (Some(v), _) => dp_config::embedded::resolve_vessel(Some(v))?,
        (None, Some(b)) => b.vessel_path.clone(),
        (None, None) => dp_config::embedded::resolve_vessel(None)?,
    };
    let vessel: Vessel = dp_config::load::load_validated(&vessel_path).map_err(|e| anyhow!("{e}"))?;
    let gains = match (&a.gains, &bundle) {
        (Some(g), _) => {
            let g = dp_config::embedded::resolve_gains(g)?;
            ScenarioBundle::load_gains(&g).map_err(|e| anyhow!("{e}"))?
        }
        (None, Some(b)) => b.gains.clone(),
        (None, None) => unreachable!("clap requires --gains without --scenario"),
    };
    for w in gains.passivity_warnings() {
        eprintln!("warning: gains: {w}");
    }
    let dir = DataDir::resolve(a.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let (mass, damping, crane) = VesselModel::observer_from_files(&vessel, &dir).map_err(|e| anyhow!(e))?;
    let obs_setup = bundle.as_ref().map(|b| b.scenario.observer.clone()).unwrap_or_default();
    let setpoint = match (&a.setpoint, &bundle) {
        (Some(v), _) => Vec3::new(v[0], v[1], v[2]),
        (None, Some(b)) => Vec3::from(b.scenario.controller.setpoint),
        (None, None) => Vec3::zeros(),
    };
    let with_crane = bundle.as_ref().is_none_or(|b| b.scenario.crane.enabled);
    let mut observer = Observer::new(
        &gains.resolve(),
        mass * obs_setup.mass_scale,
        damping * obs_setup.damping_scale,
        setpoint,
        with_crane.then_some(crane),
    )
    .map_err(|e| anyhow!(e))?
    .with_gain_mass(mass);
    let limits = Limits::of_vessel(&vessel, [setpoint[0], setpoint[1], setpoint[2]]);
    let input = read_input_checked(&a.input, a.skip_bad_rows, &|r| physical(&limits, r)).map_err(|e| anyhow!(e))?;
    let use_wind = input.has_wind && obs_setup.wind_load && !a.no_wind_load;
    if use_wind {
        let wind = dp_model::wind::WindLoadModel::of_vessel(&vessel, &dir).map_err(|e| anyhow!("{e}"))?;
        observer = observer.with_wind_model(Some(wind));
    } else if !input.has_wind && !a.no_wind_load {
        eprintln!(
            "note: {} has no meas_wind_speed/meas_wind_from columns: the observer runs without its wind term (eq. 24)",
            a.input.display()
        );
    }
    if let Some(b) = &a.initial_bias {
        observer.set_bias(Vec3::new(b[0], b[1], b[2]));
    } else if let Some(b) = &bundle
        && b.scenario.observer.initialise_bias
    {
        // The same initial bias as the closed loop: the mean environment at the start.
        let data = dp_model::plant::VesselData::load(&dir, &b.vessel).map_err(|e| anyhow!("{e}"))?;
        let mut design = dp_model::stages::Design::new(b, &data, b.scenario.seed).map_err(|e| anyhow!(e))?;
        if !use_wind {
            design.wind = None;
        }
        observer.set_bias(design.initial_bias());
    }
    for b in &input.bad {
        eprintln!("skipped {}: {b}", a.input.display());
    }
    if !input.bad.is_empty() {
        eprintln!("{}: skipped {} bad row(s)", a.input.display(), input.bad.len());
    }
    if !input.has_attitude {
        eprintln!(
            "note: {} has no meas_phi/meas_theta columns: the tip correction sees zero roll and pitch",
            a.input.display()
        );
    }
    let dt = match a.rate_hz {
        Some(r) if r.is_finite() && r > 0.0 => 1.0 / r,
        Some(r) => bail!("--rate-hz must be a positive number (got {r})"),
        None => infer_dt(&input.rows).ok_or_else(|| {
            anyhow!(
                "{}: cannot infer the step from the time column; give --rate-hz",
                a.input.display()
            )
        })?,
    };
    let n = run_observer(&mut observer, &input, dt, &a.out).map_err(|e| anyhow!(e))?;
    eprintln!("{n} estimates ({:.0} Hz) -> {}", 1.0 / dt, a.out.display());
    Ok(())
}

/// The input column of each checked field: the measurement's, then the command's τ.
const COLUMNS: [(&str, &str); 11] = [
    ("north", "meas_x"),
    ("east", "meas_y"),
    ("heading", "meas_psi"),
    ("roll", "meas_phi"),
    ("pitch", "meas_theta"),
    ("tension", "meas_tension"),
    ("wind_speed", "meas_wind_speed"),
    ("wind_from", "meas_wind_from"),
    ("command.tau[0]", "ctl_fx"),
    ("command.tau[1]", "ctl_fy"),
    ("command.tau[2]", "ctl_mz"),
];

/// A row's values within the physical bounds, by the same checks the pipeline's readers apply
/// to the measurement and command payloads ([`Meas::check`], [`Ctl::check`]); the column at
/// fault and why.
fn physical(limits: &Limits, r: &InputRow) -> Result<(), (String, String)> {
    let column = |e: &PayloadIssue| {
        let f = e.field();
        let c = COLUMNS.iter().find(|(name, _)| *name == f).map_or(f, |(_, c)| *c);
        (c.to_string(), e.problem())
    };
    Meas::new(0, r.meas).check(limits).map_err(|e| column(&e))?;
    let act = Actuation {
        command: Command {
            tau: r.ctl,
            ..Command::default()
        },
        ..Actuation::default()
    };
    Ctl::new(0, act).check(limits).map_err(|e| column(&e))
}
