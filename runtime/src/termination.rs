use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Counts SIGTERM and SIGINT; loops check it between waits. The first signal asks for an
/// orderly stop; a second one while stopping means "now" (the launcher then kills what is
/// left instead of waiting out its grace periods).
#[derive(Debug, Clone)]
pub struct Termination {
    signals: Arc<AtomicUsize>,
}

impl Termination {
    /// Registers SIGTERM and SIGINT handlers that only count the signal.
    pub fn install() -> std::io::Result<Self> {
        let signals = Arc::new(AtomicUsize::new(0));
        for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
            let count = Arc::clone(&signals);
            // SAFETY: the handler only does an atomic increment, which is async-signal-safe.
            unsafe {
                signal_hook::low_level::register(signal, move || {
                    count.fetch_add(1, Ordering::Relaxed);
                })?;
            }
        }
        Ok(Self { signals })
    }

    /// A count no signal changes (tests).
    pub fn manual() -> Self {
        Self {
            signals: Arc::new(AtomicUsize::new(0)),
        }
    }

    /// At least one signal came (or [`Termination::request`] was called).
    pub fn requested(&self) -> bool {
        self.signals.load(Ordering::Relaxed) > 0
    }

    /// A second signal came: stop without waiting.
    pub fn escalated(&self) -> bool {
        self.signals.load(Ordering::Relaxed) > 1
    }

    pub fn request(&self) {
        self.signals.fetch_add(1, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::Termination;

    #[test]
    fn a_second_request_escalates() {
        let t = Termination::manual();
        assert!(!t.requested() && !t.escalated());
        t.request();
        assert!(t.requested() && !t.escalated());
        t.clone().request();
        assert!(t.escalated(), "clones share the count");
    }

    #[test]
    fn real_signals_are_counted() {
        let t = Termination::install().expect("handlers");
        // SAFETY: raising a signal this process handles.
        unsafe { libc::raise(libc::SIGTERM) };
        assert!(t.requested());
        unsafe { libc::raise(libc::SIGINT) };
        assert!(t.escalated());
    }
}
