//! One run: start the processes in dependency order, watch them and the mission, stop them
//! safely (the robot first), and write the run directory.
//!
//! [`run`] is the sequence; each phase is its own module: [`start`] (namespace, monitor,
//! processes), [`supervise`] (the loop until the run ends), [`stop`] (the robot, then the
//! processes), [`summary`] (the typed [`Summary`] written as summary.json).

pub mod resources;
pub mod run_dir;
pub mod start;
mod status_file;
pub mod stop;
pub mod summary;
pub mod supervise;

use crate::config::Launch;
use crate::error::RunError;
use scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::Duration;

pub use summary::{ProcessSummary, RunConfigSummary, Summary};

/// What the caller asked for beyond the launch file.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out: Option<PathBuf>,
    /// Use this namespace instead of a fresh one (refused while another launch holds it).
    pub namespace: Option<String>,
    /// Profiling: run until the link has done its cycles, not until the mission ends.
    pub until_link_exits: bool,
    pub max_duration: Option<Duration>,
    pub quiet: bool,
    /// Replace a run directory that already holds a run (else it is refused).
    pub force: bool,
    /// Print the latency table and the outcome line to stdout as soon as the run is summarized,
    /// before any file is written (a full disk must not lose the outcome).
    pub report: bool,
}

/// The result of a run: its summary (as written to summary.json) and where it was written.
pub struct RunResult {
    pub summary: Summary,
    pub run_dir: PathBuf,
}

fn default_run_dir(launch: &Launch) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace(':', "-");
    launch
        .base_dir
        .join(&launch.config.runs_dir)
        .join(format!("{stamp}-{}", std::process::id()))
}

/// Creates the run directory with `facts/` and `logs/`, and copies the launch and scenario
/// files into it.
fn prepare_run_dir(launch: &Launch, options: &RunOptions) -> Result<run_dir::RunDir, RunError> {
    let path = options
        .out
        .clone()
        .unwrap_or_else(|| default_run_dir(launch));
    let dir = run_dir::claim(&path, options.force)?;
    let _ = launch.write_resolved(&dir.path.join("launch.toml"));
    let _ = std::fs::copy(launch.scenario_path(), dir.path.join("scenario.toml"));
    Ok(dir)
}

/// Shared-memory files of this namespace still present (should be none after a run).
pub fn leftover_resources(namespace: &str) -> Vec<String> {
    let prefix = format!("apfnav_{namespace}_");
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        let mut stack = vec![PathBuf::from(dir)];
        while let Some(d) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else {
                continue;
            };
            for e in entries.flatten() {
                let path = e.path();
                if path.is_dir() {
                    stack.push(path.clone());
                }
                if e.file_name().to_string_lossy().contains(&prefix) {
                    found.push(path.display().to_string());
                }
            }
        }
    }
    found
}

/// Start, supervise, stop, summarize.
pub fn run(launch: &Launch, options: &RunOptions) -> Result<RunResult, RunError> {
    let (scenario, warnings) = Scenario::load(&launch.scenario_path())?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    // What SIGKILLed launches left behind would otherwise stay until the machine reboots.
    for r in crate::clean::clean_dead_namespaces() {
        eprintln!(
            "cleaned namespace {} left by a launch that died ({} files)",
            r.namespace,
            r.paths.len()
        );
    }
    let claimed = prepare_run_dir(launch, options)?;
    let run_dir = claimed.path.clone();
    let mut started = start::start(launch, options, &scenario, &run_dir)?;
    let mut supervised = supervise::supervise(&mut started, launch, options)?;
    let stopped = stop::stop(&mut started);
    if stopped.escalated {
        supervised.events.push(
            "a second SIGINT/SIGTERM cut the stop short: the processes still running were killed"
                .into(),
        );
    }
    if supervised.end == mission::EndReason::Fault {
        supervised.events.extend(refusal_causes(&started.procs));
    }
    let mut summary = summary::summarize(launch, &scenario, &started, supervised, stopped);
    let start::Started {
        monitor,
        bus,
        procs,
        namespace,
        lock: _lock,
        ..
    } = started;
    summary.leftover_resources = stop::release(monitor, bus, &procs, &namespace);
    if options.report {
        print!("{}", report(&summary));
    }
    claimed.release_reserve();
    status_file::write_final(&run_dir, &summary, &procs, &namespace);
    write_summary(&run_dir, &summary)?;
    // Pictures come last: they read the log and the summary just written.
    if started_logger(launch) {
        if let Err(e) = plots::plot_run(&run_dir, &scenario) {
            eprintln!("warning: no pictures for this run: {e}");
        }
    }
    Ok(RunResult { summary, run_dir })
}

fn started_logger(launch: &Launch) -> bool {
    launch.config.logger.implementation != crate::config::Implementation::Off
}

/// Why a stage refused a sample (its first "sample rejected" line, naming the field and the
/// value), for each stage that did: the cause of a fault, for the summary and the console.
fn refusal_causes(procs: &[crate::supervisor::Managed]) -> Vec<String> {
    procs
        .iter()
        .filter(|p| matches!(p.spec.slot, "odometry" | "planner"))
        .filter_map(|p| {
            let log = std::fs::read_to_string(&p.log_path).ok()?;
            let line = log.lines().find(|l| l.contains("sample rejected"))?;
            Some(format!("{} refused: {}", p.spec.slot, line.trim()))
        })
        .collect()
}

/// The latency table and the outcome line, as the console shows them at the end of a run.
pub fn report(s: &Summary) -> String {
    let o = &s.outcome;
    // As JSON has it: a non-finite figure is null in summary.json and shown as NaN.
    let finite = |x: f64| if x.is_finite() { x } else { f64::NAN };
    format!(
        "\n{}\nend: {}  reached: {} (the robot's verdict)  {}  min clearance {:.3} m  cycles {}  deadline misses {}  robot stopped: {}{}\n{}",
        crate::latency_table(&s.latency_us, s.budget_us, s.deadline_misses),
        o.end_reason.name(),
        o.reached,
        o.estimate_and_truth(),
        finite(o.min_clearance_m),
        o.cycles,
        s.deadline_misses,
        s.robot_stopped,
        o.pose_source.note(),
        match o.disagreement_note() {
            "" => String::new(),
            note => format!("note: {note}\n"),
        },
    ) + &s
        .events
        .iter()
        .filter(|e| e.contains(" refused: "))
        .map(|e| format!("cause: {e}\n"))
        .collect::<String>()
}

/// Writes summary.json atomically: a temporary file, then a rename, so the file is either
/// complete or absent (a full disk leaves no half summary).
fn write_summary(run_dir: &Path, summary: &Summary) -> Result<(), RunError> {
    let path = run_dir.join("summary.json");
    let tmp = run_dir.join("summary.json.tmp");
    // Through a `Value` so the keys come out sorted, as they always have.
    let bytes = serde_json::to_vec_pretty(&serde_json::to_value(summary)?)?;
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, &path));
    written.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        RunError::Write { path, source }
    })
}
