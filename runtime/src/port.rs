use crate::bus::MAX_BUFFER;
use crate::{Bus, Clock, RuntimeError, WaitStrategy};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::Sample;
use std::time::Duration;

/// A publisher and the notifier that wakes its readers.
pub struct Output<T: Sample> {
    service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    publisher: Publisher<ipc::Service, T, ()>,
    waker: Waker<T>,
    seq: u64,
}

impl<T: Sample> Output<T> {
    pub(crate) fn open(bus: &Bus) -> Result<Self, RuntimeError> {
        let service = bus.pubsub::<T>()?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| RuntimeError::new(format!("publisher on {}", T::SERVICE), e))?;
        Ok(Self {
            service,
            publisher,
            waker: Waker::open(bus)?,
            seq: 0,
        })
    }

    /// Sends a sample: sets its sequence number, writes it straight into shared memory and
    /// wakes the readers. Returns the sequence number used.
    pub fn publish(&mut self, mut value: T) -> Result<u64, RuntimeError> {
        self.seq += 1;
        value.header_mut().seq = self.seq;
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| RuntimeError::new(format!("loan on {}", T::SERVICE), e))?;
        sample
            .write_payload(value)
            .send()
            .map_err(|e| RuntimeError::new(format!("send on {}", T::SERVICE), e))?;
        self.waker.wake()?;
        Ok(self.seq)
    }

    /// Wakes the readers without a sample (e.g. to make them look at another service).
    pub fn wake(&self) -> Result<(), RuntimeError> {
        self.waker.wake()
    }

    pub fn last_seq(&self) -> u64 {
        self.seq
    }

    /// How many subscribers the service has now.
    pub fn subscriber_count(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }
}

/// A subscriber without a listener: publishers do not notify it, so reading a service this
/// way adds no wake-up to the publisher's send. Its owner reads it when something else woke
/// it (see `run_sink_after_cycle`).
pub struct Unnotified<T: Sample> {
    subscriber: Subscriber<ipc::Service, T, ()>,
}

impl<T: Sample> Unnotified<T> {
    pub(crate) fn open(bus: &Bus, buffer: usize) -> Result<Self, RuntimeError> {
        let subscriber = bus
            .pubsub::<T>()?
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, MAX_BUFFER))
            .create()
            .map_err(|e| RuntimeError::new(format!("subscriber on {}", T::SERVICE), e))?;
        Ok(Self { subscriber })
    }

    /// Takes the oldest unread sample, copied out of shared memory, if any.
    pub fn try_take(&self) -> Result<Option<T>, RuntimeError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(RuntimeError::new(format!("receive on {}", T::SERVICE), e)),
        }
    }
}

/// A subscriber and the listener it blocks on.
pub struct Input<T: Sample> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
}

impl<T: Sample> Input<T> {
    pub(crate) fn open(bus: &Bus, buffer: usize) -> Result<Self, RuntimeError> {
        let subscriber = bus
            .pubsub::<T>()?
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, MAX_BUFFER))
            .create()
            .map_err(|e| RuntimeError::new(format!("subscriber on {}", T::SERVICE), e))?;
        let listener = bus
            .event::<T>()?
            .listener_builder()
            .create()
            .map_err(|e| RuntimeError::new(format!("listener on {}", T::SERVICE), e))?;
        Ok(Self {
            subscriber,
            listener,
        })
    }

    /// Takes the oldest unread sample, copied out of shared memory, if any.
    pub fn try_take(&self) -> Result<Option<T>, RuntimeError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(RuntimeError::new(format!("receive on {}", T::SERVICE), e)),
        }
    }

    /// Calls `f` with the oldest unread sample in place in shared memory (zero-copy), if any.
    pub fn with_next<R>(&self, f: impl FnOnce(&T) -> R) -> Result<Option<R>, RuntimeError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(f(sample.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(RuntimeError::new(format!("receive on {}", T::SERVICE), e)),
        }
    }

    /// The listener, for attaching this input to a WaitSet with other inputs.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Drops pending wake-ups (after a WaitSet woke on this input).
    pub fn clear_events(&self) {
        self.drain_events();
    }

    fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(true)
    }

    fn drain_events(&self) {
        // Notifications coalesce; dropping the pending ones only avoids a spurious wake-up.
        let _ = self.listener.try_wait(|_| {});
    }

    /// Waits until a sample may be there or `timeout` passed, by the given strategy.
    /// Returns `true` when woken by data (a caller must still handle an empty receive).
    pub fn wait(
        &self,
        strategy: WaitStrategy,
        timeout: Duration,
        clock: &impl Clock,
    ) -> Result<bool, RuntimeError> {
        Ok(self.wait_beside(strategy, timeout, clock, None)?.data)
    }

    /// [`Self::wait`], and while blocked also on `beside`: another port's listener whose
    /// events end the wait too (a stage's port that is read between cycles, such as the
    /// planner's goal requests), so that port is looked at only when it was notified, off the
    /// cycle's path. `beside`'s pending events are dropped when it fired.
    pub fn wait_beside(
        &self,
        strategy: WaitStrategy,
        timeout: Duration,
        clock: &impl Clock,
        beside: Option<&Listener<ipc::Service>>,
    ) -> Result<Woken, RuntimeError> {
        // Returned without a look at `beside`'s events: only a read tells whether it has any.
        let unseen = Woken {
            data: true,
            beside: beside.map(|_| BesideWake::Unseen),
        };
        if self.has_samples() {
            self.drain_events();
            return Ok(unseen);
        }
        let start = clock.now_ns();
        let timeout_ns = timeout.as_nanos().min(u64::MAX as u128) as u64;
        let spin_ns = match strategy {
            WaitStrategy::Event => 0,
            WaitStrategy::Spin => timeout_ns,
            WaitStrategy::Hybrid { spin } => (spin.as_nanos() as u64).min(timeout_ns),
        };
        while clock.now_ns().saturating_sub(start) < spin_ns {
            if self.has_samples() {
                self.drain_events();
                return Ok(unseen);
            }
            core::hint::spin_loop();
        }
        let elapsed = clock.now_ns().saturating_sub(start);
        if elapsed >= timeout_ns {
            return Ok(Woken {
                data: self.has_samples(),
                ..unseen
            });
        }
        // Block in ppoll on the listener's socket, not in iceoryx2's timed wait: that one
        // switches the socket to blocking and back on every call (two fcntl and a setsockopt
        // before it blocks; two fcntl and a failing recvfrom after it wakes, on the hop's
        // path). Here the socket stays non-blocking, and a wake-up returns straight to the
        // caller. Pending wake-ups are dropped first so that ppoll blocks, then the samples
        // are looked at again: one may have come with a wake-up just dropped. ppoll takes the
        // timeout in nanoseconds, so a wait under a microsecond ends too. `beside`'s pending
        // wake-ups are kept: they end this wait at once, and are dropped once seen.
        self.drain_events();
        if self.has_samples() {
            return Ok(unseen);
        }
        let mut waiter = crate::FdWaiter::new();
        waiter.add_input(self);
        let beside_slot = beside.map(|l| waiter.add_listener(l));
        waiter.wait(timeout_ns - elapsed)?;
        let beside = match (beside, beside_slot) {
            (Some(l), Some(slot)) if waiter.is_ready(slot) => {
                // Notifications coalesce; the port itself is read by its owner.
                let _ = l.try_wait(|_| {});
                Some(BesideWake::Fired)
            }
            (Some(_), _) => Some(BesideWake::Quiet),
            _ => None,
        };
        Ok(Woken {
            data: self.has_samples(),
            beside,
        })
    }
}

/// How [`Input::wait_beside`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Woken {
    /// A sample may be there (a caller must still handle an empty receive).
    pub data: bool,
    /// What is known of the other listener's events; `None` without one.
    pub beside: Option<BesideWake>,
}

impl Woken {
    /// Whether the port behind the other listener must be read now: it was notified, or the
    /// wait returned without looking (it spun, or a sample was already there).
    pub fn beside_due(&self) -> bool {
        matches!(
            self.beside,
            Some(BesideWake::Fired) | Some(BesideWake::Unseen)
        )
    }
}

/// What a wait knows of the other listener's events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BesideWake {
    /// It was notified (its events are dropped): the port has something to read.
    Fired,
    /// It was watched and not notified: nothing came on the port.
    Quiet,
    /// The wait returned without watching it (spinning, or the input already had a sample).
    Unseen,
}

/// A bare notifier on `T`'s event service: wakes `T`'s readers without publishing on `T`
/// (the launcher uses it to make the link look at a command at once).
pub struct Waker<T: Sample> {
    notifier: Notifier<ipc::Service>,
    _marker: std::marker::PhantomData<T>,
}

impl<T: Sample> Waker<T> {
    pub(crate) fn open(bus: &Bus) -> Result<Self, RuntimeError> {
        let notifier = bus
            .event::<T>()?
            .notifier_builder()
            .create()
            .map_err(|e| RuntimeError::new(format!("notifier on {}", T::SERVICE), e))?;
        Ok(Self {
            notifier,
            _marker: std::marker::PhantomData,
        })
    }

    pub fn wake(&self) -> Result<(), RuntimeError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| RuntimeError::new(format!("notify on {}", T::SERVICE), e))
    }
}
