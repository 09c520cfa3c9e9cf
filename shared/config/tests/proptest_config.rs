//! Property tests of config parsing: random edits of the repository's own scenario,
//! vessel and gain files never panic, and always give either a valid config or errors that
//! carry a location (line and column) in the file.

use dp_config::load::{Validate, parse_validated};
use dp_config::{Gains, Scenario, Vessel};
use proptest::prelude::*;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

/// One random edit of a TOML text.
#[derive(Debug, Clone)]
enum Edit {
    DeleteLine(usize),
    DuplicateLine(usize),
    /// Replace the value of the n-th `key = value` line with a token.
    Value(usize, String),
    Insert(usize, String),
    Truncate(usize),
}

fn token() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("-1.0".to_string()),
        Just("0".to_string()),
        Just("1e308".to_string()),
        Just("\"text\"".to_string()),
        Just("true".to_string()),
        Just("[]".to_string()),
        Just("[1.0, 2.0]".to_string()),
        Just("[[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]".to_string()),
        Just("{ a = 1 }".to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        any::<i64>().prop_map(|v| v.to_string()),
        "[a-z_]{1,8}".prop_map(|s| format!("\"{s}\"")),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<usize>().prop_map(Edit::DeleteLine),
        any::<usize>().prop_map(Edit::DuplicateLine),
        (any::<usize>(), token()).prop_map(|(i, t)| Edit::Value(i, t)),
        (
            any::<usize>(),
            prop_oneof![
                Just("unknown_key = 1".to_string()),
                Just("[unknown_table]".to_string()),
                Just("= broken".to_string()),
                Just("[[propulsion.thrusters]]".to_string()),
                "[a-z_]{1,10} = [0-9]{1,3}".prop_map(|s| s),
            ]
        )
            .prop_map(|(i, s)| Edit::Insert(i, s)),
        any::<usize>().prop_map(Edit::Truncate),
    ]
}

fn apply(src: &str, e: &Edit) -> String {
    let mut lines: Vec<String> = src.lines().map(str::to_string).collect();
    let n = lines.len();
    match e {
        Edit::DeleteLine(i) if n > 0 => {
            lines.remove(i % n);
        }
        Edit::DuplicateLine(i) if n > 0 => {
            let l = lines[i % n].clone();
            lines.insert(i % n, l);
        }
        Edit::DeleteLine(_) | Edit::DuplicateLine(_) => {}
        Edit::Value(i, t) => {
            let kv: Vec<usize> = (0..lines.len())
                .filter(|&k| lines[k].contains(" = ") && !lines[k].trim_start().starts_with('#'))
                .collect();
            if !kv.is_empty() {
                let k = kv[i % kv.len()];
                let key = lines[k].split(" = ").next().unwrap_or("").to_string();
                lines[k] = format!("{key} = {t}");
            }
        }
        Edit::Insert(i, s) => lines.insert(i % (n + 1), s.clone()),
        Edit::Truncate(i) => {
            let text = lines.join("\n");
            let mut cut = i % (text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            return text[..cut].to_string();
        }
    }
    lines.join("\n") + "\n"
}

fn check<T: DeserializeOwned + Validate>(file: &str, edits: &[Edit]) {
    let path = repo(file);
    let mut src = std::fs::read_to_string(&path).unwrap();
    for e in edits {
        src = apply(&src, e);
    }
    if let Err(errs) = parse_validated::<T>(&path, &src) {
        assert!(!errs.0.is_empty());
        for e in &errs.0 {
            let p = e
                .position
                .unwrap_or_else(|| panic!("error without a location: {e}\n--- text ---\n{src}"));
            assert!(p.line >= 1 && p.column >= 1, "{e}");
            assert!(
                e.to_string()
                    .starts_with(&format!("{}:{}:{}", path.display(), p.line, p.column)),
                "{e}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn scenario_edits_never_panic(edits in prop::collection::vec(edit(), 1..4)) {
        check::<Scenario>("config/scenarios/sea_state_2.toml", &edits);
    }

    #[test]
    fn vessel_edits_never_panic(edits in prop::collection::vec(edit(), 1..4)) {
        check::<Vessel>("config/vessels/s175.toml", &edits);
    }

    #[test]
    fn gain_edits_never_panic(edits in prop::collection::vec(edit(), 1..4)) {
        check::<Gains>("config/gains/default.toml", &edits);
    }
}

#[test]
fn the_unedited_files_are_valid() {
    for f in ["config/scenarios/sea_state_2.toml", "config/scenarios/current.toml"] {
        parse_validated::<Scenario>(&repo(f), &std::fs::read_to_string(repo(f)).unwrap()).unwrap();
    }
    parse_validated::<Vessel>(
        &repo("config/vessels/s175.toml"),
        &std::fs::read_to_string(repo("config/vessels/s175.toml")).unwrap(),
    )
    .unwrap();
}

#[test]
fn a_non_positive_definite_observer_mass_is_refused_with_its_location() {
    let path = repo("config/vessels/s175.toml");
    let src = std::fs::read_to_string(&path).unwrap()
        + "\n[observer_model]\nmass = [[2.6e7, 0.0, 0.0], [0.0, -4.0e7, 0.0], [0.0, 0.0, 7.6e10]]\ndamping = [[4.8e5, 0.0, 0.0], [0.0, 3.6e5, 0.0], [0.0, 0.0, 3.4e9]]\n";
    let e = parse_validated::<Vessel>(&path, &src).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("key `observer_model.mass`") && s.contains("not positive definite"),
        "{s}"
    );
    let line = src.lines().position(|l| l.starts_with("mass = ")).unwrap() + 1;
    assert_eq!(e.0[0].position.map(|p| p.line), Some(line), "{s}");
    let src2 = src.replace("[0.0, -4.0e7, 0.0]", "[1.0e6, 4.0e7, 0.0]");
    let s2 = parse_validated::<Vessel>(&path, &src2).unwrap_err().to_string();
    assert!(s2.contains("not symmetric"), "{s2}");
}
