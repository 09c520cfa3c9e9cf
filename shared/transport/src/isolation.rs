//! One iceoryx2 configuration per run: its own file prefix and its own root directory, so runs
//! and tests never meet, nothing reads a global iceoryx2 config file, and a run's resources can
//! be found and removed after it ends (also after a crash).
//!
//! A run named `NAME` uses the prefix `dp_NAME.` (shared-memory files `/dev/shm/dp_NAME.*`) and
//! the root `/dev/shm/dp_NAME.root/` (node and service directories, event sockets). The `.`
//! cannot occur in a name, so no run's prefix is the start of another's. The root is on tmpfs
//! rather than under `/tmp`: iceoryx2 fsyncs its static files (58 times for one run), which on
//! a disk-backed `/tmp` cost about 4 ms each. Everything of a run is thus `/dev/shm/dp_NAME.*`.

use anyhow::{Result, anyhow, bail};
use iceoryx2::prelude::*;
use std::path::{Path as StdPath, PathBuf};

/// Where POSIX shared memory appears on Linux; the per-run roots live there too.
pub const SHM_DIR: &str = "/dev/shm";
/// Suffix of a run's root directory after its prefix.
pub const ROOT_SUFFIX: &str = "root";
/// Longest run name (keeps every iceoryx2 file name well inside its limits).
pub const MAX_NAME: usize = 40;

/// The iceoryx2 identity of one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunIpc {
    prefix: String,
    root: PathBuf,
}

impl RunIpc {
    /// The identity of the run `name` (letters, digits, `-` and `_`; at most [`MAX_NAME`]).
    pub fn for_run(name: &str) -> Result<Self> {
        if name.is_empty() || name.len() > MAX_NAME {
            bail!("run name {name:?} must have 1 to {MAX_NAME} characters");
        }
        if let Some(c) = name
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
        {
            bail!("run name {name:?} may hold only letters, digits, '-' and '_' (found {c:?})");
        }
        let prefix = format!("dp_{name}.");
        Ok(Self {
            root: PathBuf::from(SHM_DIR).join(format!("{prefix}{ROOT_SUFFIX}")),
            prefix,
        })
    }

    /// A name no other run uses: process id and the monotonic clock.
    pub fn unique_name() -> String {
        format!("{}-{:x}", std::process::id(), dp_msgs::monotonic_ns() % 0xffff_ffff)
    }

    /// The identity handed to a child process (its `--ipc-prefix` and `--ipc-root`).
    pub fn from_parts(prefix: &str, root: &StdPath) -> Result<Self> {
        if prefix.is_empty() || !prefix.is_ascii() || prefix.contains('/') {
            bail!("invalid iceoryx2 prefix {prefix:?}");
        }
        if !root.is_absolute() {
            bail!("the iceoryx2 root {} must be an absolute path", root.display());
        }
        Ok(Self {
            prefix: prefix.to_string(),
            root: root.to_path_buf(),
        })
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    pub fn root(&self) -> &StdPath {
        &self.root
    }

    /// The run's config: iceoryx2's built-in defaults (never a config file) with this run's
    /// prefix and root, and iceoryx2's automatic dead-node clean-up off.
    ///
    /// That clean-up runs when a node is created or dropped and when a service is opened. When
    /// the four processes leave at once, one of them can see a sibling in the middle of its
    /// teardown (lock released, details already gone) as a dead node without details, and
    /// iceoryx2 then cleans it with `Config::global_config()` — which reads
    /// `./config/iceoryx2.toml` or warns that it found none. The launcher (and the TUI) clean
    /// up explicitly instead, with this config: [`RunIpc::remove_leftovers`].
    pub fn config(&self) -> Result<Config> {
        let mut c = Config::default();
        c.global.node.cleanup_dead_nodes_on_creation = false;
        c.global.node.cleanup_dead_nodes_on_destruction = false;
        c.global.service.cleanup_dead_nodes_on_open = false;
        c.global.prefix =
            FileName::new(self.prefix.as_bytes()).map_err(|e| anyhow!("iceoryx2 prefix {:?}: {e:?}", self.prefix))?;
        let mut root = self.root.display().to_string();
        if !root.ends_with('/') {
            root.push('/');
        }
        let path = Path::new(root.as_bytes()).map_err(|e| anyhow!("iceoryx2 root {root:?}: {e:?}"))?;
        c.global.set_root_path(&path);
        Ok(c)
    }

    /// The run's files in /dev/shm (shared memory and the root directory).
    pub fn shm_files(&self) -> Vec<PathBuf> {
        let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
            return Vec::new();
        };
        let mut v: Vec<PathBuf> = dir
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with(&self.prefix))
            .map(|e| e.path())
            .collect();
        v.sort();
        v
    }

    /// Everything of this run still on the machine: shared-memory files and the root directory.
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let mut v = self.shm_files();
        if self.root.exists() && !v.contains(&self.root) {
            v.push(self.root.clone());
        }
        v
    }

    /// Nodes of this run whose process is alive: (process id, node name).
    pub fn alive_nodes(&self) -> Result<Vec<(i32, String)>> {
        let cfg = self.config()?;
        let mut alive = Vec::new();
        if !self.root.exists() {
            return Ok(alive);
        }
        Node::<ipc::Service>::list(&cfg, |state| {
            if let NodeState::Alive(view) = &state {
                use iceoryx2::node::NodeView;
                let (pid, name) = view
                    .details()
                    .as_ref()
                    .map(|d| (d.process_id().value(), d.name().to_string()))
                    .unwrap_or((0, String::new()));
                alive.push((pid, name));
            }
            CallbackProgression::Continue
        })
        .map_err(|e| anyhow!("listing the iceoryx2 nodes of {}: {e:?}", self.prefix))?;
        Ok(alive)
    }

    /// Removes the resources of this run's dead nodes (processes killed without clean-up).
    /// Returns how many dead nodes were found.
    pub fn remove_stale(&self) -> Result<usize> {
        if !self.root.exists() {
            return Ok(0);
        }
        let cfg = self.config()?;
        let mut dead = Vec::new();
        Node::<ipc::Service>::list(&cfg, |state| {
            if let NodeState::Dead(view) = state {
                dead.push(view);
            }
            CallbackProgression::Continue
        })
        .map_err(|e| anyhow!("listing the iceoryx2 nodes of {}: {e:?}", self.prefix))?;
        let n = dead.len();
        for view in dead {
            use iceoryx2::node::NodeView;
            // Without its details file iceoryx2 would clean up with the global config (which
            // reads ./config/iceoryx2.toml): leave such a node to `remove_leftovers`. A failure
            // also leaves files that `remove_leftovers` deletes.
            if view.details().is_some() {
                let _ = view.try_remove_stale_resources();
            }
        }
        Ok(n)
    }

    /// Removes whatever this run left: the stale resources of dead nodes, then — when no node
    /// of the run is alive — every `/dev/shm/<prefix>*` file (a clean exit still leaves a
    /// 16-byte `global_mgmt` segment) and the root directory. Shared memory and the root are
    /// removed together, never one without the other (iceoryx2 issue #601).
    pub fn remove_leftovers(&self) -> Result<()> {
        self.remove_stale()?;
        let alive = self.alive_nodes()?;
        if !alive.is_empty() {
            bail!(
                "iceoryx2 resources of run prefix {} are still in use by {}",
                self.prefix,
                alive
                    .iter()
                    .map(|(pid, name)| format!("{name} (pid {pid})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        for f in self.leftovers() {
            let r = if f.is_dir() {
                std::fs::remove_dir_all(&f)
            } else {
                std::fs::remove_file(&f)
            };
            if let Err(e) = r
                && e.kind() != std::io::ErrorKind::NotFound
            {
                bail!("removing {}: {e}", f.display());
            }
        }
        Ok(())
    }

    /// Earlier runs that died without clean-up (e.g. their launcher was killed): every
    /// `/dev/shm/dp_*.root` older than `min_age` with no live node.
    pub fn abandoned(min_age: std::time::Duration) -> Vec<RunIpc> {
        let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for e in dir.filter_map(|e| e.ok()) {
            let file = e.file_name().to_string_lossy().to_string();
            let Some(stem) = file.strip_suffix(ROOT_SUFFIX) else {
                continue;
            };
            if !stem.starts_with("dp_") || !stem.ends_with('.') || !e.path().is_dir() {
                continue;
            }
            let old = e
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age >= min_age);
            if !old {
                continue;
            }
            let run = RunIpc {
                prefix: stem.to_string(),
                root: e.path(),
            };
            if run.alive_nodes().is_ok_and(|a| a.is_empty()) {
                out.push(run);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked_and_map_to_prefix_and_root() {
        let r = RunIpc::for_run("test-1_a").unwrap();
        assert_eq!(r.prefix(), "dp_test-1_a.");
        assert_eq!(r.root(), StdPath::new("/dev/shm/dp_test-1_a.root"));
        assert!(RunIpc::for_run("a/b").is_err());
        assert!(RunIpc::for_run("").is_err());
        assert!(RunIpc::for_run(&"x".repeat(MAX_NAME + 1)).is_err());
        let c = r.config().unwrap();
        assert_eq!(c.global.prefix.as_bytes(), b"dp_test-1_a.");
        // No run's prefix starts another's.
        let other = RunIpc::for_run("test-1_a_b").unwrap();
        assert!(!other.prefix().starts_with(r.prefix()));
    }
}
