//! One run: start the processes in dependency order, watch them and the mission, stop them
//! safely (the robot first), and write the run directory.
//!
//! [`run`] is the sequence; each phase is its own module: [`start`] (namespace, monitor,
//! processes), [`supervise`] (the loop until the run ends), [`stop`] (the robot, then the
//! processes), [`summary`] (the typed [`Summary`] written as summary.json).

mod progress;
pub mod resources;
pub mod run_dir;
pub mod start;
mod status_file;
pub mod stop;
pub mod summary;
// Still prints with `eprintln!` (a stderr whose reader went away can panic it).
#[allow(clippy::print_stdout, clippy::print_stderr)]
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

impl RunOptions {
    /// The run's wall-clock limit, start-up included: `--max-duration`, else the launch file's.
    pub fn max_duration(&self, launch: &Launch) -> Option<Duration> {
        self.max_duration.or(launch.config.max_duration)
    }
}

/// The result of a run: its summary (as written to summary.json) and where it was written.
pub struct RunResult {
    pub summary: Summary,
    pub run_dir: PathBuf,
}

fn default_run_dir(launch: &Launch) -> PathBuf {
    new_run_dir(launch, "")
}

/// A new run directory under the launch's `runs_dir`: `<prefix><time>-<pid>`.
pub(crate) fn new_run_dir(launch: &Launch, prefix: &str) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace(':', "-");
    launch
        .base_dir
        .join(&launch.config.runs_dir)
        .join(format!("{prefix}{stamp}-{}", std::process::id()))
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
    // Read, then written as a new file: `fs::copy` would open a planted link and write through it.
    if let Ok(scenario) = std::fs::read(launch.scenario_path()) {
        let _ = shared_types::run_files::write_new(&dir.path.join("scenario.toml"), &scenario);
    }
    Ok(dir)
}

/// Shared-memory and iceoryx2 files of this namespace still present (should be none after a
/// run). Matched exactly ([`runtime::is_resource_of`]): a namespace `a_b` is not `a`'s. The walk
/// never follows a symbolic link, so a link loop under /tmp/iceoryx2 cannot hang it.
pub fn leftover_resources(namespace: &str) -> Vec<String> {
    resources_under(
        &[Path::new("/dev/shm"), Path::new("/tmp/iceoryx2")],
        namespace,
    )
}

/// The files of `namespace` anywhere under `roots` (see [`leftover_resources`]).
fn resources_under(roots: &[&Path], namespace: &str) -> Vec<String> {
    let mut found = Vec::new();
    for dir in roots {
        let mut stack = vec![dir.to_path_buf()];
        while let Some(d) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else {
                continue;
            };
            for e in entries.flatten() {
                let path = e.path();
                // The entry's own type (lstat): a link to a directory is not descended into.
                if e.file_type().is_ok_and(|t| t.is_dir()) {
                    stack.push(path.clone());
                }
                if runtime::is_resource_of(&e.file_name().to_string_lossy(), namespace) {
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
        runtime::say!("warning: {w}");
    }
    launch
        .config
        .planner
        .settings
        .check(scenario.perception)
        .map_err(RunError::Plan)?;
    // What SIGKILLed launches left behind would otherwise stay until the machine reboots.
    for r in crate::clean::clean_dead_namespaces() {
        runtime::say!(
            "cleaned namespace {} left by a launch that died ({})",
            r.namespace,
            crate::clean::files(r.paths.len())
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
        out!("{}", report(&summary));
    }
    claimed.release_reserve();
    status_file::write_final(&run_dir, &summary, &procs, &namespace);
    write_summary(&run_dir, &summary)?;
    // Pictures come last: they read the log and the summary just written.
    if started_logger(launch) {
        if let Err(e) = plots::plot_run(&run_dir, &scenario) {
            runtime::say!("warning: no pictures for this run: {e}");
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
        .filter(|p| matches!(p.spec.slot, "odometry" | "route" | "planner"))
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
    // Through a `Value` so the keys come out sorted, as they always have.
    let bytes = serde_json::to_vec_pretty(&serde_json::to_value(summary)?)?;
    // A new summary.json.tmp, renamed over (removed if writing fails): never through a link.
    shared_types::run_files::write_replacing(&path, &bytes)
        .map_err(|source| RunError::Write { path, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_walk_matches_a_namespace_exactly_and_never_follows_a_link() {
        let root = std::env::temp_dir().join(format!("apfnav-walk-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let services = root.join("services");
        std::fs::create_dir_all(&services).expect("dirs");
        for f in [
            "apfnav_x.a1.service",
            "apfnav_x_y.b2.service",
            "apfnav_xy.c3.service",
        ] {
            std::fs::write(services.join(f), "").expect("file");
        }
        // A loop: followed, the walk would never end.
        std::os::unix::fs::symlink(&root, services.join("loop")).expect("loop");
        let found = resources_under(&[root.as_path()], "x");
        assert_eq!(
            found,
            vec![services.join("apfnav_x.a1.service").display().to_string()]
        );
        assert_eq!(resources_under(&[root.as_path()], "x_y").len(), 1);
        let _ = std::fs::remove_dir_all(&root);
    }
}
