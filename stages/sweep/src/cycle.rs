//! The cycle's robot timing when the cycle changes but the PI period stays the paper's 33 ms, and
//! the serial wire time that bounds the cycle (docs/protocol.md, sections 1, 5.5 and 10).
//!
//! A cycle is a whole number n of 33 ms PI periods plus the lag (T_lag1 + T_lag2 of Section 5.1).
//! The lag must carry one cycle's traffic: the Telemetry with n periods (28 + 4n payload bytes,
//! 38 + 4n on the wire) and the Setpoint (18 B), serialised, at 10 bits per byte and 115200 baud.
//! So n is the largest with n x 33 ms + wire(n) <= cycle; the paper's 480 ms keeps the scenario's
//! own 13 periods and 51 ms lag, bit for bit. A cycle too short for even one 33 ms period plus
//! its traffic (the 30 ms of the sweep) gets one period of cycle - wire(1): it cannot keep 33 ms.

use scenario::RobotParams;

pub const PI_PERIOD_S: f64 = 0.033;
pub const BAUD: f64 = 115_200.0;
pub const BITS_PER_BYTE: f64 = 10.0;
/// The Setpoint frame on the wire (protocol v4: 8-byte payload + 10).
pub const SETPOINT_WIRE_B: usize = 18;
/// The paper's cycle, which keeps the scenario's timing unchanged.
pub const PAPER_CYCLE_S: f64 = 0.480;

/// The Telemetry frame with `n` periods on the wire: payload 28 + 4n, plus 10.
pub fn telemetry_wire_b(n_periods: u32) -> usize {
    28 + 4 * n_periods as usize + 10
}

/// Serialised wire time of one cycle's traffic: Telemetry with `n` periods + Setpoint.
pub fn wire_time_s(n_periods: u32) -> f64 {
    (telemetry_wire_b(n_periods) + SETPOINT_WIRE_B) as f64 * BITS_PER_BYTE / BAUD
}

/// The most 33 ms PI periods a cycle holds beside their traffic (0 if not even one fits).
pub fn periods_for_cycle(cycle_s: f64) -> u32 {
    let mut n = 0;
    while n < 16 && (n + 1) as f64 * PI_PERIOD_S + wire_time_s(n + 1) <= cycle_s + 1e-12 {
        n += 1;
    }
    n
}

/// The shortest cycle that carries `n` 33 ms PI periods and their traffic.
pub fn shortest_cycle_s(n_periods: u32) -> f64 {
    n_periods as f64 * PI_PERIOD_S + wire_time_s(n_periods)
}

/// The robot parameters for a cycle (see the module doc).
pub fn robot_for_cycle(robot: &RobotParams, cycle_s: f64) -> RobotParams {
    if cycle_s == PAPER_CYCLE_S {
        return *robot;
    }
    let n = periods_for_cycle(cycle_s);
    let (n, period_s) = if n == 0 {
        (1, (cycle_s - wire_time_s(1)).max(cycle_s * 0.5))
    } else {
        (n, PI_PERIOD_S)
    };
    RobotParams {
        pi_periods_per_cycle: n,
        pi_period_fraction: period_s / cycle_s,
        ..*robot
    }
}
