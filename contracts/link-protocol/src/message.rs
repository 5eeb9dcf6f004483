//! Message types, their payload layouts, and unit conversions.

use std::fmt;
use std::ops::Deref;

use crate::{MAX_PERIODS, PROTOCOL_VERSION};

/// Message type codes (byte 0 of every frame). Bit 7 set = sent by the
/// microcontroller, clear = sent by the host.
pub mod msg_type {
    /// Host -> MCU handshake request ([`HostHello`](crate::HostHello)). Frozen across versions.
    pub const HOST_HELLO: u8 = 0x01;
    /// Host -> MCU wheel speed setpoint ([`WheelSpeeds`](crate::WheelSpeeds)).
    pub const SETPOINT: u8 = 0x02;
    /// Host -> MCU explicit stop (no payload).
    pub const STOP: u8 = 0x03;
    /// MCU -> host handshake announcement/reply ([`McuHello`](crate::McuHello)). Frozen across versions.
    pub const MCU_HELLO: u8 = 0x81;
    /// MCU -> host per-cycle telemetry ([`Telemetry`](crate::Telemetry)).
    pub const TELEMETRY: u8 = 0x82;

    /// Human-readable name of a type code, `"unknown"` if it is not one.
    pub const fn name(code: u8) -> &'static str {
        match code {
            HOST_HELLO => "HostHello",
            SETPOINT => "Setpoint",
            STOP => "Stop",
            MCU_HELLO => "McuHello",
            TELEMETRY => "Telemetry",
            _ => "unknown",
        }
    }
}

/// Payload length of [`HostHello`] in this protocol version.
pub const HOST_HELLO_PAYLOAD_LEN: usize = 1;
/// Payload length of [`McuHello`] in this protocol version (9 bytes of version 2, then the
/// 13 bytes of [`RobotFacts`]).
pub const MCU_HELLO_PAYLOAD_LEN: usize = 22;
/// Payload length of a Setpoint: the wheel speeds and the Telemetry cycle it answers.
pub const SETPOINT_PAYLOAD_LEN: usize = 8;

/// The oldest Setpoint the MCU latches: one latched at the start of cycle c must answer the
/// Telemetry of cycle c − 1 or c − 2 (the second at fast cycles, where the Telemetry's wire time
/// exceeds the lag). An older one waited somewhere (a stall, a buffer) and is refused
/// (docs/protocol.md section 8).
pub const MAX_SETPOINT_AGE_CYCLES: u32 = 2;

/// How many cycles old a Setpoint answering the Telemetry of cycle `answers_cycle` is at the
/// start of cycle `cycle` (wrapping u32 arithmetic, as [`cycle_gap`]).
pub const fn setpoint_age(cycle: u32, answers_cycle: u32) -> u32 {
    cycle.wrapping_sub(answers_cycle)
}

/// Whether the MCU latches, at the start of cycle `cycle`, a Setpoint that answers the
/// Telemetry of `answers_cycle`: at most [`MAX_SETPOINT_AGE_CYCLES`] old (an answer to a
/// cycle not yet reported, age 0 or "negative", is refused too).
pub const fn setpoint_is_fresh(cycle: u32, answers_cycle: u32) -> bool {
    let age = setpoint_age(cycle, answers_cycle);
    age >= 1 && age <= MAX_SETPOINT_AGE_CYCLES
}

/// Host -> MCU: the wheel speeds to hold from the next cycle start, and the Telemetry they
/// answer (protocol version 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Setpoint {
    /// Right and left wheel speeds.
    pub speeds: WheelSpeeds,
    /// The `cycle` of the Telemetry this Setpoint was computed from.
    pub answers_cycle: u32,
}

impl Setpoint {
    /// A Setpoint of `speeds` answering the Telemetry of `answers_cycle`.
    pub const fn new(speeds: WheelSpeeds, answers_cycle: u32) -> Self {
        Self {
            speeds,
            answers_cycle,
        }
    }
}
/// Payload length of Stop.
pub const STOP_PAYLOAD_LEN: usize = 0;
/// Telemetry payload length without the per-period entries (the last of these bytes is
/// `n_periods`).
pub const TELEMETRY_FIXED_LEN: usize = 28;
/// Bytes per PI-period entry in Telemetry (right i16, left i16).
pub const TELEMETRY_PERIOD_LEN: usize = 4;
/// Largest payload of any message (Telemetry with [`MAX_PERIODS`] periods).
pub const MAX_PAYLOAD_LEN: usize = TELEMETRY_FIXED_LEN + TELEMETRY_PERIOD_LEN * MAX_PERIODS;

/// Largest wheel speed representable on the wire, in rad/s (i16::MAX mrad/s).
pub const MAX_SPEED_RAD_S: f64 = i16::MAX as f64 / 1000.0;

/// Converts a wire speed (milli-radians per second) to rad/s.
pub fn mrad_s_to_rad_s(mrad_s: i16) -> f64 {
    f64::from(mrad_s) / 1000.0
}

/// Converts rad/s to the wire unit (milli-radians per second), rounding to
/// the nearest unit and saturating at ±32.767 rad/s. NaN maps to 0.
pub fn rad_s_to_mrad_s(rad_s: f64) -> i16 {
    if rad_s.is_nan() {
        return 0;
    }
    // `as` saturates for out-of-range floats.
    (rad_s * 1000.0).round() as i16
}

/// Like [`rad_s_to_mrad_s`] but returns `None` instead of saturating when
/// the value is NaN or outside ±[`MAX_SPEED_RAD_S`] (after rounding).
pub fn rad_s_to_mrad_s_checked(rad_s: f64) -> Option<i16> {
    let m = (rad_s * 1000.0).round();
    if m.is_nan() || m < f64::from(i16::MIN) || m > f64::from(i16::MAX) {
        None
    } else {
        Some(m as i16)
    }
}

/// A pair of wheel angular speeds in milli-radians per second.
///
/// Positive = the wheel turns so that the robot moves forward.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct WheelSpeeds {
    /// Right wheel, mrad/s.
    pub right_mrad_s: i16,
    /// Left wheel, mrad/s.
    pub left_mrad_s: i16,
}

impl WheelSpeeds {
    /// Both wheels at rest.
    pub const ZERO: WheelSpeeds = WheelSpeeds::new(0, 0);

    /// From wire units (mrad/s).
    pub const fn new(right_mrad_s: i16, left_mrad_s: i16) -> Self {
        WheelSpeeds {
            right_mrad_s,
            left_mrad_s,
        }
    }

    /// From rad/s, rounding and saturating as [`rad_s_to_mrad_s`].
    pub fn from_rad_s(right_rad_s: f64, left_rad_s: f64) -> Self {
        WheelSpeeds::new(rad_s_to_mrad_s(right_rad_s), rad_s_to_mrad_s(left_rad_s))
    }

    /// Right wheel speed in rad/s.
    pub fn right_rad_s(&self) -> f64 {
        mrad_s_to_rad_s(self.right_mrad_s)
    }

    /// Left wheel speed in rad/s.
    pub fn left_rad_s(&self) -> f64 {
        mrad_s_to_rad_s(self.left_mrad_s)
    }
}

/// Returned when more than [`MAX_PERIODS`] PI periods are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CapacityError {
    /// How many periods were offered.
    pub requested: usize,
}

impl fmt::Display for CapacityError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "too many PI periods: {} given, a telemetry frame carries at most {}",
            self.requested, MAX_PERIODS
        )
    }
}

impl std::error::Error for CapacityError {}

/// The measured wheel speeds of the PI periods of one cycle: a fixed-capacity
/// list of at most [`MAX_PERIODS`] entries, in time order. Derefs to a slice.
#[derive(Clone, Copy)]
pub struct PeriodSpeeds {
    len: u8,
    items: [WheelSpeeds; MAX_PERIODS],
}

impl PeriodSpeeds {
    /// An empty list.
    pub const fn new() -> Self {
        PeriodSpeeds {
            len: 0,
            items: [WheelSpeeds::ZERO; MAX_PERIODS],
        }
    }

    /// Copies `periods`; fails if there are more than [`MAX_PERIODS`].
    pub fn from_slice(periods: &[WheelSpeeds]) -> Result<Self, CapacityError> {
        let mut p = PeriodSpeeds::new();
        let dst = p.items.get_mut(..periods.len()).ok_or(CapacityError {
            requested: periods.len(),
        })?;
        dst.copy_from_slice(periods);
        p.len = periods.len() as u8; // <= MAX_PERIODS = 16
        Ok(p)
    }

    /// Appends one period; fails when the list is full.
    pub fn push(&mut self, speeds: WheelSpeeds) -> Result<(), CapacityError> {
        let slot = self
            .items
            .get_mut(usize::from(self.len))
            .ok_or(CapacityError {
                requested: usize::from(self.len) + 1,
            })?;
        *slot = speeds;
        self.len += 1;
        Ok(())
    }

    /// Removes all entries.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// The entries as a slice.
    pub fn as_slice(&self) -> &[WheelSpeeds] {
        // len <= MAX_PERIODS is an invariant; fall back to empty regardless.
        self.items.get(..usize::from(self.len)).unwrap_or(&[])
    }
}

impl Default for PeriodSpeeds {
    fn default() -> Self {
        PeriodSpeeds::new()
    }
}

impl Deref for PeriodSpeeds {
    type Target = [WheelSpeeds];
    fn deref(&self) -> &[WheelSpeeds] {
        self.as_slice()
    }
}

impl PartialEq for PeriodSpeeds {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl Eq for PeriodSpeeds {}

impl fmt::Debug for PeriodSpeeds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

impl TryFrom<&[WheelSpeeds]> for PeriodSpeeds {
    type Error = CapacityError;
    fn try_from(value: &[WheelSpeeds]) -> Result<Self, CapacityError> {
        PeriodSpeeds::from_slice(value)
    }
}

/// Telemetry status bits. Unknown (reserved) bits are preserved as received.
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct StatusFlags(u8);

impl StatusFlags {
    /// No Setpoint within the watchdog time: motors were stopped by the MCU.
    pub const WATCHDOG_TRIPPED: StatusFlags = StatusFlags(0x01);
    /// The right PI controller's output hit its limit in at least one period of the cycle.
    pub const SATURATED_RIGHT: StatusFlags = StatusFlags(0x02);
    /// The left PI controller's output hit its limit in at least one period of the cycle.
    pub const SATURATED_LEFT: StatusFlags = StatusFlags(0x04);
    /// A firmware-detected fault (details are firmware-specific in v1).
    pub const FAULT: StatusFlags = StatusFlags(0x08);
    /// Motors are in the stopped state (after boot, Stop, or a watchdog trip).
    pub const STOPPED: StatusFlags = StatusFlags(0x10);

    const NAMES: [(StatusFlags, &'static str); 5] = [
        (StatusFlags::WATCHDOG_TRIPPED, "WATCHDOG_TRIPPED"),
        (StatusFlags::SATURATED_RIGHT, "SATURATED_RIGHT"),
        (StatusFlags::SATURATED_LEFT, "SATURATED_LEFT"),
        (StatusFlags::FAULT, "FAULT"),
        (StatusFlags::STOPPED, "STOPPED"),
    ];

    /// No flag set.
    pub const fn empty() -> Self {
        StatusFlags(0)
    }

    /// From the wire byte (all bits kept).
    pub const fn from_bits(bits: u8) -> Self {
        StatusFlags(bits)
    }

    /// The wire byte.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// True if every bit of `other` is set in `self`.
    pub const fn contains(self, other: StatusFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: StatusFlags) {
        self.0 |= other.0;
    }

    /// Clears the bits of `other`.
    pub fn remove(&mut self, other: StatusFlags) {
        self.0 &= !other.0;
    }
}

impl std::ops::BitOr for StatusFlags {
    type Output = StatusFlags;
    fn bitor(self, rhs: StatusFlags) -> StatusFlags {
        StatusFlags(self.0 | rhs.0)
    }
}

impl fmt::Debug for StatusFlags {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "StatusFlags(")?;
        let mut first = true;
        let mut rest = self.0;
        for (flag, name) in StatusFlags::NAMES {
            if self.contains(flag) {
                if !first {
                    write!(f, " | ")?;
                }
                write!(f, "{name}")?;
                first = false;
                rest &= !flag.0;
            }
        }
        if rest != 0 {
            if !first {
                write!(f, " | ")?;
            }
            write!(f, "0x{rest:02X}")?;
        }
        write!(f, ")")
    }
}

/// Host -> MCU handshake request.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct HostHello {
    /// The host's protocol version.
    pub protocol_version: u8,
}

impl HostHello {
    /// A Hello announcing this crate's [`PROTOCOL_VERSION`].
    pub const fn current() -> Self {
        HostHello {
            protocol_version: PROTOCOL_VERSION,
        }
    }
}

/// MCU -> host Hello, sent at boot and in reply to a [`HostHello`].
///
/// On the wire it is [`MCU_HELLO_PAYLOAD_LEN`] (22) bytes, or more (later versions may append
/// fields, which are ignored). A shorter McuHello is accepted only when its `protocol_version`
/// differs from [`PROTOCOL_VERSION`] (e.g. the 9-byte Hello of version 2): the fields it lacks
/// read as 0, and [`handshake_check`](crate::handshake_check) refuses it for its version.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct McuHello {
    /// The firmware's protocol version.
    pub protocol_version: u8,
    /// Firmware build version (opaque to the protocol; e.g. major << 8 | minor).
    pub firmware_version: u16,
    /// Length of one PI period in microseconds.
    pub pi_period_us: u32,
    /// Largest number of PI periods the firmware runs per cycle (<= 16).
    pub max_periods: u8,
    /// Watchdog: the MCU stops the motors after this many cycles without a Setpoint.
    pub watchdog_cycles: u8,
    /// The facts odometry needs (protocol version 3 on).
    pub robot: RobotFacts,
}

/// The robot's odometry facts as the firmware announces them in its [`McuHello`]: the host
/// compares them with its own scenario ([`check_robot_facts`](crate::check_robot_facts)).
///
/// Lengths are integers in micrometres, so that a comparison is exact: convert a length in
/// metres with [`RobotFacts::from_si`] (rounded to the nearest µm) before comparing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct RobotFacts {
    /// Encoder counts per wheel revolution (after any gearbox), the unit of
    /// [`Telemetry::counts`]; 576 on this robot (12 per motor turn × 48:1). Non-zero.
    pub counts_per_wheel_rev: u32,
    /// Wheel radius R, micrometres (34 000 = 0.034 m).
    pub wheel_radius_um: u32,
    /// Wheel separation 2L (distance between the two wheels' contact points), micrometres
    /// (147 000 = 0.147 m).
    pub wheel_separation_um: u32,
    /// Turning sign convention; [`TURN_SIGN_CCW_POSITIVE`] (+1) is the only one defined: a
    /// right wheel faster than the left turns the robot counter-clockwise seen from above
    /// (heading θ increases), θ' = R (ω_R − ω_L) / 2L, with wheel speeds and counts positive
    /// when the wheel turns so that the robot moves forward.
    pub turn_sign: i8,
}

/// The one turning sign convention of this protocol ([`RobotFacts::turn_sign`]).
pub const TURN_SIGN_CCW_POSITIVE: i8 = 1;

impl RobotFacts {
    /// Builds the facts from SI values as the host's scenario holds them, rounding the lengths
    /// to whole micrometres (saturating at 0 and `u32::MAX` µm = 4294 m; NaN becomes 0).
    pub fn from_si(
        counts_per_wheel_rev: u32,
        wheel_radius_m: f64,
        wheel_separation_m: f64,
    ) -> Self {
        RobotFacts {
            counts_per_wheel_rev,
            wheel_radius_um: metres_to_um(wheel_radius_m),
            wheel_separation_um: metres_to_um(wheel_separation_m),
            turn_sign: TURN_SIGN_CCW_POSITIVE,
        }
    }

    /// Wheel radius in metres.
    pub fn wheel_radius_m(&self) -> f64 {
        f64::from(self.wheel_radius_um) * 1e-6
    }

    /// Wheel separation 2L in metres.
    pub fn wheel_separation_m(&self) -> f64 {
        f64::from(self.wheel_separation_um) * 1e-6
    }

    /// Wheel angle of one encoder count, radians (2π / counts per revolution); 0 if the count
    /// per revolution is 0.
    pub fn rad_per_count(&self) -> f64 {
        if self.counts_per_wheel_rev == 0 {
            0.0
        } else {
            std::f64::consts::TAU / f64::from(self.counts_per_wheel_rev)
        }
    }
}

fn metres_to_um(m: f64) -> u32 {
    // `as` saturates and maps NaN to 0.
    (m * 1e6).round() as u32
}

/// Cumulative encoder counts of both wheels ([`Telemetry::counts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct WheelCounts {
    /// Right wheel, counts since the MCU booted (i32, wrapping).
    pub right: i32,
    /// Left wheel, counts since the MCU booted (i32, wrapping).
    pub left: i32,
}

impl WheelCounts {
    /// From the two counters.
    pub const fn new(right: i32, left: i32) -> Self {
        WheelCounts { right, left }
    }

    /// Counts of each wheel from `prev` to `self`, by [`count_delta`].
    pub const fn delta_since(self, prev: WheelCounts) -> WheelCounts {
        WheelCounts {
            right: count_delta(prev.right, self.right),
            left: count_delta(prev.left, self.left),
        }
    }
}

/// Encoder counts that passed between two readings of a cumulative counter
/// ([`Telemetry::counts`]): `now − prev` in wrapping i32 arithmetic. Exact as long as the true
/// difference lies in −2³¹ … 2³¹ − 1, i.e. fewer than 2³¹ counts passed between the two frames
/// (at 576 counts per turn, 3.7 million wheel turns).
pub const fn count_delta(prev: i32, now: i32) -> i32 {
    now.wrapping_sub(prev)
}

/// Cycles from one Telemetry's `cycle` to a later one's: `now − prev` in wrapping u32
/// arithmetic. 1 = consecutive cycles, k > 1 = the Telemetry of k − 1 cycles in between never
/// arrived (the MCU counts every cycle, whether or not its Telemetry went out), 0 = the same
/// cycle. Exact while fewer than 2³² cycles separate the two frames; a reboot of the MCU
/// restarts the counter at 0, so the host must not apply this across an McuHello.
pub const fn cycle_gap(prev: u32, now: u32) -> u32 {
    now.wrapping_sub(prev)
}

/// How far `tick_ms` may step from what the cycles explain before the host calls it a clock
/// jump: 1 ms for each reading's resolution, 1 ms per cycle for the MCU's scheduling jitter
/// (docs/protocol.md section 5.5).
pub const CLOCK_SLACK_MS: u32 = 2;

/// Whether the MCU clock's step between two Telemetry frames is what their cycles explain:
/// `gap` cycles (see [`cycle_gap`]) of `prev_cycle_us` each (the earlier frame's
/// `n_periods × pi_period_us + lag_us`), within [`CLOCK_SLACK_MS`] + 1 ms per cycle. A
/// firmware stall (the loop hung, no cycle ran or the counter counted the stalled slots
/// without their cycles) or an overrun makes the clock step further; the host then knows the
/// counts cover more time than the cycles say.
pub fn clock_step_explained(
    prev_tick_ms: u32,
    now_tick_ms: u32,
    gap: u32,
    prev_cycle_us: u32,
) -> bool {
    let step_ms = i64::from(now_tick_ms.wrapping_sub(prev_tick_ms));
    let expected_ms = (i64::from(gap) * i64::from(prev_cycle_us) + 500) / 1000;
    let slack_ms = i64::from(CLOCK_SLACK_MS) + i64::from(gap);
    (step_ms - expected_ms).abs() <= slack_ms
}

/// MCU -> host telemetry, one per cycle. All times are MCU (robot) time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Telemetry {
    /// MCU millisecond tick (`millis()`) at the start of the cycle, ms (wraps).
    pub tick_ms: u32,
    /// The MCU's cycle counter: 0 for the first cycle after boot, +1 per cycle whether or not a
    /// Telemetry went out, wraps 2³² − 1 -> 0. See [`cycle_gap`].
    pub cycle: u32,
    /// The lag of this cycle, microseconds: from the end of its last PI period to the start of
    /// the next cycle, as scheduled when this Telemetry is sent (docs/protocol.md section 5.5).
    pub lag_us: u32,
    /// Status bits.
    pub status: StatusFlags,
    /// Sequence number of the last Setpoint (or Stop) frame applied.
    pub last_setpoint_seq: u16,
    /// Setpoints in force during this cycle.
    pub setpoint: WheelSpeeds,
    /// Cumulative encoder counts since boot (i32, wrapping), read at the end of the cycle's last
    /// PI period; positive = forward. Differences by [`count_delta`].
    pub counts: WheelCounts,
    /// Measured average speed of each PI period of the cycle, in time order.
    pub periods: PeriodSpeeds,
}

/// Which way a message travels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Sent by the host.
    HostToMcu,
    /// Sent by the microcontroller.
    McuToHost,
}

/// Every message of the protocol.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Message {
    /// Host -> MCU handshake request.
    HostHello(HostHello),
    /// Host -> MCU setpoint; applied at the start of the MCU's next cycle if fresh.
    Setpoint(Setpoint),
    /// Host -> MCU explicit stop, applied immediately.
    Stop,
    /// MCU -> host Hello.
    McuHello(McuHello),
    /// MCU -> host per-cycle telemetry.
    Telemetry(Telemetry),
}

impl Message {
    /// The type code sent in the frame header.
    pub const fn type_code(&self) -> u8 {
        match self {
            Message::HostHello(_) => msg_type::HOST_HELLO,
            Message::Setpoint(_) => msg_type::SETPOINT,
            Message::Stop => msg_type::STOP,
            Message::McuHello(_) => msg_type::MCU_HELLO,
            Message::Telemetry(_) => msg_type::TELEMETRY,
        }
    }

    /// Who sends this message.
    pub const fn direction(&self) -> Direction {
        if self.type_code() & 0x80 != 0 {
            Direction::McuToHost
        } else {
            Direction::HostToMcu
        }
    }

    /// Payload length in bytes.
    pub fn payload_len(&self) -> usize {
        match self {
            Message::HostHello(_) => HOST_HELLO_PAYLOAD_LEN,
            Message::Setpoint(_) => SETPOINT_PAYLOAD_LEN,
            Message::Stop => STOP_PAYLOAD_LEN,
            Message::McuHello(_) => MCU_HELLO_PAYLOAD_LEN,
            Message::Telemetry(t) => TELEMETRY_FIXED_LEN + TELEMETRY_PERIOD_LEN * t.periods.len(),
        }
    }

    /// Size on the wire: COBS-encoded raw frame, trailer and the 0x00
    /// delimiter (= payload length + [`FRAME_OVERHEAD`](crate::FRAME_OVERHEAD)).
    pub fn encoded_len(&self) -> usize {
        crate::cobs::max_encoded_len(crate::HEADER_LEN + self.payload_len())
            + crate::TRAILER_LEN
            + 1
    }

    /// Writes the payload into `out` (at least [`MAX_PAYLOAD_LEN`] bytes)
    /// and returns its length.
    pub(crate) fn write_payload(&self, out: &mut [u8; MAX_PAYLOAD_LEN]) -> usize {
        let mut w = Writer { buf: out, pos: 0 };
        match self {
            Message::HostHello(h) => w.u8(h.protocol_version),
            Message::Setpoint(s) => {
                w.speeds(s.speeds);
                w.u32(s.answers_cycle);
            }
            Message::Stop => {}
            Message::McuHello(h) => {
                w.u8(h.protocol_version);
                w.u16(h.firmware_version);
                w.u32(h.pi_period_us);
                w.u8(h.max_periods);
                w.u8(h.watchdog_cycles);
                w.u32(h.robot.counts_per_wheel_rev);
                w.u32(h.robot.wheel_radius_um);
                w.u32(h.robot.wheel_separation_um);
                w.bytes(&h.robot.turn_sign.to_le_bytes());
            }
            Message::Telemetry(t) => {
                w.u32(t.tick_ms);
                w.u32(t.cycle);
                w.u32(t.lag_us);
                w.u8(t.status.bits());
                w.u16(t.last_setpoint_seq);
                w.speeds(t.setpoint);
                w.bytes(&t.counts.right.to_le_bytes());
                w.bytes(&t.counts.left.to_le_bytes());
                w.u8(t.periods.len() as u8); // <= 16
                for p in t.periods.iter() {
                    w.speeds(*p);
                }
            }
        }
        w.pos
    }

    /// Parses the payload of a frame whose header carried `type_code`.
    pub(crate) fn parse(type_code: u8, payload: &[u8]) -> Result<Message, ParseError> {
        let mut r = Reader { buf: payload };
        let bad = ParseError::BadLength;
        let msg = match type_code {
            msg_type::HOST_HELLO => {
                // Hello payloads may grow in later versions: extra bytes are ignored.
                if payload.len() < HOST_HELLO_PAYLOAD_LEN {
                    return Err(bad);
                }
                Message::HostHello(HostHello {
                    protocol_version: r.u8().ok_or(bad)?,
                })
            }
            msg_type::SETPOINT => {
                if payload.len() != SETPOINT_PAYLOAD_LEN {
                    return Err(bad);
                }
                Message::Setpoint(Setpoint {
                    speeds: r.speeds().ok_or(bad)?,
                    answers_cycle: r.u32().ok_or(bad)?,
                })
            }
            msg_type::STOP => {
                if payload.len() != STOP_PAYLOAD_LEN {
                    return Err(bad);
                }
                Message::Stop
            }
            msg_type::MCU_HELLO => {
                // Byte 0 (the version) is frozen across versions. A Hello of this version must
                // carry every field; one of another version is parsed as far as it goes (the
                // missing fields read as 0), so that the host can name its version and refuse
                // it (a version 2 McuHello has 9 bytes).
                let version = *payload.first().ok_or(bad)?;
                if version == PROTOCOL_VERSION && payload.len() < MCU_HELLO_PAYLOAD_LEN {
                    return Err(bad);
                }
                let mut full = [0u8; MCU_HELLO_PAYLOAD_LEN];
                let n = payload.len().min(MCU_HELLO_PAYLOAD_LEN);
                if let (Some(dst), Some(src)) = (full.get_mut(..n), payload.get(..n)) {
                    dst.copy_from_slice(src);
                }
                let mut r = Reader { buf: &full };
                Message::McuHello(McuHello {
                    protocol_version: r.u8().ok_or(bad)?,
                    firmware_version: r.u16().ok_or(bad)?,
                    pi_period_us: r.u32().ok_or(bad)?,
                    max_periods: r.u8().ok_or(bad)?,
                    watchdog_cycles: r.u8().ok_or(bad)?,
                    robot: RobotFacts {
                        counts_per_wheel_rev: r.u32().ok_or(bad)?,
                        wheel_radius_um: r.u32().ok_or(bad)?,
                        wheel_separation_um: r.u32().ok_or(bad)?,
                        turn_sign: r.i8().ok_or(bad)?,
                    },
                })
            }
            msg_type::TELEMETRY => {
                let n = usize::from(*payload.get(TELEMETRY_FIXED_LEN - 1).ok_or(bad)?);
                if n > MAX_PERIODS
                    || payload.len() != TELEMETRY_FIXED_LEN + TELEMETRY_PERIOD_LEN * n
                {
                    return Err(bad);
                }
                let tick_ms = r.u32().ok_or(bad)?;
                let cycle = r.u32().ok_or(bad)?;
                let lag_us = r.u32().ok_or(bad)?;
                let status = StatusFlags::from_bits(r.u8().ok_or(bad)?);
                let last_setpoint_seq = r.u16().ok_or(bad)?;
                let setpoint = r.speeds().ok_or(bad)?;
                let counts = WheelCounts::new(r.i32().ok_or(bad)?, r.i32().ok_or(bad)?);
                let _n = r.u8().ok_or(bad)?;
                let mut periods = PeriodSpeeds::new();
                for _ in 0..n {
                    periods.push(r.speeds().ok_or(bad)?).map_err(|_| bad)?;
                }
                Message::Telemetry(Telemetry {
                    tick_ms,
                    cycle,
                    lag_us,
                    status,
                    last_setpoint_seq,
                    setpoint,
                    counts,
                    periods,
                })
            }
            _ => return Err(ParseError::UnknownType),
        };
        Ok(msg)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ParseError {
    UnknownType,
    BadLength,
}

/// Little-endian writer into the fixed payload buffer. Every message's
/// payload is at most `MAX_PAYLOAD_LEN` bytes, so the writes stay in bounds;
/// should that invariant ever break, bytes past the end are dropped rather
/// than panicking.
struct Writer<'a> {
    buf: &'a mut [u8; MAX_PAYLOAD_LEN],
    pos: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        if let Some(dst) = self.buf.get_mut(self.pos..self.pos + b.len()) {
            dst.copy_from_slice(b);
            self.pos += b.len();
        }
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn speeds(&mut self, s: WheelSpeeds) {
        self.bytes(&s.right_mrad_s.to_le_bytes());
        self.bytes(&s.left_mrad_s.to_le_bytes());
    }
}

/// Little-endian reader; every read returns `None` past the end.
struct Reader<'a> {
    buf: &'a [u8],
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let (head, tail) = self.buf.split_first_chunk::<N>()?;
        self.buf = tail;
        Some(*head)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take::<1>().map(|[b]| b)
    }
    fn u16(&mut self) -> Option<u16> {
        self.take().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Option<u32> {
        self.take().map(u32::from_le_bytes)
    }
    fn i8(&mut self) -> Option<i8> {
        self.take().map(i8::from_le_bytes)
    }
    fn i32(&mut self) -> Option<i32> {
        self.take().map(i32::from_le_bytes)
    }
    fn i16(&mut self) -> Option<i16> {
        self.take().map(i16::from_le_bytes)
    }
    fn speeds(&mut self) -> Option<WheelSpeeds> {
        Some(WheelSpeeds::new(self.i16()?, self.i16()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions() {
        assert_eq!(mrad_s_to_rad_s(1500), 1.5);
        assert_eq!(mrad_s_to_rad_s(-32768), -32.768);
        assert_eq!(rad_s_to_mrad_s(1.2344), 1234);
        assert_eq!(rad_s_to_mrad_s(1.2346), 1235);
        assert_eq!(rad_s_to_mrad_s(-0.0004), 0);
        assert_eq!(rad_s_to_mrad_s(100.0), i16::MAX);
        assert_eq!(rad_s_to_mrad_s(-100.0), i16::MIN);
        assert_eq!(rad_s_to_mrad_s(f64::NAN), 0);
        assert_eq!(rad_s_to_mrad_s(f64::INFINITY), i16::MAX);
        assert_eq!(rad_s_to_mrad_s_checked(32.767), Some(i16::MAX));
        assert_eq!(rad_s_to_mrad_s_checked(32.768), None);
        assert_eq!(rad_s_to_mrad_s_checked(-32.768), Some(i16::MIN));
        assert_eq!(rad_s_to_mrad_s_checked(f64::NAN), None);
        let w = WheelSpeeds::from_rad_s(2.5, -0.75);
        assert_eq!(w, WheelSpeeds::new(2500, -750));
        assert_eq!((w.right_rad_s(), w.left_rad_s()), (2.5, -0.75));
        for v in [i16::MIN, -1, 0, 1, 12345, i16::MAX] {
            assert_eq!(rad_s_to_mrad_s(mrad_s_to_rad_s(v)), v);
        }
    }

    #[test]
    fn period_speeds_capacity() {
        let many = [WheelSpeeds::new(1, 2); MAX_PERIODS + 1];
        assert_eq!(
            PeriodSpeeds::from_slice(&many),
            Err(CapacityError { requested: 17 })
        );
        let mut p = PeriodSpeeds::from_slice(&many[..MAX_PERIODS]).unwrap();
        assert_eq!(p.len(), MAX_PERIODS);
        assert!(p.push(WheelSpeeds::ZERO).is_err());
        p.clear();
        assert!(p.is_empty());
        p.push(WheelSpeeds::new(3, 4)).unwrap();
        assert_eq!(p.as_slice(), &[WheelSpeeds::new(3, 4)]);
        // Equality ignores stale entries beyond len.
        assert_eq!(
            p,
            PeriodSpeeds::from_slice(&[WheelSpeeds::new(3, 4)]).unwrap()
        );
        assert!(CapacityError { requested: 17 }
            .to_string()
            .contains("at most 16"));
    }

    #[test]
    fn count_and_cycle_helpers() {
        assert_eq!(count_delta(10, 25), 15);
        assert_eq!(count_delta(25, 10), -15);
        assert_eq!(count_delta(i32::MAX, i32::MIN), 1);
        assert_eq!(count_delta(i32::MIN, i32::MAX), -1);
        assert_eq!(count_delta(i32::MAX - 4, i32::MIN + 5), 10);
        assert_eq!(
            WheelCounts::new(i32::MIN, 3).delta_since(WheelCounts::new(i32::MAX, 5)),
            WheelCounts::new(1, -2)
        );
        assert_eq!(cycle_gap(41, 42), 1);
        assert_eq!(cycle_gap(u32::MAX, 0), 1);
        assert_eq!(cycle_gap(u32::MAX - 1, 2), 4);
        assert_eq!(cycle_gap(7, 7), 0);
        // 480 ms cycles: one cycle later 480 ms (± the slack), a stall of 1.4 s is a jump.
        assert!(clock_step_explained(1000, 1480, 1, 480_000));
        assert!(clock_step_explained(1000, 1483, 1, 480_000));
        assert!(!clock_step_explained(1000, 1484, 1, 480_000));
        assert!(!clock_step_explained(1000, 2920, 1, 480_000));
        assert!(clock_step_explained(1000, 2920, 4, 480_000));
        assert!(
            clock_step_explained(u32::MAX - 100, 379, 1, 480_000),
            "across the wrap"
        );
        assert!(!clock_step_explained(1000, 1000, 1, 480_000));
        // A Setpoint latched at the start of cycle c answers c - 1 or c - 2 (fast cycles).
        assert!(setpoint_is_fresh(25, 24) && setpoint_is_fresh(26, 24));
        assert!(
            !setpoint_is_fresh(27, 24),
            "three cycles old: it waited somewhere"
        );
        assert!(!setpoint_is_fresh(29, 24));
        assert!(
            !setpoint_is_fresh(24, 24) && !setpoint_is_fresh(24, 25),
            "not yet reported"
        );
        assert!(setpoint_is_fresh(1, u32::MAX), "across the wrap");
        assert_eq!(setpoint_age(29, 24), 5);
    }

    #[test]
    fn robot_facts_units() {
        let f = RobotFacts::from_si(576, 0.034, 0.147);
        assert_eq!(
            f,
            RobotFacts {
                counts_per_wheel_rev: 576,
                wheel_radius_um: 34_000,
                wheel_separation_um: 147_000,
                turn_sign: TURN_SIGN_CCW_POSITIVE,
            }
        );
        assert!((f.wheel_radius_m() - 0.034).abs() < 1e-12);
        assert!((f.wheel_separation_m() - 0.147).abs() < 1e-12);
        assert!((f.rad_per_count() - std::f64::consts::TAU / 576.0).abs() < 1e-15);
        assert_eq!(RobotFacts::from_si(1, -1.0, f64::NAN).wheel_radius_um, 0);
        assert_eq!(RobotFacts::from_si(1, 1e9, 0.0).wheel_radius_um, u32::MAX);
        assert_eq!(RobotFacts::from_si(0, 0.0, 0.0).rad_per_count(), 0.0);
    }

    #[test]
    fn status_flags() {
        let mut s = StatusFlags::STOPPED | StatusFlags::WATCHDOG_TRIPPED;
        assert_eq!(s.bits(), 0x11);
        assert!(s.contains(StatusFlags::STOPPED));
        assert!(!s.contains(StatusFlags::FAULT));
        s.remove(StatusFlags::STOPPED);
        s.insert(StatusFlags::SATURATED_LEFT);
        assert_eq!(s.bits(), 0x05);
        assert_eq!(
            format!("{:?}", StatusFlags::from_bits(0x85)),
            "StatusFlags(WATCHDOG_TRIPPED | SATURATED_LEFT | 0x80)"
        );
        assert_eq!(format!("{:?}", StatusFlags::empty()), "StatusFlags()");
    }

    #[test]
    fn directions() {
        assert_eq!(Message::Stop.direction(), Direction::HostToMcu);
        assert_eq!(
            Message::HostHello(HostHello::current()).direction(),
            Direction::HostToMcu
        );
        let t = Telemetry {
            tick_ms: 0,
            cycle: 0,
            lag_us: 0,
            status: StatusFlags::empty(),
            last_setpoint_seq: 0,
            setpoint: WheelSpeeds::ZERO,
            counts: WheelCounts::default(),
            periods: PeriodSpeeds::new(),
        };
        assert_eq!(Message::Telemetry(t).direction(), Direction::McuToHost);
        assert_eq!(msg_type::name(0x82), "Telemetry");
        assert_eq!(msg_type::name(0x7F), "unknown");
    }
}
