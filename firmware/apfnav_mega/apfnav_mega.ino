/*
 * apfnav_mega.ino -- wheel-speed firmware of the APF navigation robot
 * (Peixoto et al.) for an Arduino Mega 2560.
 *
 * What it does, every cycle of 480 ms:
 *
 *   |<-- 13 PI periods of 33 ms = 429 ms -->|<-- lag 51 ms -->|
 *   ^ cycle start: latch the newest setpoint from the host, run the watchdog
 *   each period boundary: measure both wheel speeds from the encoder counts of
 *                         the period just ended, then run both PI loops
 *   after the 13th period: send one Telemetry frame with the 13 measurements,
 *                         the cumulative encoder counts read at that moment and
 *                         lag_us = the time left until the next cycle start
 *   lag: the motors keep their last PWM while the host computes the next
 *        setpoint; the lag's counts are in no period (as in the paper), but
 *        the cumulative counts of the next Telemetry include them.
 *
 * The host link is docs/protocol.md (COBS + CRC-16 frames, 115200 baud).
 * Pins and constants: config.h. Protocol encoding: protocol.c (plain C,
 * tested on the host against the Rust crate's test vectors).
 *
 * Everything runs from loop(): no timer ISR besides the Arduino core's
 * millis()/micros() and the encoder pin interrupts. loop() only polls, so a
 * Stop frame is acted on within one loop pass (tens of microseconds).
 */
#include <Arduino.h>
#include <avr/wdt.h>
#include "config.h"
#include "protocol.h"
#include "encoder.h"
#include "motor.h"
#include "pi.h"

#if PROTOCOL_VERSION != PROTO_VERSION
#error "config.h PROTOCOL_VERSION and protocol.h PROTO_VERSION differ"
#endif
#if WATCHDOG_CYCLES < 1
#error "WATCHDOG_CYCLES must be at least 1 (protocol.md section 9)"
#endif
#if PERIODS_PER_CYCLE > 16 || PERIODS_PER_CYCLE * PI_PERIOD_US > CYCLE_US
#error "the PI periods must fit in the cycle, and at most 16 of them"
#endif

/* ------------------------------------------------------------ link state */
static proto_decoder_t rx;           /* bytes from the host -> frames */
static proto_seq_tracker_t rx_seq;   /* host's sequence numbers (section 6) */
static uint16_t tx_seq = 0;          /* ours: the boot Hello has seq 0 */
static proto_frame_t frame;          /* scratch frame, in and out (~90 B of RAM) */
static uint8_t wire[PROTO_MAX_FRAME_LEN];

/* ------------------------------------------------------- setpoint state */
static bool version_ok = true;       /* false after a HostHello of another version */
static bool stopped = true;          /* boot in the stopped state (section 7) */
static bool watchdog_tripped = false;
static bool pending = false;         /* a new Setpoint waits for the next cycle start */
static proto_setpoint_t pending_sp;
static uint16_t pending_seq;
static proto_speeds_t in_force = {0, 0};
static uint16_t last_setpoint_seq = 0;
static uint8_t cycles_without_setpoint = 0;

/* ------------------------------------------------------- reset cause */
/* MCUSR as it was at reset (WDRF = the hardware watchdog fired), saved before
 * anything else runs: after a watchdog reset the watchdog stays enabled at its
 * shortest timeout, so it is switched off at once and re-armed in setup(). */
uint8_t reset_cause __attribute__((section(".noinit")));
extern "C" void save_reset_cause(void) __attribute__((naked, used, section(".init3")));
extern "C" void save_reset_cause(void) {
  reset_cause = MCUSR;
  MCUSR = 0;
  wdt_disable();
}

/* ------------------------------------------------------- control state */
static PiController pi_right = {PI_KP_RIGHT, PI_KI_RIGHT, (float)PWM_MAX, 0.0f, false};
static PiController pi_left = {PI_KP_LEFT, PI_KI_LEFT, (float)PWM_MAX, 0.0f, false};
static float meas_right = 0.0f, meas_left = 0.0f;   /* rad/s, last period */
static int32_t count_ref_right, count_ref_left;     /* counts at period start */

/* ------------------------------------------------------- cycle timing */
static uint32_t cycle_no = 0;
static uint32_t cycle_start_us, next_cycle_us, period_end_us;
static uint8_t period_idx;           /* periods completed in this cycle */
static bool in_lag = true;
static proto_telemetry_t *const tel = &frame.u.telemetry;
static proto_telemetry_t telemetry;  /* built during the cycle */
static uint16_t encoder_errors_at_cycle_start;

static const float PERIOD_S = PI_PERIOD_US * 1e-6f;
/* rad/s per encoder count over one period */
static const float RAD_S_PER_COUNT = 6.28318530718f / (COUNTS_PER_WHEEL_REV * (PI_PERIOD_US * 1e-6f));

static void send_frame(uint8_t type) {
  frame.type = type;
  frame.seq = tx_seq++;
  size_t n = proto_encode(&frame, wire);
  /* 80 bytes for a Telemetry; with the default 64-byte TX buffer this blocks
   * ~1.4 ms, harmless in the 51 ms lag (the Makefile enlarges it to 128). */
  Serial.write(wire, n);
}

static void send_hello() {
  frame.u.mcu_hello.protocol_version = PROTOCOL_VERSION;
  frame.u.mcu_hello.firmware_version = FIRMWARE_VERSION;
  frame.u.mcu_hello.pi_period_us = PI_PERIOD_US;
  frame.u.mcu_hello.max_periods = PERIODS_PER_CYCLE;
  frame.u.mcu_hello.watchdog_cycles = WATCHDOG_CYCLES;
  frame.u.mcu_hello.counts_per_wheel_rev = COUNTS_PER_WHEEL_REV;
  frame.u.mcu_hello.wheel_radius_um = WHEEL_RADIUS_UM;
  frame.u.mcu_hello.wheel_separation_um = WHEEL_SEPARATION_UM;
  frame.u.mcu_hello.turn_sign = PROTO_TURN_SIGN_CCW;
  send_frame(PROTO_MCU_HELLO);
}

/* The stopped state of section 8: setpoints 0, PWM 0, integrators cleared. */
static void enter_stopped() {
  stopped = true;
  pending = false;
  in_force.right = in_force.left = 0;
  pi_right.reset();
  pi_left.reset();
  motor_right_set(0);
  motor_left_set(0);
}

static void handle_frame() {
  switch (frame.type) {
    case PROTO_HOST_HELLO:
      /* The host (re)started: forget its old numbering, answer, and refuse
       * to move for a host that speaks another protocol version. */
      proto_seq_reset(&rx_seq);
      version_ok = frame.u.host_hello.protocol_version == PROTOCOL_VERSION;
      if (!version_ok) enter_stopped();
      send_hello();
      break;
    case PROTO_SETPOINT:
      if (!version_ok) break;
      /* Only a newer seq may replace the pending setpoint: a duplicate or a
       * late frame must never bring back an old command. */
      if (!proto_seq_is_new(proto_seq_classify(&rx_seq, frame.seq))) break;
      pending = true;
      pending_sp = frame.u.setpoint;
      pending_seq = frame.seq;
      break;
    case PROTO_STOP:
      /* Immediate, not at the cycle boundary. Applied even if its seq looks
       * stale and even after a HostHello of another version (stopping is
       * always safe); only a new one is echoed. */
      if (proto_seq_is_new(proto_seq_classify(&rx_seq, frame.seq))) last_setpoint_seq = frame.seq;
      enter_stopped();
      break;
    default:
      break;  /* MCU -> host types arriving here: ignore */
  }
}

static void poll_serial() {
  while (Serial.available() > 0) {
    if (proto_decoder_push(&rx, (uint8_t)Serial.read(), &frame) == 1) handle_frame();
  }
}

static int16_t to_mrad_s(float rad_s) {
  float m = rad_s * 1000.0f;
  m += m >= 0 ? 0.5f : -0.5f;
  if (m > 32767.0f) return 32767;
  if (m < -32768.0f) return -32768;
  return (int16_t)m;
}

/* PWM for the period that starts now, from the speed measured over the last. */
static void run_pi() {
  if (stopped) return;  /* motors already at 0, integrators clear */
  float dt = PERIOD_S;
  int16_t pr = (int16_t)pi_right.update(in_force.right * 1e-3f, meas_right, dt);
  int16_t pl = (int16_t)pi_left.update(in_force.left * 1e-3f, meas_left, dt);
  if (pi_right.saturated) telemetry.status |= PROTO_ST_SATURATED_RIGHT;
  if (pi_left.saturated) telemetry.status |= PROTO_ST_SATURATED_LEFT;
  motor_right_set(pr);
  motor_left_set(pl);
}

static void start_cycle(uint32_t now) {
  cycle_start_us = next_cycle_us;
  /* Back to back on a fixed grid. If the loop fell behind by whole cycles (a
   * stall shorter than the hardware watchdog), those cycle slots are counted
   * as cycles that ran no period (section 5.5, version 4): the counter and
   * the clock then agree, and an old Setpoint shows its age. They count as
   * cycles without a setpoint for the watchdog. */
  uint32_t behind = (now - cycle_start_us) / CYCLE_US;
  if ((int32_t)(now - cycle_start_us) < 0) behind = 0;
  cycle_start_us += behind * CYCLE_US;
  cycle_no += behind;
  if (!stopped && behind > 0) {
    uint32_t silent = (uint32_t)cycles_without_setpoint + behind;
    cycles_without_setpoint = silent > 255u ? 255u : (uint8_t)silent;
  }
  next_cycle_us = cycle_start_us + CYCLE_US;

  telemetry.tick_ms = millis();
  /* One per cycle, whether or not its Telemetry goes out (section 5.5). */
  uint32_t this_cycle = cycle_no++;
  telemetry.cycle = this_cycle;
  telemetry.status = 0;
  /* A Setpoint answers a Telemetry: one more than PROTO_MAX_SETPOINT_AGE
   * cycles old waited somewhere (a stall, a buffer) and is refused (section 8). */
  if (pending && !proto_setpoint_fresh(this_cycle, pending_sp.answers_cycle)) pending = false;
  if (pending) {
    /* Latch: the setpoint in force never changes during a cycle. */
    in_force.right = pending_sp.right;
    in_force.left = pending_sp.left;
    last_setpoint_seq = pending_seq;
    pending = false;
    stopped = false;
    watchdog_tripped = false;
    cycles_without_setpoint = 0;
  } else if (!stopped && ++cycles_without_setpoint >= WATCHDOG_CYCLES) {
    /* The host went silent: stop before the robot runs away (section 9). */
    enter_stopped();
    watchdog_tripped = true;
  }
  telemetry.setpoint = in_force;
  encoder_errors_at_cycle_start = encoder_errors();

  /* Counts of the lag are not part of any period: start afresh. */
  count_ref_right = encoder_right_count();
  count_ref_left = encoder_left_count();
  period_idx = 0;
  period_end_us = cycle_start_us + PI_PERIOD_US;
  in_lag = false;
  digitalWrite(PI_TICK_PIN, !digitalRead(PI_TICK_PIN));
  run_pi();
}

static void end_period(uint32_t now) {
  int32_t cr = encoder_right_count(), cl = encoder_left_count();
  /* Wrapping differences (section 5.5): computed unsigned, read as int32. */
  meas_right = (float)(int32_t)((uint32_t)cr - (uint32_t)count_ref_right) * RAD_S_PER_COUNT;
  meas_left = (float)(int32_t)((uint32_t)cl - (uint32_t)count_ref_left) * RAD_S_PER_COUNT;
  count_ref_right = cr;
  count_ref_left = cl;
  telemetry.period[period_idx].right = to_mrad_s(meas_right);
  telemetry.period[period_idx].left = to_mrad_s(meas_left);
  period_idx++;
  digitalWrite(PI_TICK_PIN, !digitalRead(PI_TICK_PIN));
  if (period_idx < PERIODS_PER_CYCLE) {
    period_end_us += PI_PERIOD_US;
    run_pi();
    return;
  }
  /* Cycle end: the rest of the cycle is lag. lag_us is this cycle's lag as
   * scheduled: from now (the counts of the last period were just read) to the
   * next cycle start on the grid (section 5.5); it has not happened yet. */
  in_lag = true;
  telemetry.n_periods = PERIODS_PER_CYCLE;
  telemetry.count_right = cr;
  telemetry.count_left = cl;
  telemetry.lag_us = (int32_t)(next_cycle_us - now) > 0 ? next_cycle_us - now : 0;
  telemetry.last_setpoint_seq = last_setpoint_seq;
  if (stopped) telemetry.status |= PROTO_ST_STOPPED;
  if (watchdog_tripped) telemetry.status |= PROTO_ST_WATCHDOG_TRIPPED;
  if (encoder_errors() != encoder_errors_at_cycle_start) telemetry.status |= PROTO_ST_FAULT;
  *tel = telemetry;
  send_frame(PROTO_TELEMETRY);
}

void setup() {
  motors_begin();               /* first: outputs low before anything else */
  encoders_begin();
  pinMode(PI_TICK_PIN, OUTPUT);
  proto_decoder_init(&rx);
  proto_seq_reset(&rx_seq);
  /* Bytes the host sent while the bootloader ran are gone: Serial.begin()
   * starts with an empty receive buffer, and the decoder starts empty, so the
   * tail of a frame cut by the boot fails the checks of section 3 and is
   * dropped. Nothing received is acted on before the boot Hello is out. */
  Serial.begin(LINK_BAUD);
  /* A 0x00 first terminates whatever the host had buffered (e.g. bootloader
   * noise), then the boot Hello with seq 0. We do not wait for the host. */
  Serial.write((uint8_t)0x00);
  send_hello();
  next_cycle_us = micros();
  /* The hardware watchdog (section 9): a loop that does not come round within
   * HW_WATCHDOG_MS resets the board, which boots with the motors off. */
  wdt_enable(HW_WATCHDOG_WDTO);
}

#ifdef TEST_STALL_AT_CYCLE
/* Test build only (make -C firmware stall-test): the loop hangs right after
 * cycle TEST_STALL_AT_CYCLE started (its setpoint latched, motors on), once
 * per power-up (not again after the watchdog reset it causes). */
static void test_stall(void) {
  if (cycle_no == TEST_STALL_AT_CYCLE + 1 && !(reset_cause & _BV(WDRF)))
    for (;;) {}
}
#endif

void loop() {
  wdt_reset();
#ifdef TEST_STALL_AT_CYCLE
  test_stall();
#endif
  poll_serial();
  uint32_t now = micros();
  if (!in_lag) {
    if ((int32_t)(now - period_end_us) >= 0) end_period(now);
  } else if ((int32_t)(now - next_cycle_us) >= 0) {
    start_cycle(now);
  }
}
