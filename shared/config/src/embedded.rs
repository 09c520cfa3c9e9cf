//! The files compiled into every binary: the S-175 data set (`data/s175/`) and the project's
//! configuration tree (`config/`: scenarios, the vessel, observer gains, `dp check` suites).
//!
//! A `dp` copied anywhere, or installed with `cargo install`, runs with no file beside it.
//! Embedded files have virtual paths that name where they came from, so errors still point at a
//! file: `<built-in>/scenarios/sea_state_2.toml:12:3: key ...` for configuration and
//! `<built-in data>/s175_hydro.json` for the data. Relative references between configuration
//! files (`vessel = "../vessels/s175.toml"`) resolve inside the virtual tree exactly as on disk.
//!
//! Precedence for the vessel data: `--data-dir`, else `$DP_DATA_DIR`, else the embedded set.
//! For a scenario or gain file: a path that exists on disk, else a built-in name.

use std::path::{Component, Path, PathBuf};

/// Virtual root of the embedded configuration tree (the repository's `config/`).
pub const CONFIG_ROOT: &str = "<built-in>";
/// Virtual root of the embedded vessel data (the repository's `data/s175/`).
pub const DATA_ROOT: &str = "<built-in data>";

/// One embedded file: its path below its root and its text.
#[derive(Debug, Clone, Copy)]
pub struct EmbeddedFile {
    pub path: &'static str,
    pub text: &'static str,
}

macro_rules! embed {
    ($dir:literal: $($f:literal),* $(,)?) => {
        &[$(EmbeddedFile { path: $f, text: include_str!(concat!("../../../", $dir, "/", $f)) }),*]
    };
}

/// The data files the model reads (the vessel file names them), verbatim copies of the MSS
/// extracts; licence and provenance in `data/s175/`.
pub static DATA_FILES: &[EmbeddedFile] = embed!("data/s175":
    "s175_hydro.json",
    "s175_force_rao.json",
    "s175_wave_drift.json",
    "wind_coefficients.json",
);

/// The MSS licence, which must accompany every copy of the data (printed by `dp scenarios --export`).
pub static DATA_LICENCE: EmbeddedFile = EmbeddedFile {
    path: "LICENSE-MSS",
    text: include_str!("../../../data/s175/LICENSE-MSS"),
};

/// The configuration tree, paths relative to `config/`.
pub static CONFIG_FILES: &[EmbeddedFile] = embed!("config":
    "scenarios/sea_state_2.toml",
    "scenarios/sea_state_0.toml",
    "scenarios/low_load.toml",
    "scenarios/high_load.toml",
    "scenarios/high_noise.toml",
    "scenarios/current.toml",
    "scenarios/uncertainty.toml",
    "scenarios/feedforward/a_unloaded.toml",
    "scenarios/feedforward/b_no_feedforward.toml",
    "scenarios/feedforward/c_feedforward.toml",
    "scenarios/feedforward/d_feedforward_full.toml",
    "scenarios/feedforward/e_feedforward_full_all_dofs.toml",
    "scenarios/accuracy/ss2_steady_wind_100hz.toml",
    "scenarios/accuracy/ss2_steady_wind_200hz.toml",
    "scenarios/beyond/levelled_sea_state_0.toml",
    "scenarios/beyond/levelled_sea_state_2.toml",
    "scenarios/beyond/levelled_high_load.toml",
    "scenarios/capability/s175_500t.toml",
    "scenarios/capability/s175_1000t.toml",
    "vessels/s175.toml",
    "sites/level1_current_0.25.csv",
    "gains/default.toml",
    "gains/paper.toml",
    "gains/paper_q_mass_scaled.toml",
    "gains/literal_geometric_q.toml",
    "gains/design_form.toml",
    "suites/paper.toml",
    "suites/python_observer.toml",
);

/// The default scenario (`dp simulate` with no scenario): the paper's nominal case.
pub const DEFAULT_SCENARIO: &str = "sea_state_2";

/// Removes `.` and resolves `..` lexically (`a/b/../c` → `a/c`).
pub fn normalise(p: &Path) -> PathBuf {
    let mut out: Vec<Component> = Vec::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out.iter().collect()
}

/// The path below `root` if `p` is a virtual path of that root.
fn below(root: &str, p: &Path) -> Option<String> {
    let n = normalise(p);
    let rest = n.strip_prefix(root).ok()?;
    Some(rest.to_string_lossy().replace('\\', "/"))
}

/// True when `p` names the embedded configuration tree (`<built-in>/...`).
pub fn is_builtin_config(p: &Path) -> bool {
    below(CONFIG_ROOT, p).is_some()
}

/// The virtual path of an embedded configuration file (`scenarios/high_load.toml`).
pub fn config_path(rel: &str) -> PathBuf {
    Path::new(CONFIG_ROOT).join(rel)
}

/// The virtual path of an embedded data file.
pub fn data_path(name: &str) -> PathBuf {
    Path::new(DATA_ROOT).join(name)
}

/// What a built-in file, name or folder argument can fail on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EmbeddedError {
    /// A virtual configuration path with no built-in file behind it.
    #[error("no such built-in file (built-in: {known}; `dp scenarios --export DIR` writes them out)")]
    NoBuiltinFile { known: String },
    /// A virtual data path with no built-in data file behind it.
    #[error(
        "is not among the built-in data files ({known}); give the folder that holds it with --data-dir or $DP_DATA_DIR"
    )]
    NoBuiltinData { known: String },
    /// A file argument that is neither a file nor a built-in name.
    #[error("{arg}: no such file, and no built-in {what} of that name (built-in: {known}; `dp scenarios` lists them)")]
    NoSuchFile { arg: String, what: String, known: String },
    /// A folder argument that is neither a folder nor a built-in one.
    #[error(
        "{arg}: no such folder, and no built-in scenario folder of that name (built-in: scenarios, scenarios/feedforward)"
    )]
    NoSuchFolder { arg: String },
    /// A folder without scenario files.
    #[error("{folder} holds no scenario files (*.toml)")]
    NoScenarios { folder: String },
    /// An export that would replace files (without --force).
    #[error("would overwrite {what} (use --force to replace {them}){list}")]
    WouldOverwrite {
        what: String,
        them: &'static str,
        /// The files, after ": " (empty when `what` names the one file).
        list: String,
    },
    /// A file system error: the path, what was being done, the system's message.
    #[error("{path}: cannot {doing}: {message}")]
    Io {
        path: String,
        doing: &'static str,
        message: String,
    },
}

fn io(path: &Path, doing: &'static str, e: std::io::Error) -> EmbeddedError {
    EmbeddedError::Io {
        path: path.display().to_string(),
        doing,
        message: e.to_string(),
    }
}

/// The text of a virtual configuration path, normalised (`<built-in>/scenarios/../gains/x.toml`).
/// `None` for a path outside the virtual tree; `Some(Err)` for a missing virtual file.
pub fn config_text(p: &Path) -> Option<Result<&'static str, EmbeddedError>> {
    let rel = below(CONFIG_ROOT, p)?;
    Some(
        CONFIG_FILES
            .iter()
            .find(|f| f.path == rel)
            .map(|f| f.text)
            .ok_or_else(|| EmbeddedError::NoBuiltinFile {
                known: CONFIG_FILES.iter().map(|f| f.path).collect::<Vec<_>>().join(", "),
            }),
    )
}

/// The text of a virtual data path; as [`config_text`].
pub fn data_text(p: &Path) -> Option<Result<&'static str, EmbeddedError>> {
    let rel = below(DATA_ROOT, p)?;
    Some(
        DATA_FILES
            .iter()
            .find(|f| f.path == rel)
            .map(|f| f.text)
            .ok_or_else(|| EmbeddedError::NoBuiltinData {
                known: DATA_FILES.iter().map(|f| f.path).collect::<Vec<_>>().join(", "),
            }),
    )
}

/// A built-in file by name within a folder of the tree: `builtin_name("scenarios", "high_load")`
/// → `<built-in>/scenarios/high_load.toml`. Accepts the name with or without `.toml`, and
/// sub-folder names (`feedforward/c_feedforward`).
pub fn builtin_name(folder: &str, name: &str) -> Option<PathBuf> {
    let stem = name.strip_suffix(".toml").unwrap_or(name);
    let rel = format!("{folder}/{stem}.toml");
    CONFIG_FILES.iter().any(|f| f.path == rel).then(|| config_path(&rel))
}

/// The built-in names of a folder (`scenarios` → `sea_state_2`, …, `feedforward/a_unloaded`, …),
/// in the order of [`CONFIG_FILES`].
pub fn builtin_names(folder: &str) -> Vec<&'static str> {
    let prefix = format!("{folder}/");
    CONFIG_FILES
        .iter()
        .filter_map(|f| f.path.strip_prefix(prefix.as_str()))
        .filter_map(|r| r.strip_suffix(".toml"))
        .collect()
}

/// The built-in files directly in a folder of the tree (not in its sub-folders), e.g.
/// `scenarios` → the paper's seven scenarios; `scenarios/feedforward` → the five feed-forward studies.
pub fn builtin_folder(folder: &str) -> Vec<PathBuf> {
    let prefix = format!("{folder}/");
    CONFIG_FILES
        .iter()
        .filter(|f| f.path.strip_prefix(prefix.as_str()).is_some_and(|r| !r.contains('/')))
        .map(|f| config_path(f.path))
        .collect()
}

/// How a command-line file argument resolves.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Resolved {
    /// A file (or folder) on disk.
    Disk(PathBuf),
    /// A built-in file (virtual path).
    Builtin(PathBuf),
}

impl Resolved {
    pub fn path(&self) -> &Path {
        match self {
            Resolved::Disk(p) | Resolved::Builtin(p) => p,
        }
    }

    pub fn into_path(self) -> PathBuf {
        match self {
            Resolved::Disk(p) | Resolved::Builtin(p) => p,
        }
    }
}

/// Resolves a scenario or gain argument: a path that exists wins; else a built-in name of
/// `folder` (`scenarios`, `gains`, `vessels`); else an error listing the built-in names.
/// `what` names the argument in the message (e.g. "scenario").
pub fn resolve_file(arg: &Path, folder: &str, what: &str) -> Result<Resolved, EmbeddedError> {
    if arg.exists() || is_builtin_config(arg) {
        return Ok(if is_builtin_config(arg) {
            Resolved::Builtin(normalise(arg))
        } else {
            Resolved::Disk(arg.to_path_buf())
        });
    }
    if let Some(name) = arg.to_str()
        && let Some(p) = builtin_name(folder, name)
    {
        return Ok(Resolved::Builtin(p));
    }
    Err(EmbeddedError::NoSuchFile {
        arg: arg.display().to_string(),
        what: what.to_string(),
        known: builtin_names(folder).join(", "),
    })
}

/// A scenario argument: a path, a built-in name, or the default scenario when absent.
pub fn resolve_scenario(arg: Option<&Path>) -> Result<PathBuf, EmbeddedError> {
    match arg {
        Some(a) => resolve_file(a, "scenarios", "scenario").map(Resolved::into_path),
        None => Ok(config_path(&format!("scenarios/{DEFAULT_SCENARIO}.toml"))),
    }
}

/// A gain-file argument: a path or a built-in name (`paper`, `default`, …).
pub fn resolve_gains(arg: &Path) -> Result<PathBuf, EmbeddedError> {
    resolve_file(arg, "gains", "gain file").map(Resolved::into_path)
}

/// A vessel-file argument, or the built-in S-175 vessel when absent.
pub fn resolve_vessel(arg: Option<&Path>) -> Result<PathBuf, EmbeddedError> {
    match arg {
        Some(a) => resolve_file(a, "vessels", "vessel file").map(Resolved::into_path),
        None => Ok(config_path("vessels/s175.toml")),
    }
}

/// Resolves a folder of scenarios (`dp simulate --all --scenarios-dir`): a folder on disk wins,
/// else a built-in folder (`scenarios`, `scenarios/feedforward`, or just `feedforward`).
pub fn resolve_scenarios_dir(arg: &Path) -> Result<Vec<PathBuf>, EmbeddedError> {
    if arg.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(arg)
            .map_err(|e| io(arg, "read the folder", e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(EmbeddedError::NoScenarios {
                folder: arg.display().to_string(),
            });
        }
        return Ok(files);
    }
    let s = arg.to_string_lossy().replace('\\', "/");
    let s = s.trim_end_matches('/');
    let s = s.strip_prefix("config/").unwrap_or(s);
    let s = s.strip_prefix(&format!("{CONFIG_ROOT}/")).unwrap_or(s);
    for folder in [s.to_string(), format!("scenarios/{s}")] {
        let mut files = builtin_folder(&folder);
        if !files.is_empty() {
            files.sort();
            return Ok(files);
        }
    }
    Err(EmbeddedError::NoSuchFolder {
        arg: arg.display().to_string(),
    })
}

/// Writes the whole embedded configuration tree below `dir` (`dir/scenarios/…`, `dir/vessels/…`,
/// `dir/gains/…`), so the relative references between the files stay intact. Existing files
/// are never overwritten unless `force`; returns the files written.
pub fn export_config(dir: &Path, force: bool) -> Result<Vec<PathBuf>, EmbeddedError> {
    let targets: Vec<(PathBuf, &str)> = CONFIG_FILES.iter().map(|f| (dir.join(f.path), f.text)).collect();
    if !force {
        let existing: Vec<String> = targets
            .iter()
            .filter(|(p, _)| p.exists())
            .map(|(p, _)| p.display().to_string())
            .collect();
        if !existing.is_empty() {
            return Err(EmbeddedError::WouldOverwrite {
                what: if existing.len() == 1 { "a file" } else { "files" }.to_string(),
                them: "them",
                list: format!(": {}", existing.join(", ")),
            });
        }
    }
    let mut written = Vec::new();
    for (p, text) in targets {
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(|e| io(parent, "create the folder", e))?;
        }
        std::fs::write(&p, text).map_err(|e| io(&p, "write", e))?;
        written.push(p);
    }
    Ok(written)
}

/// Writes the embedded data files and their licence into `dir` (a data folder to edit and pass
/// with `--data-dir`). Existing files are never overwritten unless `force`.
pub fn export_data(dir: &Path, force: bool) -> Result<Vec<PathBuf>, EmbeddedError> {
    let files: Vec<&EmbeddedFile> = DATA_FILES.iter().chain(std::iter::once(&DATA_LICENCE)).collect();
    if !force && let Some(f) = files.iter().find(|f| dir.join(f.path).exists()) {
        return Err(EmbeddedError::WouldOverwrite {
            what: dir.join(f.path).display().to_string(),
            them: "it",
            list: String::new(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|e| io(dir, "create the folder", e))?;
    let mut written = Vec::new();
    for f in files {
        let p = dir.join(f.path);
        std::fs::write(&p, f.text).map_err(|e| io(&p, "write", e))?;
        written.push(p);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    fn tree(root: &Path, sub: &Path, out: &mut Vec<String>) {
        for e in std::fs::read_dir(root.join(sub)).unwrap() {
            let e = e.unwrap();
            let rel = sub.join(e.file_name());
            if e.file_type().unwrap().is_dir() {
                tree(root, &rel, out);
            } else {
                out.push(rel.to_string_lossy().into_owned());
            }
        }
    }

    /// Every file of config/ is embedded (a new scenario cannot be forgotten), and nothing else.
    #[test]
    fn every_config_file_is_embedded() {
        let mut on_disk = Vec::new();
        tree(&repo().join("config"), Path::new(""), &mut on_disk);
        on_disk.sort();
        let mut embedded: Vec<String> = CONFIG_FILES.iter().map(|f| f.path.to_string()).collect();
        embedded.sort();
        assert_eq!(embedded, on_disk);
    }

    /// Every data file a vessel file of config/ names is embedded.
    #[test]
    fn the_vessel_files_data_is_embedded() {
        for f in CONFIG_FILES.iter().filter(|f| f.path.starts_with("vessels/")) {
            let v: toml::Value = toml::from_str(f.text).unwrap();
            for (key, name) in v["data"].as_table().unwrap() {
                let name = name.as_str().unwrap();
                assert!(
                    DATA_FILES.iter().any(|d| d.path == name),
                    "{}: data.{key} = {name} is not embedded",
                    f.path
                );
            }
        }
    }

    #[test]
    fn relative_references_resolve_in_the_virtual_tree() {
        let p = config_path("scenarios/feedforward/a_unloaded.toml");
        let v = p.parent().unwrap().join("../../vessels/s175.toml");
        assert_eq!(
            config_text(&v).unwrap().unwrap(),
            include_str!("../../../config/vessels/s175.toml")
        );
        assert!(config_text(Path::new("config/vessels/s175.toml")).is_none());
        let missing = config_text(&config_path("gains/nope.toml"))
            .unwrap()
            .unwrap_err()
            .to_string();
        assert!(missing.contains("gains/default.toml"), "{missing}");
    }

    #[test]
    fn names_resolve_and_paths_win() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(
            resolve_file(Path::new("high_load"), "scenarios", "scenario").unwrap(),
            Resolved::Builtin(config_path("scenarios/high_load.toml"))
        );
        assert_eq!(
            resolve_file(Path::new("feedforward/c_feedforward.toml"), "scenarios", "scenario").unwrap(),
            Resolved::Builtin(config_path("scenarios/feedforward/c_feedforward.toml"))
        );
        // A file on disk with the same name as a built-in wins.
        let own = dir.path().join("high_load");
        std::fs::write(&own, "x").unwrap();
        assert_eq!(
            resolve_file(&own, "scenarios", "scenario").unwrap(),
            Resolved::Disk(own)
        );
        let e = resolve_file(Path::new("sea_state_9"), "scenarios", "scenario")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sea_state_9") && e.contains("sea_state_2") && e.contains("dp scenarios"),
            "{e}"
        );
    }

    #[test]
    fn scenario_folders_resolve() {
        assert_eq!(resolve_scenarios_dir(Path::new("config/scenarios")).unwrap().len(), 7);
        assert_eq!(resolve_scenarios_dir(Path::new("feedforward")).unwrap().len(), 5);
        assert!(
            resolve_scenarios_dir(Path::new("nowhere"))
                .unwrap_err()
                .to_string()
                .contains("nowhere")
        );
    }

    #[test]
    fn export_keeps_the_tree_and_refuses_to_overwrite() {
        let dir = tempfile::tempdir().unwrap();
        let written = export_config(dir.path(), false).unwrap();
        assert_eq!(written.len(), CONFIG_FILES.len());
        for f in CONFIG_FILES {
            assert_eq!(std::fs::read_to_string(dir.path().join(f.path)).unwrap(), f.text);
        }
        let e = export_config(dir.path(), false).unwrap_err().to_string();
        assert!(e.contains("--force") && e.contains("sea_state_2.toml"), "{e}");
        assert_eq!(export_config(dir.path(), true).unwrap().len(), CONFIG_FILES.len());
        let d = dir.path().join("data");
        assert_eq!(export_data(&d, false).unwrap().len(), DATA_FILES.len() + 1);
        assert!(export_data(&d, false).unwrap_err().to_string().contains("--force"));
    }
}
