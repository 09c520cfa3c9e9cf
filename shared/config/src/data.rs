//! The S-175 vessel data: where it comes from, and reading its JSON files into checked tables.
//!
//! The data is `--data-dir`, else `$DP_DATA_DIR`, else the set compiled into the binary
//! (`data/s175/` of the repository, see [`crate::embedded`]). The files come from the
//! MIT-licensed MSS toolbox; their licence and provenance are in `data/s175/`.

use crate::error::ConfigError;
use serde::Deserialize;
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Environment variable that sets the data directory.
pub const DATA_DIR_ENV: &str = "DP_DATA_DIR";

/// Where the vessel data is read from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DataDir {
    /// The data compiled into the binary.
    Embedded,
    /// A folder on disk (`--data-dir` or `$DP_DATA_DIR`) that exists.
    Dir(PathBuf),
}

impl DataDir {
    /// Picks the data from the flag, else the environment, else the embedded set; a folder that
    /// was named must exist.
    pub fn resolve(flag: Option<&Path>) -> Result<Self, ConfigError> {
        let (dir, how) = match flag {
            Some(p) => (p.to_path_buf(), "given by --data-dir"),
            None => match std::env::var_os(DATA_DIR_ENV) {
                Some(v) if !v.is_empty() => (PathBuf::from(v), "given by $DP_DATA_DIR"),
                _ => return Ok(Self::Embedded),
            },
        };
        if !dir.is_dir() {
            return Err(ConfigError::new(
                &dir,
                format!(
                    "the S-175 data directory ({how}) does not exist. Point --data-dir or \
                     ${DATA_DIR_ENV} at the folder that holds s175_hydro.json, or unset both to \
                     use the data built into dp (`dp scenarios --export-data DIR` writes it out)"
                ),
            ));
        }
        Ok(Self::Dir(dir))
    }

    /// The folder on disk, `None` for the embedded data.
    pub fn dir(&self) -> Option<&Path> {
        match self {
            Self::Embedded => None,
            Self::Dir(d) => Some(d),
        }
    }

    /// The path of a data file: in the folder, or the virtual `<built-in data>/NAME` that the
    /// loaders below read from the binary.
    pub fn file(&self, name: &str) -> PathBuf {
        match self {
            Self::Embedded => crate::embedded::data_path(name),
            Self::Dir(d) => d.join(name),
        }
    }

    /// Says where the data comes from, for reports and logs.
    pub fn describe(&self) -> String {
        match self {
            Self::Embedded => "built-in S-175 data (MSS)".into(),
            Self::Dir(d) => d.display().to_string(),
        }
    }
}

fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let owned;
    let text: &str = match crate::embedded::data_text(path) {
        Some(t) => t.map_err(|e| ConfigError::new(path, e.to_string()))?,
        None => {
            owned = std::fs::read_to_string(path).map_err(|e| {
                ConfigError::new(
                    path,
                    format!("cannot read the data file: {e} (is the data directory complete?)"),
                )
            })?;
            &owned
        }
    };
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let key = e.path().to_string();
        let inner = e.into_inner();
        ConfigError::new(path, format!("malformed data: {inner}")).with_key(if key == "." {
            String::new()
        } else {
            key
        })
    })
}

/// Shape and finiteness checks of JSON tables, naming the file and field.
struct Check<'a> {
    file: &'a Path,
}

impl Check<'_> {
    fn err(&self, field: &str, msg: String) -> ConfigError {
        ConfigError::new(self.file, msg).with_key(field)
    }

    fn finite(&self, field: &str, values: impl IntoIterator<Item = f64>) -> Result<(), ConfigError> {
        for (i, v) in values.into_iter().enumerate() {
            if !v.is_finite() {
                return Err(self.err(field, format!("value #{i} is not a finite number ({v})")));
            }
        }
        Ok(())
    }

    fn len<T>(&self, field: &str, v: &[T], n: usize) -> Result<(), ConfigError> {
        if v.len() != n {
            return Err(self.err(field, format!("has {} entries, expected {n}", v.len())));
        }
        Ok(())
    }

    fn increasing(&self, field: &str, v: &[f64]) -> Result<(), ConfigError> {
        self.finite(field, v.iter().copied())?;
        if v.len() < 2 || v.windows(2).any(|w| w[1] <= w[0]) {
            return Err(self.err(field, "must be a strictly increasing grid of at least 2 points".into()));
        }
        Ok(())
    }

    fn mat6(&self, field: &str, m: &[Vec<f64>]) -> Result<[[f64; 6]; 6], ConfigError> {
        self.len(field, m, 6)?;
        let mut out = [[0.0; 6]; 6];
        for (i, row) in m.iter().enumerate() {
            self.len(&format!("{field}[{i}]"), row, 6)?;
            self.finite(&format!("{field}[{i}]"), row.iter().copied())?;
            out[i].copy_from_slice(row);
        }
        Ok(out)
    }

    /// `m[i][j][k]` (6×6×nf) → one 6×6 matrix per frequency.
    fn mat6_per_freq(&self, field: &str, m: &[Vec<Vec<f64>>], nf: usize) -> Result<Vec<[[f64; 6]; 6]>, ConfigError> {
        self.len(field, m, 6)?;
        let mut out = vec![[[0.0; 6]; 6]; nf];
        for (i, rows) in m.iter().enumerate() {
            self.len(&format!("{field}[{i}]"), rows, 6)?;
            for (j, series) in rows.iter().enumerate() {
                let f = format!("{field}[{i}][{j}]");
                self.len(&f, series, nf)?;
                self.finite(&f, series.iter().copied())?;
                for (k, v) in series.iter().enumerate() {
                    out[k][i][j] = *v;
                }
            }
        }
        Ok(out)
    }

    /// `t[dof][freq][heading]` with the given sizes.
    fn table3(&self, field: &str, t: &[Vec<Vec<f64>>], nd: usize, nf: usize, nh: usize) -> Result<(), ConfigError> {
        self.len(field, t, nd)?;
        for (d, per_f) in t.iter().enumerate() {
            self.len(&format!("{field}[{d}]"), per_f, nf)?;
            for (f, per_h) in per_f.iter().enumerate() {
                let name = format!("{field}[{d}][{f}]");
                self.len(&name, per_h, nh)?;
                self.finite(&name, per_h.iter().copied())?;
            }
        }
        Ok(())
    }
}

#[derive(Deserialize)]
struct RawMain {
    g: f64,
    #[serde(rename = "Lpp")]
    lpp: f64,
    #[serde(rename = "B")]
    beam: f64,
    #[serde(rename = "T")]
    draught: f64,
    rho: f64,
    m: f64,
    /// Wetted surface of the hull (m²).
    #[serde(rename = "S")]
    wetted_surface: f64,
}

#[derive(Deserialize)]
struct RawAbc {
    #[serde(rename = "MA")]
    ma: Vec<Vec<f64>>,
    r_g: Vec<f64>,
}

#[derive(Deserialize)]
struct RawFmEntry {
    #[serde(rename = "Ar")]
    ar: Vec<Vec<f64>>,
    #[serde(rename = "Br")]
    br: Vec<Vec<f64>>,
    #[serde(rename = "Cr")]
    cr: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct RawFm {
    entries: BTreeMap<String, RawFmEntry>,
}

#[derive(Deserialize)]
struct RawHydro {
    main: RawMain,
    freqs_rad_s: Vec<f64>,
    #[serde(rename = "MRB")]
    mrb: Vec<Vec<f64>>,
    #[serde(rename = "A_U0")]
    a: Vec<Vec<Vec<f64>>>,
    #[serde(rename = "B_U0")]
    b: Vec<Vec<Vec<f64>>>,
    #[serde(rename = "C_restoring")]
    c: Vec<Vec<f64>>,
    #[serde(rename = "Bv_viscous")]
    bv: Vec<Vec<Vec<f64>>>,
    #[serde(rename = "vesselABC")]
    abc: RawAbc,
    #[serde(rename = "D_linear_MSS_DPblock")]
    d_linear: Vec<Vec<f64>>,
    fluid_memory_ss: RawFm,
}

/// One fluid-memory block: ẋ = A_r x + B_r ν_j, μ_i += C_r x (0-based DOF indices).
#[derive(Debug, Clone, PartialEq)]
pub struct FluidMemoryBlock {
    pub row: usize,
    pub col: usize,
    pub ar: Vec<Vec<f64>>,
    pub br: Vec<f64>,
    pub cr: Vec<f64>,
}

/// Hydrodynamic data of the vessel (`s175_hydro.json`), zero speed. 6×6 matrices are row-major
/// in the DOF order surge, sway, heave, roll, pitch, yaw; SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct HydroData {
    pub file: PathBuf,
    pub g: f64,
    pub rho: f64,
    pub lpp: f64,
    pub beam: f64,
    pub draught: f64,
    pub mass: f64,
    /// Wetted surface of the hull S (m²), for the ITTC-57 friction resistance.
    pub wetted_surface: f64,
    pub freqs: Vec<f64>,
    pub mrb: [[f64; 6]; 6],
    /// Added mass A(ω_k), one matrix per frequency.
    pub a: Vec<[[f64; 6]; 6]>,
    /// Potential damping B(ω_k).
    pub b: Vec<[[f64; 6]; 6]>,
    /// Viscous damping B_v(ω_k).
    pub bv: Vec<[[f64; 6]; 6]>,
    /// Hydrostatic restoring C (N/m, N m/rad).
    pub c: [[f64; 6]; 6],
    /// "Infinite-frequency" added mass of vesselABC as stored (not symmetric).
    pub ma_abc: [[f64; 6]; 6],
    /// Centre of gravity w.r.t. the body origin (m).
    pub r_g: [f64; 3],
    /// B(ω_max) + B_v(ω_min), the MSS DP block's linear damping.
    pub d_linear: [[f64; 6]; 6],
    pub fluid_memory: Vec<FluidMemoryBlock>,
}

impl HydroData {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let raw: RawHydro = read_json(path)?;
        let ck = Check { file: path };
        ck.increasing("freqs_rad_s", &raw.freqs_rad_s)?;
        let nf = raw.freqs_rad_s.len();
        let m = &raw.main;
        ck.finite("main", [m.g, m.lpp, m.beam, m.draught, m.rho, m.m, m.wetted_surface])?;
        if m.m <= 0.0 || m.rho <= 0.0 || m.g <= 0.0 {
            return Err(ck.err("main", "mass, rho and g must be positive".into()));
        }
        if m.lpp <= 0.0 || m.beam <= 0.0 || m.draught <= 0.0 || m.wetted_surface <= 0.0 {
            return Err(ck.err("main", "Lpp, B, T and S must be positive".into()));
        }
        ck.len("vesselABC.r_g", &raw.abc.r_g, 3)?;
        ck.finite("vesselABC.r_g", raw.abc.r_g.iter().copied())?;
        let mut fluid_memory = Vec::new();
        for (key, e) in &raw.fluid_memory_ss.entries {
            let field = format!("fluid_memory_ss.entries.{key}");
            let digits: Vec<usize> = key.chars().filter_map(|c| c.to_digit(10)).map(|d| d as usize).collect();
            if digits.len() != 2 || !(1..=6).contains(&digits[0]) || !(1..=6).contains(&digits[1]) {
                return Err(ck.err(&field, "the key must be two DOF digits 1–6 (row, column)".into()));
            }
            let n = e.ar.len();
            if n == 0 {
                return Err(ck.err(&format!("{field}.Ar"), "is empty".into()));
            }
            for (i, row) in e.ar.iter().enumerate() {
                ck.len(&format!("{field}.Ar[{i}]"), row, n)?;
                ck.finite(&format!("{field}.Ar[{i}]"), row.iter().copied())?;
            }
            ck.len(&format!("{field}.Br"), &e.br, 1)?;
            ck.len(&format!("{field}.Br[0]"), &e.br[0], n)?;
            ck.len(&format!("{field}.Cr"), &e.cr, 1)?;
            ck.len(&format!("{field}.Cr[0]"), &e.cr[0], n)?;
            ck.finite(&format!("{field}.Br"), e.br[0].iter().copied())?;
            ck.finite(&format!("{field}.Cr"), e.cr[0].iter().copied())?;
            fluid_memory.push(FluidMemoryBlock {
                row: digits[0] - 1,
                col: digits[1] - 1,
                ar: e.ar.clone(),
                br: e.br[0].clone(),
                cr: e.cr[0].clone(),
            });
        }
        Ok(Self {
            file: path.to_path_buf(),
            g: m.g,
            rho: m.rho,
            lpp: m.lpp,
            beam: m.beam,
            draught: m.draught,
            mass: m.m,
            wetted_surface: m.wetted_surface,
            mrb: ck.mat6("MRB", &raw.mrb)?,
            a: ck.mat6_per_freq("A_U0", &raw.a, nf)?,
            b: ck.mat6_per_freq("B_U0", &raw.b, nf)?,
            bv: ck.mat6_per_freq("Bv_viscous", &raw.bv, nf)?,
            c: ck.mat6("C_restoring", &raw.c)?,
            ma_abc: ck.mat6("vesselABC.MA", &raw.abc.ma)?,
            r_g: [raw.abc.r_g[0], raw.abc.r_g[1], raw.abc.r_g[2]],
            d_linear: ck.mat6("D_linear_MSS_DPblock", &raw.d_linear)?,
            freqs: raw.freqs_rad_s,
            fluid_memory,
        })
    }
}

#[derive(Deserialize)]
struct RawRao {
    w_rad_s: Vec<f64>,
    headings_rad: Vec<f64>,
    amp: Vec<Vec<Vec<f64>>>,
    #[serde(default)]
    phase_rad: Option<Vec<Vec<Vec<f64>>>>,
}

/// A table over frequency and heading per DOF: `amp[dof][freq][heading]` (and the phase for
/// complex RAOs). Headings in the MSS convention (0 = following sea, π = head sea).
#[derive(Debug, Clone, PartialEq)]
pub struct RaoTable {
    pub file: PathBuf,
    pub freqs: Vec<f64>,
    pub headings: Vec<f64>,
    pub amp: Vec<Vec<Vec<f64>>>,
    pub phase: Option<Vec<Vec<Vec<f64>>>>,
}

impl RaoTable {
    /// Reads a force RAO (6 DOF, amplitude and phase) or drift table (3 DOF, amplitude only).
    pub fn load(path: &Path, dofs: usize, with_phase: bool) -> Result<Self, ConfigError> {
        let raw: RawRao = read_json(path)?;
        let ck = Check { file: path };
        ck.increasing("w_rad_s", &raw.w_rad_s)?;
        ck.increasing("headings_rad", &raw.headings_rad)?;
        let (nf, nh) = (raw.w_rad_s.len(), raw.headings_rad.len());
        ck.table3("amp", &raw.amp, dofs, nf, nh)?;
        if with_phase {
            match &raw.phase_rad {
                Some(p) => ck.table3("phase_rad", p, dofs, nf, nh)?,
                None => return Err(ck.err("phase_rad", "is missing (a force RAO needs amplitude and phase)".into())),
            }
        }
        Ok(Self {
            file: path.to_path_buf(),
            freqs: raw.w_rad_s,
            headings: raw.headings_rad,
            amp: raw.amp,
            phase: if with_phase { raw.phase_rad } else { None },
        })
    }
}

/// Blendermann (1994) coefficients of one ship type.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct Blendermann {
    #[serde(rename = "CDt")]
    pub cd_t: f64,
    #[serde(rename = "CDl_AF_bow")]
    pub cd_l_af_bow: f64,
    #[serde(rename = "CDl_AF_stern")]
    pub cd_l_af_stern: f64,
    pub delta: f64,
    pub kappa: f64,
}

#[derive(Deserialize)]
struct RawWind {
    blendermann94: BTreeMap<String, Blendermann>,
    rho_air: f64,
}

/// Wind coefficients of one ship type and the air density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindCoefficients {
    pub blendermann: Blendermann,
    pub rho_air: f64,
}

impl WindCoefficients {
    pub fn load(path: &Path, ship_type: &str) -> Result<Self, ConfigError> {
        let raw: RawWind = read_json(path)?;
        let ck = Check { file: path };
        let Some(b) = raw.blendermann94.get(ship_type) else {
            let names: Vec<&str> = raw.blendermann94.keys().map(String::as_str).collect();
            return Err(ck.err(
                "blendermann94",
                format!("has no ship type \"{ship_type}\"; valid: {}", names.join(", ")),
            ));
        };
        ck.finite(
            "blendermann94",
            [b.cd_t, b.cd_l_af_bow, b.cd_l_af_stern, b.delta, b.kappa, raw.rho_air],
        )?;
        Ok(Self {
            blendermann: *b,
            rho_air: raw.rho_air,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_flag_or_environment_the_data_is_embedded() {
        // The variable is read, so only assert when the test's environment does not set it.
        if std::env::var_os(DATA_DIR_ENV).is_none() {
            assert_eq!(DataDir::resolve(None).unwrap(), DataDir::Embedded);
        }
        let hydro = HydroData::load(&DataDir::Embedded.file("s175_hydro.json")).unwrap();
        assert_eq!(hydro.mass, 24_609_620.0);
        let e = HydroData::load(&DataDir::Embedded.file("other.json")).unwrap_err();
        assert!(
            e.to_string().contains("<built-in data>/other.json") && e.message.contains("--data-dir"),
            "{e}"
        );
    }

    #[test]
    fn missing_directory_says_how_to_fix_it() {
        let e = DataDir::resolve(Some(Path::new("/nonexistent/data"))).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("/nonexistent/data"), "{s}");
        assert!(s.contains("--data-dir") && s.contains("DP_DATA_DIR"), "{s}");
    }

    #[test]
    fn malformed_json_names_file_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s175_hydro.json");
        std::fs::write(&p, r#"{"main": {"g": "nine"}}"#).unwrap();
        let e = HydroData::load(&p).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("main.g"), "{e}");
        assert!(e.to_string().contains("s175_hydro.json"), "{e}");
    }

    #[test]
    fn wrong_table_shape_is_reported() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rao.json");
        std::fs::write(&p, r#"{"w_rad_s":[0.1,0.2],"headings_rad":[0,1],"amp":[[[1,2],[3]]]}"#).unwrap();
        let e = RaoTable::load(&p, 1, false).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("amp[0][1]"), "{e}");
        assert!(e.message.contains("expected 2"), "{e}");
    }
}
