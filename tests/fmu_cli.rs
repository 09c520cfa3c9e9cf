//! `dp fmu` through the real binary: the FMU zip has FMI 2.0's layout, its start
//! values are the gain file's and the vessel's observer model as `dp observe` builds it, the
//! gain file's scaling sets the units, and a missing shared library is a clear error.

use dp_fmu::Setup;
use dp_fmu::vars::{self, V_K3, V_M};
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
}

fn pack(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dp"))
        .arg("fmu")
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn entry(zip: &mut zip::ZipArchive<std::fs::File>, name: &str) -> Vec<u8> {
    let mut f = zip.by_name(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut v = Vec::new();
    f.read_to_end(&mut v).unwrap();
    v
}

#[test]
fn dp_fmu_packs_the_fmi_layout_with_the_files_values() {
    let dir = tempfile::tempdir().unwrap();
    for (gains, scaling, k3_unit) in [
        ("default.toml", "mass_scaled", "1/s3"),
        ("paper.toml", "literal", "kg/s3"),
    ] {
        let out = dir.path().join(format!("{gains}.fmu"));
        let gpath = repo(&format!("config/gains/{gains}"));
        let o = pack(&out, &["--gains", gpath.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&out).unwrap()).unwrap();
        let mut names: Vec<String> = zip.file_names().map(String::from).collect();
        names.sort();
        assert_eq!(
            names,
            [
                "binaries/linux64/dp_observer.so",
                "modelDescription.xml",
                "resources/start_values.txt"
            ]
        );
        assert_eq!(&entry(&mut zip, "binaries/linux64/dp_observer.so")[..4], b"\x7fELF");
        let md = String::from_utf8(entry(&mut zip, "modelDescription.xml")).unwrap();
        assert!(md.contains(&format!(r#"guid="{}""#, vars::guid())));
        assert!(md.contains(r#"<DefaultExperiment startTime="0" stepSize="0.1"/>"#));
        let k3 = md.split(r#"name="gains.K3[1,1]""#).nth(1).unwrap();
        assert!(
            k3.contains(&format!(r#"<Real unit="{k3_unit}""#)),
            "K3 unit for {scaling}"
        );
        let sv = String::from_utf8(entry(&mut zip, "resources/start_values.txt")).unwrap();
        assert!(sv.contains(&format!("gains.scaling = {scaling}")));
        let values = vars::parse_start_values(&sv, "start_values.txt").unwrap();
        // The same set-up as `dp observe --gains FILE` (no scenario), value for value.
        let g: dp_config::Gains = dp_config::load::load_validated(&gpath).unwrap();
        let vessel: dp_config::Vessel = dp_config::load::load_validated(&repo("config/vessels/s175.toml")).unwrap();
        let dirs = dp_config::data::DataDir::resolve(None).unwrap();
        let want = Setup::from_files(&g.resolve(), &vessel, &dirs, 0.1)
            .unwrap()
            .to_values();
        assert_eq!(values, want);
        // A real ship's inertia, and the file's K3 entry.
        assert!(values[V_M] > 1.0e7, "M11 = {}", values[V_M]);
        assert_eq!(values[V_K3], g.bias.k3[0][0]);
    }
}

#[test]
fn a_missing_library_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.fmu");
    let o = pack(&out, &["--lib", "/nonexistent/libdp_fmu.so"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("/nonexistent/libdp_fmu.so") && e.contains("cargo build --release -p dp-fmu"),
        "{e}"
    );
    assert!(!out.exists());
    let o = pack(&out, &["--rate-hz", "0"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--rate-hz must be a positive number"));
}
