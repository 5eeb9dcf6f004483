//! Handshake validation.

use std::fmt;

use crate::message::{McuHello, RobotFacts, TURN_SIGN_CCW_POSITIVE};
use crate::{MAX_PERIODS, PROTOCOL_VERSION};

/// Why the host refuses a microcontroller's [`McuHello`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HandshakeError {
    /// The two sides speak different protocol versions.
    VersionMismatch {
        /// Version announced by the microcontroller.
        mcu: u8,
        /// Version this host implements ([`PROTOCOL_VERSION`]).
        host: u8,
    },
    /// The firmware runs more PI periods per cycle than a telemetry frame can carry.
    TooManyPeriods {
        /// `max_periods` announced by the microcontroller.
        mcu: u8,
        /// Largest value this host accepts ([`MAX_PERIODS`]).
        host: u8,
    },
    /// The firmware announced a PI period of 0 µs.
    ZeroPiPeriod,
    /// The firmware announced an impossible robot fact (0 counts per turn, a zero length, or a
    /// turning sign other than [`TURN_SIGN_CCW_POSITIVE`]).
    InvalidRobotFact {
        /// Which fact.
        fact: RobotFact,
        /// The value announced.
        mcu: i64,
    },
    /// A robot fact of the firmware differs from the host's (its scenario).
    RobotMismatch {
        /// Which fact.
        fact: RobotFact,
        /// The microcontroller's value.
        mcu: i64,
        /// The host's value.
        host: i64,
    },
}

/// One field of [`RobotFacts`], named in a [`HandshakeError`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RobotFact {
    /// [`RobotFacts::counts_per_wheel_rev`].
    CountsPerWheelRev,
    /// [`RobotFacts::wheel_radius_um`].
    WheelRadius,
    /// [`RobotFacts::wheel_separation_um`].
    WheelSeparation,
    /// [`RobotFacts::turn_sign`].
    TurnSign,
}

impl RobotFact {
    /// Name and unit for messages.
    pub const fn describe(self) -> (&'static str, &'static str) {
        match self {
            RobotFact::CountsPerWheelRev => ("encoder counts per wheel turn", ""),
            RobotFact::WheelRadius => ("wheel radius", " um"),
            RobotFact::WheelSeparation => ("wheel separation 2L", " um"),
            RobotFact::TurnSign => ("turning sign", ""),
        }
    }

    fn of(self, f: &RobotFacts) -> i64 {
        match self {
            RobotFact::CountsPerWheelRev => i64::from(f.counts_per_wheel_rev),
            RobotFact::WheelRadius => i64::from(f.wheel_radius_um),
            RobotFact::WheelSeparation => i64::from(f.wheel_separation_um),
            RobotFact::TurnSign => i64::from(f.turn_sign),
        }
    }

    const ALL: [RobotFact; 4] = [
        RobotFact::CountsPerWheelRev,
        RobotFact::WheelRadius,
        RobotFact::WheelSeparation,
        RobotFact::TurnSign,
    ];
}

impl fmt::Display for HandshakeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            HandshakeError::VersionMismatch { mcu, host } => write!(
                f,
                "protocol version mismatch: microcontroller speaks protocol v{mcu}, host speaks v{host}"
            ),
            HandshakeError::TooManyPeriods { mcu, host } => write!(
                f,
                "microcontroller runs up to {mcu} PI periods per cycle, host supports at most {host}"
            ),
            HandshakeError::ZeroPiPeriod => {
                write!(f, "microcontroller announced a PI period of 0 us")
            }
            HandshakeError::InvalidRobotFact { fact, mcu } => {
                let (name, unit) = fact.describe();
                write!(f, "microcontroller announced an invalid {name}: {mcu}{unit}")
            }
            HandshakeError::RobotMismatch { fact, mcu, host } => {
                let (name, unit) = fact.describe();
                write!(
                    f,
                    "robot mismatch: microcontroller reports {name} {mcu}{unit}, host expects {host}{unit}"
                )
            }
        }
    }
}

impl std::error::Error for HandshakeError {}

/// Checks a microcontroller's Hello against this host: the protocol version
/// must equal [`PROTOCOL_VERSION`] (checked first, so a Hello of another
/// version is refused for its version whatever else it holds), `max_periods`
/// must not exceed [`MAX_PERIODS`], the PI period must be non-zero, and the
/// robot facts must be possible (non-zero counts per turn and lengths, turning
/// sign [`TURN_SIGN_CCW_POSITIVE`]). The host must refuse the link (send no
/// Setpoint) when this fails. Comparing the facts with the host's own robot is
/// [`check_robot_facts`].
pub fn handshake_check(hello: &McuHello) -> Result<(), HandshakeError> {
    if hello.protocol_version != PROTOCOL_VERSION {
        return Err(HandshakeError::VersionMismatch {
            mcu: hello.protocol_version,
            host: PROTOCOL_VERSION,
        });
    }
    if usize::from(hello.max_periods) > MAX_PERIODS {
        return Err(HandshakeError::TooManyPeriods {
            mcu: hello.max_periods,
            host: MAX_PERIODS as u8,
        });
    }
    if hello.pi_period_us == 0 {
        return Err(HandshakeError::ZeroPiPeriod);
    }
    let r = &hello.robot;
    for fact in RobotFact::ALL {
        let v = fact.of(r);
        let ok = match fact {
            RobotFact::TurnSign => r.turn_sign == TURN_SIGN_CCW_POSITIVE,
            _ => v > 0,
        };
        if !ok {
            return Err(HandshakeError::InvalidRobotFact { fact, mcu: v });
        }
    }
    Ok(())
}

/// Compares the robot facts of a microcontroller's Hello with the host's (built from its
/// scenario with [`RobotFacts::from_si`]): every field must be equal; the first that differs is
/// reported. The host must refuse the link when this fails, like for [`handshake_check`].
pub fn check_robot_facts(hello: &McuHello, host: &RobotFacts) -> Result<(), HandshakeError> {
    for fact in RobotFact::ALL {
        let (mcu, host) = (fact.of(&hello.robot), fact.of(host));
        if mcu != host {
            return Err(HandshakeError::RobotMismatch { fact, mcu, host });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hello(v: u8) -> McuHello {
        McuHello {
            protocol_version: v,
            firmware_version: 0x0102,
            pi_period_us: 36_000,
            max_periods: 13,
            watchdog_cycles: 2,
            robot: RobotFacts::from_si(576, 0.034, 0.147),
        }
    }

    #[test]
    fn accepts_matching_version() {
        assert_eq!(handshake_check(&hello(PROTOCOL_VERSION)), Ok(()));
    }

    #[test]
    fn mismatch_names_both_versions() {
        let e = handshake_check(&hello(3)).unwrap_err();
        assert_eq!(e, HandshakeError::VersionMismatch { mcu: 3, host: 4 });
        assert_eq!(
            e.to_string(),
            "protocol version mismatch: microcontroller speaks protocol v3, host speaks v4"
        );
        let _: &dyn std::error::Error = &e;
        // A version 2 microcontroller: its Hello has no robot facts (they decode as 0); the
        // version is what is reported.
        let mut v2 = hello(2);
        v2.robot = RobotFacts {
            counts_per_wheel_rev: 0,
            wheel_radius_um: 0,
            wheel_separation_um: 0,
            turn_sign: 0,
        };
        assert_eq!(
            handshake_check(&v2).unwrap_err().to_string(),
            "protocol version mismatch: microcontroller speaks protocol v2, host speaks v4"
        );
    }

    #[test]
    fn robot_facts_must_be_possible_and_match() {
        let mut h = hello(PROTOCOL_VERSION);
        h.robot.turn_sign = -1;
        assert_eq!(
            handshake_check(&h),
            Err(HandshakeError::InvalidRobotFact {
                fact: RobotFact::TurnSign,
                mcu: -1
            })
        );
        h.robot.turn_sign = TURN_SIGN_CCW_POSITIVE;
        h.robot.counts_per_wheel_rev = 0;
        assert!(handshake_check(&h)
            .unwrap_err()
            .to_string()
            .contains("invalid encoder counts per wheel turn: 0"));
        let h = hello(PROTOCOL_VERSION);
        let host = RobotFacts::from_si(576, 0.034, 0.147);
        assert_eq!(check_robot_facts(&h, &host), Ok(()));
        let e = check_robot_facts(&h, &RobotFacts::from_si(576, 0.035, 0.147)).unwrap_err();
        assert_eq!(
            e,
            HandshakeError::RobotMismatch {
                fact: RobotFact::WheelRadius,
                mcu: 34_000,
                host: 35_000
            }
        );
        assert_eq!(
            e.to_string(),
            "robot mismatch: microcontroller reports wheel radius 34000 um, host expects 35000 um"
        );
        let e = check_robot_facts(&h, &RobotFacts::from_si(512, 0.034, 0.16)).unwrap_err();
        assert!(matches!(
            e,
            HandshakeError::RobotMismatch {
                fact: RobotFact::CountsPerWheelRev,
                mcu: 576,
                host: 512
            }
        ));
    }

    #[test]
    fn rejects_bad_parameters() {
        let mut h = hello(PROTOCOL_VERSION);
        h.max_periods = 17;
        let e = handshake_check(&h).unwrap_err();
        assert_eq!(e, HandshakeError::TooManyPeriods { mcu: 17, host: 16 });
        assert!(e.to_string().contains("17") && e.to_string().contains("16"));
        h.max_periods = 16;
        assert_eq!(handshake_check(&h), Ok(()));
        h.pi_period_us = 0;
        assert_eq!(handshake_check(&h), Err(HandshakeError::ZeroPiPeriod));
    }
}
