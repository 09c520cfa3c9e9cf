//! The split run: `dp run --roles plant,sensors` (host A, listens) and `dp run
//! --roles observer,controller` (host B, connects) on one machine, in two iceoryx2 domains
//! (two `--name`s, so two prefixes and two roots) joined only through Zenoh over loopback, with
//! the credentials `dp zenoh-certs` writes: mutual TLS + user/password, or user/password over
//! tcp/. Lockstep is byte-identical to `dp simulate`; paced 60 s at 10x overruns no more than
//! the one-host run; host B killed is noticed by host A, which stops naming it and keeps its rows.
//! Host B interrupted (SIGTERM) stops both sides in order, named; host A killed is noticed by
//! host B within 1 s. A veth pair between two network namespaces: the byte-identity again, and
//! the pair cut mid-run (`ip link set down`) noticed on both sides within 1 s, where the test
//! may make one (root and `ip netns`), otherwise skipped with the reason printed.

mod pipeline_support;

use pipeline_support::*;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The Zenoh configs `dp zenoh-certs DIR --address ADDR` writes: (listen, connect) for TLS and
/// (listen, connect) for tcp/ with user/password.
struct Certs {
    tls: (PathBuf, PathBuf),
    tcp: (PathBuf, PathBuf),
}

fn certs(dir: &Path, addr: &str) -> Certs {
    let (o, _) = dp_cmd(&["zenoh-certs", dir.to_str().unwrap(), "--address", addr]);
    assert_success(&o, "dp zenoh-certs");
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let f = |n: &str| {
        let p = dir.canonicalize().unwrap().join(n);
        assert!(
            out.contains(&p.display().to_string()),
            "dp zenoh-certs does not name {n}:\n{out}"
        );
        assert!(p.is_file(), "{} missing", p.display());
        p
    };
    Certs {
        tls: (f("listen.json5"), f("connect.json5")),
        tcp: (f("listen-tcp.json5"), f("connect-tcp.json5")),
    }
}

fn simulate(out: &Path, duration: &str) {
    let (o, _) = dp_cmd(&[
        "simulate",
        ss2().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--duration",
        duration,
        "--no-plots",
    ]);
    assert_success(&o, "dp simulate");
}

/// The two sides' command lines: A with the plant and sensors (records), B with the rest.
struct Split {
    a_name: String,
    b_name: String,
    link: String,
    a_out: PathBuf,
    b_out: PathBuf,
}

impl Split {
    fn new(tmp: &Path, tag: &str) -> Self {
        Split {
            a_name: unique(&format!("{tag}-a")),
            b_name: unique(&format!("{tag}-b")),
            link: unique(tag),
            a_out: tmp.join(format!("{tag}-a")),
            b_out: tmp.join(format!("{tag}-b")),
        }
    }

    fn args(&self, a: bool, config: &Path, endpoint: &str, extra: &[&str]) -> Vec<String> {
        let (name, out, roles, flag) = if a {
            (&self.a_name, &self.a_out, "plant,sensors", "--zenoh-listen")
        } else {
            (&self.b_name, &self.b_out, "observer,controller", "--zenoh-connect")
        };
        let mut v: Vec<String> = [
            "run",
            ss2().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
            "--name",
            name,
            "--zenoh-run",
            &self.link,
            "--roles",
            roles,
            flag,
            endpoint,
            "--zenoh-config",
            config.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    }

    /// Starts A then B; returns both children.
    fn start(&self, c: (&Path, &Path), endpoint: &str, extra: &[&str]) -> (std::process::Child, std::process::Child) {
        let a_args = self.args(true, c.0, endpoint, extra);
        let b_args = self.args(false, c.1, endpoint, extra);
        let a = spawn_dp(&a_args.iter().map(String::as_str).collect::<Vec<_>>());
        let b = spawn_dp(&b_args.iter().map(String::as_str).collect::<Vec<_>>());
        (a, b)
    }

    /// Waits for both sides; their stderr.
    fn finish(&self, mut a: std::process::Child, mut b: std::process::Child, timeout: Duration) -> (String, String) {
        let sa = wait_timeout(&mut a, timeout);
        let sb = wait_timeout(&mut b, Duration::from_secs(5));
        let (ea, eb) = (read_stderr(&mut a), read_stderr(&mut b));
        for (s, c, who) in [(sa, &mut a, "A"), (sb, &mut b, "B")] {
            if s.is_none() {
                let _ = c.kill();
                let _ = c.wait();
                panic!("side {who} did not end in time\nA:\n{ea}\nB:\n{eb}");
            }
        }
        assert!(sa.unwrap().success(), "side A failed:\n{ea}\nB:\n{eb}");
        assert!(sb.unwrap().success(), "side B failed:\n{eb}\nA:\n{ea}");
        (ea, eb)
    }

    fn assert_clean(&self) {
        assert_clean(&self.a_name);
        assert_clean(&self.b_name);
    }
}

fn json(p: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// What both sides' split.json must say after a complete run of `ticks`.
fn assert_split_files(s: &Split, ticks: u64) {
    let a = json(&s.a_out.join("split.json"));
    let b = json(&s.b_out.join("split.json"));
    assert_eq!(a["side"], "leader", "{a}");
    assert_eq!(b["side"], "follower", "{b}");
    assert_eq!(b["error"], serde_json::Value::Null, "{b}");
    assert_eq!(b["last_tick"].as_u64(), Some(ticks - 1), "{b}");
    // Every tick's truth and measurement left A and reached B, every estimate and command the
    // other way; no lossless sample reached an iceoryx2 domain without a subscriber.
    for (side, dir, ch) in [
        (&a, "to_zenoh", "dp/truth"),
        (&a, "to_zenoh", "dp/measurement"),
        (&b, "from_zenoh", "dp/truth"),
        (&b, "to_zenoh", "dp/estimate"),
        (&b, "to_zenoh", "dp/command"),
        (&a, "from_zenoh", "dp/command"),
    ] {
        assert_eq!(side["link"][dir][ch].as_u64(), Some(ticks), "{dir} {ch}: {side}");
    }
    assert_eq!(a["link"]["lossless_undelivered"], 0, "{a}");
    assert_eq!(b["link"]["lossless_undelivered"], 0, "{b}");
}

#[test]
fn split_lockstep_run_over_mutual_tls_is_byte_identical_to_simulate() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let addr = format!("127.0.0.1:{}", dp_bridge::bench::free_port().unwrap());
    let c = certs(&tmp.path().join("certs"), &addr);
    let sim = tmp.path().join("simulate");
    simulate(&sim, "60");
    let s = Split::new(tmp.path(), "ls");
    let t0 = Instant::now();
    let (a, b) = s.start((&c.tls.0, &c.tls.1), &format!("quic/{addr}"), &["--duration", "60"]);
    let (ea, eb) = s.finish(a, b, Duration::from_secs(60));
    eprintln!(
        "split lockstep 60 s of SS2 over TLS: {:.2} s wall",
        t0.elapsed().as_secs_f64()
    );
    assert!(
        ea.contains("mutual TLS"),
        "A does not say how the link is authenticated:\n{ea}"
    );
    assert!(
        csv_bytes(&s.a_out) == csv_bytes(&sim),
        "the split run's timeseries.csv differs from dp simulate's"
    );
    assert_eq!(
        metrics_text_without_wall_clock(&s.a_out),
        metrics_text_without_wall_clock(&sim)
    );
    assert!(!s.b_out.join("timeseries.csv").exists(), "host B records nothing: {eb}");
    assert_split_files(&s, 600);
    s.assert_clean();
}

/// Time the machine itself stood still while a run went on, which no link can be blamed for:
/// the hypervisor's steal time (/proc/stat, both CPUs) and the gaps of a thread that sleeps 1 ms
/// at a time (a stall of the whole guest — a vCPU pause, a host-side throttle — shows there
/// whether or not the guest's kernel counts it as steal).
struct StallWatch {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<(Duration, Duration)>,
    steal0: u64,
}

/// Steal time of all CPUs so far (USER_HZ ticks, 10 ms each); 0 where /proc/stat has none.
fn steal_ticks() -> u64 {
    std::fs::read_to_string("/proc/stat")
        .ok()
        .and_then(|t| t.lines().next().map(str::to_owned))
        .and_then(|l| l.split_whitespace().nth(8).and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

/// The watcher's sleep.
const SLEEP: Duration = Duration::from_millis(1);
/// A wake-up later than this after its sleep counts as a stall (a timer wake-up on these guests is
/// late by 0.1–0.3 ms at worst in a quiet run).
const STALL_GAP: Duration = Duration::from_millis(5);

impl StallWatch {
    fn start() -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let (mut stalled, mut longest) = (Duration::ZERO, Duration::ZERO);
            let mut last = Instant::now();
            while !flag.load(Ordering::Relaxed) {
                std::thread::sleep(SLEEP);
                let now = Instant::now();
                // What the wake-up came later than the sleep asked.
                let gap = (now - last).saturating_sub(SLEEP);
                if gap > STALL_GAP {
                    stalled += gap;
                    longest = longest.max(gap);
                }
                last = now;
            }
            (stalled, longest)
        });
        Self {
            stop,
            thread,
            steal0: steal_ticks(),
        }
    }

    /// (the watcher's stalls summed, its longest — each beyond the sleep it asked — and the steal
    /// time) since the start.
    fn finish(self) -> (Duration, Duration, Duration) {
        self.stop.store(true, Ordering::Relaxed);
        let (stalled, longest) = self.thread.join().unwrap();
        let steal = Duration::from_millis(10 * steal_ticks().saturating_sub(self.steal0));
        (stalled, longest, steal)
    }
}

/// Overruns of the split run beyond the one-host run's: 1 % of the 600 ticks. At 10x a tick
/// has 10 ms of wall time and the two Zenoh crossings per tick (truth + measurement out,
/// estimate + command back) take well under 1 ms on loopback, so the link itself adds none;
/// what it can add is a scheduling hiccup of the two extra bridge threads on this 2-core
/// machine shared with builds — a handful of ticks, not the hundreds a link that could not
/// keep up would cost. On top of them, the ticks the machine's own stalls during the split run
/// can explain ([`StallWatch`]): on the absolute release grid a stall of S late-releases the
/// next S / period ticks, so each period of stolen or stalled time allows one more overrun (a CI
/// run once had 280 with 5 on the one host: a stall of ~2.8 s, the whole guest's or the link's —
/// this tells which).
const EXTRA_OVERRUNS: u64 = 6;

#[test]
fn split_paced_run_at_10x_overruns_no_more_than_the_one_host_run() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let addr = format!("127.0.0.1:{}", dp_bridge::bench::free_port().unwrap());
    let c = certs(&tmp.path().join("certs"), &addr);
    let paced = ["--duration", "60", "--mode", "paced", "--speed", "10"];
    let local = tmp.path().join("local");
    let local_name = unique("pc-local");
    let scenario = ss2();
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--out",
        local.to_str().unwrap(),
        "--no-plots",
        "--name",
        &local_name,
    ];
    args.extend(paced);
    let (o, t_local) = dp_cmd(&args);
    assert_success(&o, "the one-host paced run");
    let local_overruns = metrics(&local)["wall_clock"]["overruns"].as_u64().unwrap();
    let local_lines = overrun_lines(&stderr(&o));

    let s = Split::new(tmp.path(), "pc");
    let t0 = Instant::now();
    let watch = StallWatch::start();
    let (a, b) = s.start((&c.tls.0, &c.tls.1), &format!("quic/{addr}"), &paced);
    let (ea, eb) = s.finish(a, b, Duration::from_secs(60));
    let (stalled, longest, steal) = watch.finish();
    let t_split = t0.elapsed();
    let m = metrics(&s.a_out);
    let overruns = m["wall_clock"]["overruns"].as_u64().unwrap();
    // 10x: a tick's wall period is 10 ms.
    let period = Duration::from_millis(10);
    let machine = ((stalled + steal).as_nanos() / period.as_nanos()) as u64;
    eprintln!(
        "paced 60 s at 10x: one host {:.2} s wall, {local_overruns} overruns; split {:.2} s wall, {overruns} overruns; \
         the machine stood still {:.0} ms (stalls of a 1 ms sleeper, longest {:.0} ms) + {:.0} ms stolen",
        t_local.as_secs_f64(),
        t_split.as_secs_f64(),
        stalled.as_secs_f64() * 1e3,
        longest.as_secs_f64() * 1e3,
        steal.as_secs_f64() * 1e3
    );
    assert_eq!(m["complete"], true, "{m}");
    assert!(
        overruns <= local_overruns + EXTRA_OVERRUNS + machine,
        "split {overruns} overruns, one host {local_overruns} (+{EXTRA_OVERRUNS} allowed, +{machine} for the \
         machine's {:.0} ms of stalls and steal)\n\
         the split's first overruns (A):\n{}\nthe one host's:\n{local_lines}\n\
         A's split.json: {}\nB's split.json: {}\nB's stderr:\n{eb}",
        (stalled + steal).as_secs_f64() * 1e3,
        overrun_lines(&ea),
        std::fs::read_to_string(s.a_out.join("split.json")).unwrap_or_default(),
        std::fs::read_to_string(s.b_out.join("split.json")).unwrap_or_default(),
    );
    // Paced at 10x: 60 s simulated in about 6 s of the run (the split's start-up adds the
    // Zenoh connection, at most a few s).
    let run_s = m["wall_clock"]["seconds"].as_f64().unwrap();
    assert!(
        (5.9..7.0).contains(&run_s),
        "the paced split run took {run_s:.2} s, expected ~6 s"
    );
    // The same values as the one-host paced run (pacing changes when, not what).
    assert!(
        csv_bytes(&s.a_out) == csv_bytes(&local),
        "paced split and one-host rows differ"
    );
    assert_split_files(&s, 600);
    s.assert_clean();
}

/// The pacer's overrun lines of a run's stderr (the first ten, each with how late its tick was
/// released): a stall shows as consecutive ticks ever later, a slow link as scattered ones.
fn overrun_lines(stderr: &str) -> String {
    stderr
        .lines()
        .filter(|l| l.contains(": overrun "))
        .collect::<Vec<_>>()
        .join("\n")
}

/// A paced split run of 60 s at 10x on loopback (`quic/` with mutual TLS, or `tcp/` with
/// user/password) just started, and the `dp simulate` run of the same 60 s to hold its rows to.
struct PacedSplit {
    tmp: tempfile::TempDir,
    reference: PathBuf,
    s: Split,
    a: Child,
    b: Child,
}

fn paced_split(tag: &str, quic: bool) -> PacedSplit {
    let tmp = tempfile::tempdir().unwrap();
    let addr = format!("127.0.0.1:{}", dp_bridge::bench::free_port().unwrap());
    let c = certs(&tmp.path().join("certs"), &addr);
    let reference = tmp.path().join("reference");
    simulate(&reference, "60");
    let s = Split::new(tmp.path(), tag);
    let (files, endpoint) = if quic {
        (&c.tls, format!("quic/{addr}"))
    } else {
        (&c.tcp, format!("tcp/{addr}"))
    };
    let (a, b) = s.start(
        (&files.0, &files.1),
        &endpoint,
        &["--duration", "60", "--mode", "paced", "--speed", "10"],
    );
    PacedSplit {
        tmp,
        reference,
        s,
        a,
        b,
    }
}

#[test]
fn host_b_killed_is_noticed_by_host_a_which_stops_naming_it_and_keeps_its_rows() {
    let _serial = serial();
    let PacedSplit {
        tmp,
        reference,
        s,
        mut a,
        mut b,
    } = paced_split("kb", false);
    wait_rows(&s.a_out, 50, Duration::from_secs(30));
    let b_kids = children_of(b.id());
    assert_eq!(
        b_kids.iter().filter(|(_, n)| n.starts_with("dp-")).count(),
        2,
        "host B runs two roles: {b_kids:?}"
    );
    kill(b.id(), libc::SIGKILL);
    let killed = Instant::now();
    b.wait().unwrap();
    let st = wait_timeout(&mut a, Duration::from_secs(10));
    let took = killed.elapsed();
    let err = read_stderr(&mut a);
    let st = st.unwrap_or_else(|| panic!("host A did not stop after host B was killed:\n{err}"));
    eprintln!("host B killed: host A stopped {:.0} ms later", took.as_secs_f64() * 1e3);
    assert!(!st.success(), "host A must fail the run:\n{err}");
    // Noticed (and the whole run stopped, files written) within 1 s: noticing comes first.
    assert!(took < Duration::from_secs(1), "host A took {took:?} to stop:\n{err}");
    assert!(
        err.contains("lost the other side of the split run (observer, controller)")
            && err.contains("observer,controller")
            && err.contains("is gone"),
        "host A does not name the lost peer:\n{err}"
    );
    // Every row written is kept: whole rows, consecutive ticks, the reference's values.
    assert_rows_kept(&s.a_out, &reference, 50);
    // Host B's roles died with its dp run; host A left nothing behind.
    assert_gone(&b_kids, Duration::from_secs(2));
    assert_clean(&s.a_name);
    // A process killed with SIGKILL cleans nothing up: host B's next run of that name removes
    // the stale files (as on one host, tests/pipeline_faults.rs), and leaves none itself.
    next_run_cleans_up(tmp.path(), &s.b_name);
}

#[test]
fn a_role_failing_on_host_b_stops_host_a_naming_it() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let addr = format!("127.0.0.1:{}", dp_bridge::bench::free_port().unwrap());
    let c = certs(&tmp.path().join("certs"), &addr);
    let s = Split::new(tmp.path(), "fb");
    let a_args = s.args(true, &c.tcp.0, &format!("tcp/{addr}"), &["--duration", "60"]);
    let b_args = s.args(
        false,
        &c.tcp.1,
        &format!("tcp/{addr}"),
        &["--duration", "60", "--fail-at-tick", "controller:100"],
    );
    let mut a = spawn_dp(&a_args.iter().map(String::as_str).collect::<Vec<_>>());
    let mut b = spawn_dp(&b_args.iter().map(String::as_str).collect::<Vec<_>>());
    let sa = wait_timeout(&mut a, Duration::from_secs(60)).expect("host A ends");
    let sb = wait_timeout(&mut b, Duration::from_secs(10)).expect("host B ends");
    let (ea, eb) = (read_stderr(&mut a), read_stderr(&mut b));
    assert!(!sa.success() && !sb.success(), "both sides fail:\nA:\n{ea}\nB:\n{eb}");
    assert!(
        ea.contains("the other side of the split run (observer, controller) failed")
            && ea.contains("dp-controller (pid"),
        "host A does not name host B's failed role:\n{ea}\nB:\n{eb}"
    );
    // The controller panics in tick 100: tick 100's command never comes, rows 0..=99 are kept.
    assert_eq!(assert_whole_rows(&s.a_out), 100, "A:\n{ea}");
    let b_json = json(&s.b_out.join("split.json"));
    assert!(
        b_json["error"].as_str().unwrap_or("").contains("dp-controller"),
        "{b_json}"
    );
    s.assert_clean();
}

#[test]
fn a_split_run_without_credentials_or_with_a_bad_role_list_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let scenario = ss2();
    let base = [
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--name",
        "refused",
    ];
    let mut args = base.to_vec();
    args.extend(["--roles", "plant,sensors", "--zenoh-listen", "tcp/127.0.0.1:7"]);
    let (o, _) = dp_cmd(&args);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--zenoh-config"), "{}", stderr(&o));
    let mut args = base.to_vec();
    args.extend(["--roles", "plant,rudder", "--zenoh-config", "x.json5"]);
    let (o, _) = dp_cmd(&args);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("unknown role \"rudder\""), "{}", stderr(&o));
    // A Zenoh config without authentication: the bridge refuses to start.
    let plain = tmp.path().join("plain.json5");
    std::fs::write(
        &plain,
        "{ mode: \"peer\", listen: { endpoints: [\"tcp/127.0.0.1:0\"] } }\n",
    )
    .unwrap();
    let mut args = base.to_vec();
    args.extend(["--roles", "plant,sensors", "--zenoh-config", plain.to_str().unwrap()]);
    let (o, _) = dp_cmd(&args);
    assert!(!o.status.success());
    assert!(stderr(&o).to_lowercase().contains("auth"), "{}", stderr(&o));
    assert_clean("refused");
}

/// Runs `ip` (or another command); Err with its stderr.
fn sh(cmd: &[&str]) -> Result<String, String> {
    let o = Command::new(cmd[0])
        .args(&cmd[1..])
        .output()
        .map_err(|e| format!("{cmd:?}: {e}"))?;
    if o.status.success() {
        Ok(String::from_utf8_lossy(&o.stdout).into_owned())
    } else {
        Err(format!("{cmd:?}: {}", String::from_utf8_lossy(&o.stderr).trim()))
    }
}

/// Two network namespaces joined by a veth pair (10.77.x.1 and .2), removed on drop.
struct Netns {
    a: String,
    b: String,
}

impl Netns {
    fn new(tag: &str, subnet: u8) -> Result<Self, String> {
        let (a, b) = (format!("dpa{tag}"), format!("dpb{tag}"));
        let n = Netns {
            a: a.clone(),
            b: b.clone(),
        };
        sh(&["ip", "netns", "add", &a])?;
        sh(&["ip", "netns", "add", &b])?;
        let (va, vb) = (format!("va{tag}"), format!("vb{tag}"));
        sh(&["ip", "link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        sh(&["ip", "link", "set", &va, "netns", &a])?;
        sh(&["ip", "link", "set", &vb, "netns", &b])?;
        let ipa = format!("10.77.{subnet}.1/24");
        let ipb = format!("10.77.{subnet}.2/24");
        sh(&["ip", "-n", &a, "addr", "add", &ipa, "dev", &va])?;
        sh(&["ip", "-n", &b, "addr", "add", &ipb, "dev", &vb])?;
        for (ns, v) in [(&a, &va), (&b, &vb)] {
            sh(&["ip", "-n", ns, "link", "set", v, "up"])?;
            sh(&["ip", "-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(n)
    }
}

/// Two namespaces with a veth pair, certificates for host A's address in `tmp/certs` (listen,
/// connect), and A's `quic/` endpoint; None (with the reason printed) where the test may not
/// make them (not root, no `ip netns`).
struct NetnsSplit {
    ns: Netns,
    /// host A's end of the pair.
    veth_a: String,
    listen: PathBuf,
    connect: PathBuf,
    endpoint: String,
}

impl NetnsSplit {
    fn new(tag: &str, subnet: u8, tmp: &Path) -> Option<Self> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            eprintln!("SKIPPED: two network namespaces and a veth pair need root");
            return None;
        }
        let ns = match Netns::new(tag, subnet) {
            Ok(n) => n,
            Err(e) => {
                eprintln!("SKIPPED: cannot make two network namespaces with a veth pair here: {e}");
                return None;
            }
        };
        let addr = format!("10.77.{subnet}.1:7447");
        let dir = tmp.join("certs");
        let (o, _) = dp_cmd(&[
            "zenoh-certs",
            dir.to_str().unwrap(),
            "--address",
            &addr,
            "--san",
            &format!("10.77.{subnet}.1"),
        ]);
        assert_success(&o, "dp zenoh-certs");
        let dir = dir.canonicalize().unwrap();
        Some(NetnsSplit {
            ns,
            veth_a: format!("va{tag}"),
            listen: dir.join("listen.json5"),
            connect: dir.join("connect.json5"),
            endpoint: format!("quic/{addr}"),
        })
    }

    /// Starts both sides of `s`, A in the first namespace, B in the second.
    fn start(&self, s: &Split, extra: &[&str]) -> (Child, Child) {
        let inside = |ns: &str, args: &[String]| {
            Command::new("ip")
                .args(["netns", "exec", ns, dp()])
                .args(args)
                .current_dir(workspace())
                .stdin(std::process::Stdio::null())
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("ip netns exec dp")
        };
        let a = inside(&self.ns.a, &s.args(true, &self.listen, &self.endpoint, extra));
        let b = inside(&self.ns.b, &s.args(false, &self.connect, &self.endpoint, extra));
        (a, b)
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = sh(&["ip", "netns", "del", &self.a]);
        let _ = sh(&["ip", "netns", "del", &self.b]);
    }
}

#[test]
fn split_lockstep_run_across_a_veth_pair_between_two_namespaces_is_byte_identical() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let tag = format!("{}", std::process::id() % 10000);
    let Some(net) = NetnsSplit::new(&tag, (std::process::id() % 200) as u8 + 20, tmp.path()) else {
        return;
    };
    let sim = tmp.path().join("simulate");
    simulate(&sim, "30");
    let s = Split::new(tmp.path(), "ns");
    let (a, b) = net.start(&s, &["--duration", "30"]);
    s.finish(a, b, Duration::from_secs(60));
    assert!(
        csv_bytes(&s.a_out) == csv_bytes(&sim),
        "the split run across the veth pair differs from dp simulate"
    );
    assert_split_files(&s, 300);
    s.assert_clean();
}

/// A child's stderr read line by line as it comes (in a thread), each line stamped with the
/// instant it arrived: the supervisors print the line naming a fault when they notice it, so
/// the stamp tells when that was.
struct Stamped(Arc<Mutex<Vec<(Instant, String)>>>);

impl Stamped {
    fn follow(c: &mut Child) -> Self {
        let err = c.stderr.take().expect("stderr is piped");
        let v = Arc::new(Mutex::new(Vec::new()));
        let w = v.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(err).lines() {
                let Ok(l) = line else { break };
                w.lock().unwrap().push((Instant::now(), l));
            }
        });
        Stamped(v)
    }

    /// When the first line containing `pat` arrived.
    fn first(&self, pat: &str) -> Option<Instant> {
        self.0
            .lock()
            .unwrap()
            .iter()
            .find(|(_, l)| l.contains(pat))
            .map(|(t, _)| *t)
    }

    fn text(&self) -> String {
        let v = self.0.lock().unwrap();
        v.iter().map(|(_, l)| l.as_str()).collect::<Vec<_>>().join("\n")
    }
}

/// A short one-host run of the name of a side killed with SIGKILL: it removes that side's stale
/// files and leaves none itself.
fn next_run_cleans_up(tmp: &Path, name: &str) {
    let after = tmp.join(format!("{name}-after"));
    let (o, _) = dp_cmd(&[
        "run",
        ss2().to_str().unwrap(),
        "--out",
        after.to_str().unwrap(),
        "--duration",
        "3",
        "--no-plots",
        "--name",
        name,
    ]);
    assert_success(&o, &format!("the next run of {name}"));
    assert_clean(name);
}

/// The `dp-*` role processes of a `dp run`, once both exist.
fn roles_of(pid: u32) -> Vec<(u32, String)> {
    let t0 = Instant::now();
    loop {
        let kids: Vec<_> = children_of(pid)
            .into_iter()
            .filter(|(_, n)| n.starts_with("dp-"))
            .collect();
        if kids.len() == 2 {
            return kids;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the roles of dp run {pid}: {kids:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn assert_gone(kids: &[(u32, String)], within: Duration) {
    let t0 = Instant::now();
    while kids.iter().any(|(p, _)| alive(*p)) {
        assert!(t0.elapsed() < within, "roles outlived their dp run: {kids:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Host A's rows: whole, consecutive, dp simulate's values, at least `min`, not the whole run.
fn assert_rows_kept(out: &Path, reference: &Path, min: usize) -> usize {
    let n = assert_whole_rows(out);
    let (_, rows) = csv_lines(out);
    let (_, want) = csv_lines(reference);
    assert!(n >= min && n < want.len(), "{n} rows");
    for (i, (r, w)) in rows.iter().zip(&want).enumerate() {
        assert_eq!(r, w, "row {i} differs from dp simulate's");
    }
    let m = metrics(out);
    assert_eq!(m["complete"], false, "{m}");
    assert_eq!(m["last_tick"].as_u64(), Some(n as u64 - 1), "{m}");
    n
}

#[test]
fn host_b_interrupted_stops_both_sides_in_order_naming_it() {
    let _serial = serial();
    // (`tmp` bound: a field left to `..` would drop the directory with the statement.)
    let PacedSplit {
        tmp: _tmp,
        reference,
        s,
        mut a,
        mut b,
    } = paced_split("ib", true);
    let (ea, eb) = (Stamped::follow(&mut a), Stamped::follow(&mut b));
    wait_rows(&s.a_out, 50, Duration::from_secs(30));
    let (a_kids, b_kids) = (roles_of(a.id()), roles_of(b.id()));
    kill(b.id(), libc::SIGTERM);
    let sent = Instant::now();
    let sb = wait_timeout(&mut b, Duration::from_secs(5));
    let sa = wait_timeout(&mut a, Duration::from_secs(5));
    let took = sent.elapsed();
    let (ta, tb) = (ea.text(), eb.text());
    let (sa, sb) = (
        sa.unwrap_or_else(|| panic!("host A did not stop:\nA:\n{ta}\nB:\n{tb}")),
        sb.unwrap_or_else(|| panic!("host B did not stop on SIGTERM:\nB:\n{tb}")),
    );
    eprintln!(
        "host B got SIGTERM: both sides stopped {:.0} ms later",
        took.as_secs_f64() * 1e3
    );
    // An interrupted run is not a complete one: both exit non-zero, saying why.
    assert!(!sa.success() && !sb.success(), "A:\n{ta}\nB:\n{tb}");
    assert!(tb.contains("SIGTERM received: stopping this host's roles"), "B:\n{tb}");
    assert!(
        ta.contains("the other side of the split run (observer, controller) failed")
            && ta.contains("interrupted by SIGTERM"),
        "host A does not name host B's interruption:\n{ta}"
    );
    // B tells A at once (its Failed status crosses before its roles stop): both in order
    // within the stop grace, far less than a lease.
    assert!(took < Duration::from_secs(2), "{took:?}");
    let b_json = json(&s.b_out.join("split.json"));
    assert!(
        b_json["error"]
            .as_str()
            .unwrap_or("")
            .contains("interrupted by SIGTERM"),
        "{b_json}"
    );
    assert_rows_kept(&s.a_out, &reference, 50);
    assert_gone(&a_kids, Duration::from_secs(2));
    assert_gone(&b_kids, Duration::from_secs(2));
    // Both stopped in order: neither leaves anything in /dev/shm.
    s.assert_clean();
}

#[test]
fn host_a_killed_is_noticed_by_host_b_within_one_second() {
    let _serial = serial();
    // Over quic/ (UDP): the killed process's kernel sends nothing, so this is the lease's case
    // (over tcp/ the kernel's FIN tells at once: host_b_killed_… above).
    let PacedSplit {
        tmp, s, mut a, mut b, ..
    } = paced_split("ka", true);
    let eb = Stamped::follow(&mut b);
    wait_rows(&s.a_out, 50, Duration::from_secs(30));
    let (a_kids, b_kids) = (roles_of(a.id()), roles_of(b.id()));
    kill(a.id(), libc::SIGKILL);
    let killed = Instant::now();
    a.wait().unwrap();
    let sb = wait_timeout(&mut b, Duration::from_secs(10));
    let ended = killed.elapsed();
    let tb = eb.text();
    let sb = sb.unwrap_or_else(|| panic!("host B did not stop after host A was killed:\n{tb}"));
    let noticed = eb
        .first("the link to the leading host failed")
        .unwrap_or_else(|| panic!("host B does not name the lost link:\n{tb}"))
        - killed;
    eprintln!(
        "host A killed: host B noticed {:.0} ms later, stopped {:.0} ms later",
        noticed.as_secs_f64() * 1e3,
        ended.as_secs_f64() * 1e3
    );
    assert!(!sb.success(), "host B must fail:\n{tb}");
    assert!(
        noticed < Duration::from_secs(1),
        "host B noticed after {noticed:?}:\n{tb}"
    );
    // and stopped soon after: its roles in order, no goodbye to wait for (the peer is gone).
    assert!(ended < Duration::from_secs(2), "host B took {ended:?} to stop:\n{tb}");
    assert!(tb.contains("is gone"), "host B does not say the peer is gone:\n{tb}");
    let b_json = json(&s.b_out.join("split.json"));
    assert!(
        b_json["error"]
            .as_str()
            .unwrap_or("")
            .contains("the link to the leading host failed"),
        "{b_json}"
    );
    // B's roles stopped in order, A's died with it (the parent-death signal).
    assert_gone(&b_kids, Duration::from_secs(2));
    assert_gone(&a_kids, Duration::from_secs(2));
    assert_clean(&s.b_name);
    // Host A's rows so far are whole (the recorder writes whole lines).
    assert!(assert_whole_rows(&s.a_out) >= 50);
    // A killed with SIGKILL cleans nothing up: its next run of that name removes the stale files.
    next_run_cleans_up(tmp.path(), &s.a_name);
}

#[test]
fn a_veth_pair_cut_mid_run_is_noticed_on_both_sides_within_one_second() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let tag = format!("c{}", std::process::id() % 10000);
    let Some(net) = NetnsSplit::new(&tag, (std::process::id() % 200) as u8 + 21, tmp.path()) else {
        return;
    };
    let reference = tmp.path().join("reference");
    simulate(&reference, "60");
    let s = Split::new(tmp.path(), "cut");
    let (mut a, mut b) = net.start(&s, &["--duration", "60", "--mode", "paced", "--speed", "10"]);
    let (ea, eb) = (Stamped::follow(&mut a), Stamped::follow(&mut b));
    wait_rows(&s.a_out, 50, Duration::from_secs(30));
    // The cable cut: host A's end of the pair goes down; nothing more crosses, nothing closes.
    sh(&["ip", "-n", &net.ns.a, "link", "set", &net.veth_a, "down"]).expect("cutting the veth pair");
    let cut = Instant::now();
    let sa = wait_timeout(&mut a, Duration::from_secs(10));
    let sb = wait_timeout(&mut b, Duration::from_secs(10));
    let (ta, tb) = (ea.text(), eb.text());
    let (sa, sb) = (
        sa.unwrap_or_else(|| panic!("host A did not stop after the cut:\nA:\n{ta}\nB:\n{tb}")),
        sb.unwrap_or_else(|| panic!("host B did not stop after the cut:\nB:\n{tb}\nA:\n{ta}")),
    );
    let seen_a = ea
        .first("lost the other side of the split run (observer, controller)")
        .unwrap_or_else(|| panic!("host A does not name the lost side:\n{ta}"))
        - cut;
    let seen_b = eb
        .first("the link to the leading host failed")
        .unwrap_or_else(|| panic!("host B does not name the lost link:\n{tb}"))
        - cut;
    eprintln!(
        "veth pair cut: host A noticed {:.0} ms later, host B {:.0} ms later",
        seen_a.as_secs_f64() * 1e3,
        seen_b.as_secs_f64() * 1e3
    );
    assert!(!sa.success() && !sb.success(), "A:\n{ta}\nB:\n{tb}");
    // The 800 ms lease: nothing heard for that long closes the link on each side.
    assert!(
        seen_a < Duration::from_secs(1),
        "host A noticed after {seen_a:?}:\n{ta}"
    );
    assert!(
        seen_b < Duration::from_secs(1),
        "host B noticed after {seen_b:?}:\n{tb}"
    );
    assert_rows_kept(&s.a_out, &reference, 50);
    // Each side stopped its own roles in order: nothing left in /dev/shm on either.
    s.assert_clean();
}
