//! `dp check SUITE.toml`: runs a suite's cases (docs/check.md), prints one line per verdict,
//! writes the JUnit, JSON and markdown reports, and with `--bless` records the golden runs.
//!
//! Exit status: 0 every check passed; 1 a check failed; 2 bad input (the suite, the golden file,
//! an option), before anything ran; 3 the check could not finish (an output not writable).

mod runs;

use anyhow::{Result, anyhow};
use dp_sim::check::report::GoldenVerdict;
use dp_sim::check::{CaseReport, CheckError, GoldenFile, GoldenMode, GoldenRun, Report, RunReport, Suite};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Suite file (TOML), or a built-in suite by name (paper, python_observer).
    #[arg(required_unless_present = "list_paths")]
    suite: Option<PathBuf>,
    /// Record every case's figures and timeseries digest as its golden run (instead of comparing).
    #[arg(long)]
    bless: bool,
    /// The golden file (default: beside the suite, SUITE.golden.json).
    #[arg(long)]
    golden: Option<PathBuf>,
    /// Output folder of the runs: <out>/<case>/seed-<N>/ (default: out/check/<suite name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Parallel runs (default: the available cores). Paced cases run alone, after the others.
    #[arg(long)]
    jobs: Option<usize>,
    /// Write a JUnit XML report (one testcase per expectation and seed, and per golden run).
    #[arg(long, value_name = "FILE")]
    junit: Option<PathBuf>,
    /// Write a JSON report (every verdict and each run's metrics.json).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the markdown summary here too (it is always in <out>/check.md), e.g.
    /// $GITHUB_STEP_SUMMARY.
    #[arg(long, value_name = "FILE")]
    markdown: Option<PathBuf>,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    data_dir: Option<PathBuf>,
    /// Print every metrics path an expectation may name, with its type, and exit.
    #[arg(long)]
    list_paths: bool,
}

/// Exit status of bad input (the suite, the golden file, an option).
const BAD_INPUT: u8 = 2;
/// Exit status of a check that could not finish.
const NOT_FINISHED: u8 = 3;

/// Runs `dp check` and maps the outcome to its exit status.
pub fn main(a: Args) -> ExitCode {
    if a.list_paths {
        for (path, kind) in dp_sim::check::schema() {
            println!("{path} {kind:?}");
        }
        return ExitCode::SUCCESS;
    }
    let prepared = match prepare(&a) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::from(BAD_INPUT);
        }
    };
    match run(&a, prepared) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(NOT_FINISHED)
        }
    }
}

/// What is checked before the first run.
struct Prepared {
    suite: Suite,
    golden_path: Option<PathBuf>,
    golden: Option<GoldenFile>,
    out: PathBuf,
    jobs: usize,
}

fn prepare(a: &Args) -> Result<Prepared> {
    let arg = a.suite.as_deref().ok_or_else(|| anyhow!("give a suite file"))?;
    let path = dp_config::embedded::resolve_file(arg, "suites", "suite")
        .map_err(|e| anyhow!(e))?
        .into_path();
    let suite = Suite::load(&path).map_err(|e| anyhow!(e))?;
    let builtin = dp_config::embedded::is_builtin_config(&path);
    let golden_path = match &a.golden {
        Some(g) => Some(g.clone()),
        None if builtin => None,
        None => Some(GoldenFile::path_for(&path)),
    };
    if a.bless && golden_path.is_none() {
        return Err(anyhow!(
            "{}: a built-in suite has no folder for its golden file: pass --golden FILE, or export the \
             suite (`dp scenarios --export DIR`) and check the copy",
            path.display()
        ));
    }
    let golden = match (&golden_path, a.bless) {
        (Some(g), false) => GoldenFile::read(g).map_err(|e: CheckError| anyhow!(e))?,
        _ => None,
    };
    let jobs = match a.jobs {
        Some(0) => return Err(anyhow!("--jobs must be at least 1")),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out/check").join(&suite.name));
    Ok(Prepared {
        suite,
        golden_path,
        golden,
        out,
        jobs,
    })
}

fn run(a: &Args, p: Prepared) -> Result<bool> {
    let start = Instant::now();
    let timestamp = timestamp();
    let runs = runs::run_all(&p.suite, &p.out, p.jobs, a.data_dir.as_deref())?;
    let mut cases = Vec::new();
    let mut blessed = GoldenFile {
        dp_version: env!("CARGO_PKG_VERSION").to_string(),
        suite: p.suite.path.display().to_string(),
        cases: Default::default(),
    };
    for (case, runs) in p.suite.cases.iter().zip(runs) {
        let metrics: Vec<(u64, Option<&serde_json::Value>)> =
            runs.iter().map(|r| (r.seed, r.metrics.as_ref())).collect();
        let verdicts = case.expect.iter().flat_map(|e| e.judge(&metrics)).collect();
        let golden = if a.bless {
            record(case, &runs, &mut blessed);
            Vec::new()
        } else {
            compare(case, &runs, p.golden.as_ref(), p.golden_path.as_deref())
        };
        cases.push(CaseReport {
            name: case.name.clone(),
            scenario: case.scenario_arg.clone(),
            mode: if case.in_process() {
                "lockstep (in process)".to_string()
            } else {
                format!("{:?} (dp run)", case.mode).to_lowercase()
            },
            line: case.line,
            runs,
            verdicts,
            golden,
        });
    }
    let report = Report {
        suite: p.suite.name.clone(),
        file: p.suite.path.display().to_string(),
        dp_version: env!("CARGO_PKG_VERSION").to_string(),
        timestamp,
        hostname: hostname(),
        seconds: start.elapsed().as_secs_f64(),
        golden_file: p.golden_path.as_ref().map(|g| g.display().to_string()),
        blessed: a.bless,
        cases,
    };
    if a.bless
        && let Some(g) = &p.golden_path
    {
        blessed.write(g).map_err(|e| anyhow!(e))?;
        let n: usize = blessed.cases.values().map(|c| c.len()).sum();
        eprintln!(
            "blessed {n} run(s) of {} case(s) -> {}",
            blessed.cases.len(),
            g.display()
        );
    }
    for l in report.lines() {
        println!("{l}");
    }
    write_reports(a, &p.out, &report)?;
    let (tests, failures) = (report.tests(), report.failures());
    println!(
        "{}: {} of {tests} checks passed, {failures} failed, in {:.1} s",
        report.file,
        tests - failures,
        report.seconds
    );
    Ok(failures == 0)
}

/// `--bless`: the record of every run of a case whose golden mode is not `off`.
fn record(case: &dp_sim::check::Case, runs: &[RunReport], golden: &mut GoldenFile) {
    if case.golden.mode == GoldenMode::Off {
        return;
    }
    for r in runs {
        let Some(m) = &r.metrics else {
            eprintln!(
                "warning: {} seed {}: no metrics.json, nothing blessed",
                case.name, r.seed
            );
            continue;
        };
        match GoldenRun::of_run(m, &r.dir.join("timeseries.csv")) {
            Ok(g) => {
                golden
                    .cases
                    .entry(case.name.clone())
                    .or_default()
                    .insert(r.seed.to_string(), g);
            }
            Err(e) => eprintln!("warning: {} seed {}: {e}, nothing blessed", case.name, r.seed),
        }
    }
}

/// The golden verdict of each run of a case (none when the case is not compared).
fn compare(
    case: &dp_sim::check::Case,
    runs: &[RunReport],
    golden: Option<&GoldenFile>,
    path: Option<&Path>,
) -> Vec<GoldenVerdict> {
    let policy = case.golden;
    if policy.mode == GoldenMode::Off {
        return Vec::new();
    }
    let Some(golden) = golden else {
        if policy.stated && policy.mode == GoldenMode::Exact {
            let where_ = path.map_or("no golden file".to_string(), |p| {
                format!("no golden file {}", p.display())
            });
            return runs
                .iter()
                .map(|r| GoldenVerdict {
                    seed: r.seed,
                    pass: false,
                    message: format!("{where_}: record one with `dp check --bless`"),
                })
                .collect();
        }
        return Vec::new();
    };
    runs.iter()
        .map(|r| {
            let result = match (golden.run(&case.name, r.seed), &r.metrics) {
                (None, _) => {
                    Err("no golden record of this case and seed: record it with `dp check --bless`".to_string())
                }
                (_, None) => Err("the run gave no metrics.json".to_string()),
                (Some(g), Some(m)) => {
                    let csv = r.dir.join("timeseries.csv");
                    GoldenRun::of_run(m, &csv)
                        .map_err(|e| e.to_string())
                        .and_then(|now| dp_sim::check::golden::compare(&policy, g, &now, &csv))
                }
            };
            GoldenVerdict {
                seed: r.seed,
                pass: result.is_ok(),
                message: result.unwrap_or_else(|e| e),
            }
        })
        .collect()
}

fn write_reports(a: &Args, out: &Path, report: &Report) -> Result<()> {
    let write = |p: &Path, text: &str| -> Result<()> {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| anyhow!("{}: {e}", dir.display()))?;
        }
        std::fs::write(p, text).map_err(|e| anyhow!("{}: {e}", p.display()))
    };
    let md = report.markdown();
    write(&out.join("check.md"), &md)?;
    if let Some(p) = &a.markdown {
        write(p, &md)?;
    }
    if let Some(p) = &a.junit {
        write(p, &report.junit())?;
    }
    if let Some(p) = &a.json {
        write(p, &report.json())?;
    }
    Ok(())
}

/// UTC now as JUnit's timestamp wants it: `2026-12-24T14:30:00`.
fn timestamp() -> String {
    let t = time::OffsetDateTime::now_utc();
    format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}",
        t.year(),
        u8::from(t.month()),
        t.day(),
        t.hour(),
        t.minute(),
        t.second()
    )
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "localhost".to_string())
}
