//! A fresh machine: `dp` copied into an empty folder outside the repository, with no
//! data directory anywhere, runs the main job from what is compiled into it: the default
//! scenario, a built-in scenario by name, an exported scenario file, and the pipeline. The
//! embedded data gives the same bytes as the same files read with `--data-dir`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
}

/// An empty folder outside the repository with copies of the built programs in it.
struct Fresh {
    dir: tempfile::TempDir,
}

impl Fresh {
    fn new(programs: &[(&str, &str)]) -> Self {
        let dir = tempfile::Builder::new()
            .prefix("dp-fresh")
            .tempdir_in(std::env::temp_dir())
            .unwrap();
        assert!(
            !dir.path().starts_with(repo("")),
            "the temporary folder must lie outside the repository"
        );
        for (name, exe) in programs {
            std::fs::copy(exe, dir.path().join(name)).unwrap();
        }
        Self { dir }
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Runs the copied `dp` in the folder, with no data directory and no pipeline-program
    /// override in its environment.
    fn dp(&self, args: &[&str]) -> Output {
        // Another test thread copying its own programs can hold a descriptor open for writing
        // across a fork (until that child's exec), which makes this exec fail with ETXTBSY for
        // a moment: try again then.
        let mut tries = 0;
        let o = loop {
            match Command::new(self.path().join("dp"))
                .args(args)
                .current_dir(self.path())
                .env_remove("DP_DATA_DIR")
                .env_remove("DP_BIN_DIR")
                .output()
            {
                Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy && tries < 100 => {
                    tries += 1;
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
                r => break r.unwrap(),
            }
        };
        assert!(
            o.status.success(),
            "dp {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr)
        );
        o
    }

    fn csv(&self, out: &str) -> String {
        std::fs::read_to_string(self.path().join(out).join("timeseries.csv")).unwrap()
    }
}

/// Rows of a timeseries (without the header), checking they are complete and the time column
/// ends at the run's length.
fn rows(csv: &str, duration_s: f64, control_hz: f64) -> usize {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    assert_eq!(header[0], "t");
    let body: Vec<&str> = lines.collect();
    assert_eq!(
        body.len(),
        (duration_s * control_hz).round() as usize,
        "one row per control tick"
    );
    let last: Vec<&str> = body.last().unwrap().split(',').collect();
    assert_eq!(last.len(), header.len(), "the last row is complete");
    let t: f64 = last[0].parse().unwrap();
    assert!((t - (duration_s - 1.0 / control_hz)).abs() < 1e-9, "last t = {t}");
    body.len()
}

fn dp_only() -> Fresh {
    Fresh::new(&[("dp", env!("CARGO_BIN_EXE_dp"))])
}

#[test]
fn the_default_scenario_runs_from_an_empty_folder() {
    let f = dp_only();
    f.dp(&["simulate", "--out", "o", "--duration", "60", "--no-plots"]);
    assert_eq!(rows(&f.csv("o"), 60.0, 10.0), 600);
    let report = std::fs::read_to_string(f.path().join("o/report.md")).unwrap();
    assert!(
        report.contains("<built-in>/vessels/s175.toml"),
        "the report names the built-in vessel file"
    );
}

#[test]
fn a_builtin_name_and_an_exported_file_run() {
    let f = dp_only();
    f.dp(&[
        "simulate",
        "high_load",
        "--out",
        "named",
        "--duration",
        "30",
        "--no-plots",
    ]);
    let named = f.csv("named");
    assert_eq!(rows(&named, 30.0, 10.0), 300);

    f.dp(&["scenarios", "--export", "cfg"]);
    let exported = f.path().join("cfg/scenarios/high_load.toml");
    assert!(exported.is_file());
    f.dp(&[
        "simulate",
        "cfg/scenarios/high_load.toml",
        "--out",
        "file",
        "--duration",
        "30",
        "--no-plots",
    ]);
    // The exported file is the built-in one: the same run, byte for byte.
    assert!(f.csv("file") == named, "the exported file gives the built-in run");

    // An edit of the exported file is a different run (the path wins over the built-in name).
    // A file called `high_load` in the working folder, with its references into cfg/.
    let text = std::fs::read_to_string(&exported).unwrap();
    let edited = text
        .replace("seed = 1\n", "seed = 2\n")
        .replace("\"../vessels/", "\"cfg/vessels/")
        .replace("\"../gains/", "\"cfg/gains/");
    assert_ne!(edited, text);
    std::fs::write(f.path().join("high_load"), edited).unwrap();
    f.dp(&[
        "simulate",
        "high_load",
        "--out",
        "edited",
        "--duration",
        "30",
        "--no-plots",
    ]);
    assert!(f.csv("edited") != named, "a file named like a built-in wins over it");

    // Built-in gain files by name.
    f.dp(&[
        "simulate",
        "--gains",
        "paper",
        "--out",
        "paper",
        "--duration",
        "10",
        "--no-plots",
    ]);
    let listing = String::from_utf8(f.dp(&["scenarios"]).stdout).unwrap();
    for name in [
        "sea_state_2",
        "sea_state_0",
        "low_load",
        "high_load",
        "high_noise",
        "current",
        "uncertainty",
    ] {
        assert!(
            listing.lines().any(|l| l.trim_start().starts_with(name)),
            "{name} listed:\n{listing}"
        );
    }
}

/// The embedded data and the same files read from disk give the same bytes.
#[test]
fn embedded_data_equals_the_files_read_with_data_dir() {
    let f = dp_only();
    f.dp(&["simulate", "--out", "embedded", "--duration", "120", "--no-plots"]);
    let data = repo("data/s175");
    f.dp(&[
        "simulate",
        "--out",
        "dir",
        "--duration",
        "120",
        "--no-plots",
        "--data-dir",
        data.to_str().unwrap(),
    ]);
    assert!(f.csv("embedded") == f.csv("dir"), "embedded and --data-dir differ");
    // The exported data is the embedded data (with its licence beside it).
    f.dp(&["scenarios", "--export-data", "mydata"]);
    assert!(f.path().join("mydata/LICENSE-MSS").is_file());
    f.dp(&[
        "simulate",
        "--out",
        "exported",
        "--duration",
        "120",
        "--no-plots",
        "--data-dir",
        "mydata",
    ]);
    assert!(
        f.csv("embedded") == f.csv("exported"),
        "embedded and exported data differ"
    );
}

/// The pipeline, copied with `dp`, runs a built-in scenario with the built-in data and gives the
/// bytes of `dp simulate`.
#[test]
fn the_pipeline_runs_from_an_empty_folder() {
    let f = Fresh::new(&[
        ("dp", env!("CARGO_BIN_EXE_dp")),
        ("dp-plant", env!("CARGO_BIN_EXE_dp-plant")),
        ("dp-sensors", env!("CARGO_BIN_EXE_dp-sensors")),
        ("dp-observer", env!("CARGO_BIN_EXE_dp-observer")),
        ("dp-controller", env!("CARGO_BIN_EXE_dp-controller")),
    ]);
    f.dp(&["run", "sea_state_0", "--out", "run", "--duration", "20", "--no-plots"]);
    f.dp(&[
        "simulate",
        "sea_state_0",
        "--out",
        "sim",
        "--duration",
        "20",
        "--no-plots",
    ]);
    assert_eq!(rows(&f.csv("run"), 20.0, 10.0), 200);
    assert!(f.csv("run") == f.csv("sim"), "dp run and dp simulate differ");
}
