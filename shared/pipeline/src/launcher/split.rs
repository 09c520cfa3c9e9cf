//! The split run: the pipeline's roles on two hosts, each host's run in its own
//! iceoryx2 domain, the domains joined by a link (the dp CLI starts a dp-bridge over Zenoh).
//!
//! - The **leader** is the side with the plant: it records `timeseries.csv` (its domain gets
//!   every tick channel), sends Start and Stop, and does everything `dp run` does, for its own
//!   roles only ([`super::launch_split`]).
//! - The **follower** ([`follow`]) spawns the other roles, checks its own domain's ports once
//!   they all reported ready, then tells the leader with a `Ready` status of role `Launcher`
//!   (repeated until Start comes); Start and Stop reach its roles through the link. A role of
//!   its own that dies is reported to the leader as a `Failed` status of role `Launcher` naming
//!   it. It writes `split.json` (its outcome and the link's counters), no time series.
//!
//! [`Plan::of`] decides which channels cross and how many ports each domain must have at the
//! barrier: the link's publishers and subscribers stand in for the remote side's.

use super::spawn::{Proc, RunSpec, reap_all, reap_exited, spawn, stopping};
use super::{LaunchOptions, Prepared, STOP_GRACE, prepare};
use anyhow::{Context, Result, anyhow, bail};
use dp_msgs::{Channel, FixedText, ProcessState, Role, RunCommand, RunControl, Status};
use dp_transport::RunIpc;
use dp_transport::ports::{In, Out, Services, Svc, node};
use dp_transport::sys::{SignalFd, describe_exit, signal_name};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// Who publishes each tick channel and which roles subscribe to it (docs/protocol.md); the
/// recorder (on the leader) subscribes to all four.
const TICK: [(Channel, Role, &[Role]); 4] = [
    (
        Channel::Truth,
        Role::Plant,
        &[Role::Sensors, Role::Observer, Role::Controller],
    ),
    (Channel::Meas, Role::Sensors, &[Role::Observer]),
    (Channel::Est, Role::Observer, &[Role::Controller]),
    (Channel::Ctl, Role::Controller, &[Role::Plant, Role::Observer]),
];

/// How often the follower repeats its `Ready` until Start arrives (status is a monitoring
/// channel: one sample may be dropped under congestion).
pub const READY_REPEAT: Duration = Duration::from_millis(200);

/// What one side of a split run carries over the link and expects at the barrier.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// This side's roles.
    pub local: Vec<Role>,
    /// True on the side with the plant (records, sends Start/Stop).
    pub leader: bool,
    /// Channels published here and carried to the other side.
    pub to_link: Vec<Channel>,
    /// Channels carried from the other side and published here by the link.
    pub from_link: Vec<Channel>,
    /// (channel, publishers, subscribers) this domain must have at least at the barrier,
    /// counting the link's ports and the launcher's own.
    pub ports: Vec<(Channel, usize, usize)>,
}

impl Plan {
    /// The plan of the side that runs `local` (a non-empty proper subset of the four roles).
    pub fn of(local: &[Role]) -> Result<Plan> {
        let mut roles: Vec<Role> = Vec::new();
        for &r in local {
            if !Role::PIPELINE.contains(&r) {
                bail!(
                    "--roles: {} is no pipeline role (plant, sensors, observer, controller)",
                    r.name()
                );
            }
            if roles.contains(&r) {
                bail!("--roles: {} is given twice", super::role_key(r));
            }
            roles.push(r);
        }
        if roles.is_empty() {
            bail!("--roles: no role given (plant, sensors, observer, controller)");
        }
        if roles.len() == Role::PIPELINE.len() {
            bail!("--roles: all four roles on one host is no split run: leave out --roles");
        }
        let leader = roles.contains(&Role::Plant);
        let here = |r: &Role| roles.contains(r);
        let (mut to_link, mut from_link, mut ports) = (Vec::new(), Vec::new(), Vec::new());
        for (ch, publisher, subs) in TICK {
            let local_pub = here(&publisher);
            let local_subs = subs.iter().filter(|r| here(r)).count() + usize::from(leader);
            let remote_subs = subs.iter().any(|r| !here(r)) || !leader;
            if local_pub && remote_subs {
                to_link.push(ch);
                ports.push((ch, 1, local_subs + 1));
            } else if local_pub {
                ports.push((ch, 1, local_subs));
            } else if local_subs > 0 {
                from_link.push(ch);
                ports.push((ch, 1, local_subs));
            }
        }
        // Run control: the leader's launcher publishes; every role and each launcher listens.
        if leader {
            to_link.push(Channel::Control);
            ports.push((Channel::Control, 1, roles.len() + 2));
        } else {
            from_link.push(Channel::Control);
            ports.push((Channel::Control, 2, roles.len() + 1));
        }
        // Gains go to the observer (a TUI attaches on the leader, where the telemetry is); the
        // observer's acknowledgements come back to the leader's recorder.
        let observer_here = here(&Role::Observer);
        match (leader, observer_here) {
            (true, false) => {
                to_link.push(Channel::Gains);
                from_link.push(Channel::GainAck);
            }
            (false, true) => {
                from_link.push(Channel::Gains);
                to_link.push(Channel::GainAck);
            }
            _ => {}
        }
        // The follower's roles report to the leader (status, latency histograms).
        if leader {
            from_link.extend([Channel::Status, Channel::Latency]);
        } else {
            to_link.extend([Channel::Status, Channel::Latency]);
        }
        Ok(Plan {
            local: roles,
            leader,
            to_link,
            from_link,
            ports,
        })
    }

    /// The roles on the other side.
    pub fn remote(&self) -> Vec<Role> {
        Role::PIPELINE.into_iter().filter(|r| !self.local.contains(r)).collect()
    }
}

/// Parses `plant,sensors` (for `--roles`).
pub fn parse_roles(s: &str) -> Result<Vec<Role>> {
    s.split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| match t {
            "plant" => Ok(Role::Plant),
            "sensors" => Ok(Role::Sensors),
            "observer" => Ok(Role::Observer),
            "controller" => Ok(Role::Controller),
            other => Err(anyhow!(
                "--roles: unknown role {other:?} (plant, sensors, observer, controller)"
            )),
        })
        .collect()
}

/// The link between the two domains, as the launcher sees it.
pub trait Link {
    /// Why the link failed (the lost peer named), if it did.
    fn fault(&self) -> Option<String>;
    /// Waits until the link fails or the peer leaves, at most `timeout`; true if it did.
    fn wait_gone(&self, timeout: Duration) -> bool;
    /// The link's counters (for `split.json`).
    fn summary(&self) -> serde_json::Value;
}

/// Starts the link once this side's services exist (it opens them).
pub type StartLink<'a> = dyn FnMut(&RunIpc, &Plan) -> Result<Box<dyn Link>> + 'a;

/// After every local role reported ready: each channel has the ports of the plan.
pub fn check_ports(s: &Services, want: &[(Channel, usize, usize)]) -> Result<()> {
    for &(ch, p, sub) in want {
        let (hp, hs) = s.ports(ch);
        if hp < p || hs < sub {
            bail!(
                "start-up barrier: {} has {hp} publishers and {hs} subscribers, expected at least {p} and {sub}",
                ch.name()
            );
        }
    }
    Ok(())
}

/// How the follower's side ended.
pub struct FollowOutcome {
    pub run_name: String,
    pub error: Option<String>,
    /// The last tick its roles handled.
    pub last_tick: Option<u64>,
    pub ticks: u64,
    pub leftovers: Vec<std::path::PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Starting,
    /// Local ports checked; `Ready` sent to the leader until Start.
    Ready,
    Running,
    Stopping,
}

/// The follower's side of a split run: spawns `plan.local`, starts the link, relays readiness
/// and failures to the leader, and stops with it. Writes `<out>/split.json`.
pub fn follow(opts: &LaunchOptions, plan: &Plan, start_link: &mut StartLink) -> Result<FollowOutcome> {
    let sigfd = SignalFd::new(&[libc::SIGCHLD, libc::SIGINT, libc::SIGTERM]).context("creating a signalfd")?;
    if plan.leader {
        bail!("the side with the plant leads the run (dp run --roles with plant)");
    }
    let p = prepare(opts)?;
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    let mut procs: Vec<Proc> = Vec::new();
    let result = follow_run(opts, plan, &p, start_link, &sigfd, &mut procs);
    reap_all(&mut procs);
    if let Err(e) = &p.ipc.remove_leftovers() {
        eprintln!("warning: clean-up of run {:?}: {e:#}", p.run_name);
    }
    let (error, last_tick, link) = match result {
        Ok(Followed {
            run: Ok(()),
            error,
            last_tick,
            link,
        }) => (error, last_tick, link),
        Ok(Followed {
            run: Err(e),
            last_tick,
            link,
            ..
        }) => (Some(format!("{e:#}")), last_tick, link),
        Err(e) => (Some(format!("{e:#}")), None, serde_json::Value::Null),
    };
    let summary = serde_json::json!({
        "side": "follower",
        "run": p.run_name,
        "roles": plan.local.iter().map(|r| super::role_key(*r)).collect::<Vec<_>>(),
        "to_link": plan.to_link.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "from_link": plan.from_link.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "ticks": p.ticks,
        "last_tick": last_tick,
        "error": error,
        "link": link,
    });
    dp_sim::run::write_atomic(
        &opts.out.join("split.json"),
        &(serde_json::to_string_pretty(&summary)? + "\n"),
    )
    .map_err(|e| anyhow!(e))?;
    Ok(FollowOutcome {
        run_name: p.run_name.clone(),
        error,
        last_tick,
        ticks: p.ticks,
        leftovers: p.ipc.leftovers(),
    })
}

/// How the follower's supervision ended: its result, the error it reported, the last tick seen
/// and the link's counters.
struct Followed {
    run: Result<()>,
    error: Option<String>,
    last_tick: Option<u64>,
    link: serde_json::Value,
}

/// The follower's run: its services and ports, the link, its roles, supervised to the end (an
/// error here is one of the set-up).
fn follow_run(
    opts: &LaunchOptions,
    plan: &Plan,
    p: &Prepared,
    start_link: &mut StartLink,
    sigfd: &SignalFd,
    procs: &mut Vec<Proc>,
) -> Result<Followed> {
    let node = node(&p.ipc, Role::Launcher.name(), SignalHandlingMode::Disabled)?;
    let services = Services::create(&node)?;
    let status_in = In::<Status>::open(&node, Channel::Status, true)?;
    let control_in = In::<RunControl>::open(&node, Channel::Control, true)?;
    let control = Out::<RunControl>::open(&node, Channel::Control)?;
    let status = Out::<Status>::open(&node, Channel::Status)?;
    let link = start_link(&p.ipc, plan)?;
    let spec = spec(opts, p);
    for &role in &plan.local {
        procs.push(spawn(role, &spec)?);
    }
    let mut f = Follower {
        plan,
        procs,
        services: &services,
        status_in: &status_in,
        control_in: &control_in,
        control: &control,
        status: &status,
        link: link.as_ref(),
        phase: Phase::Starting,
        error: None,
        stop_deadline: None,
        last_tick: None,
        started: Instant::now(),
        next_ready: Instant::now(),
    };
    let r = f.run(sigfd);
    if f.error.is_some() {
        // The `Failed` status naming the cause is on its way to the leader, which stops and
        // leaves: wait for that (at most 1 s) so the link does not close before it crosses.
        link.wait_gone(Duration::from_secs(1));
    }
    let last_tick = f.last_tick;
    let error = f.error.take();
    reap_all(f.procs);
    let summary = link.summary();
    drop(link);
    Ok(Followed {
        run: r,
        error,
        last_tick,
        link: summary,
    })
}

pub(super) fn spec<'a>(opts: &'a LaunchOptions, p: &'a Prepared) -> RunSpec<'a> {
    RunSpec {
        opts,
        bundle: &p.bundle,
        design: &p.design,
        run_name: &p.run_name,
        ipc: &p.ipc,
        scenario: &p.scenario,
        gains: p.gains.as_deref(),
        data_dir: p.data_dir.as_deref(),
        bins: &p.bins,
        seed: p.seed,
        ticks: p.ticks,
    }
}

struct Follower<'a> {
    plan: &'a Plan,
    procs: &'a mut Vec<Proc>,
    services: &'a Services,
    status_in: &'a In<Status>,
    control_in: &'a In<RunControl>,
    control: &'a Out<RunControl>,
    status: &'a Out<Status>,
    link: &'a dyn Link,
    phase: Phase,
    error: Option<String>,
    stop_deadline: Option<Instant>,
    last_tick: Option<u64>,
    started: Instant,
    next_ready: Instant,
}

impl Follower<'_> {
    fn run(&mut self, sigfd: &SignalFd) -> Result<()> {
        let ws = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| anyhow!("creating the launcher's WaitSet: {e:?}"))?;
        let sig_guard = ws
            .attach_notification(sigfd)
            .map_err(|e| anyhow!("attaching the signalfd: {e:?}"))?;
        let listeners = [
            self.status_in.listener().expect("wakes"),
            self.control_in.listener().expect("wakes"),
        ];
        let mut guards = Vec::new();
        for l in listeners {
            guards.push((
                ws.attach_notification(l)
                    .map_err(|e| anyhow!("attaching a listener: {e:?}"))?,
                l,
            ));
        }
        loop {
            let mut signals = Vec::new();
            // The link's fault is read on each turn (it wakes no listener): while the run goes,
            // a turn every 10 ms keeps the cut link's notice at the lease + 10 ms.
            let turn = match self.phase {
                Phase::Running => Duration::from_millis(10),
                _ => Duration::from_millis(50),
            };
            ws.wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&sig_guard) {
                        signals.extend(sigfd.drain());
                    }
                    for (g, l) in &guards {
                        if id.has_event_from(g) {
                            let _ = l.try_wait(|_| {});
                        }
                    }
                    CallbackProgression::Continue
                },
                turn,
            )
            .map_err(|e| anyhow!("waiting in the launcher's WaitSet: {e:?}"))?;
            for &s in &signals {
                if (s == libc::SIGINT || s == libc::SIGTERM) && self.phase != Phase::Stopping {
                    eprintln!("dp run: {} received: stopping this host's roles", signal_name(s));
                    self.fail(format!("interrupted by {}", signal_name(s)))?;
                }
            }
            self.reap()?;
            self.read()?;
            if self.step()? {
                return Ok(());
            }
        }
    }

    /// Records the first failure, tells the leader (a `Failed` status of role `Launcher`),
    /// and stops this host's roles.
    fn fail(&mut self, msg: String) -> Result<()> {
        if self.error.is_none() {
            let _ = self.status.send(Status {
                role: Role::Launcher,
                pid: std::process::id(),
                state: ProcessState::Failed,
                tick: self.last_tick.unwrap_or(0),
                overruns: 0,
                message: FixedText::new(&format!("host {}: {msg}", host())),
            });
            self.error = Some(msg);
        }
        self.stop()
    }

    fn stop(&mut self) -> Result<()> {
        if self.phase != Phase::Stopping {
            self.phase = Phase::Stopping;
            self.stop_deadline = Some(Instant::now() + STOP_GRACE);
            self.control.update_connections()?;
            self.control.send(RunControl {
                seq: u64::MAX,
                command: RunCommand::Stop,
                value: 0.0,
            })?;
        }
        Ok(())
    }

    fn reap(&mut self) -> Result<()> {
        reap_exited(self.procs)
    }

    fn read(&mut self) -> Result<()> {
        let (procs, last) = (&mut *self.procs, &mut self.last_tick);
        self.status_in.drain(|s| {
            // A status with codes no variant has (an outside process's) is not matched on.
            if s.check().is_err() {
                return;
            }
            if let Some(p) = procs.iter_mut().find(|p| p.role == s.role) {
                match s.state {
                    ProcessState::Ready => p.ready = true,
                    ProcessState::Failed => p.failed = Some(s.message.as_str().to_string()),
                    ProcessState::Running | ProcessState::Finished | ProcessState::Degraded => {
                        *last = Some(last.map_or(s.tick, |t: u64| t.max(s.tick)));
                    }
                    _ => {}
                }
            }
        })?;
        let mut start = false;
        let mut stop = false;
        self.control_in.drain(|c| match c.command {
            RunCommand::Start => start = true,
            RunCommand::Stop if c.seq != u64::MAX => stop = true,
            _ => {}
        })?;
        if start && matches!(self.phase, Phase::Starting | Phase::Ready) {
            self.phase = Phase::Running;
        }
        if stop && self.phase != Phase::Stopping {
            // From the leader: the roles got the same Stop.
            self.phase = Phase::Stopping;
            self.stop_deadline = Some(Instant::now() + STOP_GRACE);
        }
        Ok(())
    }

    /// The phase's checks; true when every local role has left.
    fn step(&mut self) -> Result<bool> {
        if self.phase != Phase::Stopping {
            if let Some(p) = self.procs.iter().find(|p| p.exit.is_some()) {
                let why = p
                    .failed
                    .clone()
                    .map(|m| format!(" after reporting: {m}"))
                    .unwrap_or_default();
                let msg = format!("{} {}{why}", p.name(), describe_exit(p.exit.as_ref().expect("exited")));
                eprintln!("dp run: {msg}");
                self.fail(msg)?;
            } else if let Some(f) = self.link.fault() {
                let msg = format!("the link to the leading host failed: {f}");
                eprintln!("dp run: {msg}");
                self.fail(msg)?;
            } else if let Some(p) = self
                .procs
                .iter()
                .find(|p| p.failed.is_some() && p.role != Role::Observer)
            {
                let msg = format!("{} failed: {}", p.name(), p.failed.clone().unwrap_or_default());
                eprintln!("dp run: {msg}");
                self.fail(msg)?;
            }
        }
        match self.phase {
            Phase::Starting => {
                if self.procs.iter().all(|p| p.ready) {
                    check_ports(self.services, &self.plan.ports)?;
                    self.phase = Phase::Ready;
                } else if self.started.elapsed() > super::READY_TIMEOUT {
                    let waiting: Vec<String> = self.procs.iter().filter(|p| !p.ready).map(Proc::name).collect();
                    self.fail(format!(
                        "start-up barrier: no ready report within {} s from {}",
                        super::READY_TIMEOUT.as_secs(),
                        waiting.join(", ")
                    ))?;
                }
            }
            Phase::Ready => {
                if Instant::now() >= self.next_ready {
                    self.next_ready = Instant::now() + READY_REPEAT;
                    let roles: Vec<&str> = self.plan.local.iter().map(|r| super::role_key(*r)).collect();
                    self.status.send(Status {
                        role: Role::Launcher,
                        pid: std::process::id(),
                        state: ProcessState::Ready,
                        tick: 0,
                        overruns: 0,
                        message: FixedText::new(&format!("host {}: {} ready", host(), roles.join(", "))),
                    })?;
                }
            }
            Phase::Running => {}
            Phase::Stopping => {
                if stopping(self.procs, &mut self.stop_deadline) {
                    return Ok(true);
                }
            }
        }
        Ok(false)
    }
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn find(p: &Plan, ch: Channel) -> (usize, usize) {
        p.ports.iter().find(|x| x.0 == ch).map(|x| (x.1, x.2)).unwrap_or((0, 0))
    }

    #[test]
    fn the_usual_split_carries_each_channel_one_way_and_counts_the_link_ports() {
        let a = Plan::of(&[Role::Plant, Role::Sensors]).unwrap();
        let b = Plan::of(&[Role::Observer, Role::Controller]).unwrap();
        assert!(a.leader && !b.leader);
        for ch in &a.to_link {
            assert!(
                b.from_link.contains(ch),
                "{} leaves A but is not taken in by B",
                ch.name()
            );
        }
        for ch in &b.to_link {
            assert!(
                a.from_link.contains(ch),
                "{} leaves B but is not taken in by A",
                ch.name()
            );
        }
        assert_eq!(a.to_link.len(), b.from_link.len());
        assert_eq!(b.to_link.len(), a.from_link.len());
        // A: truth -> sensors, recorder, link; B: truth from the link -> observer, controller.
        assert_eq!(find(&a, Channel::Truth), (1, 3));
        assert_eq!(find(&b, Channel::Truth), (1, 2));
        assert_eq!(find(&a, Channel::Meas), (1, 2));
        assert_eq!(find(&b, Channel::Meas), (1, 1));
        assert_eq!(find(&a, Channel::Est), (1, 1));
        assert_eq!(find(&b, Channel::Est), (1, 2));
        assert_eq!(find(&a, Channel::Ctl), (1, 2));
        assert_eq!(find(&b, Channel::Ctl), (1, 2));
        assert_eq!(find(&a, Channel::Control), (1, 4));
        assert_eq!(find(&b, Channel::Control), (2, 3));
        // Each side's counts plus the other's, minus the link's stand-ins, are the one-host
        // barrier's (docs/protocol.md): truth 1/4, measurement 1/2, estimate 1/2, command 1/3.
        for (ch, subs) in [
            (Channel::Truth, 4),
            (Channel::Meas, 2),
            (Channel::Est, 2),
            (Channel::Ctl, 3),
        ] {
            let (sa, sb) = (find(&a, ch).1, find(&b, ch).1);
            let stand_ins = usize::from(a.to_link.contains(&ch)) + usize::from(b.to_link.contains(&ch));
            assert_eq!(sa + sb - stand_ins, subs, "{}", ch.name());
        }
    }

    #[test]
    fn bad_role_lists_are_refused_with_the_flag_named() {
        assert!(parse_roles("plant,rudder").unwrap_err().to_string().contains("--roles"));
        assert!(Plan::of(&Role::PIPELINE).unwrap_err().to_string().contains("no split"));
        assert!(Plan::of(&[]).is_err());
        assert!(Plan::of(&[Role::Plant, Role::Plant]).is_err());
    }
}
