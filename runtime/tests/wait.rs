//! Waiting on a real iceoryx2 listener.

use runtime::{Bus, MonotonicClock, WaitStrategy};
use shared_types::Telemetry;
use std::time::Duration;

/// A wait whose remaining time is below one microsecond must still end by itself. (iceoryx2
/// 0.10 would turn it into a zero SO_RCVTIMEO, which blocks forever.)
#[test]
fn sub_microsecond_waits_end_by_themselves() {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let ns = format!("wait{}", std::process::id());
        let bus = Bus::open(&ns, "wait-test").expect("bus");
        let input = bus.input::<Telemetry>(4).expect("input");
        for timeout_ns in [1u64, 300, 999, 1000, 1500] {
            let woke = input
                .wait(
                    WaitStrategy::Event,
                    Duration::from_nanos(timeout_ns),
                    &MonotonicClock,
                )
                .expect("wait");
            assert!(!woke, "nothing was published");
        }
        drop(input);
        drop(bus);
        let _ = Bus::remove_namespace_segment(&ns);
        let _ = tx.send(());
    });
    // Generous: this checks that the waits end at all, not how fast.
    rx.recv_timeout(Duration::from_secs(20))
        .expect("a sub-microsecond wait hung");
}

#[test]
fn a_published_sample_wakes_the_waiter_and_is_read_in_place() {
    let ns = format!("wake{}", std::process::id());
    let bus = Bus::open(&ns, "wake-test").expect("bus");
    let input = bus.input::<Telemetry>(4).expect("input");
    let mut output = bus.output::<Telemetry>().expect("output");
    let mut t = Telemetry::default();
    t.header.cycle = 7;
    assert_eq!(output.publish(t).expect("publish"), 1);
    for strategy in [
        WaitStrategy::Event,
        WaitStrategy::Spin,
        WaitStrategy::Hybrid {
            spin: Duration::from_micros(50),
        },
    ] {
        if strategy != WaitStrategy::Event {
            output.publish(t).expect("publish");
        }
        assert!(input
            .wait(strategy, Duration::from_secs(5), &MonotonicClock)
            .expect("wait"));
        let got = input
            .with_next(|s| (s.header.cycle, s.header.seq))
            .expect("receive");
        assert!(matches!(got, Some((7, _))), "{strategy}: {got:?}");
    }
    drop((input, output, bus));
    let _ = Bus::remove_namespace_segment(&ns);
}

/// `wait_beside` says what it knows of the other listener: quiet when only the input came,
/// fired when the other port was notified (and its events are then dropped), unseen when the
/// input was already there and nothing was watched.
#[test]
fn a_wait_beside_another_listener_says_whether_that_one_fired() {
    use runtime::BesideWake;
    use shared_types::GoalSample;
    let ns = format!("beside{}", std::process::id());
    let bus = Bus::open(&ns, "beside-test").expect("bus");
    let input = bus.input::<Telemetry>(4).expect("input");
    let other = bus.input::<GoalSample>(4).expect("other input");
    let mut output = bus.output::<Telemetry>().expect("output");
    let mut requests = bus.output::<GoalSample>().expect("other output");
    let wait = |timeout| {
        input
            .wait_beside(
                WaitStrategy::Event,
                timeout,
                &MonotonicClock,
                Some(other.listener()),
            )
            .expect("wait")
    };

    // Nothing anywhere: the wait times out, and it watched the other listener.
    let woken = wait(Duration::from_millis(20));
    assert!(!woken.data);
    assert_eq!(woken.beside, Some(BesideWake::Quiet));
    assert!(!woken.beside_due());

    // Only the other port: it ends the wait, and is due.
    requests.publish(GoalSample::default()).expect("publish");
    let woken = wait(Duration::from_secs(5));
    assert!(!woken.data);
    assert_eq!(woken.beside, Some(BesideWake::Fired));
    assert!(woken.beside_due());
    assert!(other.try_take().expect("take").is_some());
    // Its events were dropped: the next wait blocks until its timeout.
    let woken = wait(Duration::from_millis(20));
    assert_eq!(woken.beside, Some(BesideWake::Quiet));

    // The input already there: returned without a look, so the other port is due.
    output.publish(Telemetry::default()).expect("publish");
    std::thread::sleep(Duration::from_millis(1));
    let woken = wait(Duration::from_secs(5));
    assert!(woken.data);
    assert_eq!(woken.beside, Some(BesideWake::Unseen));
    assert!(woken.beside_due());
    drop((input, other, output, requests, bus));
    let _ = Bus::remove_namespace_segment(&ns);
}
