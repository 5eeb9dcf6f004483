/*
 * config.h -- every pin and constant of the APF-nav Arduino Mega 2560 firmware.
 *
 * Change things HERE, not in the code. The values are the ones of the robot
 * of Peixoto et al. (and of the Rust model in processes/sim-robot), so the
 * host cannot tell this firmware from the simulated microcontroller.
 *
 * Plain C header: it is included by the sketch, by protocol.c (only the
 * protocol constants) and by the simavr runner in firmware/sim/, which must
 * agree with the firmware on pins and timings.
 */
#ifndef APFNAV_CONFIG_H
#define APFNAV_CONFIG_H

/* ---------------------------------------------------------------- version */
/* Announced in McuHello.firmware_version: major * 256 + minor. */
#define FIRMWARE_VERSION        0x0100u
/* docs/protocol.md is version 4. Never change without changing the doc. */
#define PROTOCOL_VERSION        4u

/* ----------------------------------------------------------------- serial */
/* docs/protocol.md section 1: 115200 8N1. On 16 MHz the core uses U2X, which
 * gives 117647 baud (+2.1 %), inside what the USB bridge accepts. */
#define LINK_BAUD               115200UL

/* ----------------------------------------------------------------- timing */
/* The paper's cycle: 13 PI periods of 33 ms (429 ms of control) followed by
 * 51 ms of "lag" in which the telemetry is sent and the host computes. The
 * PI period is the T_PI of the PI gains below: change one, retune the other. */
#define PI_PERIOD_US            33000UL
#define PERIODS_PER_CYCLE       13u
#define CYCLE_US                480000UL
/* Watchdog (protocol section 9): cycles a setpoint may stay in force without
 * a newer one before the motors are stopped. Must be >= 1. */
#define WATCHDOG_CYCLES         2u
/* The AVR hardware watchdog (protocol section 9): a main loop that does not
 * come round within this time resets the board (motors off until the first
 * fresh Setpoint after the boot). The loop comes round every few tens of us;
 * nothing in it blocks (the TX buffer holds a whole Telemetry frame). The
 * AVR's watchdog oscillator is 128 kHz +- 10 %, so the nominal 250 ms is
 * 225-275 ms. WDTO_* of <avr/wdt.h>. */
#define HW_WATCHDOG_WDTO        WDTO_250MS
#define HW_WATCHDOG_MS          250u

/* ------------------------------------------------------------ PI control */
/* Gains of the paper (Table 1), output in PWM counts per rad/s of error. The
 * two wheels were identified separately, hence different gains. */
#define PI_KP_RIGHT             25.64f
#define PI_KI_RIGHT             756.00f
#define PI_KP_LEFT              30.32f
#define PI_KI_LEFT              667.93f
/* analogWrite() range: 8-bit timers. The PI output is clamped to +-PWM_MAX
 * (that is the saturation reported in Telemetry.status). */
#define PWM_MAX                 255

/* ---------------------------------------------------------------- encoders */
/* 12 counts per motor revolution (both channels, every edge: x4 decoding of a
 * 3-pulse-per-revolution magnetic encoder) times the 48:1 gearbox. */
#define ENCODER_COUNTS_PER_MOTOR_REV 12u
#define GEAR_RATIO              48u
#define COUNTS_PER_WHEEL_REV    (ENCODER_COUNTS_PER_MOTOR_REV * GEAR_RATIO) /* 576 */

/* ---------------------------------------------------------------- geometry */
/* Announced in McuHello (protocol v3) so that the host can check them against
 * its scenario: wheel radius R and wheel separation 2L, in micrometres
 * (scenario robot.wheel_radius_m = 0.034, robot.wheel_separation_m = 0.147). */
#define WHEEL_RADIUS_UM         34000UL
#define WHEEL_SEPARATION_UM     147000UL

/* Encoder pins: all four must be external-interrupt pins of the Mega
 * (2, 3, 18, 19, 20, 21). 20/21 are left free for I2C.
 *   pin 2 = PE4/INT4, pin 3 = PE5/INT5, pin 18 = PD3/INT3, pin 19 = PD2/INT2 */
#define ENC_RIGHT_A_PIN         2
#define ENC_RIGHT_B_PIN         3
#define ENC_LEFT_A_PIN          18
#define ENC_LEFT_B_PIN          19
/* Set to 1 if a wheel counts backwards when the robot drives forward (the
 * left motor is mounted mirrored on most chassis; swap here, not in wiring). */
#define ENC_RIGHT_INVERT        0
#define ENC_LEFT_INVERT         0

/* ------------------------------------------------------------------ motors */
/* H-bridge shield with one PWM and one direction input per motor (L298N /
 * L293D style "PWM + DIR"). PWM pins are chosen on 16-bit timers 1 and 4 so
 * timer 0 (millis/micros) is not touched, and on ports B and H, away from
 * the encoder ports D and E (simavr copies a port's PORT register onto its
 * input pins on every write, which would fake encoder edges in the HIL
 * runner; on the real board it does not matter):
 *   pin 11 = PB5/OC1A (PWM right), pin 6 = PH3/OC4A (PWM left),
 *   pin 4  = PG5 (DIR right),      pin 7 = PH4 (DIR left).
 * DIR HIGH = the wheel turns so that the robot moves forward. */
#define MOTOR_RIGHT_PWM_PIN     11
#define MOTOR_RIGHT_DIR_PIN     4
#define MOTOR_LEFT_PWM_PIN      6
#define MOTOR_LEFT_DIR_PIN      7
#define MOTOR_RIGHT_INVERT      0
#define MOTOR_LEFT_INVERT       0

/* A pin toggled at every PI period boundary, to check T_PI with a scope (or
 * with the simavr runner, which measures it). Pin 13 = PB7 = on-board LED. */
#define PI_TICK_PIN             13

#endif /* APFNAV_CONFIG_H */
