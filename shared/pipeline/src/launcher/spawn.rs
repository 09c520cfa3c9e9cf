//! Starting the run's processes: our own pipeline programs with their command line, or an
//! outside command that takes a role (`dp run --exec ROLE=COMMAND`) with the run's identity in
//! its environment and its stage set-up in a JSON file (docs/protocol.md). Every process is
//! bound to the launcher (it dies with it) and reaped by it.

use super::{LaunchOptions, STOP_GRACE};
use anyhow::{Context, Result, anyhow, bail};
use dp_config::ScenarioBundle;
use dp_model::stages::{Design, ObserverStage};
use dp_msgs::Role;
use dp_transport::RunIpc;
use dp_transport::sys::{send_signal, spawn_bound_to_parent};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Instant;

/// Environment variable naming the folder of the pipeline binaries (default: next to `dp`).
pub const BIN_DIR_ENV: &str = "DP_BIN_DIR";

/// Parses `ROLE=COMMAND` (`observer=python3 my_observer.py`) for `--exec`.
pub fn parse_exec(s: &str) -> Result<(Role, String)> {
    let (who, cmd) = s
        .split_once('=')
        .ok_or_else(|| anyhow!("--exec wants ROLE=COMMAND, e.g. observer='python3 my_observer.py' (got {s:?})"))?;
    let role = match who.trim() {
        "plant" => Role::Plant,
        "sensors" => Role::Sensors,
        "observer" => Role::Observer,
        "controller" => Role::Controller,
        other => bail!("--exec: unknown role {other:?} (plant, sensors, observer, controller)"),
    };
    if cmd.trim().is_empty() {
        bail!("--exec {who}=: the command is empty");
    }
    Ok((role, cmd.to_string()))
}

/// The `--exec` key of a role.
pub fn role_key(role: Role) -> &'static str {
    match role {
        Role::Plant => "plant",
        Role::Sensors => "sensors",
        Role::Observer => "observer",
        Role::Controller => "controller",
        Role::Launcher => "launcher",
        Role::Tui => "tui",
    }
}

/// One pipeline process as the launcher sees it.
pub struct Proc {
    pub role: Role,
    /// The outside command that took the role (`--exec`), if any.
    pub exec: Option<String>,
    pub child: Child,
    pub pid: u32,
    pub exit: Option<ExitStatus>,
    pub ready: bool,
    /// Message of a `Failed` status.
    pub failed: Option<String>,
}

/// After Stop: true once every process has left; a process still there when `deadline` has
/// passed is killed (SIGKILL, named on stderr) and the deadline moves on by [`STOP_GRACE`].
pub fn stopping(procs: &[Proc], deadline: &mut Option<Instant>) -> bool {
    if procs.iter().all(|p| p.exit.is_some()) {
        return true;
    }
    if deadline.is_some_and(|d| Instant::now() > d) {
        for p in procs.iter().filter(|p| p.exit.is_none()) {
            eprintln!(
                "dp run: {} did not leave within {} ms of Stop: killing it",
                p.name(),
                STOP_GRACE.as_millis()
            );
            send_signal(p.pid, libc::SIGKILL);
        }
        *deadline = Some(Instant::now() + STOP_GRACE);
    }
    false
}

/// Records the exit of every process that has ended since the last look (without waiting).
pub fn reap_exited(procs: &mut [Proc]) -> Result<()> {
    for p in procs.iter_mut().filter(|p| p.exit.is_none()) {
        if let Some(st) = p
            .child
            .try_wait()
            .with_context(|| format!("waiting for {}", p.name()))?
        {
            p.exit = Some(st);
        }
    }
    Ok(())
}

/// Kills (SIGKILL) and reaps every process of the run that has not been reaped yet.
pub fn reap_all(procs: &mut [Proc]) {
    for p in procs.iter_mut().filter(|p| p.exit.is_none()) {
        if let Ok(None) = p.child.try_wait() {
            send_signal(p.pid, libc::SIGKILL);
        }
        p.exit = p.child.wait().ok();
    }
}

pub fn bin_dir(opt: Option<&Path>) -> Result<PathBuf> {
    if let Some(d) = opt {
        return Ok(d.to_path_buf());
    }
    if let Some(d) = std::env::var_os(BIN_DIR_ENV).filter(|v| !v.is_empty()) {
        return Ok(PathBuf::from(d));
    }
    let exe = std::env::current_exe().context("locating the dp executable")?;
    Ok(exe
        .parent()
        .ok_or_else(|| anyhow!("{} has no parent folder", exe.display()))?
        .to_path_buf())
}

impl Proc {
    /// How the launcher names it in messages.
    pub fn name(&self) -> String {
        match &self.exec {
            None => format!("{} (pid {})", self.role.name(), self.pid),
            Some(cmd) => format!("the {} role's `{cmd}` (pid {})", role_key(self.role), self.pid),
        }
    }

    fn new(role: Role, exec: Option<String>, child: Child) -> Self {
        Self {
            role,
            exec,
            pid: child.id(),
            child,
            exit: None,
            ready: false,
            failed: None,
        }
    }
}

/// What every process of a run is started with.
pub struct RunSpec<'a> {
    pub opts: &'a LaunchOptions,
    pub bundle: &'a ScenarioBundle,
    pub design: &'a Design,
    pub run_name: &'a str,
    pub ipc: &'a RunIpc,
    /// Absolute paths (a built-in file keeps its virtual path; built-in data is no path).
    pub scenario: &'a Path,
    pub gains: Option<&'a Path>,
    pub data_dir: Option<&'a Path>,
    pub bins: &'a Path,
    pub seed: u64,
    pub ticks: u64,
}

/// Starts the process of `role`: the `--exec` command given for it, or our own program.
pub fn spawn(role: Role, run: &RunSpec) -> Result<Proc> {
    let opts = run.opts;
    if let Some((_, command)) = opts.exec.iter().rev().find(|(r, _)| *r == role) {
        return spawn_exec(role, command, run);
    }
    let mut cmd = Command::new(run.bins.join(role.name()));
    cmd.arg("--scenario")
        .arg(run.scenario)
        .arg("--ipc-prefix")
        .arg(run.ipc.prefix())
        .arg("--ipc-root")
        .arg(run.ipc.root())
        .arg("--seed")
        .arg(run.seed.to_string())
        .arg("--ticks")
        .arg(run.ticks.to_string())
        .arg("--mode")
        .arg(opts.mode.name())
        .arg("--speed")
        .arg(opts.speed.to_string())
        .arg("--waiting")
        .arg(opts.waiting.name())
        .arg("--spin-us")
        .arg(opts.spin_us.to_string())
        .arg("--rt-priority")
        .arg(opts.rt_priority.to_string())
        .arg("--anticipate-us")
        .arg(opts.anticipate_us.to_string())
        .stdin(Stdio::null());
    if let Some(d) = run.data_dir {
        cmd.arg("--data-dir").arg(d);
    }
    if let Some(g) = run.gains {
        cmd.arg("--gains").arg(g);
    }
    if let Some((r, t)) = opts.fail
        && r == role
    {
        cmd.arg("--fail-at-tick").arg(t.to_string());
    }
    let child = spawn_bound_to_parent(&mut cmd).with_context(|| format!("starting {}", role.name()))?;
    Ok(Proc::new(role, None, child))
}

/// Starts an outside command for `role` under `sh -c`, with the run's identity in its
/// environment and its stage set-up in `<out>/exec/<role>.json`.
fn spawn_exec(role: Role, command: &str, run: &RunSpec) -> Result<Proc> {
    let setup = stage_setup(role, run)?;
    let dir = run.opts.out.join("exec");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = dir.join(format!("{}.json", role_key(role)));
    std::fs::write(&file, serde_json::to_string_pretty(&setup)? + "\n")
        .with_context(|| format!("writing {}", file.display()))?;
    let file = std::fs::canonicalize(&file).unwrap_or(file);
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(format!("exec {command}"))
        .env("DP_RUN_NAME", run.run_name)
        .env("DP_IPC_PREFIX", run.ipc.prefix())
        .env("DP_IPC_ROOT", run.ipc.root())
        .env("DP_ROLE", role_key(role))
        .env("DP_STAGE_SETUP", &file)
        .stdin(Stdio::null());
    let child = spawn_bound_to_parent(&mut cmd)
        .with_context(|| format!("starting `{command}` for the {} role", role_key(role)))?;
    Ok(Proc::new(role, Some(command.to_string()), child))
}

/// What an outside stage learns of its run (`$DP_STAGE_SETUP`, a JSON file): the run's
/// identity, the tick grid and, for the observer role, the observer's resolved set-up — built
/// by the same [`ObserverStage::build`] as our own observer process.
fn stage_setup(role: Role, run: &RunSpec) -> Result<serde_json::Value> {
    let opts = run.opts;
    let mut v = serde_json::json!({
        "protocol_version": dp_msgs::layout::PROTOCOL_VERSION,
        "role": role_key(role),
        "run_name": run.run_name,
        "ipc_prefix": run.ipc.prefix(),
        "ipc_root": run.ipc.root().display().to_string(),
        "scenario": run.scenario.display().to_string(),
        "seed": run.seed,
        "ticks": run.ticks,
        "control_dt_s": run.design.control_dt,
        "mode": opts.mode.name(),
        "speed": opts.speed,
    });
    if role == Role::Observer {
        let stage = ObserverStage::build(run.bundle, run.design).map_err(|e| anyhow!(e))?;
        v["observer"] = stage.map_or(serde_json::Value::Null, |o| {
            let s = o.observer.spec();
            // The wind term of eq. 24: Blendermann's coefficients, the areas and the air
            // density, for τ_wind from the wind sensor (null: no wind term).
            let wind = o.observer.wind_model().map(|w| {
                let (b, a) = (&w.coeff.blendermann, &w.areas);
                serde_json::json!({
                    "cd_t": b.cd_t, "cd_l_af_bow": b.cd_l_af_bow, "cd_l_af_stern": b.cd_l_af_stern,
                    "delta": b.delta, "kappa": b.kappa, "rho_air": w.coeff.rho_air,
                    "frontal_area_m2": a.frontal_area_m2, "lateral_area_m2": a.lateral_area_m2,
                    "centroid_height_m": a.centroid_height_m, "centroid_x_m": a.centroid_x_m,
                    "length_overall_m": a.length_overall_m,
                })
            });
            serde_json::json!({
                "m": s.m, "d": s.d, "omega_o": s.omega_o, "lambda": s.lambda,
                "k1": s.k1, "k2": s.k2, "k3": s.k3, "k4": s.k4, "t_b": s.t_b,
                "k5": s.k5, "k5_form": s.k5_form, "q": s.q, "tip_correction": s.tip_correction,
                "attitude_lowpass_s": s.attitude_lowpass_s, "eta_ref": s.eta_ref,
                "crane": s.crane.map(|(tip, l0)| serde_json::json!({"tip": tip, "l0": l0})),
                "bias": s.bias,
                "wind": wind,
                "max_innovation": dp_model::observer::MAX_INNOVATION,
                "max_speed": dp_model::observer::MAX_SPEED,
            })
        });
    }
    Ok(v)
}

/// Checks that every role has a program: our own in `bins`, or an `--exec` command.
pub fn check_programs(bins: &Path, exec: &[(Role, String)]) -> Result<()> {
    for r in Role::PIPELINE {
        let p = bins.join(r.name());
        if !p.is_file() && !exec.iter().any(|(e, _)| *e == r) {
            bail!(
                "cannot find the pipeline program {} (looked in {}; build it with `cargo build --bins`, or set ${BIN_DIR_ENV})",
                r.name(),
                bins.display()
            );
        }
    }
    Ok(())
}
