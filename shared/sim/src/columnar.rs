//! The time series as Parquet (beside or instead of `timeseries.csv`), written as the run goes,
//! optionally rolled into segments, and read back by every reader of the CSV.
//!
//! **Files.** One run writes `timeseries.parquet`, or with a roll `timeseries-0001.parquet`,
//! `timeseries-0002.parquet`, …, and `timeseries.index.json` listing the closed segments (file,
//! rows, first and last tick) and the open one. The columns are the CSV's, in its order, as
//! `double` (the estimate's `optional`: null in a run without an observer); the file's
//! key-value metadata holds `dp.units` (column → unit, JSON), `dp.run` (scenario, seed, gains
//! file, plant, control rate, dp version, segment number) and `dp.gains_versions` (the observer
//! gain versions in force in the segment). Snappy-compressed row groups of [`ROW_GROUP_ROWS`].
//!
//! **What a killed run keeps.** A Parquet file is unreadable without its footer, which is
//! written when the segment closes. The open segment is written to `<name>.parquet.tmp` and its
//! rows also to `<name>.partial.csv`, one whole row per `write` as `timeseries.csv` is; a
//! segment that closes is renamed into place (after `fsync`) and its partial CSV removed. So a
//! run killed with SIGKILL keeps every closed segment (readable) and the open segment's rows in
//! the partial CSV; [`open_timeseries`] reads both back, in order.
//!
//! **Memory.** One row group's values (at most [`ROW_GROUP_ROWS`] rows) and the writer's
//! metadata per row group; a roll bounds the latter too.

use crate::record::{RowFormat, RowWriter, TickRecord, WriteError, push_cells, unit};
use parquet::basic::Compression;
use parquet::column::reader::ColumnReader;
use parquet::data_type::DoubleType;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Rows per Parquet row group (≈ 7 min at 10 Hz; ≈ 3.3 MB of values for 101 columns).
pub const ROW_GROUP_ROWS: usize = 4096;

/// Which time-series files a run writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// `timeseries.csv` only (the default of a run of fixed length: every tool reads it).
    #[default]
    Csv,
    /// Parquet only.
    Parquet,
    /// Both, with the same rows.
    Both,
}

impl Format {
    pub fn csv(self) -> bool {
        matches!(self, Self::Csv | Self::Both)
    }

    pub fn parquet(self) -> bool {
        matches!(self, Self::Parquet | Self::Both)
    }
}

impl std::str::FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "csv" => Ok(Self::Csv),
            "parquet" => Ok(Self::Parquet),
            "both" => Ok(Self::Both),
            other => Err(format!("unknown format `{other}`; valid: csv, parquet, both")),
        }
    }
}

/// When a Parquet segment closes and the next opens.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Roll {
    /// When the file reaches this many bytes (checked at each row group).
    Bytes(u64),
    /// After this many simulated seconds of rows.
    Seconds(f64),
}

impl std::str::FromStr for Roll {
    type Err = String;
    /// `64MB`, `1GiB`, `500kB` (bytes) or `3600s`, `30min`, `1h`, `1d` (simulated time).
    fn from_str(s: &str) -> Result<Self, String> {
        let split = s.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(s.len());
        let (num, suffix) = s.split_at(split);
        let bad = || format!("`{s}` is not a roll size or time (e.g. 64MB, 1GiB, 30min, 1h)");
        let v: f64 = num.parse().map_err(|_| bad())?;
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("`{s}`: a roll must be positive"));
        }
        let bytes = |m: f64| Ok(Self::Bytes((v * m).round() as u64));
        let seconds = |m: f64| Ok(Self::Seconds(v * m));
        match suffix {
            "B" => bytes(1.0),
            "kB" | "KB" => bytes(1e3),
            "KiB" => bytes(1024.0),
            "MB" => bytes(1e6),
            "MiB" => bytes(1024.0 * 1024.0),
            "GB" => bytes(1e9),
            "GiB" => bytes(1024.0 * 1024.0 * 1024.0),
            "s" => seconds(1.0),
            "min" => seconds(60.0),
            "h" => seconds(3600.0),
            "d" => seconds(86400.0),
            _ => Err(bad()),
        }
    }
}

/// The time-series output of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Output {
    pub format: Format,
    /// Parquet only: roll segments by size or time.
    pub roll: Option<Roll>,
}

impl Output {
    /// The combination is valid: a roll needs Parquet.
    pub fn check(&self) -> Result<(), OutputError> {
        match (self.format, self.roll) {
            (Format::Csv, Some(_)) => Err(OutputError::RollNeedsParquet),
            _ => Ok(()),
        }
    }
}

/// An output option that does not fit the others.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OutputError {
    #[error("--roll needs --format parquet or both (the CSV is not rolled)")]
    RollNeedsParquet,
}

/// A time series that could not be read: the file and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct ReadError {
    pub path: PathBuf,
    pub message: String,
}

impl ReadError {
    fn at(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> Self + '_ {
        move |e| Self {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}

/// The name of the segment index in a run's directory.
pub const INDEX: &str = "timeseries.index.json";

/// `timeseries.index.json`: the closed segments in order and the open one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Index {
    pub segments: Vec<Segment>,
    /// The open segment's partial CSV (absent once the run has closed its last segment).
    pub open: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    pub file: String,
    pub rows: u64,
    pub first_tick: u64,
    pub last_tick: u64,
    pub bytes: u64,
}

/// What identifies the run in each file's metadata (`dp.run`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identity {
    pub scenario: String,
    pub seed: u64,
    pub gains_file: String,
    pub plant: String,
    pub control_hz: f64,
    pub dp_version: String,
}

/// The segment being written.
struct Open {
    path: PathBuf,
    tmp: PathBuf,
    writer: SerializedFileWriter<File>,
    partial: RowWriter,
    /// Column-major values of the rows not yet in a row group, and the definition levels of
    /// the optional columns (1: present, 0: null).
    values: Vec<Vec<f64>>,
    defined: Vec<Vec<i16>>,
    buffered: usize,
    rows: u64,
    first_tick: u64,
    last_tick: u64,
    versions: Vec<u64>,
}

/// Writes the rows as Parquet segments (module docs).
pub struct ParquetLog {
    dir: PathBuf,
    roll: Option<Roll>,
    n_units: usize,
    format: RowFormat,
    optional: std::ops::Range<usize>,
    schema: Arc<Type>,
    identity: String,
    units: String,
    index: Index,
    open: Option<Open>,
    scratch: Vec<Option<f64>>,
    rows: u64,
    /// Ticks per simulated second (a time roll counts rows).
    control_hz: f64,
}

fn io(e: parquet::errors::ParquetError) -> std::io::Error {
    std::io::Error::other(e)
}

/// The Parquet schema of the CSV's columns.
fn schema(format: &RowFormat) -> Result<Type, parquet::errors::ParquetError> {
    use parquet::basic::{Repetition, Type as Physical};
    let optional = format.optional();
    let fields = format
        .header()
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let rep = if optional.contains(&i) {
                Repetition::OPTIONAL
            } else {
                Repetition::REQUIRED
            };
            Type::primitive_type_builder(name, Physical::DOUBLE)
                .with_repetition(rep)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Type::group_type_builder("timeseries").with_fields(fields).build()
}

impl ParquetLog {
    /// A log in `dir` for a vessel with `n_units` thrusters; nothing is written before the
    /// first row.
    pub fn create(dir: &Path, n_units: usize, roll: Option<Roll>, identity: &Identity) -> Result<Self, WriteError> {
        let format = RowFormat::new(n_units);
        let at = WriteError::at(dir);
        let schema = schema(&format).map_err(io).map_err(at)?;
        let units: serde_json::Map<String, serde_json::Value> = format
            .header()
            .into_iter()
            .map(|n| {
                let u = unit(&n).to_string();
                (n, u.into())
            })
            .collect();
        Ok(Self {
            dir: dir.to_path_buf(),
            roll,
            n_units,
            optional: format.optional(),
            format,
            schema: Arc::new(schema),
            identity: serde_json::to_string(identity).expect("identity"),
            units: serde_json::to_string(&units).expect("units"),
            index: Index::default(),
            open: None,
            scratch: Vec::new(),
            rows: 0,
            control_hz: identity.control_hz,
        })
    }

    /// Rows written (closed and open segments).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn stem(&self, number: u32) -> String {
        match self.roll {
            Some(_) => format!("timeseries-{number:04}"),
            None => "timeseries".into(),
        }
    }

    fn open_segment(&mut self, r: &TickRecord) -> Result<(), WriteError> {
        let number = self.index.segments.len() as u32 + 1;
        let stem = self.stem(number);
        let path = self.dir.join(format!("{stem}.parquet"));
        let tmp = self.dir.join(format!("{stem}.parquet.tmp"));
        let partial_name = format!("{stem}.partial.csv");
        let partial = RowWriter::create(&self.dir.join(&partial_name), self.n_units)?;
        let file = File::create(&tmp).map_err(WriteError::at(&tmp))?;
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(parquet::basic::ZstdLevel::try_new(3).expect("level")))
            .set_dictionary_enabled(false)
            // Min/max per row group, no page indexes: the writer keeps each row group's
            // metadata until the footer, and page indexes would make that ~100 kB a row group.
            .set_statistics_enabled(parquet::file::properties::EnabledStatistics::Chunk)
            .set_encoding(parquet::basic::Encoding::BYTE_STREAM_SPLIT)
            .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
            .set_key_value_metadata(Some(vec![
                KeyValue::new("dp.units".into(), self.units.clone()),
                KeyValue::new("dp.run".into(), self.identity.clone()),
                KeyValue::new("dp.segment".into(), number.to_string()),
            ]))
            .build();
        let writer = SerializedFileWriter::new(file, self.schema.clone(), Arc::new(props))
            .map_err(io)
            .map_err(WriteError::at(&tmp))?;
        let width = self.format.header().len();
        self.open = Some(Open {
            path,
            tmp,
            writer,
            partial,
            values: vec![Vec::with_capacity(ROW_GROUP_ROWS); width],
            defined: vec![Vec::with_capacity(ROW_GROUP_ROWS); self.optional.len()],
            buffered: 0,
            rows: 0,
            first_tick: r.tick,
            last_tick: r.tick,
            versions: Vec::new(),
        });
        self.index.open = Some(partial_name);
        self.write_index()
    }

    /// Appends row `r` (computed with observer gains `gains_version`).
    pub fn push(&mut self, r: &TickRecord, gains_version: u64) -> Result<(), WriteError> {
        if self.open.is_none() {
            self.open_segment(r)?;
        }
        self.format.values(r, &mut self.scratch);
        let optional = self.optional.clone();
        let o = self.open.as_mut().expect("open segment");
        o.partial.push(r)?;
        for (i, v) in self.scratch.iter().enumerate() {
            match v {
                Some(v) => o.values[i].push(*v),
                None if optional.contains(&i) => {}
                None => unreachable!("a required column without a value"),
            }
            if optional.contains(&i) {
                o.defined[i - optional.start].push(v.is_some() as i16);
            }
        }
        o.buffered += 1;
        o.rows += 1;
        o.last_tick = r.tick;
        if o.versions.last() != Some(&gains_version) {
            o.versions.push(gains_version);
        }
        self.rows += 1;
        if o.buffered >= ROW_GROUP_ROWS {
            self.flush_row_group()?;
        }
        let o = self.open.as_ref().expect("open segment");
        let full = match self.roll {
            Some(Roll::Bytes(b)) => o.writer.bytes_written() as u64 >= b,
            Some(Roll::Seconds(s)) => o.rows as f64 >= (s * self.control_hz).round(),
            None => false,
        };
        if full {
            self.close_segment()?;
        }
        Ok(())
    }

    fn flush_row_group(&mut self) -> Result<(), WriteError> {
        let optional = self.optional.clone();
        let Some(o) = self.open.as_mut().filter(|o| o.buffered > 0) else {
            return Ok(());
        };
        let tmp = o.tmp.clone();
        let at = || WriteError::at(&tmp);
        let mut rg = o.writer.next_row_group().map_err(io).map_err(at())?;
        let mut i = 0;
        while let Some(mut col) = rg.next_column().map_err(io).map_err(at())? {
            let defs = optional.contains(&i).then(|| o.defined[i - optional.start].as_slice());
            col.typed::<DoubleType>()
                .write_batch(&o.values[i], defs, None)
                .map_err(io)
                .map_err(at())?;
            col.close().map_err(io).map_err(at())?;
            i += 1;
        }
        rg.close().map_err(io).map_err(at())?;
        o.values.iter_mut().for_each(Vec::clear);
        o.defined.iter_mut().for_each(Vec::clear);
        o.buffered = 0;
        Ok(())
    }

    /// Writes the open segment's footer, moves it into place and drops its partial CSV.
    fn close_segment(&mut self) -> Result<(), WriteError> {
        self.flush_row_group()?;
        let Some(mut o) = self.open.take() else {
            return Ok(());
        };
        let versions = o.versions.iter().map(u64::to_string).collect::<Vec<_>>().join(",");
        o.writer
            .append_key_value_metadata(KeyValue::new("dp.gains_versions".into(), format!("[{versions}]")));
        let file = o.writer.into_inner().map_err(io).map_err(WriteError::at(&o.tmp))?;
        file.sync_all().map_err(WriteError::at(&o.tmp))?;
        let bytes = file.metadata().map_err(WriteError::at(&o.tmp))?.len();
        std::fs::rename(&o.tmp, &o.path).map_err(WriteError::at(&o.path))?;
        // The index lists the segment before its partial CSV goes: a kill in between leaves
        // either the partial CSV listed (and present) or the segment, never neither.
        self.index.segments.push(Segment {
            file: o.path.file_name().expect("name").to_string_lossy().into_owned(),
            rows: o.rows,
            first_tick: o.first_tick,
            last_tick: o.last_tick,
            bytes,
        });
        self.index.open = None;
        self.write_index()?;
        let partial = o.partial.path().to_path_buf();
        drop(o.partial);
        std::fs::remove_file(&partial).map_err(WriteError::at(&partial))
    }

    fn write_index(&self) -> Result<(), WriteError> {
        let path = self.dir.join(INDEX);
        let text = serde_json::to_string_pretty(&self.index).expect("index") + "\n";
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, text).map_err(WriteError::at(&tmp))?;
        std::fs::rename(&tmp, &path).map_err(WriteError::at(&path))
    }

    /// Closes the open segment; returns the rows written.
    pub fn finish(mut self) -> Result<u64, WriteError> {
        self.close_segment()?;
        Ok(self.rows)
    }
}

/// One file of a run's time series, in order.
#[derive(Debug, Clone, PartialEq)]
enum Source {
    Parquet(PathBuf),
    Csv(PathBuf),
}

/// The files of a run's time series: `path` is a run directory (its index, else
/// `timeseries.parquet`, else `timeseries.csv`), an index, a `.parquet` file or a CSV file.
fn sources(path: &Path) -> Result<Vec<Source>, ReadError> {
    let index_of = |p: &Path| -> Result<Vec<Source>, ReadError> {
        let text = std::fs::read_to_string(p).map_err(|e| ReadError::at(p)(&e))?;
        let index: Index = serde_json::from_str(&text).map_err(|e| ReadError::at(p)(&e))?;
        let dir = p.parent().unwrap_or(Path::new("."));
        let mut out: Vec<Source> = index
            .segments
            .iter()
            .map(|s| Source::Parquet(dir.join(&s.file)))
            .collect();
        if let Some(open) = index.open {
            let partial = dir.join(open);
            if partial.exists() {
                out.push(Source::Csv(partial));
            }
        }
        Ok(out)
    };
    if path.is_dir() {
        for (name, kind) in [(INDEX, 0), ("timeseries.parquet", 1), ("timeseries.csv", 2)] {
            let p = path.join(name);
            if p.exists() {
                return match kind {
                    0 => index_of(&p),
                    1 => Ok(vec![Source::Parquet(p)]),
                    _ => Ok(vec![Source::Csv(p)]),
                };
            }
        }
        return Err(ReadError::at(path)(&format!(
            "no time series (timeseries.csv, timeseries.parquet or {INDEX})"
        )));
    }
    let name = path.to_string_lossy();
    if name.ends_with(".index.json") {
        index_of(path)
    } else if name.ends_with(".parquet") {
        Ok(vec![Source::Parquet(path.to_path_buf())])
    } else {
        Ok(vec![Source::Csv(path.to_path_buf())])
    }
}

/// A Parquet file's row groups as CSV lines (the same text `timeseries.csv` has for the same
/// rows), one row group at a time.
struct ParquetRows {
    path: PathBuf,
    reader: SerializedFileReader<File>,
    header: Vec<String>,
    next_group: usize,
}

impl ParquetRows {
    fn open(path: &Path) -> Result<Self, ReadError> {
        let at = ReadError::at(path);
        let file = File::open(path).map_err(|e| at(&e))?;
        let reader = SerializedFileReader::new(file).map_err(|e| at(&e))?;
        let header = reader
            .metadata()
            .file_metadata()
            .schema_descr()
            .columns()
            .iter()
            .map(|c| c.name().to_string())
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            header,
            next_group: 0,
        })
    }

    /// The next row group's rows as CSV lines appended to `out`; false when none is left.
    fn next_lines(&mut self, out: &mut String) -> Result<bool, ReadError> {
        let at = ReadError::at(&self.path);
        if self.next_group >= self.reader.num_row_groups() {
            return Ok(false);
        }
        let group = self.reader.get_row_group(self.next_group).map_err(|e| at(&e))?;
        let rows = group.metadata().num_rows() as usize;
        let mut columns: Vec<Vec<Option<f64>>> = Vec::with_capacity(self.header.len());
        for c in 0..self.header.len() {
            let ColumnReader::DoubleColumnReader(mut r) = group.get_column_reader(c).map_err(|e| at(&e))? else {
                return Err(at(&format!("column `{}` is not double", self.header[c])));
            };
            let (mut values, mut defs) = (Vec::with_capacity(rows), Vec::with_capacity(rows));
            let optional = group.metadata().column(c).column_descr().max_def_level() > 0;
            let mut read = 0;
            while read < rows {
                let (n, _, _) = r
                    .read_records(rows - read, optional.then_some(&mut defs), None, &mut values)
                    .map_err(|e| at(&e))?;
                if n == 0 {
                    return Err(at(&format!("column `{}`: {read} of {rows} rows", self.header[c])));
                }
                read += n;
            }
            let mut it = values.into_iter();
            columns.push(if optional {
                defs.iter().map(|d| if *d > 0 { it.next() } else { None }).collect()
            } else {
                it.map(Some).collect()
            });
        }
        let mut row = Vec::with_capacity(self.header.len());
        for k in 0..rows {
            row.clear();
            row.extend(columns.iter().map(|c| c[k]));
            push_cells(&row, out);
            out.push('\n');
        }
        self.next_group += 1;
        Ok(true)
    }
}

/// Reads a run's time series, whatever its format, as the text of one `timeseries.csv`: the
/// header once, then every row in order (closed segments, then the open one's partial CSV).
pub struct TimeseriesReader {
    sources: std::vec::IntoIter<Source>,
    header: Option<String>,
    current: Option<Current>,
    buf: Vec<u8>,
    pos: usize,
}

enum Current {
    Parquet(ParquetRows),
    Csv(PathBuf, std::io::BufReader<File>),
}

impl TimeseriesReader {
    /// The header of the next source, checked against the first one.
    fn start(&mut self, src: Source) -> Result<(), ReadError> {
        let (Source::Parquet(path) | Source::Csv(path)) = &src;
        let path = path.clone();
        let (header, current) = match src {
            Source::Parquet(p) => {
                let rows = ParquetRows::open(&p)?;
                (rows.header.join(","), Current::Parquet(rows))
            }
            Source::Csv(p) => {
                use std::io::BufRead as _;
                let file = File::open(&p).map_err(|e| ReadError::at(&p)(&e))?;
                let mut rd = std::io::BufReader::new(file);
                let mut line = String::new();
                rd.read_line(&mut line).map_err(|e| ReadError::at(&p)(&e))?;
                (line.trim_end().to_string(), Current::Csv(p, rd))
            }
        };
        match &self.header {
            None => {
                self.buf.extend_from_slice(header.as_bytes());
                self.buf.push(b'\n');
                self.header = Some(header);
            }
            Some(h) if *h != header => {
                return Err(ReadError::at(&path)(&"its columns differ from the first segment's"));
            }
            Some(_) => {}
        }
        self.current = Some(current);
        Ok(())
    }

    fn fill(&mut self) -> Result<usize, ReadError> {
        self.buf.clear();
        self.pos = 0;
        loop {
            match &mut self.current {
                None => match self.sources.next() {
                    Some(src) => self.start(src)?,
                    None => return Ok(0),
                },
                Some(Current::Parquet(rows)) => {
                    let mut text = String::new();
                    if rows.next_lines(&mut text)? {
                        self.buf.extend_from_slice(text.as_bytes());
                    } else {
                        self.current = None;
                    }
                }
                Some(Current::Csv(path, rd)) => {
                    let mut chunk = vec![0; 1 << 16];
                    let n = rd.read(&mut chunk).map_err(|e| ReadError::at(path)(&e))?;
                    if n == 0 {
                        self.current = None;
                    } else {
                        self.buf.extend_from_slice(&chunk[..n]);
                    }
                }
            }
            if !self.buf.is_empty() {
                return Ok(self.buf.len());
            }
        }
    }
}

impl Read for TimeseriesReader {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        if self.pos >= self.buf.len() && self.fill().map_err(std::io::Error::other)? == 0 {
            return Ok(0);
        }
        let n = out.len().min(self.buf.len() - self.pos);
        out[..n].copy_from_slice(&self.buf[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// A run's time series as CSV text ([`TimeseriesReader`]) and the name of what was opened:
/// `path` is a run directory, `timeseries.index.json`, a `.parquet` file or a CSV file.
pub fn open_timeseries(path: &Path) -> Result<(TimeseriesReader, String), ReadError> {
    let sources = sources(path)?;
    let name = match sources.as_slice() {
        [Source::Csv(p)] | [Source::Parquet(p)] => p.display().to_string(),
        _ => path.display().to_string(),
    };
    Ok((
        TimeseriesReader {
            sources: sources.into_iter(),
            header: None,
            current: None,
            buf: Vec::new(),
            pos: 0,
        },
        name,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rolls_parse_sizes_and_times() {
        assert_eq!("64MB".parse::<Roll>(), Ok(Roll::Bytes(64_000_000)));
        assert_eq!("1GiB".parse::<Roll>(), Ok(Roll::Bytes(1 << 30)));
        assert_eq!("30min".parse::<Roll>(), Ok(Roll::Seconds(1800.0)));
        assert_eq!("1h".parse::<Roll>(), Ok(Roll::Seconds(3600.0)));
        for bad in ["", "0h", "-1h", "12", "5 parsecs", "h"] {
            assert!(bad.parse::<Roll>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_roll_needs_parquet() {
        let o = Output {
            format: Format::Csv,
            roll: Some(Roll::Seconds(60.0)),
        };
        assert_eq!(o.check(), Err(OutputError::RollNeedsParquet));
        assert!(
            Output {
                format: Format::Both,
                ..o
            }
            .check()
            .is_ok()
        );
    }

    #[test]
    fn every_column_has_a_unit() {
        for name in crate::record::header(5) {
            assert!(!unit(&name).is_empty(), "{name}");
        }
        assert_eq!(unit("est_k0"), "N/m");
        assert_eq!(unit("thr3_rps"), "1/s");
        assert_eq!(unit("ballast_trim_rate_t_per_h"), "t/h");
        assert_eq!(unit("crane_body_mx"), "N m");
    }
}
