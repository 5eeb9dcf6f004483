use serde::Serialize;

/// What scheduling a process actually got (so a latency figure can be explained).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SchedulingReport {
    pub core: Option<usize>,
    pub policy: &'static str,
    pub priority: i32,
    pub warnings: Vec<String>,
}

/// Pins the calling thread to `core` and, if asked, switches it to SCHED_FIFO at `priority`.
/// Neither is fatal: when not permitted the process goes on with a warning.
pub fn apply_scheduling(core: Option<usize>, fifo_priority: Option<i32>) -> SchedulingReport {
    let mut report = SchedulingReport {
        core: None,
        policy: "SCHED_OTHER",
        priority: 0,
        warnings: Vec::new(),
    };
    if let Some(c) = core {
        let ids = core_affinity::get_core_ids().unwrap_or_default();
        match ids.iter().find(|id| id.id == c) {
            Some(id) if core_affinity::set_for_current(*id) => report.core = Some(c),
            Some(_) => report
                .warnings
                .push(format!("could not pin to core {c}; running unpinned")),
            None => report.warnings.push(format!(
                "core {c} does not exist (this machine has {}); running unpinned",
                ids.len()
            )),
        }
    }
    if let Some(p) = fifo_priority {
        let param = libc::sched_param { sched_priority: p };
        // SAFETY: sched_setscheduler reads the param struct we own; pid 0 is this thread.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc == 0 {
            report.policy = "SCHED_FIFO";
            report.priority = p;
        } else {
            report.warnings.push(format!(
                "SCHED_FIFO priority {p} not permitted ({}); staying on SCHED_OTHER \
                 (needs root, CAP_SYS_NICE or an rtprio limit)",
                std::io::Error::last_os_error()
            ));
        }
    }
    report
}

/// Switches the calling thread (and the threads it starts afterwards, which inherit it) to
/// SCHED_IDLE: it runs only when no other thread wants the CPU, so waking it never preempts
/// one that does. Permitted to ordinary users.
pub fn set_idle_policy() -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler reads the param struct we own; pid 0 is this thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}
