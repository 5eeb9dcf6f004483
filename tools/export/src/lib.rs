//! A run's samples as CSV files for MATLAB, Scilab, pandas and spreadsheets: one file per
//! channel (`telemetry.csv`, `pose.csv`, `setpoint.csv`, `cycle_report.csv`, `command.csv`), a
//! header row of flat column names (`cycle,seq,stamp_telemetry_arrived_ns,...`, see
//! [`flatten`]), one row per sample in the order logged, the logger's receive time last
//! (`log_ns`).
//!
//! The samples are read from the run's `log/*.jsonl` or, without a `log/` directory, from its
//! MCAP files ([`records`]); the same typed readers give the replay link its recording.
//!
//! ```text
//! pandas:  pd.read_csv("out/telemetry.csv")
//! MATLAB:  T = readtable("out/telemetry.csv");
//! Scilab:  M = csvRead("out/telemetry.csv", ",", ".", "double", [], [], [], 1);
//! ```

pub mod flatten;
pub mod records;
pub mod repair;

pub use records::{channel_name, LoggedSample, Record, RunRecords, Source};

use serde::Serialize;
use shared_types::{Command, CycleReport, PoseEstimate, Sample, SetpointSample, Telemetry};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a run could not be read or exported; each names the file (and line or message).
#[derive(Debug, Clone, PartialEq)]
pub enum ExportError {
    Io {
        path: PathBuf,
        message: String,
    },
    /// A line of a JSON Lines file that is not a sample.
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// An MCAP message that is not a sample (`index` counts the file's messages from 1).
    Message {
        path: PathBuf,
        topic: String,
        index: usize,
        message: String,
    },
}

impl ExportError {
    pub(crate) fn io(path: &Path, e: impl fmt::Display) -> Self {
        ExportError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}

impl fmt::Display for ExportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExportError::Io { path, message } => write!(f, "{}: {message}", path.display()),
            ExportError::Parse {
                path,
                line,
                message,
            } => write!(f, "{} line {line}: {message}", path.display()),
            ExportError::Message {
                path,
                topic,
                index,
                message,
            } => write!(
                f,
                "{} message {index} (topic {topic}): {message}",
                path.display()
            ),
        }
    }
}

impl std::error::Error for ExportError {}

/// The CSV files [`export_csv`] writes, in order.
pub const CSV_FILES: [&str; 5] = [
    "telemetry.csv",
    "pose.csv",
    "setpoint.csv",
    "cycle_report.csv",
    "command.csv",
];

/// The column names of `T`'s CSV file (the sample's flat fields, then `log_ns` and `t_s`).
pub fn csv_columns<T: Sample + Serialize>() -> Vec<String> {
    // Every sample type is plain structs of numbers: flattening cannot fail.
    let mut names = flatten::column_names(&T::default()).unwrap_or_default();
    names.push("log_ns".into());
    names.push("t_s".into());
    names
}

/// Writes one channel's CSV file; `t0_ns` is the log time `t_s` counts from.
pub fn write_csv<T: Sample + Serialize>(
    records: &[Record<T>],
    t0_ns: u64,
    path: &Path,
) -> Result<(), ExportError> {
    // A new file: a link planted under the name is replaced, not written through.
    let file = shared_types::run_files::create_new(path).map_err(|e| ExportError::io(path, e))?;
    let mut out = std::io::BufWriter::new(file);
    let mut line = csv_columns::<T>().join(",");
    line.push('\n');
    let write_err = |e: std::io::Error| ExportError::io(path, e);
    out.write_all(line.as_bytes()).map_err(write_err)?;
    for r in records {
        line.clear();
        flatten::write_row(&r.sample, &mut line).map_err(|e| ExportError::io(path, e))?;
        line.push(',');
        line.push_str(&r.log_ns.to_string());
        line.push(',');
        flatten::write_f64(&mut line, seconds_since(t0_ns, r.log_ns));
        line.push('\n');
        out.write_all(line.as_bytes()).map_err(write_err)?;
    }
    out.flush().map_err(write_err)
}

/// Where `t_s` counts from: the log time of the run's first cycle (its first telemetry), or of
/// its first sample of any kind when it has no telemetry.
pub fn run_start_ns(records: &RunRecords) -> u64 {
    let first = |v: Option<u64>| v.unwrap_or(u64::MAX);
    let telemetry = records.telemetry.iter().map(|r| r.log_ns).min();
    telemetry.unwrap_or_else(|| {
        [
            first(records.pose.iter().map(|r| r.log_ns).min()),
            first(records.setpoint.iter().map(|r| r.log_ns).min()),
            first(records.cycle_report.iter().map(|r| r.log_ns).min()),
            first(records.command.iter().map(|r| r.log_ns).min()),
        ]
        .into_iter()
        .min()
        .filter(|t| *t != u64::MAX)
        .unwrap_or(0)
    })
}

/// Seconds from `t0_ns` to `t_ns` (negative for a sample logged before the first cycle).
fn seconds_since(t0_ns: u64, t_ns: u64) -> f64 {
    (t_ns as i128 - t0_ns as i128) as f64 / 1e9
}

/// The log file of the route's maps (`apfnav/map`), which [`export_csv`] writes no CSV for.
pub const MAP_LOG: &str = "log/map.jsonl";

/// Why the run in `run_dir` has channels [`export_csv`] leaves out, one line each (empty when
/// it has none): a map is a grid of up to 160 x 160 cells per sample, not a row of fields.
pub fn not_exported(run_dir: &Path) -> Vec<String> {
    let maps = run_dir.join(MAP_LOG);
    if maps.is_file() {
        vec![format!(
            "{}: the route's maps are not exported as CSV (each is a grid of up to 160 x 160 \
             cells, not a row of fields); read them from that file (`cells`, row by row from \
             the bottom, with `width`, `origin_x_m`, `origin_y_m`, `cell_m`) or from run.mcap's \
             apfnav/map",
            maps.display()
        )]
    } else {
        Vec::new()
    }
}

/// Writes one CSV file per channel of the run in `run_dir` (its `log/*.jsonl`, or its MCAP
/// files when it has no `log/`) into `out_dir` (created if needed) and returns their paths.
/// A channel without samples gets a file with the header row only.
pub fn export_csv(run_dir: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, ExportError> {
    export_csv_from(run_dir, out_dir, Source::Auto)
}

/// [`export_csv`] from a chosen source.
pub fn export_csv_from(
    run_dir: &Path,
    out_dir: &Path,
    source: Source,
) -> Result<Vec<PathBuf>, ExportError> {
    let records = RunRecords::read(run_dir, source)?;
    std::fs::create_dir_all(out_dir).map_err(|e| ExportError::io(out_dir, e))?;
    let paths: Vec<PathBuf> = CSV_FILES.iter().map(|f| out_dir.join(f)).collect();
    let t0 = run_start_ns(&records);
    write_csv::<Telemetry>(&records.telemetry, t0, &paths[0])?;
    write_csv::<PoseEstimate>(&records.pose, t0, &paths[1])?;
    write_csv::<SetpointSample>(&records.setpoint, t0, &paths[2])?;
    write_csv::<CycleReport>(&records.cycle_report, t0, &paths[3])?;
    write_csv::<Command>(&records.command, t0, &paths[4])?;
    Ok(paths)
}
