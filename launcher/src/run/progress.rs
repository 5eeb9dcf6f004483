//! Whether a bridge is still making progress. The Foxglove and Zenoh bridges publish nothing
//! the launcher reads, so their progress is their main thread's waits: its loop blocks on the
//! run's samples at most a 100 ms tick at a time, and each wait it ends is a voluntary context
//! switch. A main thread that neither switches nor waits to run (SIGSTOPped, or stuck in a
//! wait that never ends) makes none; one that waits for a CPU (a loaded machine, SCHED_IDLE)
//! is runnable and not taken for hung.

/// One look at a process's main thread (`/proc/PID/task/PID/status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MainThread {
    pub voluntary_switches: u64,
    /// State `R`: running or waiting for a CPU.
    pub runnable: bool,
}

pub fn main_thread(pid: u32) -> Option<MainThread> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/status")).ok()?;
    parse(&text)
}

fn parse(status: &str) -> Option<MainThread> {
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .map(str::trim)
    };
    Some(MainThread {
        voluntary_switches: field("voluntary_ctxt_switches:")?.parse().ok()?,
        runnable: field("State:")?.starts_with('R'),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_state_and_the_voluntary_switches() {
        let text = "Name:\tzenoh\nState:\tT (stopped)\nvoluntary_ctxt_switches:\t42\n\
                    nonvoluntary_ctxt_switches:\t7\n";
        assert_eq!(
            parse(text),
            Some(MainThread {
                voluntary_switches: 42,
                runnable: false
            })
        );
        assert!(
            parse("State:\tR (running)\nvoluntary_ctxt_switches:\t1\n").is_some_and(|t| t.runnable)
        );
        assert_eq!(parse("State:\tS (sleeping)\n"), None);
    }

    #[test]
    fn this_process_is_seen() {
        let me = main_thread(std::process::id()).expect("our own status");
        assert!(me.voluntary_switches < u64::MAX);
    }
}
