//! Children: started in their own process group, tied to the launcher's life with
//! PR_SET_PDEATHSIG, watched, restarted by policy, and stopped with SIGTERM then SIGKILL.

use crate::config::RestartPolicy;
use crate::error::SupervisorError;
use runtime::Termination;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How to start one process.
#[derive(Debug, Clone)]
pub struct ProcessSpec {
    pub slot: &'static str,
    pub program: PathBuf,
    pub args: Vec<String>,
    pub env: Vec<(String, String)>,
    pub restart: RestartPolicy,
    pub max_restarts: u32,
}

impl ProcessSpec {
    pub fn command_line(&self) -> String {
        std::iter::once(self.program.display().to_string())
            .chain(self.args.iter().cloned())
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// A running (or ended) child.
pub struct Managed {
    pub spec: ProcessSpec,
    child: Option<Child>,
    pub log_path: PathBuf,
    pub restarts: u32,
    pub exit: Option<ExitStatus>,
    pub started_at: Instant,
    /// The arguments the last restart added (the odometry's resume point).
    extra_args: Vec<String>,
}

fn spawn(spec: &ProcessSpec, log_path: &Path) -> std::io::Result<Child> {
    let log = shared_types::run_files::open_append(log_path)?;
    let mut cmd = Command::new(&spec.program);
    cmd.args(&spec.args)
        .envs(spec.env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        // Its own group: a terminal's Ctrl-C reaches only the launcher, which stops the
        // children in order (the robot first).
        .process_group(0);
    // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            // If the launcher dies, even by SIGKILL, the kernel kills the child.
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.spawn()
}

impl Managed {
    pub fn start(spec: ProcessSpec, log_dir: &Path) -> Result<Self, SupervisorError> {
        let log_path = log_dir.join(format!("{}.log", spec.slot));
        let child = spawn(&spec, &log_path).map_err(|source| SupervisorError::Start {
            slot: spec.slot,
            command: spec.command_line(),
            source,
        })?;
        Ok(Self {
            spec,
            child: Some(child),
            log_path,
            restarts: 0,
            exit: None,
            started_at: Instant::now(),
            extra_args: Vec::new(),
        })
    }

    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    pub fn is_running(&self) -> bool {
        self.child.is_some()
    }

    /// Reaps the child if it ended; returns its status once.
    pub fn poll_exit(&mut self) -> Option<ExitStatus> {
        let child = self.child.as_mut()?;
        match child.try_wait() {
            Ok(Some(status)) => {
                self.child = None;
                self.exit = Some(status);
                Some(status)
            }
            _ => None,
        }
    }

    /// Starts the process again under its restart policy. Returns false when not allowed.
    /// `extra_args` go after the process's own arguments for this start only (e.g. the pose a
    /// restarted odometry resumes from).
    pub fn restart(&mut self, extra_args: &[String]) -> Result<bool, SupervisorError> {
        if self.spec.restart != RestartPolicy::OnFailure || self.restarts >= self.spec.max_restarts
        {
            return Ok(false);
        }
        // Back off a little more each time, so a crash loop does not spin.
        std::thread::sleep(Duration::from_millis(50 * (1 << self.restarts.min(4))));
        let mut spec = self.spec.clone();
        spec.args.extend_from_slice(extra_args);
        let child = spawn(&spec, &self.log_path).map_err(|source| SupervisorError::Restart {
            slot: self.spec.slot,
            source,
        })?;
        self.child = Some(child);
        self.extra_args = extra_args.to_vec();
        self.restarts += 1;
        self.exit = None;
        self.started_at = Instant::now();
        Ok(true)
    }

    /// The command line the process runs now (with a restart's extra arguments).
    pub fn command_line(&self) -> String {
        std::iter::once(self.spec.command_line())
            .chain(self.extra_args.iter().cloned())
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// SIGTERM, then SIGKILL after `grace`, or at once when `termination` escalates (a second
    /// SIGTERM/SIGINT to the launcher). Returns how it ended.
    pub fn stop(&mut self, grace: Duration, termination: &Termination) -> Option<ExitStatus> {
        let child = self.child.as_mut()?;
        // SAFETY: kill with a pid we spawned and have not reaped.
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline && !termination.escalated() {
            if let Some(s) = self.poll_exit() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let child = self.child.as_mut()?;
        let _ = child.kill();
        let status = child.wait().ok();
        self.child = None;
        self.exit = status;
        status
    }

    /// SIGKILL without waiting (a hung process); `poll_exit` reaps it.
    pub fn kill_now(&mut self) {
        if let Some(child) = self.child.as_mut() {
            let _ = child.kill();
        }
    }

    /// The last lines of the process's log, for error messages.
    pub fn log_tail(&self, lines: usize) -> String {
        let text = std::fs::read_to_string(&self.log_path).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        all[all.len().saturating_sub(lines)..].join("\n")
    }
}
