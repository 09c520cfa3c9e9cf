//! The shape of the code: no import circle between the modules of any library crate
//! (the graph of `crate::<module>` references between the top-level modules of each crate,
//! comments and test modules left out, has no cycle); the TUI's dependency tree has no plotting,
//! CSV or runner crate; the four roles share one tick loop (the stage driver) instead of each
//! writing its own; a gain set's live check (validation + passivity) is written once, in
//! dp-config's `ObserverGains::check`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const CRATES: [&str; 8] = [
    "shared/config",
    "shared/model",
    "shared/sim",
    "shared/msgs",
    "shared/transport",
    "shared/pipeline",
    "tui",
    "fmu",
];

fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().filter_map(|e| e.ok()) {
        let p = e.path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `crate::name` references in code (not comments), before the first `#[cfg(test)]`.
fn references(text: &str) -> BTreeSet<String> {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    let mut refs = BTreeSet::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap_or("");
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                refs.insert(name);
            }
        }
    }
    refs
}

fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rs_files(src, &mut files);
    let module = |f: &Path| -> String {
        let rel = f.strip_prefix(src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .to_string();
        first.trim_end_matches(".rs").to_string()
    };
    // Modules that exist only in tests: `#[cfg(test)] mod x;` in lib.rs, and `tests.rs` files.
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap_or_default();
    let test_only: BTreeSet<String> = lib
        .split("#[cfg(test)]")
        .skip(1)
        .filter_map(|rest| {
            let decl = rest.trim_start().strip_prefix("mod ")?;
            Some(decl.split(';').next()?.trim().to_string())
        })
        .collect();
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let m = module(f);
        if m == "lib" || m == "main" || test_only.contains(&m) || f.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let refs = references(&std::fs::read_to_string(f).unwrap());
        g.entry(m.clone())
            .or_default()
            .extend(refs.into_iter().filter(|r| *r != m));
    }
    let names: BTreeSet<String> = g.keys().cloned().collect();
    for deps in g.values_mut() {
        deps.retain(|d| names.contains(d));
    }
    g
}

fn cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == n) {
            let mut c = path[i..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for d in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(d, g, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    g.keys().find_map(|n| visit(n, g, &mut Vec::new(), &mut done))
}

#[test]
fn no_crate_has_an_import_circle_between_its_modules() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for c in CRATES {
        let g = graph(&root.join(c).join("src"));
        assert!(g.len() > 1, "{c}: no modules found");
        if let Some(cy) = cycle(&g) {
            panic!("{c}: import circle {}", cy.join(" -> "));
        }
    }
}

#[test]
fn the_check_finds_a_circle() {
    let g: BTreeMap<String, BTreeSet<String>> = [
        ("a".to_string(), BTreeSet::from(["b".to_string()])),
        ("b".to_string(), BTreeSet::from(["a".to_string()])),
    ]
    .into();
    assert_eq!(cycle(&g), Some(vec!["a".into(), "b".into(), "a".into()]));
    assert_eq!(
        references("use crate::x::Y; // crate::z\nlet a = crate::w::f();"),
        BTreeSet::from(["x".into(), "w".into()])
    );
}

/// The normal (non-dev, non-build) dependencies of `package`, transitively, from `cargo metadata`.
fn dependency_tree(package: &str) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = std::process::Command::new(cargo)
        .args(["metadata", "--format-version", "1"])
        .current_dir(&root)
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("metadata is JSON");
    let name_of: BTreeMap<String, String> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["id"].as_str().unwrap().to_string(),
                p["name"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let nodes = meta["resolve"]["nodes"].as_array().unwrap();
    let deps_of = |id: &str| -> Vec<String> {
        let node = nodes.iter().find(|n| n["id"] == id).expect("node of the package");
        node["deps"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].is_null()))
            .map(|d| d["pkg"].as_str().unwrap().to_string())
            .collect()
    };
    let start = name_of
        .iter()
        .find(|(_, n)| *n == package)
        .map(|(id, _)| id.clone())
        .expect("the package is in the workspace");
    let (mut seen, mut todo) = (BTreeSet::new(), vec![start]);
    while let Some(id) = todo.pop() {
        for d in deps_of(&id) {
            if seen.insert(d.clone()) {
                todo.push(d);
            }
        }
    }
    seen.into_iter().map(|id| name_of[&id].clone()).collect()
}

#[test]
fn the_tui_depends_on_transport_and_messages_not_on_the_runner_or_plotting() {
    let tree = dependency_tree("dp-tui");
    for wanted in ["dp-transport", "dp-msgs", "ratatui", "iceoryx2"] {
        assert!(tree.contains(wanted), "dp-tui should depend on {wanted}: {tree:?}");
    }
    for banned in ["plotters", "csv", "dp-sim", "dp-pipeline"] {
        assert!(!tree.contains(banned), "dp-tui depends on {banned} (through its tree)");
    }
    // The check can fail: the runner crate does have both.
    let sim = dependency_tree("dp-sim");
    assert!(sim.contains("plotters") && sim.contains("csv"));
}

#[test]
fn the_roles_share_one_tick_loop() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/pipeline/src/roles");
    // What only a hand-written tick loop needs: the wait, the barrier, the tick check, the end.
    let skeleton = [
        "wait_for(",
        "Attached::new",
        "barrier(",
        "expect_tick(",
        "finish(",
        "await_queued(",
    ];
    for role in ["plant", "sensors", "observer", "controller"] {
        let text = std::fs::read_to_string(root.join(format!("{role}.rs"))).unwrap();
        assert_eq!(
            text.matches("drive(").count(),
            1,
            "{role}.rs should run on the stage driver once"
        );
        for s in skeleton {
            assert!(!text.contains(s), "{role}.rs writes its own tick loop ({s})");
        }
    }
    let driver = std::fs::read_to_string(root.join("../../../transport/src/driver.rs")).unwrap();
    for s in ["wait_for(", "barrier(", "expect_tick(", "finish("] {
        assert!(driver.contains(s), "the stage driver has the loop ({s})");
    }
}

/// The workspace's packages other than the lab, from Cargo.toml's members.
const PRODUCT: [&str; 10] = [
    "dp-config",
    "dp-model",
    "dp-sim",
    "dp-msgs",
    "dp-transport",
    "dp-pipeline",
    "dp-processes",
    "dp-tui",
    "dp-fmu",
    "dp-bridge",
];

#[test]
fn no_product_crate_depends_on_the_lab_and_the_lab_has_no_import_circle() {
    for p in PRODUCT {
        let tree = dependency_tree(p);
        assert!(!tree.contains("dp-lab"), "{p} depends on the lab (through its tree)");
    }
    // The check can fail: the lab does depend on the product.
    assert!(dependency_tree("dp-lab").contains("dp-pipeline"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let g = graph(&root.join("lab/src"));
    assert!(g.len() > 1, "lab: no modules found");
    if let Some(cy) = cycle(&g) {
        panic!("lab: import circle {}", cy.join(" -> "));
    }
}

/// Where a gain set's live check is written out: code (comments and test modules left out)
/// that calls the passivity rule or runs the gain file's validation together with it.
fn gain_check_calls(text: &str) -> usize {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    code.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .filter(|l| l.contains(".passivity()"))
        .count()
}

#[test]
fn a_gain_set_is_checked_in_one_place() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let home = root.join("shared/config/src/gains.rs");
    let mut files = Vec::new();
    for dir in ["shared", "tui", "fmu", "processes", "bridge", "lab"] {
        rs_files(&root.join(dir), &mut files);
    }
    let mut found = Vec::new();
    for f in files
        .iter()
        .filter(|f| **f != home && !f.components().any(|c| c.as_os_str() == "tests"))
    {
        let n = gain_check_calls(&std::fs::read_to_string(f).unwrap());
        if n > 0 {
            found.push(format!("{} ({n})", f.strip_prefix(&root).unwrap().display()));
        }
    }
    assert!(
        found.is_empty(),
        "the gain check (validation + passivity) is written in dp-config's `ObserverGains::check`; also in {found:?}"
    );
    // Its two users call it.
    for user in ["tui/src/state/gains.rs", "shared/pipeline/src/roles/observer.rs"] {
        let text = std::fs::read_to_string(root.join(user)).unwrap();
        assert!(text.contains(".check()"), "{user} should use the one gain check");
    }
    // The rule can fail: a second copy of the check is found.
    assert_eq!(
        gain_check_calls("let p = g.passivity();\n// g.passivity()\n#[cfg(test)]\nx.passivity()"),
        1
    );
}
