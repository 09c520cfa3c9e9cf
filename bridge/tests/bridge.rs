//! Two iceoryx2 domains of one run (two roots and prefixes, as on two hosts) joined only
//! through Zenoh over loopback TCP/TLS by two bridges.
//!
//! The tests run one at a time (one lock): the fault-timing tests must not share the two cores
//! with the load test.

use dp_bridge::bench::{Pair, config_with, free_port, pattern, start_pair};
use dp_bridge::wire::bytes_of;
use dp_bridge::{Bridge, BridgeConfig, FaultKind, certs};
use dp_msgs::{Channel, Ctl, Truth};
use dp_transport::ports::{In, Out, node};
use dp_transport::wait::{Attached, waitset};
use iceoryx2::prelude::*;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use zenoh::Wait;

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn tcp() -> String {
    format!("tcp/127.0.0.1:{}", free_port().unwrap())
}

/// A bridge of `pair`'s domain A (`listen`) or B (`connect`) with the config file `file`.
fn bridge_config(pair: &Pair, side_a: bool, file: &Path, ep: &str) -> BridgeConfig {
    let (ipc, listen, connect, label) = if side_a {
        (pair.a.clone(), vec![ep.to_string()], vec![], "host-a")
    } else {
        (pair.b.clone(), vec![], vec![ep.to_string()], "host-b")
    };
    let z = config_with(file, &listen, &connect).unwrap();
    let mut c = BridgeConfig::with_zenoh(&pair.run, ipc, z, &file.display().to_string());
    c.label = label.into();
    c.connect_timeout = Duration::from_secs(10);
    c
}

/// 20 000 truths at full speed from A, and a receiver on B (the recorder's 256-sample buffer) that
/// stalls 200 ms first so that the
/// back-pressure runs through the whole chain (B's subscriber, bridge B's queue, Zenoh, bridge
/// A, A's publisher): every sample arrives, in order, byte for byte. Commands go back B → A.
#[test]
fn samples_cross_byte_identical_in_order_and_none_lost_under_load() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let set = certs::write(dir.path(), &certs::default_names(), "tcp/127.0.0.1:0").unwrap();
    let pair = Pair::new(&format!("zf{}", std::process::id())).unwrap();
    let ep = tcp();
    let mut a = bridge_config(&pair, true, &set.listen_tcp, &ep);
    a.to_zenoh = vec![Channel::Truth, Channel::Status];
    a.from_zenoh = vec![Channel::Ctl];
    let mut b = bridge_config(&pair, false, &set.connect_tcp, &ep);
    b.to_zenoh = vec![Channel::Ctl];
    b.from_zenoh = vec![Channel::Truth, Channel::Status];

    // Subscribers on B exist before anything is sent.
    const N: u64 = 20_000;
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
    let (attached_tx, attached_rx) = std::sync::mpsc::channel::<()>();
    let b_ipc = pair.b.clone();
    let receiver = std::thread::spawn(move || {
        let n = node(&b_ipc, "test-b", SignalHandlingMode::Disabled).unwrap();
        let truth = In::<Truth>::open_recorder(&n, Channel::Truth, true).unwrap();
        let status = In::<dp_msgs::Status>::open(&n, Channel::Status, false).unwrap();
        let ctl = Out::<Ctl>::open(&n, Channel::Ctl).unwrap();
        let ws = waitset(SignalHandlingMode::Disabled).unwrap();
        let att = Attached::new(&ws, &[truth.listener().unwrap()]).unwrap();
        ready_tx.send(()).unwrap();
        // Once the bridges are up: one receive attaches this subscriber to bridge B's publisher
        // (iceoryx2 connects a subscriber when it receives or updates its connections; a
        // publisher whose subscriber is not attached yet drops once that buffer is full).
        go_rx.recv().unwrap();
        assert!(truth.next().unwrap().is_none() && status.next().unwrap().is_none());
        attached_tx.send(()).unwrap();
        std::thread::sleep(Duration::from_millis(200));
        let mut next = 0u64;
        let mut wrong = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(120);
        while next < N && Instant::now() < deadline {
            truth
                .drain(|t| {
                    let mut want: Truth = pattern(Channel::Truth, t.tick);
                    want.tick = next;
                    if bytes_of(t) != bytes_of(&want) && wrong.len() < 5 {
                        wrong.push(format!("sample {next}: tick {} differs", t.tick));
                    }
                    next += 1;
                })
                .unwrap();
            if next < N {
                att.wait(Some(Duration::from_millis(100))).unwrap();
            }
        }
        // Back B → A: 100 commands.
        for k in 0..100u64 {
            let mut c: Ctl = pattern(Channel::Ctl, 1000 + k);
            c.tick = k;
            ctl.send(c).unwrap();
        }
        let mut statuses = Vec::new();
        let until = Instant::now() + Duration::from_secs(5);
        while statuses.len() < 10 && Instant::now() < until {
            status.drain(|s| statuses.push(s.tick)).unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
        (next, wrong, statuses)
    });
    ready_rx.recv().unwrap();
    let a_ipc = pair.a.clone();
    let (ba, bb) = start_pair(a, b).unwrap();
    assert_eq!(ba.health().peers[0].label, "host-b");
    assert_eq!(bb.health().peers[0].label, "host-a");

    let n = node(&a_ipc, "test-a", SignalHandlingMode::Disabled).unwrap();
    let truth = Out::<Truth>::open(&n, Channel::Truth).unwrap();
    let status = Out::<dp_msgs::Status>::open(&n, Channel::Status).unwrap();
    let ctl = In::<Ctl>::open(&n, Channel::Ctl, true).unwrap();
    assert!(
        ctl.next().unwrap().is_none(),
        "attached to bridge A's publisher, nothing yet"
    );
    go_tx.send(()).unwrap();
    attached_rx.recv().unwrap();
    // Bridge A's subscriber connects to this new publisher when it next receives or updates
    // its connections; until then the publisher drops what overflows its buffer. Send the
    // first truth alone and wait until bridge A has forwarded it (it is connected then).
    let mut first: Truth = pattern(Channel::Truth, 0);
    first.tick = 0;
    truth.send(first).unwrap();
    let until = Instant::now() + Duration::from_secs(20);
    while ba.health().to_zenoh[0].1 < 1 {
        assert!(Instant::now() < until, "bridge A never forwarded the first truth");
        std::thread::sleep(Duration::from_millis(2));
    }
    let t0 = Instant::now();
    for k in 1..N {
        let mut t: Truth = pattern(Channel::Truth, k);
        t.tick = k;
        truth.send(t).unwrap();
    }
    let send_s = t0.elapsed().as_secs_f64();
    // Monitoring: 10 statuses, paced (no congestion: none may drop).
    for k in 0..10u64 {
        let mut s = dp_bridge::wire::from_bytes::<dp_msgs::Status>(
            Channel::Status,
            &vec![0u8; std::mem::size_of::<dp_msgs::Status>()],
        )
        .unwrap();
        s.tick = k;
        status.send(s).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let (got, wrong, statuses) = receiver.join().unwrap();
    assert_eq!(
        got,
        N,
        "lost truths on a lossless channel: {:?} {:?}",
        ba.health(),
        bb.health()
    );
    assert!(wrong.is_empty(), "{wrong:?}");
    assert_eq!(statuses, (0..10).collect::<Vec<_>>(), "monitoring samples in order");

    let mut back = Vec::new();
    let until = Instant::now() + Duration::from_secs(10);
    while back.len() < 100 && Instant::now() < until {
        ctl.drain(|c| {
            let mut want: Ctl = pattern(Channel::Ctl, 1000 + c.tick);
            want.tick = c.tick;
            back.push((c.tick, bytes_of(c) == bytes_of(&want)));
        })
        .unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(back.len(), 100);
    assert!(
        back.iter().enumerate().all(|(i, (k, same))| *k == i as u64 && *same),
        "{back:?}"
    );

    let (ha, hb) = (ba.health(), bb.health());
    assert_eq!(ha.to_zenoh[0], (Channel::Truth, N));
    assert_eq!(hb.from_zenoh[0], (Channel::Truth, N));
    assert_eq!(hb.from_zenoh[1], (Channel::Status, 10));
    assert_eq!(ha.from_zenoh[0], (Channel::Ctl, 100));
    assert_eq!((ha.undelivered, hb.undelivered), (0, 0));
    assert!(
        ha.fault.is_none() && hb.fault.is_none(),
        "{:?} {:?}",
        ha.fault,
        hb.fault
    );
    eprintln!("20 000 truths (960 B) A → B in {send_s:.2} s through the bridges");
}

/// A peer advertising another layout (Truth 8 bytes longer, protocol v2) is refused with a
/// message naming each difference.
#[test]
fn a_layout_mismatch_is_refused() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let set = certs::write(dir.path(), &certs::default_names(), "tcp/127.0.0.1:0").unwrap();
    let pair = Pair::new(&format!("zl{}", std::process::id())).unwrap();
    let ep = tcp();
    let mut a = bridge_config(&pair, true, &set.listen_tcp, &ep);
    a.to_zenoh = vec![Channel::Truth];
    a.connect_timeout = Duration::from_secs(8);
    let run = pair.run.clone();
    let bridge = std::thread::spawn(move || Bridge::start(a));

    // The fake peer: a plain Zenoh session with valid credentials and a wrong advert.
    std::thread::sleep(Duration::from_millis(200));
    let mut z = config_with(&set.connect_tcp, &[], &[ep]).unwrap();
    z.insert_json5("scouting/multicast/enabled", "false").unwrap();
    let s = zenoh::open(z).wait().unwrap();
    let zid = s.zid().to_string();
    let mut advert = dp_bridge::advert::Advert::local(&zid, "old-build", &[], &[Channel::Truth]);
    advert.protocol_version = 3;
    let t = advert
        .payloads
        .iter_mut()
        .find(|p| p.type_name == "dp.v2.Truth")
        .unwrap();
    let size = t.size;
    t.size += 8;
    let json = advert.to_json();
    let _q = s
        .declare_queryable(dp_bridge::keys::layout_key(&run, &zid))
        .callback(move |q| {
            let _ = q.reply(q.key_expr().clone(), json.clone()).wait();
        })
        .wait()
        .unwrap();
    let _sub = s
        .declare_subscriber(dp_bridge::keys::channel_key(&run, Channel::Truth))
        .wait()
        .unwrap();
    let _tok = s
        .liveliness()
        .declare_token(dp_bridge::keys::token_key(&run, &zid))
        .wait()
        .unwrap();
    let t0 = Instant::now();
    let e = match bridge.join().unwrap() {
        Ok(_) => panic!("a bridge accepted a peer of another layout"),
        Err(e) => e.to_string(),
    };
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "refused only after {:?}",
        t0.elapsed()
    );
    assert!(e.contains("refusing the peer bridge old-build"), "{e}");
    assert!(e.contains("protocol version 2 here, 3 there"), "{e}");
    let sizes = format!("dp.v2.Truth is {size} bytes (align 8) here, {} bytes", size + 8);
    assert!(e.contains(&sizes), "{e}");
}

/// Over tcp/ with user/password: a plain Zenoh session without credentials and a bridge with a
/// wrong password are refused (and the refusals logged); the right credentials get through.
/// Over quic/ with mutual TLS: a session without a client certificate is refused, the right set
/// gets through.
#[test]
fn peers_without_or_with_wrong_credentials_are_refused() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let set = certs::write(dir.path(), &certs::default_names(), "tcp/127.0.0.1:0").unwrap();
    let refused_before = dp_bridge::log::refusals().len();
    let plain_open = |z: zenoh::Config| {
        let mut z = z;
        for (k, v) in [
            ("scouting/multicast/enabled", "false"),
            ("connect/exit_on_failure", "true"),
            ("connect/timeout_ms", "2000"),
        ] {
            z.insert_json5(k, v).unwrap();
        }
        zenoh::open(z).wait()
    };

    for tls in [false, true] {
        let pair = Pair::new(&format!("za{}{}", std::process::id(), tls as u8)).unwrap();
        let ep = if tls {
            format!("quic/127.0.0.1:{}", free_port().unwrap())
        } else {
            tcp()
        };
        let (lfile, cfile) = if tls {
            (&set.listen, &set.connect)
        } else {
            (&set.listen_tcp, &set.connect_tcp)
        };
        let mut a = bridge_config(&pair, true, lfile, &ep);
        a.to_zenoh = vec![Channel::Truth];
        a.connect_timeout = Duration::from_secs(20);
        let listener = std::thread::spawn(move || Bridge::start(a));
        std::thread::sleep(Duration::from_millis(300));

        // No credentials at all over tcp/; over quic/ the CA (the server is trusted) and even the
        // right password, but no client certificate: mutual TLS alone must refuse it.
        let none = if tls {
            let ca = serde_json::to_string(&set.dir.join("ca.pem")).unwrap();
            let (user, pw) = (certs::USER, &set.password);
            zenoh::Config::from_json5(&format!(
                r#"{{mode: "peer", connect: {{endpoints: ["{ep}"]}}, listen: {{endpoints: []}},
                    transport: {{link: {{tls: {{root_ca_certificate: {ca}}}}},
                                 auth: {{usrpwd: {{user: "{user}", password: "{pw}"}}}}}}}}"#
            ))
            .unwrap()
        } else {
            zenoh::Config::from_json5(&format!(
                r#"{{mode: "peer", connect: {{endpoints: ["{ep}"]}}, listen: {{endpoints: []}}}}"#
            ))
            .unwrap()
        };
        assert!(
            plain_open(none).is_err(),
            "tls={tls}: a peer without credentials was let in"
        );

        // A bridge with a wrong password (tcp/), or a client certificate of another CA with the
        // right CA and password (quic/).
        let wrong_dir = tempfile::tempdir().unwrap();
        let other = certs::write(wrong_dir.path(), &certs::default_names(), "tcp/127.0.0.1:0").unwrap();
        let wrong = if tls {
            let text = std::fs::read_to_string(&set.connect).unwrap().replace(
                &set.dir.join("client").display().to_string(),
                &other.dir.join("client").display().to_string(),
            );
            let f = wrong_dir.path().join("foreign-client.json5");
            std::fs::write(&f, text).unwrap();
            f
        } else {
            other.connect_tcp.clone()
        };
        let mut b = bridge_config(&pair, false, &wrong, &ep);
        b.from_zenoh = vec![Channel::Truth];
        b.connect_timeout = Duration::from_secs(3);
        let e = Bridge::start(b)
            .err()
            .expect("a bridge with wrong credentials got in")
            .to_string();
        assert!(e.contains("opening the Zenoh session"), "tls={tls}: {e}");

        // The right credentials: both sides start and check each other.
        let mut b = bridge_config(&pair, false, cfile, &ep);
        b.from_zenoh = vec![Channel::Truth];
        let bb = Bridge::start(b).unwrap();
        let ba = listener.join().unwrap().unwrap();
        assert_eq!(ba.health().peers.len(), 1);
        assert_eq!(bb.health().peers[0].label, "host-a");
    }
    // The listener logged each kind of refused attempt, with Zenoh's reason.
    let refused = dp_bridge::log::refusals()[refused_before..].join("\n");
    for why in [
        "UsrPwd extension - Recv InitSyn. Expected extension", // tcp/, no credentials
        "Invalid password",                                    // tcp/, wrong password
        "peer sent no certificates",                           // quic/, no client certificate
        "invalid peer certificate: BadSignature",              // quic/, another CA's certificate
    ] {
        assert!(refused.contains(why), "no refusal {why:?} logged in:\n{refused}");
    }
}

/// The other bridge as a child process (`dp-bridge run`), connecting to the endpoint of its
/// config file, carrying truth in.
fn spawn_bridge(pair: &Pair, file: &Path, lease_ms: u64) -> Child {
    Command::new(env!("CARGO_BIN_EXE_dp-bridge"))
        .args([
            "run",
            "--name",
            &pair.run,
            "--ipc-prefix",
            pair.b.prefix(),
            "--ipc-root",
        ])
        .arg(pair.b.root())
        .arg("--zenoh-config")
        .arg(file)
        .args(["--from-zenoh", "truth", "--label", "host-b"])
        .args(["--lease-ms", &lease_ms.to_string()])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The started bridge, or a panic with the child bridge's own words.
fn started(r: anyhow::Result<Bridge>, child: &mut Child) -> Bridge {
    match r {
        Ok(b) => b,
        Err(e) => {
            let _ = child.kill();
            let _ = child.wait();
            let mut err = String::new();
            use std::io::Read;
            let _ = child.stderr.take().unwrap().read_to_string(&mut err);
            panic!("{e:#}\nthe child bridge said:\n{err}");
        }
    }
}

fn fault_after(stop_signal: i32, lease_ms: u64) -> (FaultKind, String, Duration) {
    let dir = tempfile::tempdir().unwrap();
    let ep = tcp();
    let set = certs::write(dir.path(), &certs::default_names(), &ep).unwrap();
    let pair = Pair::new(&format!("zk{}{stop_signal}", std::process::id())).unwrap();
    let mut a = bridge_config(&pair, true, &set.listen_tcp, &ep);
    a.to_zenoh = vec![Channel::Truth];
    a.lease = Duration::from_millis(lease_ms);
    let listener = std::thread::spawn(move || Bridge::start(a));
    std::thread::sleep(Duration::from_millis(200));
    let mut child = spawn_bridge(&pair, &set.connect_tcp, lease_ms);
    let ba = started(listener.join().unwrap(), &mut child);
    assert_eq!(ba.health().peers[0].label, "host-b");
    std::thread::sleep(Duration::from_millis(300));
    assert!(ba.health().fault.is_none());

    // SAFETY: a signal to our own child.
    unsafe { libc::kill(child.id() as i32, stop_signal) };
    let t0 = Instant::now();
    let f = ba
        .wait_fault(Duration::from_secs(5))
        .expect("the lost peer was not noticed");
    let dt = t0.elapsed();
    unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
    let _ = child.wait();
    (f.kind, f.message, dt)
}

/// Killing the other bridge (SIGKILL: its TCP connection closes) is noticed, named, within 1 s.
#[test]
fn a_killed_bridge_is_noticed_within_one_second() {
    let _g = serial();
    let (kind, msg, dt) = fault_after(libc::SIGKILL, 800);
    assert_eq!(kind, FaultKind::PeerLost, "{msg}");
    assert!(msg.contains("host-b") && msg.contains("is gone"), "{msg}");
    assert!(dt < Duration::from_secs(1), "noticed after {dt:?}");
    eprintln!("killed bridge noticed after {:.1} ms", dt.as_secs_f64() * 1e3);
}

/// A bridge that goes silent without closing its connection (SIGSTOP: what a cut cable or a
/// hung host looks like from here) is noticed when Zenoh's lease expires: within 1 s with the
/// 800 ms lease.
#[test]
fn a_silent_bridge_is_noticed_within_the_lease() {
    let _g = serial();
    let (kind, msg, dt) = fault_after(libc::SIGSTOP, 800);
    assert_eq!(kind, FaultKind::PeerLost, "{msg}");
    assert!(msg.contains("host-b"), "{msg}");
    assert!(dt < Duration::from_secs(1), "noticed after {dt:?}");
    eprintln!("silent bridge noticed after {:.1} ms", dt.as_secs_f64() * 1e3);
}

/// The child bridge notices the in-process one going away and exits 2 naming it.
#[test]
fn the_other_side_exits_non_zero_naming_the_lost_peer() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let ep = tcp();
    let set = certs::write(dir.path(), &certs::default_names(), &ep).unwrap();
    let pair = Pair::new(&format!("zx{}", std::process::id())).unwrap();
    let mut a = bridge_config(&pair, true, &set.listen_tcp, &ep);
    a.to_zenoh = vec![Channel::Truth];
    let listener = std::thread::spawn(move || Bridge::start(a));
    std::thread::sleep(Duration::from_millis(200));
    let mut child = spawn_bridge(&pair, &set.connect_tcp, 800);
    let ba = started(listener.join().unwrap(), &mut child);
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    drop(ba);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "the child did not notice");
        std::thread::sleep(Duration::from_millis(5));
    };
    let dt = t0.elapsed();
    let mut err = String::new();
    use std::io::Read;
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains("host-a") && err.contains("is gone"), "{err}");
    assert!(dt < Duration::from_secs(1), "noticed after {dt:?}");
}

/// `certs DIR --san localhost --address 127.0.0.1:PORT`: the address's host goes into the
/// server certificate's names, so the written connect.json5 (`quic/127.0.0.1:PORT`, name check
/// on) connects; an address of every interface is refused.
#[test]
fn the_address_host_is_named_in_the_certificate_and_the_written_configs_connect() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let port = free_port().unwrap();
    let set = certs::write(dir.path(), &["localhost".to_string()], &format!("127.0.0.1:{port}")).unwrap();
    assert_eq!(set.names, ["localhost", "127.0.0.1"]);
    let connect = std::fs::read_to_string(&set.connect).unwrap();
    let ep = format!("quic/127.0.0.1:{port}");
    assert!(
        connect.contains(&ep) && connect.contains("verify_name_on_connect: true"),
        "{connect}"
    );
    let pair = Pair::new(&format!("zn{}", std::process::id())).unwrap();
    let mut a = bridge_config(&pair, true, &set.listen, &ep);
    a.to_zenoh = vec![Channel::Truth];
    a.connect_timeout = Duration::from_secs(20);
    let listener = std::thread::spawn(move || Bridge::start(a));
    std::thread::sleep(Duration::from_millis(300));
    let mut b = bridge_config(&pair, false, &set.connect, &ep);
    b.from_zenoh = vec![Channel::Truth];
    let bb = Bridge::start(b).unwrap();
    let ba = listener.join().unwrap().unwrap();
    assert_eq!(ba.health().peers.len(), 1);
    assert_eq!(bb.health().peers[0].label, "host-a");

    let e = certs::write(dir.path(), &["localhost".to_string()], "0.0.0.0:7447")
        .unwrap_err()
        .to_string();
    assert!(e.contains("0.0.0.0 is every interface"), "{e}");
}

/// A connect config whose listener's certificate does not name the host connected to (only
/// `localhost`, connecting to `127.0.0.1`) fails within a second, saying the name check failed,
/// instead of waiting out the connect timeout with Zenoh's bare "Timeout!".
#[test]
fn a_failed_name_check_is_named_within_a_second() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let port = free_port().unwrap();
    let set = certs::write(dir.path(), &["localhost".to_string()], &format!("localhost:{port}")).unwrap();
    assert_eq!(set.names, ["localhost"]);
    let ep = format!("quic/127.0.0.1:{port}");
    let pair = Pair::new(&format!("zv{}", std::process::id())).unwrap();
    let mut a = bridge_config(&pair, true, &set.listen, &ep);
    a.to_zenoh = vec![Channel::Truth];
    a.connect_timeout = Duration::from_secs(3);
    let listener = std::thread::spawn(move || Bridge::start(a));
    std::thread::sleep(Duration::from_millis(300));
    let mut b = bridge_config(&pair, false, &set.connect, &ep);
    b.from_zenoh = vec![Channel::Truth];
    b.connect_timeout = Duration::from_secs(10);
    let t0 = Instant::now();
    let e = format!(
        "{:#}",
        Bridge::start(b)
            .err()
            .expect("connected to a host its certificate does not name")
    );
    let took = t0.elapsed();
    eprintln!("name check failure reported after {:.0} ms", took.as_secs_f64() * 1e3);
    assert!(e.contains("the TLS name check failed"), "{e}");
    assert!(e.contains("127.0.0.1"), "{e}");
    assert!(took < Duration::from_secs(1), "reported after {took:?}: {e}");
    assert!(listener.join().unwrap().is_err(), "the listener found a peer");
}
