//! The Parquet log: the same rows as the CSV, read back to the same text; rolled segments whose
//! concatenation is the unrolled run; the units and the run's identity in the metadata.

use dp_config::ScenarioBundle;
use dp_sim::columnar::{Format, INDEX, Index, Output, Roll, open_timeseries};
use dp_sim::run::{RunOptions, simulate};
use std::io::Read;
use std::path::Path;

mod common;

fn run(out: &Path, seconds: f64, output: Output) {
    let path = dp_config::embedded::builtin_name("scenarios", "sea_state_2").unwrap();
    let b = ScenarioBundle::load(&path).unwrap();
    let data = common::data(&b);
    let opts = RunOptions {
        out: out.to_path_buf(),
        seed: None,
        duration: Some(seconds),
        plots: false,
        output,
    };
    simulate(&b, &data, &opts, &mut |_, _| {}).unwrap();
}

fn text(path: &Path) -> String {
    let (mut rd, _) = open_timeseries(path).unwrap();
    let mut s = String::new();
    rd.read_to_string(&mut s).unwrap();
    s
}

fn index(dir: &Path) -> Index {
    serde_json::from_str(&std::fs::read_to_string(dir.join(INDEX)).unwrap()).unwrap()
}

#[test]
fn parquet_holds_the_csv_rows_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    run(
        dir.path(),
        600.0,
        Output {
            format: Format::Both,
            roll: None,
        },
    );
    let csv = std::fs::read_to_string(dir.path().join("timeseries.csv")).unwrap();
    // Every cell is the shortest round-trip text of its f64: equal text, equal bits.
    assert_eq!(text(&dir.path().join("timeseries.parquet")), csv);
    assert_eq!(csv.lines().count(), 6001);
    let ix = index(dir.path());
    assert_eq!(ix.open, None);
    assert_eq!(ix.segments.len(), 1);
    assert_eq!((ix.segments[0].rows, ix.segments[0].last_tick), (6000, 5999));
    assert!(!dir.path().join("timeseries.partial.csv").exists());
    // The run directory reads through its index.
    assert_eq!(text(dir.path()), csv);

    // The metadata: units of every column, the run's identity.
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let f = std::fs::File::open(dir.path().join("timeseries.parquet")).unwrap();
    let r = SerializedFileReader::new(f).unwrap();
    let kv = r.metadata().file_metadata().key_value_metadata().unwrap();
    let get = |k: &str| kv.iter().find(|e| e.key == k).and_then(|e| e.value.clone()).unwrap();
    let units: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&get("dp.units")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(units.len(), header.len());
    assert_eq!(units["x"], "m");
    assert_eq!(units["est_crane_fy"], "N");
    let run: serde_json::Value = serde_json::from_str(&get("dp.run")).unwrap();
    assert_eq!(run["scenario"], "sea_state_2");
    assert_eq!(run["seed"], 1);
    assert_eq!(get("dp.gains_versions"), "[0]");
}

#[test]
fn rolled_segments_concatenate_to_the_unrolled_run() {
    let whole = tempfile::tempdir().unwrap();
    run(whole.path(), 1200.0, Output::default());
    let csv = std::fs::read_to_string(whole.path().join("timeseries.csv")).unwrap();

    // By time: 240 s segments of a 1200 s run are five segments of 2400 rows.
    let by_time = tempfile::tempdir().unwrap();
    run(
        by_time.path(),
        1200.0,
        Output {
            format: Format::Parquet,
            roll: Some(Roll::Seconds(240.0)),
        },
    );
    let ix = index(by_time.path());
    assert_eq!(ix.segments.len(), 5);
    for (k, s) in ix.segments.iter().enumerate() {
        assert_eq!(s.file, format!("timeseries-{:04}.parquet", k + 1));
        assert_eq!((s.rows, s.first_tick), (2400, 2400 * k as u64));
    }
    assert_eq!(text(by_time.path()), csv);
    assert!(!by_time.path().join("timeseries.csv").exists());

    // By size: a segment closes at the first row group that takes it past 1 MB (a row group
    // of 4096 rows is about 2 MB here: one per segment).
    let by_size = tempfile::tempdir().unwrap();
    run(
        by_size.path(),
        1200.0,
        Output {
            format: Format::Parquet,
            roll: Some(Roll::Bytes(1_000_000)),
        },
    );
    let ix = index(by_size.path());
    assert!(ix.segments.len() >= 2, "{} segments", ix.segments.len());
    assert_eq!(ix.segments.iter().map(|s| s.rows).sum::<u64>(), 12000);
    for s in &ix.segments[..ix.segments.len() - 1] {
        assert!(s.bytes >= 1_000_000, "{} closed at {} B", s.file, s.bytes);
        assert_eq!(s.rows % dp_sim::columnar::ROW_GROUP_ROWS as u64, 0);
    }
    assert_eq!(text(by_size.path()), csv);
}

#[test]
fn the_readers_of_a_run_read_its_parquet_log_as_its_csv() {
    let dir = tempfile::tempdir().unwrap();
    run(
        dir.path(),
        120.0,
        Output {
            format: Format::Both,
            roll: Some(Roll::Seconds(50.0)),
        },
    );
    let csv = dir.path().join("timeseries.csv");
    // `dp observe`'s and `dp tui --replay`'s input, and the series of reports and plots.
    let a = dp_sim::observe::read_input(&csv, false).unwrap();
    let b = dp_sim::observe::read_input(&dir.path().join(INDEX), false).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.rows.len(), 1200);
    assert!(a.has_wind && a.has_attitude);
    assert_eq!(
        dp_sim::Series::read(&csv).unwrap(),
        dp_sim::Series::read(dir.path()).unwrap()
    );
    let second = dp_sim::Series::read(&dir.path().join("timeseries-0002.parquet")).unwrap();
    assert_eq!((second.len(), second.t[0]), (500, 50.0));
    let bad = dp_sim::Series::read(&dir.path().join("missing")).unwrap_err();
    assert!(bad.path.ends_with("missing"), "{bad}");
}
