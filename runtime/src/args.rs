use crate::{
    apply_scheduling, namespace_from_env, Bus, ProcessFacts, ResourceUsage, RuntimeError,
    SchedulingReport, WaitStrategy,
};
use std::path::PathBuf;
use std::time::Duration;

/// Options every process takes; the launcher passes them from launch.toml. A process's own
/// settings come from its section of the launch file (`--launch`, `--set`): see
/// [`Settings`](crate::Settings).
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// iceoryx2 namespace of the run (default: $APFNAV_NAMESPACE).
    #[arg(long)]
    pub namespace: Option<String>,
    /// CPU core to pin this process to.
    #[arg(long)]
    pub core: Option<usize>,
    /// SCHED_FIFO priority (1-99); a warning, not an error, when not permitted.
    #[arg(long)]
    pub fifo_priority: Option<i32>,
    /// How to wait for input: event, spin or hybrid.
    #[arg(long, default_value = "event")]
    pub wait: WaitStrategy,
    /// Write this process's facts (scheduling, context switches, memory, counters) here at exit.
    #[arg(long)]
    pub facts: Option<PathBuf>,
    /// The scenario file.
    #[arg(long, default_value = "scenarios/paper.toml")]
    pub scenario: PathBuf,
    /// Robot time of one control cycle.
    #[arg(long, default_value = "480ms", value_parser = humantime::parse_duration)]
    pub cycle: Duration,
    /// The run's launch file; this process reads its own section of it (default:
    /// $APFNAV_LAUNCH; without either, the settings' defaults).
    #[arg(long)]
    pub launch: Option<PathBuf>,
    /// Override a setting of this process's section, KEY=VALUE (repeatable); the key is
    /// relative to the section (`--set vortex=false` for the planner), the value is TOML or
    /// else a string, as the launcher's --set.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl CommonArgs {
    /// The launch file: `--launch`, or else $APFNAV_LAUNCH.
    pub fn launch_path(&self) -> Option<PathBuf> {
        crate::launch_path(self.launch.as_deref())
    }

    /// This process's settings of type `T`: defaults <- `section` of the launch file <- `--set`
    /// (see [`load_section`](crate::load_section)).
    pub fn settings<T: serde::de::DeserializeOwned + Default>(
        &self,
        section: &str,
    ) -> Result<T, String> {
        crate::load_section(self.launch_path().as_deref(), section, &self.set)
    }

    pub fn namespace(&self) -> Result<String, RuntimeError> {
        self.namespace
            .clone()
            .or_else(namespace_from_env)
            .ok_or_else(|| {
                RuntimeError::msg(
                    "no namespace",
                    "pass --namespace or set APFNAV_NAMESPACE (the launcher does both)",
                )
            })
    }

    /// Applies core pinning and priority, printing any warning, and opens the bus.
    pub fn start(&self, node_name: &str) -> Result<(Bus, SchedulingReport), RuntimeError> {
        let report = apply_scheduling(self.core, self.fifo_priority);
        for w in &report.warnings {
            crate::say!("{node_name}: warning: {w}");
        }
        let bus = Bus::open(&self.namespace()?, node_name)?;
        Ok((bus, report))
    }

    /// Writes the facts file if one was asked for.
    /// `counters` is the process's own typed counters (see [`crate::StageCounters`] etc.).
    pub fn finish<C: serde::Serialize>(
        &self,
        process: &str,
        scheduling: SchedulingReport,
        counters: C,
    ) {
        let Some(path) = &self.facts else { return };
        let facts = ProcessFacts {
            process: process.to_string(),
            pid: std::process::id(),
            wait_strategy: self.wait.name().to_string(),
            scheduling,
            usage: ResourceUsage::of_self(),
            counters,
        };
        if let Err(e) = facts.write(path) {
            crate::say!("{process}: could not write {}: {e}", path.display());
        }
    }
}

/// How a stage that plans on the range sensor's scans takes them (the planner and the route
/// process, which pair each pose with its cycle's scan): the wiring the launcher gives when
/// the `[sensor]` slot is on and the scenario's perception is "sensed".
#[derive(Debug, Clone, clap::Args)]
pub struct ScanArgs {
    /// Subscribe to the range sensor's scans (`apfnav/scan`) and pair each pose with the scan
    /// of its cycle.
    #[arg(long)]
    pub with_scan: bool,
    /// How long to wait for a cycle's scan once its pose is in (wall time; the launcher gives
    /// one cycle's wall-clock budget). The scan and the pose are computed in parallel from the
    /// same telemetry (a scan of 360 beams takes tens of microseconds), so this only bounds a
    /// late or dead sensor; then the pose goes on without its scan (the planner plans on the
    /// last scan's points, which stay where they were seen, in the world frame).
    #[arg(long, default_value = "480ms", value_parser = humantime::parse_duration)]
    pub scan_wait: Duration,
    /// Plan on a scan at most this many cycles older than the pose; past that the planner
    /// commands a stop each cycle until a fresh scan comes, and the route does not move on
    /// either (the launcher gives its hang bound, `watchdog_cycles + 2`, so nothing plans past
    /// it on a frozen sensor's scan).
    #[arg(long, default_value_t = stages::DEFAULT_MAX_SCAN_AGE_CYCLES)]
    pub max_scan_age_cycles: u64,
}
