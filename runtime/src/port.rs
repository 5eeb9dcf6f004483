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
        if self.has_samples() {
            self.drain_events();
            return Ok(true);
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
                return Ok(true);
            }
            core::hint::spin_loop();
        }
        let elapsed = clock.now_ns().saturating_sub(start);
        if elapsed >= timeout_ns {
            return Ok(self.has_samples());
        }
        // Block in ppoll on the listener's socket, not in iceoryx2's timed wait: that one
        // switches the socket to blocking and back on every call (two fcntl and a setsockopt
        // before it blocks; two fcntl and a failing recvfrom after it wakes, on the hop's
        // path). Here the socket stays non-blocking, and a wake-up returns straight to the
        // caller. Pending wake-ups are dropped first so that ppoll blocks, then the samples
        // are looked at again: one may have come with a wake-up just dropped. ppoll takes the
        // timeout in nanoseconds, so a wait under a microsecond ends too.
        self.drain_events();
        if self.has_samples() {
            return Ok(true);
        }
        let mut waiter = crate::FdWaiter::new();
        waiter.add_input(self);
        waiter.wait(timeout_ns - elapsed)?;
        Ok(self.has_samples())
    }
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
