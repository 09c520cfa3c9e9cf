//! Helpers of the pipeline tests (tests/pipeline_*.rs): start the real `dp` binary, read its
//! outputs, find its child processes, and check that a run left no shared memory.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn dp() -> &'static str {
    env!("CARGO_BIN_EXE_dp")
}

pub fn ss2() -> PathBuf {
    workspace().join("config/scenarios/sea_state_2.toml")
}

/// A run name of this test process.
pub fn unique(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id())
}

static SERIAL: Mutex<()> = Mutex::new(());

/// One pipeline at a time per test binary: five processes per run on a 2-core machine, and
/// several tests measure time.
pub fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `dp` with `args` to the end; returns its output and wall time.
pub fn dp_cmd(args: &[&str]) -> (Output, Duration) {
    let t0 = Instant::now();
    let out = Command::new(dp())
        .args(args)
        .current_dir(workspace())
        .stdin(Stdio::null())
        .output()
        .expect("starting dp");
    (out, t0.elapsed())
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn assert_success(o: &Output, what: &str) {
    let err = stderr(o);
    assert!(o.status.success(), "{what} failed ({}):\n{err}", o.status);
    // iceoryx2 prints this when something fell back to its global config.
    assert!(
        !err.contains("No config file was loaded"),
        "{what} used a global iceoryx2 config:\n{err}"
    );
}

/// Starts `dp` with `args` in the background (stderr captured).
pub fn spawn_dp(args: &[&str]) -> Child {
    Command::new(dp())
        .args(args)
        .current_dir(workspace())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting dp")
}

/// Waits for a child, at most `timeout`; None if it is still running.
pub fn wait_timeout(c: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let t0 = Instant::now();
    loop {
        if let Some(s) = c.try_wait().expect("waiting for dp") {
            return Some(s);
        }
        if t0.elapsed() > timeout {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub fn read_stderr(c: &mut Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    if let Some(e) = c.stderr.as_mut() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

pub fn metrics(dir: &Path) -> serde_json::Value {
    let p = dir.join("metrics.json");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// metrics.json's text with the `wall_clock` object cut out (the only runner-specific part).
pub fn metrics_text_without_wall_clock(dir: &Path) -> String {
    let p = dir.join("metrics.json");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut out = Vec::new();
    let mut skipping = false;
    for line in text.lines() {
        if !skipping && line.starts_with("  \"wall_clock\": {") {
            skipping = true;
            continue;
        }
        if skipping {
            if line == "  }" || line == "  }," {
                skipping = false;
            }
            continue;
        }
        out.push(line);
    }
    assert!(text.contains("\"wall_clock\""), "{}: no wall_clock object", p.display());
    out.join("\n")
}

pub fn csv_bytes(dir: &Path) -> Vec<u8> {
    let p = dir.join("timeseries.csv");
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Header and data lines of timeseries.csv.
pub fn csv_lines(dir: &Path) -> (String, Vec<String>) {
    let text = String::from_utf8(csv_bytes(dir)).expect("UTF-8 CSV");
    assert!(text.is_empty() || text.ends_with('\n'), "the CSV ends in a partial row");
    let mut lines = text.lines().map(String::from);
    let header = lines.next().expect("a CSV header");
    (header, lines.collect())
}

/// Every row has as many cells as the header, and every non-empty cell is a number.
pub fn assert_whole_rows(dir: &Path) -> usize {
    let (header, rows) = csv_lines(dir);
    let n = header.split(',').count();
    for (i, r) in rows.iter().enumerate() {
        let cells: Vec<&str> = r.split(',').collect();
        assert_eq!(cells.len(), n, "row {i} has {} cells, the header {n}", cells.len());
        for c in cells.iter().filter(|c| !c.is_empty()) {
            c.parse::<f64>().unwrap_or_else(|e| panic!("row {i}: cell {c:?}: {e}"));
        }
    }
    rows.len()
}

/// Data rows written so far (0 while the file does not exist).
pub fn rows_so_far(dir: &Path) -> usize {
    std::fs::read(dir.join("timeseries.csv"))
        .map(|b| b.iter().filter(|&&c| c == b'\n').count().saturating_sub(1))
        .unwrap_or(0)
}

pub fn wait_rows(dir: &Path, n: usize, timeout: Duration) {
    let t0 = Instant::now();
    while rows_so_far(dir) < n {
        assert!(t0.elapsed() < timeout, "fewer than {n} rows after {timeout:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The run's files: `/dev/shm/dp_<name>.*` (shared memory and the iceoryx2 root).
pub fn leftovers(name: &str) -> Vec<String> {
    shm_files(&format!("dp_{name}."))
}

/// Names of the files in /dev/shm that start with `prefix`.
pub fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|f| f.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

pub fn assert_clean(name: &str) {
    let l = leftovers(name);
    assert!(l.is_empty(), "run {name} left files in /dev/shm: {l:?}");
}

/// (pid, command name) of the live child processes of `pid`.
pub fn children_of(pid: u32) -> Vec<(u32, String)> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").expect("/proc").filter_map(|e| e.ok()) {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let comm = stat[open + 1..close].to_string();
        let rest: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        let (state, ppid) = (rest.first().copied(), rest.get(1).and_then(|s| s.parse::<u32>().ok()));
        if ppid == Some(pid) && state != Some("Z") {
            v.push((p, comm));
        }
    }
    v.sort();
    v
}

pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        s.rfind(')')
            .and_then(|i| s[i + 1..].split_whitespace().next())
            .is_some_and(|st| st != "Z" && st != "X")
    })
}

/// Waits until the four pipeline processes of `dp_pid` exist.
pub fn pipeline_pids(dp_pid: u32, timeout: Duration) -> Vec<(u32, String)> {
    let t0 = Instant::now();
    loop {
        let c = children_of(dp_pid);
        if c.iter().filter(|(_, n)| n.starts_with("dp-")).count() == 4 {
            return c;
        }
        assert!(
            t0.elapsed() < timeout,
            "the pipeline processes of dp ({dp_pid}) did not appear: {c:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

pub fn kill(pid: u32, sig: i32) {
    // SAFETY: kill has no memory-safety preconditions.
    let rc = unsafe { libc::kill(pid as libc::pid_t, sig) };
    assert_eq!(rc, 0, "kill -{sig} {pid}: {}", std::io::Error::last_os_error());
}

/// A short run with `name` must start and end cleanly after a fault.
pub fn assert_next_run_is_clean(tmp: &Path, name: &str) {
    let out = tmp.join(format!("after-{name}"));
    let (o, _) = dp_cmd(&[
        "run",
        ss2().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "3",
        "--no-plots",
        "--name",
        name,
    ]);
    assert_success(&o, "the run after the fault");
    assert_eq!(metrics(&out)["complete"], true);
    assert_clean(name);
}
