//! `status.json` in the run directory, rewritten twice a second while a launch runs, and the
//! `apf-nav status` view of it from a second terminal.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};

pub const STATUS_FILE: &str = "status.json";
/// The most `status` reads of a status.json (the launcher writes about 10 KiB).
const STATUS_MAX_BYTES: u64 = 16 * 1024 * 1024;

/// Writes the status atomically (a reader never sees half a file).
pub fn write(run_dir: &Path, status: &Value) {
    // A new status.json.tmp each time, renamed over: never written through a planted link.
    let _ = shared_types::run_files::write_replacing(
        &run_dir.join(STATUS_FILE),
        status.to_string().as_bytes(),
    );
}

/// Whether a process runs: it exists and is not a zombie (a killed launcher's children stay
/// zombies until someone reaps them).
pub(crate) fn alive(pid: u64) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    // The state follows the parenthesised command name, which may itself hold spaces.
    let state = stat
        .rsplit_once(')')
        .and_then(|(_, rest)| rest.trim_start().chars().next());
    !matches!(state, Some('Z') | Some('X') | None)
}

/// What `status` says of a process: what the launcher last wrote while it runs; once the
/// launcher is gone (finished, or killed before it could say so), only what /proc still shows,
/// so a SIGKILLed launch never lists its dead children as up.
fn process_state(p: &Value, launcher_running: bool) -> &'static str {
    let said_up = p["running"] == json!(true);
    let pid_alive = p["pid"].as_u64().is_some_and(alive);
    match (launcher_running, said_up, pid_alive) {
        (true, true, _) => "up",
        (true, false, _) => "down",
        (false, _, true) => "orphan",
        (false, _, false) => "gone",
    }
}

/// The newest run directory under `runs_dir` that has a status file.
pub fn newest_run(runs_dir: &Path) -> Option<PathBuf> {
    let mut dirs: Vec<(std::time::SystemTime, PathBuf)> = std::fs::read_dir(runs_dir)
        .ok()?
        .flatten()
        .filter(|e| e.path().join(STATUS_FILE).exists())
        .filter_map(|e| Some((e.metadata().ok()?.modified().ok()?, e.path())))
        .collect();
    dirs.sort();
    dirs.pop().map(|(_, p)| p)
}

/// The text `apf-nav status` prints.
pub fn render(run_dir: &Path) -> Result<String, String> {
    let path = run_dir.join(STATUS_FILE);
    // A regular file of a sane size only: a FIFO planted as status.json must not block `status`.
    let text = shared_types::run_files::read_regular(&path, STATUS_MAX_BYTES)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let s: Value = serde_json::from_slice(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let pid = s["launcher_pid"].as_u64().unwrap_or(0);
    let running = s["finished"] != json!(true) && alive(pid);
    let mut out = format!(
        "run {} (namespace {}): {}\n{}\n",
        run_dir.display(),
        s["namespace"].as_str().unwrap_or("?"),
        if running { "running" } else { "not running" },
        s["line"].as_str().unwrap_or(""),
    );
    if let Some(procs) = s["processes"].as_array() {
        out.push_str(&format!(
            "{:<10} {:>8} {:>8} {:>9}\n",
            "process", "pid", "state", "restarts"
        ));
        for p in procs {
            out.push_str(&format!(
                "{:<10} {:>8} {:>8} {:>9}\n",
                p["slot"].as_str().unwrap_or("?"),
                p["pid"].as_u64().map_or("-".into(), |v| v.to_string()),
                process_state(p, running),
                p["restarts"],
            ));
        }
    }
    if !running {
        if let Some(w) = export::repair::mcap_integrity(run_dir).warning(run_dir) {
            out.push_str(&w);
            out.push('\n');
        }
    }
    if let Some(events) = s["events"].as_array() {
        for e in events {
            out.push_str(&format!("event: {}\n", e.as_str().unwrap_or("")));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fifo_in_place_of_the_status_is_refused_not_waited_on() {
        let dir = std::env::temp_dir().join(format!("apfnav-status-fifo-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let fifo = dir.join(STATUS_FILE);
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).expect("path");
        // SAFETY: mkfifo on a NUL-terminated path this test owns.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = render(&dir).expect_err("refused");
        assert!(e.contains("not a regular file"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_dead_launchers_processes_are_gone_whatever_it_last_wrote() {
        let dead_pid = json!(u32::MAX);
        let p = json!({"slot": "planner", "pid": dead_pid, "running": true, "restarts": 0});
        assert_eq!(process_state(&p, false), "gone");
        assert_eq!(process_state(&p, true), "up");
        let me = json!({"pid": std::process::id(), "running": true});
        assert_eq!(process_state(&me, false), "orphan");
    }
}
