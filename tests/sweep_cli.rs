//! `dp sweep --shard I/N` and `dp sweep merge` through the real binary:
//! two shards merged give the whole sweep's files byte for byte (all but timing.json), no
//! progress bar reaches a pipe, and a bad `--shard` or an incomplete merge is refused by name.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `dp sweep ...` from the workspace root (relative scenario paths, as a user types them).
fn dp(args: &[&str], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dp"))
        .current_dir(root())
        .arg("sweep")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

const GRID: [&str; 9] = [
    "config/scenarios/sea_state_2.toml",
    "config/scenarios/sea_state_0.toml",
    "--seeds",
    "3",
    "--vary",
    "crane.max_load_t=250..1000",
    "--duration",
    "20",
    "--no-plots",
];

fn ok(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "failed: {e}");
    // stderr is a pipe here: no progress bar (no carriage returns, no ETA).
    assert!(
        !e.contains('\r') && !e.contains("ETA"),
        "a progress bar in a pipe: {e:?}"
    );
    e
}

fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn two_shards_merged_are_the_whole_sweep_and_bad_ones_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, shards, merged) = (
        tmp.path().join("whole"),
        tmp.path().join("shards"),
        tmp.path().join("merged"),
    );
    let e = ok(&dp(&GRID, &whole));
    assert!(e.contains("sweep: 6 of 6 runs (0 incomplete)"), "{e}");
    for i in 1..=2 {
        let shard = format!("{i}/2");
        let mut args = GRID.to_vec();
        args.extend(["--shard", &shard, "--jobs", "1"]);
        let e = ok(&dp(&args, &shards));
        assert!(e.contains(&format!("shard {i}/2: 3 of 6 runs")), "{e}");
    }
    assert_eq!(
        files_under(&shards),
        [PathBuf::from("shard-1-of-2.json"), PathBuf::from("shard-2-of-2.json")]
    );
    let e = ok(&dp(&["merge", shards.to_str().unwrap(), "--no-plots"], &merged));
    assert!(e.contains("merged 2 shard(s), 6 runs"), "{e}");
    let files = files_under(&whole);
    assert_eq!(files, files_under(&merged));
    // 2 × (3 metrics.json, sweep.md, sweep.json), summary.md, summary.json, timing.json.
    assert_eq!(files.len(), 2 * 5 + 3, "{files:?}");
    for f in files.iter().filter(|f| f.as_path() != Path::new("timing.json")) {
        let (a, b) = (
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
        );
        assert!(!a.is_empty() && a == b, "{}: differs", f.display());
    }
    let summary = std::fs::read_to_string(merged.join("summary.md")).unwrap();
    assert!(
        summary.contains(
            "Command: `dp sweep config/scenarios/sea_state_2.toml config/scenarios/sea_state_0.toml --seeds 3 --vary crane.max_load_t=250..1000 --duration 20`"
        ),
        "{summary}"
    );
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("timing.json")).unwrap()).unwrap();
    assert_eq!(timing["shards"].as_array().unwrap().len(), 2);
    assert_eq!(timing["runs"].as_array().unwrap().len(), 6);

    // A bad --shard is refused before anything runs or is written.
    let bad = tmp.path().join("bad");
    let mut args = GRID.to_vec();
    args.extend(["--shard", "0/2"]);
    let o = dp(&args, &bad);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("--shard `0/2`: I counts from 1"),
        "{e}"
    );
    assert!(!bad.exists());
    // A merge without shard 2.
    std::fs::remove_file(shards.join("shard-2-of-2.json")).unwrap();
    let o = dp(&["merge", shards.to_str().unwrap()], &bad);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("shard(s) 2/2 missing") && e.contains("shard-1-of-2.json"),
        "{e}"
    );
    assert!(!bad.exists());
}
