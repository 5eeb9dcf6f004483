//! Typed readers of what the logger writes: `log/<channel>.jsonl` (one
//! `{"log_ns":..,"sample":{..}}` per line) and `run.mcap`, `run.1.mcap`, ... (one `json` message
//! per sample on the service's topic). Every sample comes back as the `shared_types` value it was,
//! bit for bit (JSON numbers are written as the shortest text that reads back to the same f64),
//! except that a non-finite float, which serde_json writes as `null`, comes back as NaN.

use crate::ExportError;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize};
use shared_types::{
    services, Command, CycleReport, Header, PoseEstimate, PoseSample, Sample, SetpointSample,
    Stamps, Telemetry, WheelPair, MAX_PI_PERIODS, STAMP_COUNT,
};
use std::path::{Path, PathBuf};

/// A sample as logged, with the logger's receive time (CLOCK_MONOTONIC ns).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record<T> {
    pub log_ns: u64,
    pub sample: T,
}

/// A sample type the logger records, with the serde form it is read back through.
pub trait LoggedSample: Sample + Serialize {
    /// What one logged sample deserializes into.
    type Row: DeserializeOwned + Into<Self>;
}

/// The file stem of a service's files: `telemetry` for `apfnav/telemetry` (the logger's naming).
pub fn channel_name(service: &str) -> &str {
    service.rsplit('/').next().unwrap_or(service)
}

/// `null` (serde_json's form of NaN and infinities) reads as NaN.
fn f64_or_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[derive(Deserialize)]
struct StampsRow {
    ns: [u64; STAMP_COUNT],
}

#[derive(Deserialize)]
pub struct HeaderRow {
    cycle: u64,
    seq: u64,
    stamps: StampsRow,
}

impl From<HeaderRow> for Header {
    fn from(h: HeaderRow) -> Self {
        Header {
            cycle: h.cycle,
            seq: h.seq,
            stamps: Stamps { ns: h.stamps.ns },
        }
    }
}

#[derive(Deserialize)]
struct WheelRow {
    #[serde(deserialize_with = "f64_or_null")]
    right_rad_s: f64,
    #[serde(deserialize_with = "f64_or_null")]
    left_rad_s: f64,
}

impl From<WheelRow> for WheelPair {
    fn from(w: WheelRow) -> Self {
        WheelPair {
            right_rad_s: w.right_rad_s,
            left_rad_s: w.left_rad_s,
        }
    }
}

#[derive(Deserialize)]
struct PoseRow {
    #[serde(deserialize_with = "f64_or_null")]
    x_m: f64,
    #[serde(deserialize_with = "f64_or_null")]
    y_m: f64,
    #[serde(deserialize_with = "f64_or_null")]
    theta_rad: f64,
}

impl From<PoseRow> for PoseSample {
    fn from(p: PoseRow) -> Self {
        PoseSample {
            x_m: p.x_m,
            y_m: p.y_m,
            theta_rad: p.theta_rad,
        }
    }
}

#[derive(Deserialize)]
pub struct TelemetryRow {
    header: HeaderRow,
    n_periods: u32,
    status: u32,
    #[serde(deserialize_with = "f64_or_null")]
    pi_period_s: f64,
    #[serde(deserialize_with = "f64_or_null")]
    lag_s: f64,
    measured: [WheelRow; MAX_PI_PERIODS],
    setpoint_in_force: WheelRow,
    setpoint_next: WheelRow,
    last_setpoint_seq: u64,
    true_pose: PoseRow,
    // Telemetry.v2; absent in older logs, which carry no counts (0 = none).
    #[serde(default)]
    count_right: i32,
    #[serde(default)]
    count_left: i32,
    #[serde(default)]
    mcu_cycle: u32,
    #[serde(default)]
    counts_per_wheel_rev: u32,
    // Telemetry.v3; absent in older logs (nothing measured).
    #[serde(default = "no_clearance_m", deserialize_with = "f64_or_null")]
    true_min_clearance_m: f64,
}

fn no_clearance_m() -> f64 {
    shared_types::NO_CLEARANCE_M
}

impl From<TelemetryRow> for Telemetry {
    fn from(t: TelemetryRow) -> Self {
        Telemetry {
            header: t.header.into(),
            n_periods: t.n_periods,
            status: t.status,
            pi_period_s: t.pi_period_s,
            lag_s: t.lag_s,
            measured: t.measured.map(WheelPair::from),
            setpoint_in_force: t.setpoint_in_force.into(),
            setpoint_next: t.setpoint_next.into(),
            last_setpoint_seq: t.last_setpoint_seq,
            true_pose: t.true_pose.into(),
            count_right: t.count_right,
            count_left: t.count_left,
            mcu_cycle: t.mcu_cycle,
            counts_per_wheel_rev: t.counts_per_wheel_rev,
            true_min_clearance_m: t.true_min_clearance_m,
        }
    }
}

#[derive(Deserialize)]
pub struct PoseEstimateRow {
    header: HeaderRow,
    pose: PoseRow,
    predicted: PoseRow,
    use_predicted: u32,
    link_status: u32,
    // PoseEstimate.v2; absent in older logs.
    #[serde(default)]
    bridged_cycles: u32,
}

impl From<PoseEstimateRow> for PoseEstimate {
    fn from(p: PoseEstimateRow) -> Self {
        PoseEstimate {
            header: p.header.into(),
            pose: p.pose.into(),
            predicted: p.predicted.into(),
            use_predicted: p.use_predicted,
            link_status: p.link_status,
            bridged_cycles: p.bridged_cycles,
        }
    }
}

#[derive(Deserialize)]
pub struct SetpointRow {
    header: HeaderRow,
    wheels: WheelRow,
    #[serde(deserialize_with = "f64_or_null")]
    force_x: f64,
    #[serde(deserialize_with = "f64_or_null")]
    force_y: f64,
    input_pose: PoseRow,
    #[serde(deserialize_with = "f64_or_null")]
    distance_to_goal_m: f64,
    state: u32,
    vortex_active: u32,
}

impl From<SetpointRow> for SetpointSample {
    fn from(s: SetpointRow) -> Self {
        SetpointSample {
            header: s.header.into(),
            wheels: s.wheels.into(),
            force_x: s.force_x,
            force_y: s.force_y,
            input_pose: s.input_pose.into(),
            distance_to_goal_m: s.distance_to_goal_m,
            state: s.state,
            vortex_active: s.vortex_active,
        }
    }
}

#[derive(Deserialize)]
pub struct CycleReportRow {
    header: HeaderRow,
    setpoint_seq: u64,
    wire_time_ns: u64,
}

impl From<CycleReportRow> for CycleReport {
    fn from(r: CycleReportRow) -> Self {
        CycleReport {
            header: r.header.into(),
            setpoint_seq: r.setpoint_seq,
            wire_time_ns: r.wire_time_ns,
        }
    }
}

#[derive(Deserialize)]
pub struct CommandRow {
    header: HeaderRow,
    kind: u32,
}

impl From<CommandRow> for Command {
    fn from(c: CommandRow) -> Self {
        Command {
            header: c.header.into(),
            kind: c.kind,
        }
    }
}

impl LoggedSample for Telemetry {
    type Row = TelemetryRow;
}
impl LoggedSample for PoseEstimate {
    type Row = PoseEstimateRow;
}
impl LoggedSample for SetpointSample {
    type Row = SetpointRow;
}
impl LoggedSample for CycleReport {
    type Row = CycleReportRow;
}
impl LoggedSample for Command {
    type Row = CommandRow;
}

#[derive(Deserialize)]
struct Line<R> {
    log_ns: u64,
    sample: R,
}

/// serde_json's message without its " at line L column C" (the position is reported apart).
fn json_message(e: &serde_json::Error) -> String {
    let text = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let text = text.strip_suffix(&suffix).unwrap_or(&text);
    if e.column() > 0 {
        format!("column {}: {text}", e.column())
    } else {
        text.to_string()
    }
}

/// Parses one sample's JSON (the `sample` object), as the MCAP messages carry it.
pub fn parse_sample<T: LoggedSample>(json: &[u8]) -> Result<T, String> {
    serde_json::from_slice::<T::Row>(json)
        .map(Into::into)
        .map_err(|e| json_message(&e))
}

/// Reads one JSON Lines file of the logger. A line that is not a sample is an error naming the
/// file and line, except a cut last line (the file does not end with a newline: the logger was
/// killed while writing it), which is skipped. A missing file is an error.
pub fn read_jsonl<T: LoggedSample>(path: &Path) -> Result<Vec<Record<T>>, ExportError> {
    let text = std::fs::read_to_string(path).map_err(|e| ExportError::io(path, e))?;
    let complete = text.ends_with('\n');
    let count = text.lines().count();
    let mut records = Vec::with_capacity(count);
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Line<T::Row>>(line) {
            Ok(l) => records.push(Record {
                log_ns: l.log_ns,
                sample: l.sample.into(),
            }),
            Err(_) if !complete && i + 1 == count => {}
            Err(e) => {
                return Err(ExportError::Parse {
                    path: path.to_path_buf(),
                    line: i + 1,
                    message: json_message(&e),
                })
            }
        }
    }
    Ok(records)
}

/// Where a run's samples are read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// `log/*.jsonl` if the run has a `log/` directory, else its MCAP files.
    Auto,
    /// `log/*.jsonl` (a missing file is a channel without samples).
    Jsonl,
    /// `run.mcap`, then `run.1.mcap`, `run.2.mcap`, ... (one per logger instance).
    Mcap,
}

/// Every recorded sample of a run, per channel in the order logged.
#[derive(Debug, Clone, Default)]
pub struct RunRecords {
    pub telemetry: Vec<Record<Telemetry>>,
    pub pose: Vec<Record<PoseEstimate>>,
    pub setpoint: Vec<Record<SetpointSample>>,
    pub cycle_report: Vec<Record<CycleReport>>,
    pub command: Vec<Record<Command>>,
    /// The files read.
    pub files: Vec<PathBuf>,
}

/// The MCAP files of a run, in the order the logger instances wrote them.
pub fn mcap_files(run_dir: &Path) -> Result<Vec<PathBuf>, ExportError> {
    let entries = std::fs::read_dir(run_dir).map_err(|e| ExportError::io(run_dir, e))?;
    let mut numbered = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| ExportError::io(run_dir, e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let index = if name == "run.mcap" {
            Some(0)
        } else {
            name.strip_prefix("run.")
                .and_then(|r| r.strip_suffix(".mcap"))
                .and_then(|n| n.parse::<u64>().ok())
                .filter(|&n| n > 0)
        };
        if let Some(i) = index {
            numbered.push((i, entry.path()));
        }
    }
    numbered.sort();
    Ok(numbered.into_iter().map(|(_, p)| p).collect())
}

impl RunRecords {
    /// Reads a run directory's samples from `source`.
    pub fn read(run_dir: &Path, source: Source) -> Result<Self, ExportError> {
        let log = run_dir.join("log");
        let source = match source {
            Source::Auto if log.is_dir() => Source::Jsonl,
            Source::Auto => Source::Mcap,
            s => s,
        };
        match source {
            Source::Jsonl => Self::read_jsonl_dir(&log),
            _ => {
                let files = mcap_files(run_dir)?;
                if files.is_empty() {
                    return Err(ExportError::Io {
                        path: run_dir.to_path_buf(),
                        message: "no log/ directory and no run.mcap: is this a run directory?"
                            .into(),
                    });
                }
                Self::read_mcap(&files)
            }
        }
    }

    fn read_jsonl_dir(log: &Path) -> Result<Self, ExportError> {
        if !log.is_dir() {
            return Err(ExportError::Io {
                path: log.to_path_buf(),
                message: "not a directory (is this a run directory?)".into(),
            });
        }
        let mut files = Vec::new();
        let mut read = |service: &str| -> Option<PathBuf> {
            let path = log.join(format!("{}.jsonl", channel_name(service)));
            path.exists().then(|| {
                files.push(path.clone());
                path
            })
        };
        fn opt<T: LoggedSample>(p: Option<PathBuf>) -> Result<Vec<Record<T>>, ExportError> {
            p.map_or(Ok(Vec::new()), |p| read_jsonl(&p))
        }
        let (t, p, s, r, c) = (
            read(Telemetry::SERVICE),
            read(PoseEstimate::SERVICE),
            read(SetpointSample::SERVICE),
            read(CycleReport::SERVICE),
            read(Command::SERVICE),
        );
        Ok(Self {
            telemetry: opt(t)?,
            pose: opt(p)?,
            setpoint: opt(s)?,
            cycle_report: opt(r)?,
            command: opt(c)?,
            files,
        })
    }

    /// Reads the MCAP files in order (their Unix-epoch log times mapped back to the monotonic
    /// clock with the file's `clock` metadata, so both sources give the same `log_ns`). A file cut short (a killed logger) ends at its last
    /// complete chunk; any other damage is an error naming the file.
    pub fn read_mcap(files: &[PathBuf]) -> Result<Self, ExportError> {
        let mut out = Self {
            files: files.to_vec(),
            ..Self::default()
        };
        for path in files {
            let bytes = std::fs::read(path).map_err(|e| ExportError::io(path, e))?;
            let offset = unix_minus_monotonic_ns(&bytes);
            let stream = mcap::MessageStream::new_with_options(
                &bytes,
                mcap::read::Options::IgnoreEndMagic.into(),
            )
            .map_err(|e| ExportError::io(path, e))?;
            for (index, message) in stream.enumerate() {
                let m = match message {
                    Ok(m) => m,
                    Err(mcap::McapError::UnexpectedEof) => break,
                    Err(e) => return Err(ExportError::io(path, e)),
                };
                let topic = m.channel.topic.as_str();
                let err = |message: String| ExportError::Message {
                    path: path.clone(),
                    topic: topic.to_string(),
                    index: index + 1,
                    message,
                };
                fn push<T: LoggedSample>(
                    v: &mut Vec<Record<T>>,
                    log_ns: u64,
                    data: &[u8],
                ) -> Result<(), String> {
                    v.push(Record {
                        log_ns,
                        sample: parse_sample(data)?,
                    });
                    Ok(())
                }
                // Back to the monotonic clock of the samples' stamps and of log/*.jsonl.
                let t = (m.log_time as i128 - offset).clamp(0, u64::MAX as i128) as u64;
                let d = &m.data[..];
                match topic {
                    services::TELEMETRY => push(&mut out.telemetry, t, d),
                    services::POSE => push(&mut out.pose, t, d),
                    services::SETPOINT => push(&mut out.setpoint, t, d),
                    services::CYCLE_REPORT => push(&mut out.cycle_report, t, d),
                    services::COMMAND => push(&mut out.command, t, d),
                    // `/world`, `/log_gaps` and anything else are not samples.
                    _ => Ok(()),
                }
                .map_err(err)?;
            }
        }
        Ok(out)
    }
}

/// The `unix_minus_monotonic_ns` of a run.mcap's `clock` metadata record (written at its
/// start), or 0 for a file without one (log times already monotonic).
pub fn unix_minus_monotonic_ns(bytes: &[u8]) -> i128 {
    let Ok(reader) = mcap::read::LinearReader::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    ) else {
        return 0;
    };
    for record in reader {
        match record {
            Ok(mcap::records::Record::Metadata(m)) if m.name == "clock" => {
                return m
                    .metadata
                    .get("unix_minus_monotonic_ns")
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0);
            }
            // The record is written before any message: once data starts, there is none.
            Ok(mcap::records::Record::Chunk { .. }) | Ok(mcap::records::Record::Message { .. }) => {
                return 0
            }
            Ok(_) => {}
            Err(_) => return 0,
        }
    }
    0
}
