//! A recorded run as the replay needs it, read once at start: the telemetry in recorded order
//! with each sample's offset from the first, and the recorded setpoints by cycle.

use export::{ExportError, Record, RunRecords, Source};
use shared_types::{SetpointSample, Telemetry};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the pacing of a recording comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pacing {
    /// The logger's receive times of the telemetry.
    LogTimes,
    /// The telemetry's cycle numbers times the cycle duration (the log times were unusable:
    /// all equal, or going backwards).
    Cycles,
}

#[derive(Debug, Clone)]
pub struct Recording {
    /// The recorded telemetry, in the order it was logged.
    pub telemetry: Vec<Telemetry>,
    /// Per telemetry sample: recorded nanoseconds after the first one.
    pub offsets_ns: Vec<u64>,
    pub pacing: Pacing,
    /// The recorded setpoints sorted by cycle, the first of each cycle only.
    setpoints: Vec<SetpointSample>,
    /// The files the recording was read from.
    pub files: Vec<PathBuf>,
}

/// Offsets of the samples from the first: by log time when those are usable, else by cycle.
fn offsets(telemetry: &[Record<Telemetry>], cycle: Duration) -> (Vec<u64>, Pacing) {
    let log: Vec<u64> = telemetry.iter().map(|r| r.log_ns).collect();
    let monotonic = log.windows(2).all(|w| w[0] <= w[1]);
    if let (true, Some(&first), Some(&last)) = (monotonic, log.first(), log.last()) {
        if last > first || log.len() == 1 {
            return (log.iter().map(|&t| t - first).collect(), Pacing::LogTimes);
        }
    }
    let cycle_ns = cycle.as_nanos().min(u64::MAX as u128) as u64;
    let first = telemetry.first().map_or(0, |r| r.sample.header.cycle);
    let mut last = 0;
    let by_cycle = telemetry
        .iter()
        .map(|r| {
            // Never backwards: a restarted link's cycles start again, its samples follow at once.
            let o = r
                .sample
                .header
                .cycle
                .saturating_sub(first)
                .saturating_mul(cycle_ns)
                .max(last);
            last = o;
            o
        })
        .collect();
    (by_cycle, Pacing::Cycles)
}

impl Recording {
    /// Reads a run directory (its `log/*.jsonl`, or its MCAP files without a `log/`).
    /// `cycle` paces a recording whose log times are unusable.
    pub fn load(run_dir: &Path, cycle: Duration) -> Result<Self, ExportError> {
        let records = RunRecords::read(run_dir, Source::Auto)?;
        Ok(Self::from_records(records, cycle))
    }

    pub fn from_records(records: RunRecords, cycle: Duration) -> Self {
        let (offsets_ns, pacing) = offsets(&records.telemetry, cycle);
        let mut setpoints: Vec<SetpointSample> =
            records.setpoint.into_iter().map(|r| r.sample).collect();
        // Stable: the first recorded setpoint of a cycle stays first.
        setpoints.sort_by_key(|s| s.header.cycle);
        setpoints.dedup_by_key(|s| s.header.cycle);
        Self {
            telemetry: records.telemetry.into_iter().map(|r| r.sample).collect(),
            offsets_ns,
            pacing,
            setpoints,
            files: records.files,
        }
    }

    /// The setpoint recorded for `cycle`, if any (no allocation).
    pub fn recorded_setpoint(&self, cycle: u64) -> Option<&SetpointSample> {
        self.setpoints
            .binary_search_by_key(&cycle, |s| s.header.cycle)
            .ok()
            .map(|i| &self.setpoints[i])
    }

    pub fn recorded_setpoints(&self) -> usize {
        self.setpoints.len()
    }

    /// The files, for messages.
    pub fn describe(&self) -> String {
        let names: Vec<String> = self.files.iter().map(|p| p.display().to_string()).collect();
        if names.is_empty() {
            "no files".into()
        } else {
            names.join(", ")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(cycle: u64, log_ns: u64) -> Record<Telemetry> {
        let mut t = Telemetry::default();
        t.header.cycle = cycle;
        Record { log_ns, sample: t }
    }

    fn set(cycle: u64, right: f64) -> Record<SetpointSample> {
        let mut s = SetpointSample::default();
        s.header.cycle = cycle;
        s.wheels.right_rad_s = right;
        Record {
            log_ns: 0,
            sample: s,
        }
    }

    #[test]
    fn pacing_follows_the_log_times_or_else_the_cycles() {
        let ms = Duration::from_millis(480);
        let (o, p) = offsets(&[rec(5, 1000), rec(6, 1500), rec(7, 4000)], ms);
        assert_eq!((o, p), (vec![0, 500, 3000], Pacing::LogTimes));
        // Log times going backwards (or all equal): by cycle, never backwards.
        let (o, p) = offsets(&[rec(5, 9), rec(6, 3), rec(8, 3), rec(1, 3)], ms);
        assert_eq!(p, Pacing::Cycles);
        assert_eq!(o, vec![0, 480_000_000, 1_440_000_000, 1_440_000_000]);
        let (o, p) = offsets(&[rec(2, 7), rec(3, 7)], ms);
        assert_eq!((o, p), (vec![0, 480_000_000], Pacing::Cycles));
        assert_eq!(offsets(&[rec(2, 7)], ms).0, vec![0]);
        assert!(offsets(&[], ms).0.is_empty());
    }

    #[test]
    fn the_first_recorded_setpoint_of_a_cycle_is_the_one_compared() {
        let records = RunRecords {
            telemetry: vec![rec(1, 0)],
            setpoint: vec![set(3, 1.0), set(1, 2.0), set(3, 9.0), set(2, 3.0)],
            ..Default::default()
        };
        let r = Recording::from_records(records, Duration::from_millis(480));
        assert_eq!(r.recorded_setpoints(), 3);
        let right = |c| r.recorded_setpoint(c).map(|s| s.wheels.right_rad_s);
        assert_eq!(right(3), Some(1.0));
        assert_eq!(right(1), Some(2.0));
        assert_eq!(right(2), Some(3.0));
        assert_eq!(right(4), None);
    }
}
