use std::error::Error;
use std::fmt;

/// A failure of the middleware layer, naming what was being done. The cause is kept as the
/// error's `source()` (iceoryx2's error, an `io::Error`), and named in the message as iceoryx2
/// names it (`IncompatibleTypes`, ...).
#[derive(Debug, thiserror::Error)]
#[error("{context}: {detail}")]
pub struct RuntimeError {
    pub context: String,
    /// The cause as its type names it (its `Debug` form), or a plain explanation.
    pub detail: String,
    #[source]
    source: Option<Box<dyn Error + Send + Sync + 'static>>,
}

impl RuntimeError {
    /// `context` failed because of `cause`, which stays reachable through `source()`.
    pub fn new(context: impl Into<String>, cause: impl Error + Send + Sync + 'static) -> Self {
        Self {
            context: context.into(),
            detail: format!("{cause:?}"),
            source: Some(Box::new(cause)),
        }
    }

    /// `context` cannot be done, for the reason `why` (no underlying error).
    pub fn msg(context: impl Into<String>, why: impl fmt::Display) -> Self {
        Self {
            context: context.into(),
            detail: why.to_string(),
            source: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cause_is_kept_as_the_source() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such fd");
        let e = RuntimeError::new("ppoll", io);
        assert!(e.to_string().starts_with("ppoll: "), "{e}");
        let source = e.source().expect("a source");
        assert_eq!(source.to_string(), "no such fd");
        let m = RuntimeError::msg("no namespace", "pass --namespace");
        assert_eq!(m.to_string(), "no namespace: pass --namespace");
        assert!(m.source().is_none());
    }
}

/// A process could not write what it records (a full disk, a read-only or vanished
/// filesystem). [`crate::entry`] exits with [`EXIT_CANNOT_WRITE`] for it, so the launcher can
/// tell "the log is lost, the robot is fine" from a crash even when the process's own log
/// file cannot be written either.
#[derive(Debug, thiserror::Error)]
#[error("cannot write: {0}")]
pub struct CannotWrite(pub String);

/// The exit code of a [`CannotWrite`] (sysexits' EX_IOERR).
pub const EXIT_CANNOT_WRITE: i32 = 74;

/// The robot's microcontroller reset during the run: the link stopped the wheels and ends,
/// because the motion the reset took with the board's RAM is not measured (docs/protocol.md
/// section 7). [`crate::entry`] exits with [`EXIT_MCU_RESET`] for it, so the launcher ends the
/// run as a fault instead of restarting the link.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct McuReset(pub String);

/// The exit code of an [`McuReset`].
pub const EXIT_MCU_RESET: i32 = 75;
