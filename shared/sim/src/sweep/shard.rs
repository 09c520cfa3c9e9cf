//! Sharded sweeps (`dp sweep ... --shard I/N`, `dp sweep merge`, docs/sweep.md).
//!
//! Shard I of N runs the grid cells k with k mod N = I − 1 (cells are numbered scenario-major,
//! [`Identity::cell`]), so the N shards are disjoint, their union is the grid, and the costly
//! and cheap scenarios spread evenly over the shards. Each writes a partial file
//! `shard-I-of-N.json`: the sweep's [`Identity`], the shard, every run's metrics at full
//! precision (serde_json's shortest round-trip form, read back to the bit by
//! [`super::exact_json`]; checked when the file is written) and the shard's wall clock.
//!
//! [`merge`] checks that the partials are shards 1..N of one sweep, each once, each holding
//! exactly its cells, and rebuilds the per-scenario results from the runs in grid order with the
//! same code as a sweep run whole ([`super::summarise`]), so every file but `timing.json` is
//! the same bytes.

use super::{GridRun, Identity, Plan, ShardClock, SweepError, SweepResult, Timing, machine, run_cells, summarise};
use dp_config::ScenarioBundle;
use dp_model::plant::VesselData;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The partial file's format tag.
pub const FORMAT: &str = "dp-sweep-partial/1";

/// Shard `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// The whole sweep as one shard.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Parses `I/N` with 1 ≤ I ≤ N.
    pub fn parse(spec: &str) -> Result<Self, SweepError> {
        let bad = |why: &str| {
            SweepError::Input(format!(
                "--shard `{spec}`: {why}; expected I/N with 1 ≤ I ≤ N, e.g. --shard 2/8"
            ))
        };
        let (i, n) = spec.split_once('/').ok_or_else(|| bad("no `/`"))?;
        let parse = |s: &str, what: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad(&format!("{what} `{}` is not a whole number", s.trim())))
        };
        let (index, count) = (parse(i, "I")?, parse(n, "N")?);
        if count == 0 {
            return Err(bad("N is 0"));
        }
        if index == 0 {
            return Err(bad(
                "I counts from 1 (a Kubernetes JOB_COMPLETION_INDEX counts from 0: give index + 1)",
            ));
        }
        if index > count {
            return Err(bad(&format!("I = {index} is more than N = {count}")));
        }
        Ok(Self { index, count })
    }

    /// This shard's cells of a grid of `total` runs: k = I − 1, I − 1 + N, …
    pub fn cells(&self, total: usize) -> Vec<usize> {
        (self.index - 1..total).step_by(self.count).collect()
    }

    /// `shard-I-of-N.json`, I zero-padded to N's digits so that the files list in order.
    pub fn file_name(&self) -> String {
        let w = self.count.to_string().len();
        format!("shard-{:0w$}-of-{}.json", self.index, self.count)
    }
}

/// SHA-256 (hex) of what a scenario's runs depend on besides the seed and `--vary`: the parsed
/// scenario, vessel and gain files (JSON of their values, so comments and layout do not count)
/// and the loaded vessel data (every number, shortest round-trip form), without file paths, so
/// shards may read the same files from different places.
pub fn content_hash(bundle: &ScenarioBundle, data: &VesselData) -> String {
    let mut h = Sha256::new();
    for part in [
        serde_json::to_string(&bundle.scenario),
        serde_json::to_string(&bundle.vessel),
        serde_json::to_string(&bundle.gains),
    ] {
        // The config types serialise without fail (plain structs of numbers and strings).
        h.update(part.unwrap_or_default().as_bytes());
        h.update([0]);
    }
    let mut d = data.clone();
    d.hydro.file = PathBuf::new();
    d.force_rao.file = PathBuf::new();
    d.drift.file = PathBuf::new();
    h.update(format!("{d:?}").as_bytes());
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// A shard's result (`shard-I-of-N.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Partial {
    pub format: String,
    pub identity: Identity,
    pub shard: Shard,
    /// Runs in the whole grid.
    pub grid: usize,
    /// This shard's cells, in grid order.
    pub runs: Vec<GridRun>,
    pub wall_clock: ShardClock,
}

/// Runs shard `shard` of the plan (`Shard::WHOLE` for a whole sweep).
pub fn run_shard(
    plan: &Plan,
    shard: Shard,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Partial, SweepError> {
    let total = plan.len();
    if shard.count > total {
        return Err(SweepError::Input(format!(
            "--shard {shard}: the sweep has {total} run(s), so at most {total} shards (N ≤ {total})"
        )));
    }
    let start = Instant::now();
    let cells = shard.cells(total);
    let runs = run_cells(plan, &cells, jobs, progress)?;
    let (machine, cpus) = machine();
    Ok(Partial {
        format: FORMAT.to_string(),
        identity: plan.identity.clone(),
        shard,
        grid: total,
        wall_clock: ShardClock {
            shard,
            file: None,
            runs: runs.len(),
            seconds: start.elapsed().as_secs_f64(),
            jobs: jobs.clamp(1, cells.len().max(1)),
            cpus,
            machine,
        },
        runs,
    })
}

/// Writes the partial as `dir/shard-I-of-N.json`, after checking that the text parses back to
/// exactly the runs (a non-finite number, which JSON cannot hold, is refused here).
pub fn write_partial(p: &Partial, dir: &Path) -> Result<PathBuf, SweepError> {
    std::fs::create_dir_all(dir).map_err(|e| SweepError::Input(format!("{}: {e}", dir.display())))?;
    let path = dir.join(p.shard.file_name());
    let text =
        serde_json::to_string_pretty(p).map_err(|e| SweepError::Input(format!("{}: {e}", path.display())))? + "\n";
    let back = from_text(&text).map_err(|e| SweepError::Input(format!("{}: {e}", path.display())))?;
    if back != *p {
        let bad = p
            .runs
            .iter()
            .zip(&back.runs)
            .find(|(a, b)| a != b)
            .map_or(String::new(), |(a, _)| format!(" (first: seed {})", a.run.seed));
        return Err(SweepError::Input(format!(
            "{}: a run's metrics do not survive JSON (a NaN or infinite value?){bad}",
            path.display()
        )));
    }
    crate::run::write_atomic(&path, &text)?;
    Ok(path)
}

/// A partial from its text, every number to the bit ([`super::exact_json`]); a file that is not
/// one is reported with serde_json's line and column.
fn from_text(text: &str) -> Result<Partial, String> {
    let exact = super::exact_json::parse(text)
        .map_err(|e| e.to_string())
        .and_then(|v| serde_json::from_value(v).map_err(|e| e.to_string()));
    exact.map_err(|e| match serde_json::from_str::<Partial>(text) {
        Err(located) => located.to_string(),
        Ok(_) => e,
    })
}

/// Is this a partial's file name (`shard-I-of-N.json`)?
fn is_partial_name(name: &str) -> bool {
    name.strip_prefix("shard-")
        .and_then(|s| s.strip_suffix(".json"))
        .and_then(|s| s.split_once("-of-"))
        .is_some_and(|(i, n)| {
            !i.is_empty() && !n.is_empty() && (i.bytes().chain(n.bytes())).all(|b| b.is_ascii_digit())
        })
}

/// Reads the partials at `paths`: a file is read as a partial, a directory for every
/// `shard-*-of-*.json` in it (in name order).
pub fn read_partials(paths: &[PathBuf]) -> Result<Vec<(PathBuf, Partial)>, SweepError> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| SweepError::Input(format!("{}: {e}", p.display())))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.is_file() && f.file_name().and_then(|n| n.to_str()).is_some_and(is_partial_name))
                .collect();
            if found.is_empty() {
                return Err(SweepError::Input(format!(
                    "{}: no shard-I-of-N.json partial in this directory (written by dp sweep ... --shard I/N --out DIR)",
                    p.display()
                )));
            }
            found.sort();
            files.extend(found);
        } else {
            files.push(p.clone());
        }
    }
    files
        .into_iter()
        .map(|f| {
            let text = std::fs::read_to_string(&f)
                .map_err(|e| SweepError::Input(format!("{}: cannot read the file: {e}", f.display())))?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| SweepError::Input(format!("{}: not JSON: {e}", f.display())))?;
            match v.get("format").and_then(|x| x.as_str()) {
                Some(FORMAT) => {}
                Some(other) => {
                    return Err(SweepError::Input(format!(
                        "{}: format `{other}`, but this dp reads `{FORMAT}` partials",
                        f.display()
                    )));
                }
                None => {
                    return Err(SweepError::Input(format!(
                        "{}: not a sweep partial (no `format` field; written by dp sweep ... --shard I/N)",
                        f.display()
                    )));
                }
            }
            let p = from_text(&text).map_err(|e| SweepError::Input(format!("{}: {e}", f.display())))?;
            Ok((f, p))
        })
        .collect()
}

/// The first difference of two identities, in words.
fn identity_difference(a: &Identity, b: &Identity) -> String {
    if a.scenarios.len() != b.scenarios.len() {
        return format!("{} scenario(s) vs {}", a.scenarios.len(), b.scenarios.len());
    }
    for (x, y) in a.scenarios.iter().zip(&b.scenarios) {
        if x.file != y.file {
            return format!("scenario file `{}` vs `{}`", x.file, y.file);
        }
        if x.sha256 != y.sha256 {
            return format!(
                "`{}`: the scenario, vessel, gains or vessel data differ (content hash {} vs {})",
                x.file,
                &x.sha256[..x.sha256.len().min(12)],
                &y.sha256[..y.sha256.len().min(12)]
            );
        }
        if x.seeds != y.seeds {
            let r = |s: &[u64]| {
                format!(
                    "{} seeds ({}–{})",
                    s.len(),
                    s.first().unwrap_or(&0),
                    s.last().unwrap_or(&0)
                )
            };
            return format!("`{}`: {} vs {}", x.file, r(&x.seeds), r(&y.seeds));
        }
        if x.duration_s != y.duration_s {
            return format!("`{}`: {} s per run vs {} s", x.file, x.duration_s, y.duration_s);
        }
        if x.name != y.name {
            return format!("scenario name `{}` vs `{}`", x.name, y.name);
        }
    }
    if a.vary != b.vary {
        let l = |v: &[super::Vary]| {
            if v.is_empty() {
                "no --vary".to_string()
            } else {
                v.iter()
                    .map(|v| format!("--vary {}", v.spec()))
                    .collect::<Vec<_>>()
                    .join(" ")
            }
        };
        return format!("{} vs {}", l(&a.vary), l(&b.vary));
    }
    format!("command `{}` vs `{}`", a.command, b.command)
}

/// A sweep's results from its runs, as written by [`super::write_sweep`].
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    pub identity: Identity,
    /// Per scenario, in the command's order.
    pub results: Vec<SweepResult>,
    pub timing: Timing,
}

/// Merges partials (from [`read_partials`], or a [`run_shard`] of `Shard::WHOLE` with any
/// path): they must be shards 1..N of one sweep, each exactly once, written by this `dp`
/// version, each with exactly its cells.
pub fn merge(parts: Vec<(PathBuf, Partial)>) -> Result<Merged, SweepError> {
    let Some((first_path, first)) = parts.first() else {
        return Err(SweepError::Input(
            "nothing to merge: give the partials' directories or files".into(),
        ));
    };
    let ours = env!("CARGO_PKG_VERSION");
    let n = first.shard.count;
    let mut by_index: BTreeMap<usize, &Path> = BTreeMap::new();
    for (path, p) in &parts {
        let f = path.display();
        if p.identity.dp_version != ours {
            return Err(SweepError::Input(format!(
                "{f}: written by dp {}, this is dp {ours}: merge with the version that ran the shards",
                p.identity.dp_version
            )));
        }
        if p.identity != first.identity {
            return Err(SweepError::Input(format!(
                "{f}: not the same sweep as {}: {}",
                first_path.display(),
                identity_difference(&first.identity, &p.identity)
            )));
        }
        if p.shard.count != n {
            return Err(SweepError::Input(format!(
                "{f}: shard {}, but {} is shard {}: all shards of a sweep have the same N",
                p.shard,
                first_path.display(),
                first.shard
            )));
        }
        if p.shard.index == 0 || p.shard.index > n {
            return Err(SweepError::Input(format!(
                "{f}: shard {} is not one of 1..{n}",
                p.shard
            )));
        }
        if let Some(other) = by_index.insert(p.shard.index, path) {
            return Err(SweepError::Input(format!(
                "shard {} given twice: {} and {f}",
                p.shard,
                other.display()
            )));
        }
        let grid = p.identity.len();
        if p.grid != grid {
            return Err(SweepError::Input(format!(
                "{f}: a grid of {} runs, but its sweep has {grid}",
                p.grid
            )));
        }
        let expect = p.shard.cells(grid);
        let got: Vec<usize> = p.runs.iter().map(|r| r.index).collect();
        if got != expect {
            let missing: Vec<String> = expect
                .iter()
                .filter(|k| !got.contains(k))
                .map(usize::to_string)
                .collect();
            let foreign: Vec<String> = got
                .iter()
                .filter(|k| !expect.contains(k))
                .map(usize::to_string)
                .collect();
            return Err(SweepError::Input(format!(
                "{f}: shard {} of a grid of {grid} must hold its {} runs (k mod {n} = {}) once each, in order; \
                 missing: [{}]; not its own: [{}]{}",
                p.shard,
                expect.len(),
                p.shard.index - 1,
                missing.join(", "),
                foreign.join(", "),
                if missing.is_empty() && foreign.is_empty() {
                    "; a run repeated or out of order"
                } else {
                    ""
                }
            )));
        }
        for r in &p.runs {
            let cell = p.identity.cell(r.index);
            if cell != Some((r.scenario, r.run.seed)) || r.run.metrics.seed != r.run.seed {
                return Err(SweepError::Input(format!(
                    "{f}: run {} is scenario {} seed {}, but that cell of the grid is {cell:?}",
                    r.index, r.scenario, r.run.seed
                )));
            }
        }
    }
    let missing: Vec<String> = (1..=n)
        .filter(|i| !by_index.contains_key(i))
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(SweepError::Input(format!(
            "shard(s) {} missing (have {} of {n}: {})",
            missing.join(", "),
            by_index.len(),
            by_index
                .iter()
                .map(|(i, p)| format!("{i}/{n} in {}", p.display()))
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let identity = first.identity.clone();
    let mut shards = Vec::new();
    let mut runs: Vec<GridRun> = Vec::with_capacity(identity.len());
    for (path, p) in parts {
        let mut clock = p.wall_clock;
        clock.file = Some(path.display().to_string()).filter(|s| !s.is_empty());
        shards.push(clock);
        runs.extend(p.runs);
    }
    shards.sort_by_key(|c| c.shard);
    runs.sort_by_key(|r| r.index);
    let mut per: Vec<Vec<super::SweepRun>> = vec![Vec::new(); identity.scenarios.len()];
    let mut clocks = Vec::with_capacity(runs.len());
    for r in runs {
        per[r.scenario].push(r.run);
        clocks.push(r.wall_clock);
    }
    let results = identity
        .scenarios
        .iter()
        .zip(per)
        .map(|(id, runs)| summarise(id, &identity.vary, runs))
        .collect();
    Ok(Merged {
        identity,
        results,
        timing: Timing { shards, runs: clocks },
    })
}
