//! Reading a run directory's `log/*.jsonl` files (the logger's `{"log_ns":..,"sample":{..}}`
//! lines) into the few fields the pictures need.

use crate::PlotError;
use serde::de::DeserializeOwned;
use serde::Deserialize;
use shared_types::STAMP_COUNT;
use std::path::Path;

#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct StampsRow {
    pub ns: [u64; STAMP_COUNT],
}

/// A sample's header as the pictures read it: its cycle. The stamps are skipped unparsed (only
/// the cycle reports' are drawn, [`StampedHeaderRow`]): skipping a number is cheaper than
/// converting it, and three of the four big files carry ten per line.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct HeaderRow {
    pub cycle: u64,
}

/// A header with its stamp trail (the cycle reports, for the latency picture).
#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct StampedHeaderRow {
    pub cycle: u64,
    #[serde(default)]
    pub stamps: StampsRow,
}

#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct WheelRow {
    pub right_rad_s: f64,
    pub left_rad_s: f64,
}

#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct PoseRow {
    pub x_m: f64,
    pub y_m: f64,
    #[serde(default)]
    pub theta_rad: f64,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct TelemetryRow {
    pub header: HeaderRow,
    pub n_periods: u32,
    pub status: u32,
    pub pi_period_s: f64,
    pub lag_s: f64,
    pub measured: Vec<WheelRow>,
    /// Absent in logs older than this field's reader: zero speeds.
    #[serde(default)]
    pub setpoint_in_force: WheelRow,
    pub true_pose: PoseRow,
}

#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct PoseEstimateRow {
    pub header: HeaderRow,
    pub pose: PoseRow,
}

#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct SetpointRow {
    pub header: HeaderRow,
    pub wheels: WheelRow,
    pub input_pose: PoseRow,
    pub vortex_active: u32,
}

#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct CycleReportRow {
    pub header: StampedHeaderRow,
}

/// A range sensor's scan (`scan.jsonl`): the pose it was taken from and its ranges.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct ScanRow {
    pub header: HeaderRow,
    pub pose: PoseRow,
    pub angle_min_rad: f64,
    pub angle_increment_rad: f64,
    pub range_max_m: f64,
    pub ranges_m: Vec<f64>,
}

impl ScanRow {
    /// The returns as world points, placed with the pose the scan was taken from.
    pub fn world_points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.ranges_m
            .iter()
            .enumerate()
            .filter(|(_, r)| **r <= self.range_max_m)
            .map(|(i, r)| {
                let a =
                    self.pose.theta_rad + self.angle_min_rad + i as f64 * self.angle_increment_rad;
                (self.pose.x_m + r * a.cos(), self.pose.y_m + r * a.sin())
            })
    }
}

/// A goal status (`goal_status.jsonl`, the planner's): what became of a goal, and where it is.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct GoalStatusRow {
    pub header: HeaderRow,
    pub id: u64,
    pub source: u32,
    pub state: u32,
    /// NaN goals are logged as null.
    #[serde(default)]
    pub x_m: Option<f64>,
    #[serde(default)]
    pub y_m: Option<f64>,
    #[serde(default)]
    pub precision_m: Option<f64>,
}

#[derive(Deserialize)]
struct Line<T> {
    #[allow(dead_code)]
    log_ns: u64,
    sample: T,
}

/// A waypoint of a route.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct RoutePointRow {
    pub x_m: f64,
    pub y_m: f64,
}

/// A route the planner's route variant followed (`route.jsonl`, one per change).
#[derive(Debug, Clone, Default, Deserialize)]
pub struct RouteRow {
    pub header: HeaderRow,
    pub reason: u32,
    pub points: Vec<RoutePointRow>,
}

/// The samples of one run, in file order.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    pub telemetry: Vec<TelemetryRow>,
    pub pose: Vec<PoseEstimateRow>,
    pub setpoint: Vec<SetpointRow>,
    pub cycle_report: Vec<CycleReportRow>,
    /// Empty for a run without a range sensor.
    pub scan: Vec<ScanRow>,
    /// Empty for a run logged before goals had statuses.
    pub goal_status: Vec<GoalStatusRow>,
    /// Empty for a planner that follows no route.
    pub route: Vec<RouteRow>,
}

/// Reads one JSON Lines file. A missing file is an empty log (a run without that stage); a
/// line that does not parse is an error naming the file and line, except a cut last line
/// (a killed logger), which is skipped.
pub fn read_jsonl<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, PlotError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(PlotError::io(path, e)),
    };
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut rows = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Line<T>>(line) {
            Ok(l) => rows.push(l.sample),
            Err(_) if !complete && i + 1 == lines.len() => {}
            Err(e) => {
                return Err(PlotError::Parse {
                    path: path.display().to_string(),
                    line: i + 1,
                    message: e.to_string(),
                })
            }
        }
    }
    Ok(rows)
}

impl RunLog {
    /// Reads `run_dir/log/{telemetry,pose,setpoint,cycle_report,scan,goal_status,route}.jsonl`.
    pub fn read(run_dir: &Path) -> Result<Self, PlotError> {
        let log = run_dir.join("log");
        if !log.is_dir() {
            return Err(PlotError::Io {
                path: log.display().to_string(),
                message: "not a directory (is this a run directory?)".into(),
            });
        }
        // Telemetry is about half of a log's bytes: it is parsed on a thread of its own while
        // this one parses the rest.
        let (telemetry, rest) = std::thread::scope(|s| {
            let telemetry = s.spawn(|| read_jsonl(&log.join("telemetry.jsonl")));
            let rest = Self::read_all_but_telemetry(&log);
            let telemetry = telemetry.join().unwrap_or_else(|_| {
                Err(PlotError::Io {
                    path: log.join("telemetry.jsonl").display().to_string(),
                    message: "its reader panicked".into(),
                })
            });
            (telemetry, rest)
        });
        Ok(Self {
            telemetry: telemetry?,
            ..rest?
        })
    }

    fn read_all_but_telemetry(log: &Path) -> Result<Self, PlotError> {
        Ok(Self {
            telemetry: Vec::new(),
            pose: read_jsonl(&log.join("pose.jsonl"))?,
            setpoint: read_jsonl(&log.join("setpoint.jsonl"))?,
            cycle_report: read_jsonl(&log.join("cycle_report.jsonl"))?,
            scan: read_jsonl(&log.join("scan.jsonl"))?,
            goal_status: read_jsonl(&log.join("goal_status.jsonl"))?,
            route: read_jsonl(&log.join("route.jsonl"))?,
        })
    }

    /// The cycle duration the telemetry implies (PI periods + lag), if any telemetry has it.
    pub fn cycle_s(&self) -> Option<f64> {
        self.telemetry
            .iter()
            .map(|t| t.n_periods as f64 * t.pi_period_s + t.lag_s)
            .find(|c| c.is_finite() && *c > 0.0)
    }
}
