//! Run isolation: a stale run left by a killed launcher is detected and cleaned at the
//! next start with a message; two runs at once with different names do not interfere; SIGTERM
//! stops a run in order like SIGINT.

mod pipeline_support;

use pipeline_support::*;
use std::time::Duration;

fn paced(out: &str, name: &str) -> Vec<String> {
    [
        "run",
        ss2().to_str().unwrap(),
        "--out",
        out,
        "--mode",
        "paced",
        "--speed",
        "20",
        "--duration",
        "600",
        "--no-plots",
        "--name",
        name,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn a_stale_run_is_reported_and_cleaned_at_the_next_start() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("stale");
    let out = tmp.path().join("killed");
    let args = paced(out.to_str().unwrap(), &name);
    let mut dp = spawn_dp(&args.iter().map(String::as_str).collect::<Vec<_>>());
    pipeline_pids(dp.id(), Duration::from_secs(20));
    wait_rows(&out, 10, Duration::from_secs(20));
    kill(dp.id(), libc::SIGKILL);
    dp.wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        !leftovers(&name).is_empty(),
        "a killed launcher leaves its shared memory"
    );
    let next = tmp.path().join("next");
    let (o, _) = dp_cmd(&[
        "run",
        ss2().to_str().unwrap(),
        "--out",
        next.to_str().unwrap(),
        "--duration",
        "2",
        "--no-plots",
        "--name",
        &name,
    ]);
    assert_success(&o, "the run after the killed one");
    let e = stderr(&o);
    assert!(
        e.contains("ended without cleaning up") && e.contains("stale file"),
        "no message about the stale run:\n{e}"
    );
    assert_clean(&name);
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let reference = tmp.path().join("reference");
    let (o, _) = dp_cmd(&[
        "simulate",
        ss2().to_str().unwrap(),
        "--out",
        reference.to_str().unwrap(),
        "--duration",
        "60",
        "--no-plots",
    ]);
    assert_success(&o, "dp simulate");
    let (a, b) = (unique("twin-a"), unique("twin-b"));
    let outs = [tmp.path().join("a"), tmp.path().join("b")];
    let mut kids: Vec<_> = [(&a, &outs[0]), (&b, &outs[1])]
        .iter()
        .map(|(name, out)| {
            spawn_dp(&[
                "run",
                ss2().to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--duration",
                "60",
                "--no-plots",
                "--name",
                name,
            ])
        })
        .collect();
    for k in &mut kids {
        let st = wait_timeout(k, Duration::from_secs(60)).expect("a concurrent run hung");
        assert!(st.success(), "{}", read_stderr(k));
    }
    for out in &outs {
        assert_eq!(
            csv_bytes(out),
            csv_bytes(&reference),
            "{} differs from dp simulate",
            out.display()
        );
        assert_eq!(
            metrics_text_without_wall_clock(out),
            metrics_text_without_wall_clock(&reference)
        );
    }
    assert_clean(&a);
    assert_clean(&b);
}

#[test]
fn sigterm_stops_the_run_in_order() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let name = unique("sigterm");
    let out = tmp.path().join("run");
    let args = paced(out.to_str().unwrap(), &name);
    let mut dp = spawn_dp(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let kids = pipeline_pids(dp.id(), Duration::from_secs(20));
    wait_rows(&out, 20, Duration::from_secs(20));
    kill(dp.id(), libc::SIGTERM);
    let st = wait_timeout(&mut dp, Duration::from_secs(3)).expect("dp run did not stop on SIGTERM");
    assert!(!st.success());
    for (pid, n) in &kids {
        assert!(!alive(*pid), "{n} (pid {pid}) outlived the run");
    }
    let rows = assert_whole_rows(&out);
    let m = metrics(&out);
    assert_eq!(m["complete"], false);
    assert_eq!(m["steps"].as_u64(), Some(rows as u64));
    assert_clean(&name);
}
