//! A running study's progress, for `dp capability --watch` and `dp capability watch DIR`: each
//! study (or shard) appends one JSON line per event to `progress.jsonl`
//! (`progress-shard-I-of-N.jsonl`) in its output directory, and [`Watch::read`] folds every
//! progress file of a directory into the polar so far. The file is a view, not a result: the
//! study's answer is `capability.json`, which does not depend on it.

use super::{CapabilityError, CellResult, Progress, StaticResult, StudySpec};
use crate::sweep::Shard;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The progress file's format tag (the first line's `format`).
pub const PROGRESS_FORMAT: &str = "dp-capability-progress/1";

/// One line of a progress file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// The study's shape: what the polar will hold and which cells this file will report.
    Start {
        format: String,
        shard: Shard,
        cases: Vec<String>,
        directions_deg: Vec<f64>,
        /// This file's cells (indices into the case-major (case × direction) list).
        cells: Vec<usize>,
        /// Bisection steps a cell counts for at most (the progress total is cells × this).
        steps_per_cell: usize,
        /// The environment table's top wind speed (m/s).
        top_m_s: f64,
        /// Wall-clock start (s since the Unix epoch): for the ETA only.
        started_unix_s: f64,
    },
    /// The Level 1 static answer of every (case, direction).
    Statics { statics: Vec<StaticResult> },
    /// One speed of a cell's bisection tried over the seeds.
    Trial {
        cell: usize,
        wind_m_s: f64,
        held: bool,
        /// The criterion that failed it (none if held).
        limited_by: Option<String>,
    },
    /// A cell's answer.
    Cell {
        cell: usize,
        limit_m_s: f64,
        limited_by: String,
    },
    /// The file's study (shard) ended: wall-clock seconds it took.
    End { wall_clock_s: f64 },
}

/// The progress file of a shard (`Shard::WHOLE`: `progress.jsonl`).
pub fn progress_file(dir: &Path, shard: Shard) -> PathBuf {
    if shard == Shard::WHOLE {
        dir.join("progress.jsonl")
    } else {
        dir.join(format!("progress-shard-{}-of-{}.jsonl", shard.index, shard.count))
    }
}

/// The progress files of `dir` (every shard's), in name order; none before a study starts.
pub fn progress_files(dir: &Path) -> Result<Vec<PathBuf>, CapabilityError> {
    super::files::files_named(dir, "progress", ".jsonl")
}

/// A progress line that does not fit the study the files describe.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FoldError {
    #[error("the first line must be the `start` event")]
    NoStart,
    #[error("format `{0}`, expected `{PROGRESS_FORMAT}`")]
    Format(String),
    #[error("a start of another study (cases, directions or shard count differ)")]
    OtherStudy,
    #[error("cell {0} is not in the study")]
    NoSuchCell(usize),
    #[error("cell {0} is reported by another progress file too")]
    ReportedTwice(usize),
}

/// Appends a study's events to its progress file, a whole line per write. A write that fails
/// is kept (the study goes on) and returned by [`ProgressLog::finish`].
pub struct ProgressLog {
    path: PathBuf,
    state: Mutex<(std::fs::File, Option<std::io::Error>)>,
}

impl ProgressLog {
    /// Creates (truncates) the shard's progress file in `dir` and writes the `start` line.
    pub fn create(dir: &Path, shard: Shard, spec: &StudySpec) -> Result<Self, CapabilityError> {
        std::fs::create_dir_all(dir).map_err(|e| CapabilityError::file(dir, e))?;
        let path = progress_file(dir, shard);
        let file = std::fs::File::create(&path).map_err(|e| CapabilityError::file(&path, e))?;
        let log = ProgressLog {
            path,
            state: Mutex::new((file, None)),
        };
        let started_unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        log.write(&Event::Start {
            format: PROGRESS_FORMAT.into(),
            shard,
            cases: spec.cases.iter().map(|c| c.name.clone()).collect(),
            directions_deg: spec.directions_deg.clone(),
            cells: shard.cells(spec.cells()),
            steps_per_cell: spec.max_steps(),
            top_m_s: spec.env.max_wind(),
            started_unix_s,
        });
        Ok(log)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write(&self, e: &Event) {
        let mut line = serde_json::to_string(e).expect("events serialise");
        line.push('\n');
        let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        if s.1.is_none()
            && let Err(err) = s.0.write_all(line.as_bytes())
        {
            s.1 = Some(err);
        }
    }

    /// Writes the `end` line; the first write error, if any, naming the file.
    pub fn finish(&self, wall_clock_s: f64) -> Result<(), CapabilityError> {
        self.write(&Event::End { wall_clock_s });
        let s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        s.1.as_ref()
            .map_or(Ok(()), |e| Err(CapabilityError::file(&self.path, e)))
    }
}

impl Progress for ProgressLog {
    fn statics(&self, statics: &[StaticResult]) {
        self.write(&Event::Statics {
            statics: statics.to_vec(),
        });
    }
    fn trial(&self, cell: usize, wind_m_s: f64, held: bool, limited_by: Option<&str>) {
        self.write(&Event::Trial {
            cell,
            wind_m_s,
            held,
            limited_by: limited_by.map(String::from),
        });
    }
    fn cell(&self, cell: usize, r: &CellResult) {
        self.write(&Event::Cell {
            cell,
            limit_m_s: r.limit_m_s,
            limited_by: r.limited_by.clone(),
        });
    }
}

/// Where one cell's bisection stands.
#[derive(Debug, Clone, PartialEq)]
pub enum CellState {
    /// Not started.
    Pending,
    /// Bisecting: the highest speed held so far and the lowest failed (m/s), speeds tried.
    Running {
        held: Option<f64>,
        failed: Option<f64>,
        trials: usize,
    },
    /// Answered: the limiting speed (m/s) and what limited it.
    Done { limit_m_s: f64, limited_by: String },
}

/// A study's progress as the files in its directory tell it.
#[derive(Debug, Clone, PartialEq)]
pub struct Watch {
    pub cases: Vec<String>,
    pub directions_deg: Vec<f64>,
    pub top_m_s: f64,
    /// The static answers (m/s) by (case, direction), once a file has reported them.
    pub statics: Vec<StaticResult>,
    /// Case-major, `cases × directions`.
    pub cells: Vec<CellState>,
    /// Bisection steps done, over the shards seen ([`Watch::steps_total_expected`]: in all).
    pub steps_done: usize,
    /// Shards: of how many, how many files seen, how many ended.
    pub shard_count: usize,
    pub shards_seen: usize,
    pub shards_ended: usize,
    /// The earliest start among the files (s since the Unix epoch).
    pub started_unix_s: f64,
    /// Steps a cell counts for; which cells the files seen so far will report.
    steps_per_cell: usize,
    reported: Vec<bool>,
}

impl Watch {
    /// Folds every `progress*.jsonl` of `dir`. A last line without its newline is being written
    /// and is left for the next read; any other line that is not an event is an error naming
    /// the file and line.
    pub fn read(dir: &Path) -> Result<Watch, CapabilityError> {
        let files = progress_files(dir)?;
        if files.is_empty() {
            return Err(CapabilityError::file(
                dir,
                "no progress*.jsonl here yet (a study writes it in its --out directory)",
            ));
        }
        let mut w: Option<Watch> = None;
        for f in &files {
            let text = std::fs::read_to_string(f).map_err(|e| CapabilityError::file(f, e))?;
            let whole = text.rfind('\n').map_or("", |i| &text[..i]);
            for (i, line) in whole.lines().enumerate() {
                let event: Event = serde_json::from_str(line)
                    .map_err(|e| CapabilityError::file(f, format!("line {}: not a progress event: {e}", i + 1)))?;
                let at = |m: FoldError| CapabilityError::file(f, format!("line {}: {m}", i + 1));
                match (&mut w, event) {
                    (None, e @ Event::Start { .. }) => w = Some(Watch::start(e).map_err(at)?),
                    (None, _) => return Err(at(FoldError::NoStart)),
                    (Some(w), e) => w.take(e).map_err(at)?,
                }
            }
        }
        w.ok_or_else(|| CapabilityError::file(dir, "the progress files are empty"))
    }

    fn start(e: Event) -> Result<Watch, FoldError> {
        let mut w = Watch {
            cases: Vec::new(),
            directions_deg: Vec::new(),
            top_m_s: 0.0,
            statics: Vec::new(),
            cells: Vec::new(),
            steps_done: 0,
            shard_count: 0,
            shards_seen: 0,
            shards_ended: 0,
            started_unix_s: f64::INFINITY,
            steps_per_cell: 0,
            reported: Vec::new(),
        };
        if let Event::Start {
            cases,
            directions_deg,
            shard,
            top_m_s,
            ..
        } = &e
        {
            w.cases = cases.clone();
            w.directions_deg = directions_deg.clone();
            w.cells = vec![CellState::Pending; cases.len() * directions_deg.len()];
            w.reported = vec![false; w.cells.len()];
            w.shard_count = shard.count;
            w.top_m_s = *top_m_s;
        }
        w.take(e)?;
        Ok(w)
    }

    /// One event into the state.
    fn take(&mut self, e: Event) -> Result<(), FoldError> {
        match e {
            Event::Start {
                format,
                shard,
                cases,
                directions_deg,
                cells,
                steps_per_cell,
                started_unix_s,
                ..
            } => {
                if format != PROGRESS_FORMAT {
                    return Err(FoldError::Format(format));
                }
                if cases != self.cases || directions_deg != self.directions_deg || shard.count != self.shard_count {
                    return Err(FoldError::OtherStudy);
                }
                if let Some(&k) = cells.iter().find(|k| **k >= self.cells.len()) {
                    return Err(FoldError::NoSuchCell(k));
                }
                if let Some(&k) = cells.iter().find(|k| self.reported[**k]) {
                    return Err(FoldError::ReportedTwice(k));
                }
                for k in &cells {
                    self.reported[*k] = true;
                }
                self.steps_per_cell = steps_per_cell;
                self.shards_seen += 1;
                self.started_unix_s = self.started_unix_s.min(started_unix_s);
            }
            Event::Statics { statics } => self.statics = statics,
            Event::Trial {
                cell,
                wind_m_s,
                held: ok,
                ..
            } => {
                let c = self.cells.get_mut(cell).ok_or(FoldError::NoSuchCell(cell))?;
                if let CellState::Pending = c {
                    *c = CellState::Running {
                        held: None,
                        failed: None,
                        trials: 0,
                    };
                }
                if let CellState::Running { held, failed, trials } = c {
                    *trials += 1;
                    if ok {
                        *held = Some(held.map_or(wind_m_s, |h| h.max(wind_m_s)));
                    } else {
                        *failed = Some(failed.map_or(wind_m_s, |f| f.min(wind_m_s)));
                    }
                    self.steps_done += 1;
                }
            }
            Event::Cell {
                cell,
                limit_m_s,
                limited_by,
            } => {
                let c = self.cells.get_mut(cell).ok_or(FoldError::NoSuchCell(cell))?;
                let tried = match c {
                    CellState::Running { trials, .. } => *trials,
                    _ => 0,
                };
                // A cell counts for its full share of steps once answered (the progress bar's
                // padding of bisections that ended early).
                let share = self.steps_per_cell.saturating_sub(tried);
                self.steps_done += share;
                *c = CellState::Done { limit_m_s, limited_by };
            }
            Event::End { .. } => self.shards_ended += 1,
        }
        Ok(())
    }

    /// The case's index.
    pub fn case_index(&self, name: &str) -> Option<usize> {
        self.cases.iter().position(|c| c == name)
    }

    /// The cell of (case, direction).
    pub fn cell(&self, case: usize, direction: usize) -> &CellState {
        &self.cells[case * self.directions_deg.len() + direction]
    }

    /// Every shard has started and ended.
    pub fn finished(&self) -> bool {
        self.shard_count > 0 && self.shards_ended >= self.shard_count
    }

    /// Cells answered, of all.
    pub fn cells_done(&self) -> usize {
        self.cells
            .iter()
            .filter(|c| matches!(c, CellState::Done { .. }))
            .count()
    }

    /// Seconds left at the rate so far, from `now_unix_s` (none before the first step).
    pub fn eta_s(&self, now_unix_s: f64) -> Option<f64> {
        let elapsed = now_unix_s - self.started_unix_s;
        (self.steps_done > 0 && elapsed.is_finite() && elapsed > 0.0).then(|| {
            let all = self.steps_total_expected() as f64;
            elapsed * (all - self.steps_done as f64).max(0.0) / self.steps_done as f64
        })
    }

    /// Steps of the whole study, counting shards not yet started.
    pub fn steps_total_expected(&self) -> usize {
        self.cells.len() * self.steps_per_cell
    }
}
