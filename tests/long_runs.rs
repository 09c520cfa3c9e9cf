//! Long sessions: bounded memory in every process of a lockstep run of hours and of a paced run
//! until stopped, every tick written to the rolled Parquet log, and what a run killed with
//! SIGKILL keeps (the closed segments, and the open segment's rows in its partial CSV).
//! The 24-hour soak is a command in docs/benchmarks.md ("Long runs"); CI runs 6 hours.

use std::io::Read as _;
use std::path::Path;
use std::time::Duration;

mod pipeline_support;

use pipeline_support::*;

fn index(dir: &Path) -> dp_sim::columnar::Index {
    serde_json::from_str(&std::fs::read_to_string(dir.join(dp_sim::columnar::INDEX)).unwrap()).unwrap()
}

fn rows_of(dir: &Path) -> Vec<String> {
    let (mut rd, _) = dp_sim::columnar::open_timeseries(dir).unwrap();
    let mut s = String::new();
    rd.read_to_string(&mut s).unwrap();
    s.lines().skip(1).map(str::to_string).collect()
}

/// Every process's resident memory after the first simulated hour stays within 10 % of its
/// first hour's peak: what the run keeps is bounded (the recorder's figures are streamed, its
/// plot and lag series capped at 32 768 entries, ≈ 55 min), so a later peak above that would
/// be growth, not noise (readings move by tens of KiB).
fn assert_bounded_memory(m: &serde_json::Value) {
    let procs = m["wall_clock"]["memory"].as_array().expect("memory readings");
    assert_eq!(procs.len(), 5, "{procs:?}");
    for p in procs {
        let first = p["first_hour_peak_kib"].as_u64().unwrap();
        let later = p["later_peak_kib"].as_u64().expect("a reading after the first hour");
        eprintln!("{}: first hour {first} KiB, later {later} KiB", p["process"]);
        assert!(first > 0);
        assert!(
            later as f64 <= first as f64 * 1.10,
            "{}: {later} KiB after the first hour against {first} KiB in it",
            p["process"]
        );
    }
}

#[test]
fn a_six_hour_lockstep_run_keeps_its_memory_and_writes_every_tick() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let (o, took) = dp_cmd(&[
        "run",
        "sea_state_2",
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "21600",
        "--format",
        "parquet",
        "--roll",
        "1h",
        "--no-plots",
        "--name",
        &unique("soak"),
    ]);
    assert_success(&o, "dp run (6 h)");
    eprintln!("6 h lockstep in {took:?}");
    let m = metrics(&out);
    assert_eq!(m["complete"], true);
    assert_eq!(m["steps"], 216_000);
    assert_bounded_memory(&m);
    let ix = index(&out);
    assert_eq!(ix.open, None);
    assert_eq!(ix.segments.len(), 6);
    for (k, s) in ix.segments.iter().enumerate() {
        assert_eq!(
            (s.rows, s.first_tick, s.last_tick),
            (36_000, 36_000 * k as u64, 36_000 * k as u64 + 35_999)
        );
    }
    // Every tick once, in order.
    let rows = rows_of(&out);
    assert_eq!(rows.len(), 216_000);
    for (k, r) in rows.iter().enumerate().step_by(997) {
        let t: f64 = r.split(',').next().unwrap().parse().unwrap();
        assert!((t - k as f64 * 0.1).abs() < 1e-6, "row {k}: t = {t}");
    }
}

#[test]
fn a_paced_run_until_stopped_ends_on_sigterm_with_its_files_closed() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let name = unique("until-stopped");
    // 300× real time: the first simulated hour takes 12 s of wall time.
    let mut dp = spawn_dp(&[
        "run",
        "sea_state_2",
        "--out",
        out.to_str().unwrap(),
        "--mode",
        "paced",
        "--speed",
        "300",
        "--until-stopped",
        "--roll",
        "30min",
        "--no-plots",
        "--name",
        &name,
    ]);
    let kids = pipeline_pids(dp.id(), Duration::from_secs(20));
    // Past the first hour (12 s) by a few memory readings (about one a second), and two
    // closed segments.
    let t0 = std::time::Instant::now();
    let closed = || out.join(dp_sim::columnar::INDEX).exists() && index(&out).segments.len() >= 2;
    while !closed() || t0.elapsed() < Duration::from_secs(18) {
        assert!(t0.elapsed() < Duration::from_secs(60), "no second segment");
        std::thread::sleep(Duration::from_millis(200));
    }
    kill(dp.id(), libc::SIGTERM);
    let status = wait_timeout(&mut dp, Duration::from_secs(5)).expect("dp run did not stop on SIGTERM");
    let err = read_stderr(&mut dp);
    assert!(status.success(), "a run until stopped ends well on SIGTERM: {err}");
    for (pid, n) in &kids {
        assert!(!alive(*pid), "{n} (pid {pid}) outlived the run");
    }
    let m = metrics(&out);
    let steps = m["steps"].as_u64().unwrap();
    assert!(steps > 36_000, "{steps} ticks: not past the first hour");
    assert_bounded_memory(&m);
    // Closed in order: no open segment, every row in a segment.
    let ix = index(&out);
    assert_eq!(ix.open, None, "{ix:?}");
    assert_eq!(ix.segments.iter().map(|s| s.rows).sum::<u64>(), steps);
    assert!(ix.segments[..ix.segments.len() - 1].iter().all(|s| s.rows == 18_000));
    assert_eq!(rows_of(&out).len() as u64, steps);
    assert_clean(&name);
}

#[test]
fn a_run_killed_with_sigkill_keeps_its_closed_segments_and_the_open_rows() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let reference = tmp.path().join("reference");
    let (o, _) = dp_cmd(&[
        "simulate",
        "sea_state_2",
        "--out",
        reference.to_str().unwrap(),
        "--duration",
        "1800",
        "--no-plots",
    ]);
    assert_success(&o, "dp simulate");
    let (_, want) = csv_lines(&reference);
    let out = tmp.path().join("run");
    let name = unique("sigkill-parquet");
    let mut dp = spawn_dp(&[
        "run",
        "sea_state_2",
        "--out",
        out.to_str().unwrap(),
        "--mode",
        "paced",
        "--speed",
        "100",
        "--format",
        "parquet",
        "--roll",
        "60s",
        "--no-plots",
        "--name",
        &name,
    ]);
    let kids = pipeline_pids(dp.id(), Duration::from_secs(20));
    let t0 = std::time::Instant::now();
    // Two closed segments and some rows of the third.
    loop {
        let ix = out.join(dp_sim::columnar::INDEX).exists().then(|| index(&out));
        if let Some(ix) = ix
            && ix.segments.len() >= 2
            && ix
                .open
                .as_ref()
                .is_some_and(|p| std::fs::metadata(out.join(p)).is_ok_and(|m| m.len() > 20_000))
        {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no segments");
        std::thread::sleep(Duration::from_millis(20));
    }
    kill(dp.id(), libc::SIGKILL);
    dp.wait().unwrap();
    let t0 = std::time::Instant::now();
    while kids.iter().any(|(p, _)| alive(*p)) {
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "processes outlived their launcher"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let ix = index(&out);
    assert!(ix.segments.len() >= 2);
    let open = ix.open.clone().expect("the open segment's partial CSV");
    assert!(out.join(&open).is_file());
    // The closed segments read alone (footer written), and all rows read in order: the
    // reference run's first rows, whole.
    for s in &ix.segments {
        let n = rows_of(&out.join(&s.file)).len() as u64;
        assert_eq!(n, s.rows, "{}", s.file);
    }
    let kept = rows_of(&out);
    let closed: u64 = ix.segments.iter().map(|s| s.rows).sum();
    assert!(kept.len() as u64 > closed, "no rows of the open segment");
    assert_eq!(kept[..], want[..kept.len()]);
    assert_next_run_is_clean(tmp.path(), &name);
}

/// A 4 MB tmpfs (needs root, as CI has): the disk fills during the run.
struct SmallDisk(std::path::PathBuf);

impl SmallDisk {
    fn mount(dir: &Path) -> Option<Self> {
        let ok = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=4m", "tmpfs"])
            .arg(dir)
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| Self(dir.to_path_buf()))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_stops_the_run_in_order_naming_the_file() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let disk = tmp.path().join("disk");
    std::fs::create_dir(&disk).unwrap();
    let Some(_mounted) = SmallDisk::mount(&disk) else {
        eprintln!("skipped: cannot mount a tmpfs here (not root)");
        return;
    };
    for (runner, extra) in [("simulate", vec![]), ("run", vec!["--name", "full-disk"])] {
        let out = disk.join(runner);
        let mut args = vec!["--out", out.to_str().unwrap(), "--no-plots"];
        args.extend(extra);
        let name = unique("full-disk");
        if runner == "run" {
            args[4] = &name;
        }
        let (o, _) = dp_cmd(&[&[runner, "sea_state_2"][..], &args[..]].concat());
        let err = stderr(&o);
        assert!(!o.status.success(), "dp {runner} on a full disk succeeded");
        let csv = out.join("timeseries.csv");
        assert!(
            err.contains(&format!("{}: No space left on device", csv.display())),
            "dp {runner}: {err}"
        );
        // The rows written before are whole rows (the cut one removed).
        let text = std::fs::read_to_string(&csv).unwrap();
        assert!(text.ends_with('\n'));
        let rows = text.lines().count() - 1;
        assert!(rows > 500, "dp {runner}: {rows} rows kept");
        let width = text.lines().next().unwrap().split(',').count();
        assert!(
            text.lines().all(|l| l.split(',').count() == width),
            "dp {runner}: a cut row"
        );
        std::fs::remove_dir_all(&out).unwrap();
        if runner == "run" {
            assert_clean(&name);
        }
    }
}
