//! A suite file (docs/check.md): suite-wide defaults and `[[case]]` tables, read with the
//! configuration crate's located errors, so every problem names the suite's file:line:column
//! and key (`suite.toml:14:3: key `case[1].expect[0]`: unknown metrics path ...`).
//!
//! Files a case names (scenario, gains, vessel) resolve against the suite's folder; a name
//! that is no file there is a built-in one (`sea_state_2`, `paper`), as on the command line.

use super::CheckError;
use super::expect::{Expectation, schema};
use super::golden::{GoldenMode, GoldenPolicy};
use dp_config::embedded::{is_builtin_config, normalise, resolve_file};
use dp_config::load::Issues;
use dp_config::{ConfigError, ConfigErrors, ScenarioBundle};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How a case runs: lockstep (deterministic, as fast as it goes) or paced (real time × speed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    Lockstep,
    Paced,
}

/// Keys a suite and a case share (the suite's are the defaults of its cases).
#[derive(Debug, Default)]
struct Common {
    seeds: Option<Vec<u64>>,
    duration_s: Option<f64>,
    gains: Option<String>,
    vessel: Option<String>,
    mode: Option<Mode>,
    speed: Option<f64>,
    golden: Option<GoldenMode>,
    golden_rel: Option<f64>,
    golden_abs: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFile {
    description: Option<String>,
    seeds: Option<Vec<u64>>,
    duration_s: Option<f64>,
    gains: Option<String>,
    vessel: Option<String>,
    mode: Option<Mode>,
    speed: Option<f64>,
    golden: Option<GoldenMode>,
    golden_rel: Option<f64>,
    golden_abs: Option<f64>,
    #[serde(default)]
    case: Vec<CaseFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseFile {
    name: Option<String>,
    scenario: String,
    seeds: Option<Vec<u64>>,
    duration_s: Option<f64>,
    gains: Option<String>,
    vessel: Option<String>,
    mode: Option<Mode>,
    speed: Option<f64>,
    golden: Option<GoldenMode>,
    golden_rel: Option<f64>,
    golden_abs: Option<f64>,
    /// Role → command, as `dp run --exec ROLE=COMMAND`.
    #[serde(default)]
    exec: BTreeMap<String, String>,
    #[serde(default)]
    expect: Vec<String>,
}

impl CaseFile {
    /// The case's keys over the suite's defaults.
    fn common(&self, s: &SuiteFile) -> Common {
        Common {
            seeds: self.seeds.clone().or_else(|| s.seeds.clone()),
            duration_s: self.duration_s.or(s.duration_s),
            gains: self.gains.clone().or_else(|| s.gains.clone()),
            vessel: self.vessel.clone().or_else(|| s.vessel.clone()),
            mode: self.mode.or(s.mode),
            speed: self.speed.or(s.speed),
            golden: self.golden.or(s.golden),
            golden_rel: self.golden_rel.or(s.golden_rel),
            golden_abs: self.golden_abs.or(s.golden_abs),
        }
    }
}

/// One case, checked and resolved.
#[derive(Debug, Clone)]
pub struct Case {
    pub name: String,
    /// 1-based line of the case's `[[case]]` table in the suite.
    pub line: usize,
    /// The scenario as written and as resolved (a file, absolute, or a built-in path).
    pub scenario_arg: String,
    pub scenario: PathBuf,
    /// The gain file replacing the scenario's own (resolved), if any.
    pub gains: Option<PathBuf>,
    /// The vessel file replacing the scenario's own (resolved), if any.
    pub vessel: Option<PathBuf>,
    /// The scenario with the gain and vessel files in force, loaded and validated.
    pub bundle: ScenarioBundle,
    pub seeds: Vec<u64>,
    /// Simulated time per run (s).
    pub duration_s: f64,
    pub mode: Mode,
    /// Paced mode: simulated seconds per wall-clock second.
    pub speed: f64,
    /// `dp run --exec` roles: (role, command).
    pub exec: Vec<(String, String)>,
    pub golden: GoldenPolicy,
    pub expect: Vec<Expectation>,
}

impl Case {
    /// Lockstep with the project's own four roles: `dp run` gives the bytes of the in-process
    /// runner, so the case runs in process. Others go through the pipeline launcher.
    pub fn in_process(&self) -> bool {
        self.mode == Mode::Lockstep && self.exec.is_empty()
    }
}

/// A checked suite.
#[derive(Debug, Clone)]
pub struct Suite {
    /// The suite file (or its built-in path).
    pub path: PathBuf,
    /// The file's stem: the suite's name in the reports.
    pub name: String,
    pub description: String,
    pub cases: Vec<Case>,
}

const ROLES: [&str; 4] = ["plant", "sensors", "observer", "controller"];

impl Suite {
    /// Reads and checks a suite: every problem of the file at once, each located.
    pub fn load(path: &Path) -> Result<Self, CheckError> {
        let src = dp_config::load::read_text(path).map_err(ConfigErrors::from)?;
        Self::from_source(path, &src)
    }

    /// [`Self::load`] with the text given.
    pub fn from_source(path: &Path, src: &str) -> Result<Self, CheckError> {
        let file: SuiteFile = dp_config::load::parse_toml(path, src).map_err(ConfigErrors::from)?;
        let mut issues = Issues::default();
        if file.case.is_empty() {
            let e = ConfigError::new(
                path,
                "the suite has no cases: add a [[case]] table with a scenario and its expectations",
            )
            .at(Some(dp_config::Position { line: 1, column: 1 }));
            return Err(ConfigErrors::from(e).into());
        }
        let schema = schema();
        let mut cases = Vec::new();
        let mut names = BTreeMap::new();
        for (i, c) in file.case.iter().enumerate() {
            let key = format!("case[{i}]");
            if let Some(case) = resolve_case(path, src, &file, c, &key, &schema, &mut issues) {
                if let Some(first) = names.insert(case.name.clone(), i) {
                    issues.push(
                        format!("{key}.name"),
                        format!(
                            "the name `{}` is taken by case[{first}]; case names are unique",
                            case.name
                        ),
                    );
                }
                cases.push(case);
            }
        }
        if !issues.is_empty() {
            return Err(issues.into_errors(path, src).into());
        }
        Ok(Self {
            path: path.to_path_buf(),
            name: path
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| "suite".into()),
            description: file.description.unwrap_or_default(),
            cases,
        })
    }
}

/// A file a case names: relative to the suite's folder when it is a file there, else a
/// built-in name of `folder`.
fn resolve_in(suite: &Path, arg: &str, folder: &str, what: &str) -> Result<PathBuf, String> {
    let beside = suite.parent().unwrap_or(Path::new(".")).join(arg);
    if is_builtin_config(&beside) && dp_config::embedded::config_text(&beside).is_some_and(|t| t.is_ok()) {
        return Ok(normalise(&beside));
    }
    if !is_builtin_config(&beside) && beside.is_file() {
        return std::fs::canonicalize(&beside).map_err(|e| format!("{}: {e}", beside.display()));
    }
    resolve_file(Path::new(arg), folder, what)
        .map(|r| r.into_path())
        .map_err(|e| {
            format!(
                "{e} (a file is looked for beside the suite, in {})",
                suite.parent().unwrap_or(Path::new(".")).display()
            )
        })
        .and_then(|p| {
            // resolve_file also takes a path relative to the working folder; a suite's paths
            // are relative to the suite only, so that is a built-in name or nothing.
            if is_builtin_config(&p) {
                Ok(p)
            } else {
                Err(format!(
                    "{arg}: no such file beside the suite ({}), and no built-in {what} of that name",
                    beside.display()
                ))
            }
        })
}

/// One case, or `None` with its problems pushed.
fn resolve_case(
    path: &Path,
    src: &str,
    file: &SuiteFile,
    c: &CaseFile,
    key: &str,
    schema: &BTreeMap<String, super::Kind>,
    issues: &mut Issues,
) -> Option<Case> {
    let k = |s: &str| format!("{key}.{s}");
    let m = c.common(file);
    // A case's own key if it has one, else the suite's (so the error points where the value is).
    let at = |own: bool, s: &str| if own { k(s) } else { s.to_string() };
    let before = issues.list.len();
    let scenario = resolve_in(path, &c.scenario, "scenarios", "scenario")
        .map_err(|e| issues.push(k("scenario"), e))
        .ok();
    let gains = m.gains.as_ref().and_then(|g| {
        resolve_in(path, g, "gains", "gain file")
            .map_err(|e| issues.push(at(c.gains.is_some(), "gains"), e))
            .ok()
    });
    let vessel = m.vessel.as_ref().and_then(|v| {
        resolve_in(path, v, "vessels", "vessel file")
            .map_err(|e| issues.push(at(c.vessel.is_some(), "vessel"), e))
            .ok()
    });
    let mode = m.mode.unwrap_or(Mode::Lockstep);
    let speed = m.speed.unwrap_or(1.0);
    if !(speed.is_finite() && speed > 0.0) {
        issues.push(
            at(c.speed.is_some(), "speed"),
            format!("{speed} must be > 0 (simulated s per wall-clock s)"),
        );
    }
    if let Some(d) = m.duration_s
        && !(d.is_finite() && d > 0.0)
    {
        issues.push(
            at(c.duration_s.is_some(), "duration_s"),
            format!("{d} must be a positive number of seconds"),
        );
    }
    if m.seeds.as_ref().is_some_and(Vec::is_empty) {
        issues.push(
            at(c.seeds.is_some(), "seeds"),
            "the list of seeds is empty; give at least one",
        );
    }
    let golden = golden_policy(&m, c, issues, &at);
    let exec = exec_roles(c, &k, issues);
    if vessel.is_some() && !(mode == Mode::Lockstep && exec.is_empty()) {
        issues.push(
            at(c.vessel.is_some(), "vessel"),
            "a vessel override needs the in-process runner (lockstep, no exec): the pipeline's \
             processes read the vessel the scenario names; give a scenario file that names this vessel",
        );
    }
    let expect: Vec<Expectation> = c
        .expect
        .iter()
        .enumerate()
        .filter_map(|(j, e)| {
            Expectation::parse(e, schema)
                .map_err(|msg| issues.push(format!("{key}.expect[{j}]"), msg))
                .ok()
        })
        .collect();
    let scenario = scenario?;
    let bundle = load_bundle(&scenario, gains.as_deref(), vessel.as_deref())
        .map_err(|e| issues.push(k("scenario"), format!("{}: {e}", c.scenario)))
        .ok()?;
    if issues.list.len() > before {
        return None;
    }
    let name = c.name.clone().unwrap_or_else(|| {
        Path::new(&c.scenario)
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default()
    });
    if name.is_empty()
        || !name.chars().all(|ch| ch.is_ascii_alphanumeric() || "_-.".contains(ch))
        || name.starts_with('.')
    {
        issues.push(
            k("name"),
            format!("`{name}` is not a case name: letters, digits, _ - . (it names the case's output folder)"),
        );
        return None;
    }
    Some(Case {
        name,
        line: dp_config::locate::locate_key(src, key).map_or(0, |p| p.line),
        scenario_arg: c.scenario.clone(),
        scenario,
        gains,
        vessel,
        seeds: m.seeds.unwrap_or_else(|| vec![bundle.scenario.seed]),
        duration_s: m.duration_s.unwrap_or(bundle.scenario.duration_s),
        bundle,
        mode,
        speed,
        exec,
        golden,
        expect,
    })
}

fn golden_policy(m: &Common, c: &CaseFile, issues: &mut Issues, at: &dyn Fn(bool, &str) -> String) -> GoldenPolicy {
    let d = GoldenPolicy::default();
    let p = GoldenPolicy {
        mode: m.golden.unwrap_or(d.mode),
        rel: m.golden_rel.unwrap_or(d.rel),
        abs: m.golden_abs.unwrap_or(d.abs),
        stated: m.golden.is_some(),
    };
    for (name, v, own) in [
        ("golden_rel", p.rel, c.golden_rel.is_some()),
        ("golden_abs", p.abs, c.golden_abs.is_some()),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            issues.push(at(own, name), format!("{v} must be a finite number >= 0"));
        }
    }
    p
}

fn exec_roles(c: &CaseFile, k: &dyn Fn(&str) -> String, issues: &mut Issues) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for (role, cmd) in &c.exec {
        if !ROLES.contains(&role.as_str()) {
            issues.push(
                k(&format!("exec.{role}")),
                format!("unknown role `{role}` (valid: {})", ROLES.join(", ")),
            );
        } else if cmd.trim().is_empty() {
            issues.push(k(&format!("exec.{role}")), "the command is empty");
        } else {
            out.push((role.clone(), cmd.clone()));
        }
    }
    out
}

/// The scenario with the gain and vessel files in force, checked as a scenario file is (the
/// load against the crane's rating included).
fn load_bundle(scenario: &Path, gains: Option<&Path>, vessel: Option<&Path>) -> Result<ScenarioBundle, ConfigErrors> {
    let mut b = ScenarioBundle::load_with_gains(scenario, gains)?;
    if let Some(v) = vessel {
        b.vessel = dp_config::load::load_validated(v)?;
        b.vessel_path = v.to_path_buf();
        if b.scenario.crane.max_load_t > b.vessel.crane.rated_load_t {
            return Err(ConfigError::new(
                v,
                format!(
                    "the scenario's crane.max_load_t of {} t exceeds this vessel's rating of {} t",
                    b.scenario.crane.max_load_t, b.vessel.crane.rated_load_t
                ),
            )
            .into());
        }
    }
    Ok(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(src: &str) -> Result<Suite, String> {
        Suite::from_source(Path::new("s.toml"), src).map_err(|e| e.to_string())
    }

    #[test]
    fn a_suite_with_defaults_resolves() {
        let s = load(
            "duration_s = 30.0\nseeds = [1, 2]\n[[case]]\nname = \"a\"\nscenario = \"sea_state_2\"\n\
             expect = [\"complete == true\", \"max position.y.rmse < 1\"]\n\
             [[case]]\nscenario = \"high_load\"\nseeds = [7]\nmode = \"paced\"\nspeed = 20.0\n",
        )
        .unwrap();
        assert_eq!(s.cases.len(), 2);
        assert_eq!(s.cases[0].seeds, vec![1, 2]);
        assert_eq!(s.cases[0].duration_s, 30.0);
        assert!(s.cases[0].in_process());
        assert_eq!(s.cases[1].name, "high_load");
        assert_eq!((s.cases[1].seeds.clone(), s.cases[1].mode), (vec![7], Mode::Paced));
        assert_eq!(s.cases[1].line, 7);
    }

    /// The built-in suites load (their scenarios resolve as built-in names) and mean what
    /// their files say.
    #[test]
    fn the_built_in_suites_load() {
        let paper = Suite::load(&dp_config::embedded::config_path("suites/paper.toml")).unwrap();
        let names: Vec<&str> = paper.cases.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "sea_state_0",
                "sea_state_2",
                "high_load",
                "low_load",
                "high_noise",
                "uncertainty",
                "current"
            ]
        );
        assert!(
            paper
                .cases
                .iter()
                .all(|c| c.in_process() && c.seeds == [1, 2, 3] && c.duration_s == 1800.0)
        );
        let py = Suite::load(&dp_config::embedded::config_path("suites/python_observer.toml")).unwrap();
        assert!(!py.cases[0].in_process());
        assert_eq!(py.cases[0].exec[0].0, "observer");
    }

    #[test]
    fn a_vessel_override_is_loaded_and_needs_the_in_process_runner() {
        let s = load("[[case]]\nscenario = \"sea_state_2\"\nvessel = \"s175\"\nduration_s = 10.0\n").unwrap();
        assert_eq!(
            s.cases[0].vessel,
            Some(dp_config::embedded::config_path("vessels/s175.toml"))
        );
        assert_eq!(
            s.cases[0].bundle.vessel_path,
            dp_config::embedded::config_path("vessels/s175.toml")
        );
        let e = load("[[case]]\nscenario = \"sea_state_2\"\nvessel = \"s175\"\nmode = \"paced\"\n").unwrap_err();
        assert!(
            e.starts_with("s.toml:3:10: key `case[0].vessel`") && e.contains("in-process runner"),
            "{e}"
        );
        let e = load("[[case]]\nscenario = \"sea_state_2\"\nvessel = \"nope\"\n").unwrap_err();
        assert!(e.contains("key `case[0].vessel`") && e.contains("nope"), "{e}");
    }

    #[test]
    fn problems_are_located_in_the_suite() {
        let e = load("[[case]]\nscenario = \"sea_state_2\"\nexpect = [\n  \"complete == true\",\n  \"position.q.rmse < 1\",\n]\n").unwrap_err();
        assert!(e.starts_with("s.toml:5:3: key `case[0].expect[1]`: "), "{e}");
        let e = load("description = \"x\"\n").unwrap_err();
        assert!(e.starts_with("s.toml:1:1: ") && e.contains("no cases"), "{e}");
        let e = load("[[case]]\nscenario = \"sea_state_9\"\n").unwrap_err();
        assert!(
            e.starts_with("s.toml:2:12: key `case[0].scenario`") && e.contains("sea_state_9"),
            "{e}"
        );
        let e = load("[[case]]\nscenario = \"sea_state_2\"\nseeds = 3\n").unwrap_err();
        assert!(e.starts_with("s.toml:3:9:"), "{e}");
        let e = load("[[case]]\nscenario = \"sea_state_2\"\nexec = { pilot = \"x\" }\n").unwrap_err();
        assert!(e.contains("unknown role `pilot`"), "{e}");
        let e = load("[[case]]\nscenario = \"sea_state_2\"\n[[case]]\nscenario = \"sea_state_2\"\n").unwrap_err();
        assert!(e.contains("taken by case[0]"), "{e}");
    }
}
