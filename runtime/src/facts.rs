use crate::SchedulingReport;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// getrusage(RUSAGE_SELF) figures.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub struct ResourceUsage {
    pub max_rss_kib: i64,
    pub voluntary_context_switches: i64,
    pub involuntary_context_switches: i64,
    pub user_time_us: i64,
    pub system_time_us: i64,
}

impl ResourceUsage {
    pub fn of_self() -> Self {
        // SAFETY: getrusage fills the zeroed struct we own.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
        Self {
            max_rss_kib: u.ru_maxrss,
            voluntary_context_switches: u.ru_nvcsw,
            involuntary_context_switches: u.ru_nivcsw,
            user_time_us: u.ru_utime.tv_sec * 1_000_000 + u.ru_utime.tv_usec,
            system_time_us: u.ru_stime.tv_sec * 1_000_000 + u.ru_stime.tv_usec,
        }
    }
}

/// What a process reports about itself when it ends (written as JSON for the launcher).
/// `C` is the process's own counters (one of the structs below, or any serde value).
#[derive(Debug, Clone, Serialize)]
pub struct ProcessFacts<C = serde_json::Value> {
    pub process: String,
    pub pid: u32,
    pub wait_strategy: String,
    pub scheduling: SchedulingReport,
    pub usage: ResourceUsage,
    pub counters: C,
}

impl<C: Serialize> ProcessFacts<C> {
    /// Writes the facts to `path` (atomically: a half-written file is never read).
    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        // A new NAME.tmp renamed over: never through a link planted in the run directory.
        shared_types::run_files::write_replacing(path, &serde_json::to_vec_pretty(self)?)
    }
}

/// The typed parts of a facts file a reader (the launcher) uses: `counters` as `C` and the
/// memory figure; everything else in the file is ignored here.
#[derive(Debug, Clone, Deserialize)]
pub struct FactsCounters<C> {
    pub counters: C,
    pub usage: ResourceUsage,
}

/// Reads the counters of a facts file as `C`; `None` when the file is missing or does not
/// hold `C` (e.g. another implementation sat in the slot).
pub fn read_counters<C: DeserializeOwned>(path: &std::path::Path) -> Option<FactsCounters<C>> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Counters of a transform stage (odometry, planner): `serve_stage` writes them.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct StageCounters {
    pub processed: u64,
    pub refused: u64,
    pub input_gaps: u64,
}

/// Counters of the simulated link (sim-robot).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct LinkCounters {
    pub cycles: u64,
    pub watchdog_trips: u64,
    pub rejected_setpoints: u64,
    pub stopped_by_command: bool,
}

/// The logger's account of one service.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct ChannelCounters {
    pub received: u64,
    pub missing: u64,
    pub gaps: u64,
    pub publisher_restarts: u64,
    pub resumed_after_seq: Option<u64>,
    pub dropped_cut_line_bytes: u64,
}

/// Counters of the logger: the MCAP file and one [`ChannelCounters`] per service.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct LoggerCounters {
    pub mcap_file: String,
    pub gap_messages: u32,
    pub telemetry: ChannelCounters,
    pub pose: ChannelCounters,
    pub setpoint: ChannelCounters,
    pub cycle_report: ChannelCounters,
    pub command: ChannelCounters,
    /// The range sensor's scans (all zero when no sensor ran).
    #[serde(default)]
    pub scan: ChannelCounters,
    /// Goal requests and statuses (all zero when no goal was asked for at run time; the
    /// scenario's goals' statuses come from the planner).
    #[serde(default)]
    pub goal: ChannelCounters,
    #[serde(default)]
    pub goal_status: ChannelCounters,
    /// The route variant's routes and maps (all zero for the other planners).
    #[serde(default)]
    pub route: ChannelCounters,
    #[serde(default)]
    pub map: ChannelCounters,
}

impl LoggerCounters {
    /// Samples of the pipeline's own services the logger missed (the command service is the
    /// launcher's and the goal requests come from outside: not counted).
    pub fn pipeline_missing(&self) -> u64 {
        [
            self.telemetry,
            self.pose,
            self.setpoint,
            self.cycle_report,
            self.scan,
            self.goal_status,
            self.route,
            self.map,
        ]
        .iter()
        .map(|c| c.missing)
        .sum()
    }
}

/// Counts per service of the Zenoh bridge (`null`-free: a service the bridge does not carry
/// stays 0).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct ServiceCounts {
    pub telemetry: u64,
    pub pose: u64,
    pub setpoint: u64,
    pub cycle_report: u64,
    pub command: u64,
    /// The route variant's routes and maps (put only, never taken from Zenoh).
    #[serde(default)]
    pub route: u64,
    #[serde(default)]
    pub map: u64,
}

/// Counters of the Zenoh bridge (`processes.zenoh.facts.counters` in summary.json). Out: what
/// it put on Zenoh and what it could not; in: what it took from Zenoh into the run, and what it
/// refused or dropped.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct BridgeCounters {
    /// Samples put on Zenoh, per service.
    pub published: ServiceCounts,
    /// Samples the bridge never saw: gaps in the sequence numbers of its iceoryx2 inputs (it
    /// fell behind by more than the input buffer; the cycle did not wait for it).
    pub missed: u64,
    /// Samples dropped because the queue to Zenoh was full (the network or the other host
    /// slower than the cycle).
    pub out_queue_full: u64,
    /// Puts Zenoh refused (an error returned).
    pub put_errors: u64,
    /// Samples taken from Zenoh and published into the run, per service.
    pub received: ServiceCounts,
    /// Samples from Zenoh that failed the sample checks (a non-finite value): dropped.
    pub refused_invalid: u64,
    /// Samples from Zenoh of the wrong size or schema: dropped.
    pub refused_format: u64,
    /// Samples from Zenoh dropped because the bridge's queue into the run was full.
    pub in_queue_full: u64,
    /// Goal requests from `<key_prefix>/goal`, and the goal states put on
    /// `<key_prefix>/goal_status`.
    #[serde(default)]
    pub goals: GoalCounts,
}

/// What the Zenoh bridge did with goal requests from peers. Nothing refused enters the run.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct GoalCounts {
    /// Requests published on the run's `goal` service.
    pub received: u64,
    /// Refused because the bridge takes no goals (`zenoh.accept_goals = false`).
    pub refused_not_accepted: u64,
    /// Refused for their schema or size.
    pub refused_format: u64,
    /// Refused by the request's own checks (unknown codes, a non-finite number, a negative
    /// precision, a source other than Zenoh).
    pub refused_invalid: u64,
    /// Dropped because the queue into the run was full.
    pub in_queue_full: u64,
    /// Goal states put on `<key_prefix>/goal_status`: the run's, and the bridge's refusals.
    pub statuses_published: u64,
}

impl BridgeCounters {
    /// Every sample the bridge dropped, whichever way.
    pub fn dropped(&self) -> u64 {
        self.missed
            + self.out_queue_full
            + self.put_errors
            + self.refused_invalid
            + self.refused_format
            + self.in_queue_full
    }
}
