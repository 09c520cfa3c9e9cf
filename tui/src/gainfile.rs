//! Writing a gain set into a gain file with `toml_edit`: values are replaced in place, so the
//! file's comments, key order and array layout stay as they were. The written text is read back
//! with the project's loader before it replaces anything, so a saved file always loads.

use dp_config::gains::{Gains, InjectionForm};
use std::path::Path;
use toml_edit::{Array, DocumentMut, Item, Table, TableLike, Value};

fn table<'a>(doc: &'a mut DocumentMut, name: &str) -> &'a mut dyn TableLike {
    if doc.get(name).and_then(Item::as_table_like).is_none() {
        doc.insert(name, Item::Table(Table::new()));
    }
    doc.get_mut(name)
        .and_then(Item::as_table_like_mut)
        .expect("inserted above")
}

/// Replaces a value, keeping the decoration (spacing, trailing comment) of the old one.
fn set_value(t: &mut dyn TableLike, key: &str, mut new: Value) {
    if let Some(old) = t.get(key).and_then(Item::as_value) {
        *new.decor_mut() = old.decor().clone();
    }
    t.insert(key, Item::Value(new));
}

fn set_str(t: &mut dyn TableLike, key: &str, s: &str) {
    if t.get(key).and_then(Item::as_str) != Some(s) {
        set_value(t, key, Value::from(s));
    }
}

fn set_floats(t: &mut dyn TableLike, key: &str, values: &[f64]) {
    if let Some(a) = t.get_mut(key).and_then(Item::as_array_mut)
        && a.len() == values.len()
    {
        for (i, v) in values.iter().enumerate() {
            a.replace(i, *v);
        }
        return;
    }
    set_value(t, key, Value::Array(values.iter().copied().collect()));
}

fn set_matrix(t: &mut dyn TableLike, key: &str, rows: &[[f64; 3]]) {
    if let Some(a) = t.get_mut(key).and_then(Item::as_array_mut)
        && a.len() == rows.len()
        && a.iter().all(|r| r.as_array().is_some_and(|r| r.len() == 3))
    {
        for (i, row) in rows.iter().enumerate() {
            if let Some(r) = a.get_mut(i).and_then(Value::as_array_mut) {
                for (j, v) in row.iter().enumerate() {
                    r.replace(j, *v);
                }
            }
        }
        return;
    }
    // A new matrix: one row per line, as the project's files write them.
    let mut outer = Array::new();
    for row in rows {
        let mut v = Value::Array(row.iter().copied().collect());
        v.decor_mut().set_prefix("\n    ");
        outer.push_formatted(v);
    }
    outer.set_trailing_comma(true);
    outer.set_trailing("\n");
    set_value(t, key, Value::Array(outer));
}

/// Writes `g` into the document in place.
pub fn update_document(doc: &mut DocumentMut, g: &Gains) {
    if doc.get("description").and_then(Item::as_str) != Some(g.description.as_str()) && !g.description.is_empty() {
        let mut v = Value::from(g.description.as_str());
        if let Some(old) = doc.get("description").and_then(Item::as_value) {
            *v.decor_mut() = old.decor().clone();
        }
        doc.insert("description", Item::Value(v));
    }
    let wf = table(doc, "wave_filter");
    set_floats(wf, "omega_o_rad_s", &g.wave_filter.omega_o_rad_s);
    set_floats(wf, "lambda", &g.wave_filter.lambda);

    let inj = table(doc, "injection");
    let i = &g.injection;
    match i.form {
        InjectionForm::Matrices => {
            set_str(inj, "form", "matrices");
            set_matrix(inj, "k1", &i.k1.unwrap_or_default());
            set_matrix(inj, "k2", &i.k2.unwrap_or_default());
            inj.remove("zeta_n");
            inj.remove("omega_c_rad_s");
        }
        InjectionForm::Design => {
            set_str(inj, "form", "design");
            set_floats(inj, "zeta_n", &i.zeta_n.unwrap_or_default());
            set_floats(inj, "omega_c_rad_s", &i.omega_c_rad_s.unwrap_or_default());
            inj.remove("k1");
            inj.remove("k2");
        }
    }

    let bias = table(doc, "bias");
    set_floats(bias, "time_constants_s", &g.bias.time_constants_s);
    set_matrix(bias, "k3", &g.bias.k3);
    set_matrix(bias, "k4", &g.bias.k4);
    set_str(bias, "scaling", g.bias.scaling.as_str());

    let crane = table(doc, "crane");
    let c = &g.crane;
    set_matrix(crane, "k5", &c.k5);
    set_str(crane, "k5_form", c.k5_form.as_str());
    set_matrix(crane, "q", &c.q);
    set_str(crane, "tip_correction", c.tip_correction.as_str());
    if crane.get("attitude_lowpass_s").and_then(Item::as_float) != Some(c.attitude_lowpass_s) {
        set_value(crane, "attitude_lowpass_s", Value::from(c.attitude_lowpass_s));
    }
}

/// Why a gain file could not be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SaveError {
    /// The file the layout comes from could not be read.
    #[error(transparent)]
    Read(#[from] dp_config::ConfigError),
    /// The new text does not load back as a valid gain file.
    #[error(transparent)]
    Invalid(#[from] dp_config::ConfigErrors),
    /// It is not TOML.
    #[error("{file} is not valid TOML: {message}")]
    NotToml { file: String, message: String },
    /// The new text would not load back as the same gains.
    #[error("the written file would not read back as the same gains")]
    NotTheSame,
    /// The temporary file could not be written, or not renamed over the target.
    #[error("cannot {doing} {path}: {message}")]
    Write {
        doing: &'static str,
        path: String,
        message: String,
    },
}

/// The text of `file` with the gains `g` written into it.
pub fn render(file: &Path, g: &Gains) -> Result<String, SaveError> {
    let src = dp_config::load::read_text(file)?;
    let mut doc: DocumentMut = src.parse().map_err(|e: toml_edit::TomlError| SaveError::NotToml {
        file: file.display().to_string(),
        message: e.to_string(),
    })?;
    update_document(&mut doc, g);
    Ok(doc.to_string())
}

/// Writes `g` to `to`, keeping the comments and layout of `file` (often the same path). The new
/// text must load back as exactly `g` before it replaces `to` (atomically, by rename).
pub fn save(file: &Path, to: &Path, g: &Gains) -> Result<(), SaveError> {
    let text = render(file, g)?;
    let back: Gains = dp_config::load::parse_validated(to, &text)?;
    if back != *g {
        return Err(SaveError::NotTheSame);
    }
    let mut tmp = to.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    fn failed<'p>(doing: &'static str, path: &'p Path) -> impl FnOnce(std::io::Error) -> SaveError + 'p {
        move |e| SaveError::Write {
            doing,
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
    std::fs::write(&tmp, text).map_err(failed("write", &tmp))?;
    std::fs::rename(&tmp, to).map_err(failed("replace", to))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::gains::{Field, GainSet};
    use crate::tests_support::gains_path;

    fn comments(s: &str) -> Vec<&str> {
        s.lines().filter(|l| l.trim_start().starts_with('#')).collect()
    }

    #[test]
    fn unchanged_gains_leave_the_file_byte_for_byte() {
        let path = gains_path("default.toml");
        let g = dp_config::ScenarioBundle::load_gains(&path).unwrap();
        assert_eq!(render(&path, &g).unwrap(), std::fs::read_to_string(&path).unwrap());
    }

    #[test]
    fn changed_values_keep_comments_and_layout() {
        let path = gains_path("default.toml");
        let src = std::fs::read_to_string(&path).unwrap();
        let g = dp_config::ScenarioBundle::load_gains(&path).unwrap();
        let mut set = GainSet::from_file(&g);
        set.set(Field::K1(3), 0, 0.7);
        set.set(Field::Tb, 2, 500.0);
        set.cycle(Field::Scaling, true);
        let new = set.to_file(&g.description).unwrap();
        let text = render(&path, &new).unwrap();
        assert_eq!(comments(&text), comments(&src));
        assert!(text.contains("    [0.7, 0.0, 0.0],\n"), "{text}");
        assert!(text.contains("time_constants_s = [1000.0, 1000.0, 500.0]"), "{text}");
        assert!(text.contains("scaling = \"literal\""), "{text}");
        assert_eq!(text.lines().count(), src.lines().count());
    }

    #[test]
    fn switching_the_form_swaps_the_keys_and_saves_atomically() {
        let path = gains_path("default.toml");
        let g = dp_config::ScenarioBundle::load_gains(&path).unwrap();
        let mut set = GainSet::from_file(&g);
        set.step(Field::OmegaC, 1, 0.1, true);
        let design = set.to_file(&g.description).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("tuned.toml");
        save(&path, &out, &design).unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.contains("form = \"design\""), "{text}");
        assert!(text.contains("omega_c_rad_s = [1.0, 1.1, 1.0]"), "{text}");
        assert!(!text.contains("k1 ="), "{text}");
        assert_eq!(dp_config::ScenarioBundle::load_gains(&out).unwrap(), design);
        // And back to matrices: k1 comes back one row per line.
        set.cycle(Field::InjectionForm, true);
        let matrices = set.to_file(&g.description).unwrap();
        save(&out, &out, &matrices).unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.contains("k1 = [\n    ["), "{text}");
        assert_eq!(dp_config::ScenarioBundle::load_gains(&out).unwrap(), matrices);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
