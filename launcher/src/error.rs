//! The launcher's error types. Each keeps what caused it as its `source()`; the messages are
//! the ones the command prints after `error: ` (tests match on them).

use crate::config::ConfigError;
use runtime::RuntimeError;
use scenario::ScenarioError;
use std::path::PathBuf;

/// Starting or restarting a child.
#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    #[error("cannot start {slot} ({command}): {source}")]
    Start {
        slot: &'static str,
        command: String,
        source: std::io::Error,
    },
    #[error("cannot restart {slot}: {source}")]
    Restart {
        slot: &'static str,
        source: std::io::Error,
    },
}

/// Taking a namespace's lock.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// The namespace breaks `lock::NAMESPACE_RULE` (checked before any file is touched).
    #[error("{0}")]
    BadName(String),
    #[error("cannot create {}: {source}", .dir.display())]
    CreateDir {
        dir: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot open lock {}: {source}", .path.display())]
    Open {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("namespace {namespace:?} is in use by another launch ({holder}); lock {}", .path.display())]
    InUse {
        namespace: String,
        holder: String,
        path: PathBuf,
    },
    #[error("{0}")]
    Write(#[from] std::io::Error),
}

/// A process that did not come up.
#[derive(Debug, thiserror::Error)]
pub enum StartupError {
    #[error("{slot} exited during start-up ({status}); its log {}:\n{tail}", .log.display())]
    Exited {
        slot: &'static str,
        status: std::process::ExitStatus,
        log: PathBuf,
        tail: String,
    },
    #[error("{slot} did not subscribe to its input within {timeout:?}; its log {}:\n{tail}", .log.display())]
    NotSubscribed {
        slot: &'static str,
        timeout: std::time::Duration,
        log: PathBuf,
        tail: String,
    },
    #[error("interrupted (SIGTERM or SIGINT) while starting {slot}; what had started was stopped")]
    Interrupted { slot: &'static str },
    #[error(
        "{slot} was not ready when the run's max_duration ({}) ran out during start-up; what \
         had started was stopped; its log {}:\n{tail}",
        humantime::format_duration(*.max_duration), .log.display()
    )]
    OutOfTime {
        slot: &'static str,
        max_duration: std::time::Duration,
        log: PathBuf,
        tail: String,
    },
}

/// Anything that ends a run (or a profile) early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The process plan (plan.rs reports its errors as text).
    #[error("{0}")]
    Plan(String),
    #[error(transparent)]
    Lock(#[from] LockError),
    #[error(transparent)]
    Supervisor(#[from] SupervisorError),
    #[error(transparent)]
    Startup(#[from] StartupError),
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error("signal handlers: {0}")]
    Signals(#[source] std::io::Error),
    #[error("run directory {} is in use by another launch", .path.display())]
    RunDirInUse { path: PathBuf },
    #[error("run directory {} already holds a run ({found}): choose another --out, or pass --force to replace it", .path.display())]
    RunDirHoldsARun { path: PathBuf, found: String },
    #[error("run directory {} holds what is not a run's ({found}): apf-nav writes only into a new or empty directory, or one holding its own run; choose another --out", .path.display())]
    RunDirNotARun { path: PathBuf, found: String },
    #[error("run directory {} {why}: choose a directory of your own for --out", .path.display())]
    RunDirNotOurs { path: PathBuf, why: String },
    #[error("--force would empty {}, which is {what}: refused; choose another --out", .path.display())]
    RunDirProtected { path: PathBuf, what: &'static str },
    #[error("cannot create {}: {source}", .path.display())]
    CreateDir {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {}: {source}", .path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The profile's helper processes (bare chain, bare hop).
    #[error("{what}: {source}")]
    Spawn {
        what: String,
        source: std::io::Error,
    },
    #[error("{0}")]
    Profile(String),
    /// `std::env::current_exe` failed.
    #[error("{0}")]
    Exe(#[source] std::io::Error),
}

impl RunError {
    /// The exit code of a run that could not happen: a process that failed while starting is a
    /// fault (3), one interrupted while starting exits 130; everything else means nothing was run for a reason in the input (1).
    pub fn exit_code(&self) -> i32 {
        match self {
            RunError::Startup(StartupError::Interrupted { .. }) => crate::exit::INTERRUPTED,
            RunError::Startup(_) | RunError::Supervisor(_) | RunError::Runtime(_) => {
                crate::exit::FAULT
            }
            _ => crate::exit::CONFIG_OR_USAGE,
        }
    }
}
