//! What `apf-nav status` shows: the live line, the processes, the events (status.json).

use super::Summary;
use crate::monitor::Monitor;
use crate::status;
use crate::supervisor::Managed;
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
struct StatusFile<'a> {
    launcher_pid: u32,
    namespace: &'a str,
    finished: bool,
    line: String,
    processes: Vec<StatusProcess>,
    events: &'a [String],
}

#[derive(Serialize)]
struct StatusProcess {
    slot: &'static str,
    pid: Option<u32>,
    running: bool,
    restarts: u32,
}

fn write(
    run_dir: &Path,
    line: String,
    procs: &[Managed],
    namespace: &str,
    events: &[String],
    finished: bool,
) {
    let file = StatusFile {
        launcher_pid: std::process::id(),
        namespace,
        finished,
        line,
        processes: procs
            .iter()
            .map(|p| StatusProcess {
                slot: p.spec.slot,
                pid: p.pid(),
                running: p.is_running(),
                restarts: p.restarts,
            })
            .collect(),
        events,
    };
    if let Ok(v) = serde_json::to_value(&file) {
        status::write(run_dir, &v);
    }
}

/// While the run goes: the monitor's status line.
pub fn write_live(
    run_dir: &Path,
    monitor: &Monitor,
    procs: &[Managed],
    namespace: &str,
    events: &[String],
) {
    write(
        run_dir,
        monitor.status_line(),
        procs,
        namespace,
        events,
        false,
    );
}

/// At the end: the verdict line, no events.
pub fn write_final(run_dir: &Path, summary: &Summary, procs: &[Managed], namespace: &str) {
    let o = &summary.outcome;
    let mut line = format!(
        "finished: {} after {} cycles; {}{}",
        o.end_reason.name(),
        o.cycles,
        o.estimate_and_truth(),
        o.pose_source.note(),
    );
    if !o.disagreement_note().is_empty() {
        line += &format!(" ({})", o.disagreement_note());
    }
    write(run_dir, line, procs, namespace, &[], true);
}
