//! Waiting on file descriptors: a serial port or a pty together with iceoryx2 listeners (which
//! are fd-based), in one `ppoll(2)`. The only wait loop on raw fds in the workspace.

use crate::{Clock, Input, RuntimeError, Termination};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{ipc, FileDescriptorBased};
use shared_types::Sample;
use std::error::Error;
use std::os::fd::RawFd;

/// How many fds one wait may watch.
pub const MAX_WAIT_FDS: usize = 8;

/// A slot of an [`FdWaiter`]: which fd woke the wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FdSlot(usize);

/// A fixed set of fds to block on (no allocation): add fds and inputs, [`FdWaiter::wait`], then
/// ask which slots are ready. A negative fd (a port that is closed now) is ignored by the kernel.
#[derive(Debug, Clone)]
pub struct FdWaiter {
    fds: [libc::pollfd; MAX_WAIT_FDS],
    len: usize,
}

impl Default for FdWaiter {
    fn default() -> Self {
        Self::new()
    }
}

impl FdWaiter {
    pub fn new() -> Self {
        Self {
            fds: [libc::pollfd {
                fd: -1,
                events: 0,
                revents: 0,
            }; MAX_WAIT_FDS],
            len: 0,
        }
    }

    /// Forgets every fd (before building the next wait).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Watches a raw fd for input (negative: ignored). Panics past [`MAX_WAIT_FDS`] fds.
    pub fn add_fd(&mut self, fd: RawFd) -> FdSlot {
        assert!(self.len < MAX_WAIT_FDS, "FdWaiter holds {MAX_WAIT_FDS} fds");
        self.fds[self.len] = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        self.len += 1;
        FdSlot(self.len - 1)
    }

    /// Watches an input's iceoryx2 listener.
    pub fn add_input<T: Sample>(&mut self, input: &Input<T>) -> FdSlot {
        self.add_listener(input.listener())
    }

    /// Watches an iceoryx2 listener.
    pub fn add_listener(&mut self, listener: &Listener<ipc::Service>) -> FdSlot {
        // SAFETY: the fd is only polled while the caller holds the listener (which owns it):
        // the waiter is rebuilt before every wait.
        let fd = unsafe { listener.file_descriptor().native_handle() };
        self.add_fd(fd)
    }

    /// Blocks until one of the fds is ready or `timeout_ns` passed. A signal ends the wait like
    /// a timeout (no slot ready), so the caller can look at its termination flag.
    pub fn wait(&mut self, timeout_ns: u64) -> Result<(), RuntimeError> {
        for f in &mut self.fds[..self.len] {
            f.revents = 0;
        }
        let ts = libc::timespec {
            tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: ppoll reads `len` pollfds and the timespec, both owned here; fds < 0 are
        // ignored by the kernel.
        let rc = unsafe {
            libc::ppoll(
                self.fds.as_mut_ptr(),
                self.len as libc::nfds_t,
                &ts,
                std::ptr::null(),
            )
        };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            for f in &mut self.fds[..self.len] {
                f.revents = 0;
            }
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(RuntimeError::new("ppoll on fds and iceoryx2 listeners", e));
            }
        }
        Ok(())
    }

    /// Whether the slot's fd reported anything (input, hang-up, error).
    pub fn is_ready(&self, slot: FdSlot) -> bool {
        slot.0 < self.len && self.fds[slot.0].revents != 0
    }

    /// Whether the slot's fd is readable, hung up or in error (not merely invalid).
    pub fn is_readable(&self, slot: FdSlot) -> bool {
        slot.0 < self.len
            && self.fds[slot.0].revents & (libc::POLLIN | libc::POLLHUP | libc::POLLERR) != 0
    }
}

/// Something driven by its own timers and one fd (virtual-mcu's pty), off the bus.
pub trait FdDevice {
    /// The fd to wait on (negative: none now).
    fn fd(&self) -> RawFd;
    /// Acts on the timers at `now_ns`; returns the next deadline. An error ends the run.
    fn tick(&mut self, now_ns: u64) -> Result<u64, Box<dyn Error>>;
    /// The fd is readable (or hung up): read it and act.
    fn on_readable(&mut self) -> Result<(), Box<dyn Error>>;
    /// Whether the device is done (e.g. a cycle limit).
    fn finished(&self) -> bool;
}

/// Runs an [`FdDevice`] until termination or until it is finished: timers, then one wait on
/// its fd until the next deadline (at most `max_wait_ns`, so a termination request is noticed),
/// then its input.
pub fn run_fd_device(
    device: &mut impl FdDevice,
    clock: &impl Clock,
    termination: &Termination,
    max_wait_ns: u64,
) -> Result<(), Box<dyn Error>> {
    let mut waiter = FdWaiter::new();
    while !termination.requested() && !device.finished() {
        let deadline = device.tick(clock.now_ns())?;
        let timeout = deadline.saturating_sub(clock.now_ns()).min(max_wait_ns);
        waiter.clear();
        let slot = waiter.add_fd(device.fd());
        waiter.wait(timeout)?;
        if waiter.is_readable(slot) {
            device.on_readable()?;
        }
    }
    Ok(())
}
