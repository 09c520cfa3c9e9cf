//! `dp fmu`: packs the observer's FMI 2.0 co-simulation FMU (docs/fmu.md): the shared library
//! built from the `dp-fmu` crate, `modelDescription.xml` and the start values, with the gain
//! file's values and the vessel's observer model as parameter defaults.

use anyhow::{Context, Result, anyhow, bail};
use dp_config::data::DataDir;
use dp_config::{ScenarioBundle, Vessel};
use dp_fmu::instance::Core;
use dp_fmu::vars::{self, Causality};
use dp_fmu::{MODEL_IDENTIFIER, Setup};
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// The FMU to write (a zip), e.g. observer.fmu.
    #[arg(long)]
    out: PathBuf,
    /// Observer gain file (TOML) whose values become the parameters' defaults
    /// or a built-in name (default: the built-in default gains).
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Vessel file (TOML) for the observer's model M, D and the crane geometry
    /// (default: the built-in S-175 vessel).
    #[arg(long)]
    vessel: Option<PathBuf>,
    /// Observer step rate (Hz): the FMU's fixed communication step is 1/rate.
    #[arg(long, default_value_t = 10.0)]
    rate_hz: f64,
    /// The FMU's shared library (default: the dp-fmu library next to this dp executable, as
    /// `cargo build --release -p dp-fmu` leaves it, or in deps/ beside it as building dp does).
    #[arg(long)]
    lib: Option<PathBuf>,
    /// S-175 data directory to use instead of the built-in data (default: $DP_DATA_DIR, else built in).
    #[arg(long)]
    data_dir: Option<PathBuf>,
}

/// FMI 2.0's binaries folder and the cdylib's file name on this platform.
fn platform() -> Result<(&'static str, &'static str, &'static str)> {
    if cfg!(all(target_os = "linux", target_arch = "x86_64")) {
        Ok(("linux64", "libdp_fmu.so", "so"))
    } else if cfg!(all(target_os = "macos", target_arch = "x86_64")) {
        Ok(("darwin64", "libdp_fmu.dylib", "dylib"))
    } else if cfg!(all(target_os = "windows", target_arch = "x86_64")) {
        Ok(("win64", "dp_fmu.dll", "dll"))
    } else {
        bail!("FMI 2.0 names binaries folders for x86-64 Linux, macOS and Windows only (linux64, darwin64, win64)")
    }
}

pub fn run(a: Args) -> Result<()> {
    let (folder, lib_name, ext) = platform()?;
    let gains_path = dp_config::embedded::resolve_gains(a.gains.as_deref().unwrap_or(Path::new("default")))?;
    let vessel_path = dp_config::embedded::resolve_vessel(a.vessel.as_deref())?;
    let gains = ScenarioBundle::load_gains(&gains_path).map_err(|e| anyhow!("{e}"))?;
    for w in gains.passivity_warnings() {
        eprintln!("warning: gains: {w}");
    }
    let vessel: Vessel = dp_config::load::load_validated(&vessel_path).map_err(|e| anyhow!("{e}"))?;
    if !(a.rate_hz.is_finite() && a.rate_hz > 0.0) {
        bail!("--rate-hz must be a positive number (got {})", a.rate_hz);
    }
    let dir = DataDir::resolve(a.data_dir.as_deref()).map_err(|e| anyhow!("{e}"))?;
    let setup = Setup::from_files(&gains.resolve(), &vessel, &dir, 1.0 / a.rate_hz).map_err(|e| anyhow!(e))?;
    let values = setup.to_values();
    // The FMU's own checks, now rather than at the user's first fmi2ExitInitializationMode.
    let mut core = Core::new(values.clone());
    core.enter_initialization()
        .and_then(|()| core.exit_initialization())
        .map_err(|r| anyhow!("the packed parameters would be refused: {}", r.message))?;

    let lib = match &a.lib {
        Some(l) => l.clone(),
        None => {
            // `cargo build -p dp-fmu` leaves it next to dp; building dp alone, in deps/ (dp
            // depends on the crate). The newer of the two.
            let exe = std::env::current_exe().context("cannot locate the dp executable")?;
            let near = exe.with_file_name(lib_name);
            let deps = exe.with_file_name("deps").join(lib_name);
            let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
            match (mtime(&near), mtime(&deps)) {
                (Some(a), Some(b)) if b > a => deps,
                (None, Some(_)) => deps,
                _ => near,
            }
        }
    };
    let binary = std::fs::read(&lib).map_err(|e| {
        anyhow!(
            "{}: {e}: the FMU's shared library is not built; run `cargo build --release -p dp-fmu` \
             (the same profile as this dp) or give --lib",
            lib.display()
        )
    })?;
    let description = format!(
        "Joint position / crane-force observer (Ye, Godjevac, Baldi, Hopman), crane-dp {}. Gains: {} ({}). Model: {} ({}), step {} s.",
        env!("CARGO_PKG_VERSION"),
        gains_path.display(),
        gains.description,
        vessel.name,
        vessel_path.display(),
        setup.step,
    );
    let md = vars::model_description(&values, &description);
    let start = vars::start_values_text(
        &values,
        &format!(
            "Start values of the FMU's parameters, read by the shared library at fmi2Instantiate.\n\
             Written by `dp fmu` from {} and {}.",
            gains_path.display(),
            vessel_path.display()
        ),
    );

    let file = std::fs::File::create(&a.out).with_context(|| format!("{}: cannot create", a.out.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let entries: [(String, &[u8], u32); 3] = [
        ("modelDescription.xml".into(), md.as_bytes(), 0o644),
        (format!("binaries/{folder}/{MODEL_IDENTIFIER}.{ext}"), &binary, 0o755),
        (
            format!("resources/{}", dp_fmu::ffi::START_VALUES_FILE),
            start.as_bytes(),
            0o644,
        ),
    ];
    for (name, bytes, mode) in entries {
        zip.start_file(name.as_str(), opts.unix_permissions(mode))
            .with_context(|| format!("{}: {name}", a.out.display()))?;
        zip.write_all(bytes)
            .with_context(|| format!("{}: {name}", a.out.display()))?;
    }
    zip.finish()
        .with_context(|| format!("{}: cannot finish the zip", a.out.display()))?;

    let table = vars::table_for(&values);
    let count = |c: Causality| table.iter().filter(|v| v.causality == c).count();
    eprintln!(
        "{}: FMI 2.0 co-simulation, {} inputs, {} outputs, {} parameters, {} constants; step {} s; GUID {}; library {}",
        a.out.display(),
        count(Causality::Input),
        count(Causality::Output),
        count(Causality::Parameter),
        count(Causality::Constant),
        setup.step,
        vars::guid(),
        lib.display()
    );
    Ok(())
}
