/*
 * hil_host.c -- a minimal host for the HIL test (firmware/test/hil.sh).
 *
 * Speaks docs/protocol.md through the firmware's own protocol.c to the
 * emulated board behind a pty and checks, with deadlines that tolerate the
 * emulator's delivery jitter but exact assertions on what the MCU reports:
 *   1. handshake: HostHello -> McuHello v3 (PROTOCOL_VERSION), pi_period 33000 us, 13 periods,
 *      watchdog 2 cycles, 576 counts per wheel turn, R 34000 um, 2L 147000 um, turn sign +1;
 *      Telemetry before any Setpoint has STOPPED set, lag_us in (50000, 51000];
 *   2. closed loop: one Setpoint (3000, 3000) mrad/s per Telemetry; every
 *      Telemetry echoes the seq sent after the previous one, STOPPED and
 *      WATCHDOG clear, 13 periods, and after 6 cycles every period of both
 *      wheels is within 3 encoder counts (992 mrad/s) of 3000 and the mean
 *      of those 52 periods per wheel is within 100 mrad/s of 3000; the cycle
 *      counter counts up by one and the cumulative counts grow by at least
 *      the counts of the periods in between (the lag's counts come on top);
 *   3. watchdog: the host goes silent; the cycle that latched the last
 *      Setpoint is c; cycles c and c+1 still drive, cycle c+2 reports
 *      WATCHDOG_TRIPPED | STOPPED with setpoint (0,0), and cycle c+3 measures
 *      exactly 0 on every period of both wheels (motors stopped);
 *   4. recovery and Stop: a new Setpoint clears WATCHDOG_TRIPPED at the next
 *      cycle; a Stop takes effect at once: the next Telemetry is STOPPED and
 *      echoes the Stop's seq.
 * Prints the Telemetry arrival intervals (host wall clock) at the end.
 * Exit 0 = passed.
 */
#define _GNU_SOURCE
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>
#include "protocol.h"
#include "config.h"

static int fd;
static uint16_t tx_seq = 0;
static proto_decoder_t dec;
static int failures = 0;
static double t_prev = 0, gap_min = 1e9, gap_max = 0, gap_sum = 0;
static int gaps = 0;

#define CHECK(cond, ...) do { if (!(cond)) { failures++; printf("FAIL line %d: ", __LINE__); \
  printf(__VA_ARGS__); printf("\n"); } } while (0)

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

static void send_frame(proto_frame_t *f) {
  uint8_t out[PROTO_MAX_FRAME_LEN];
  f->seq = tx_seq++;
  size_t n = proto_encode(f, out);
  if (write(fd, out, n) != (ssize_t)n) { perror("write"); exit(1); }
}
static void send_hello(void) { proto_frame_t f = {0}; f.type = PROTO_HOST_HELLO; f.u.host_hello.protocol_version = PROTOCOL_VERSION; send_frame(&f); }
/* The cycle of the newest Telemetry: what a Setpoint answers (protocol v4). */
static uint32_t last_tel_cycle = 0;
static uint16_t send_setpoint(int16_t r, int16_t l) {
  proto_frame_t f = {0}; f.type = PROTO_SETPOINT; f.u.setpoint.right = r; f.u.setpoint.left = l;
  f.u.setpoint.answers_cycle = last_tel_cycle; send_frame(&f);
  return (uint16_t)(tx_seq - 1);
}
static uint16_t send_stop(void) { proto_frame_t f = {0}; f.type = PROTO_STOP; send_frame(&f); return (uint16_t)(tx_seq - 1); }

/* Next frame of the wanted type within timeout_s, or 0. */
static int recv_frame(uint8_t type, double timeout_s, proto_frame_t *f) {
  double deadline = now() + timeout_s;
  for (;;) {
    double left = deadline - now();
    if (left <= 0) return 0;
    struct pollfd p = {fd, POLLIN, 0};
    if (poll(&p, 1, (int)(left * 1000) + 1) <= 0) continue;
    uint8_t buf[256];
    ssize_t n = read(fd, buf, sizeof buf);
    if (n <= 0) continue;
    for (ssize_t i = 0; i < n; i++) {
      if (proto_decoder_push(&dec, buf[i], f) != 1) continue;
      if (f->type == PROTO_TELEMETRY) {
        last_tel_cycle = f->u.telemetry.cycle;
        double t = now();
        if (t_prev > 0) { double g = t - t_prev; gap_sum += g; gaps++; if (g < gap_min) gap_min = g; if (g > gap_max) gap_max = g; }
        t_prev = t;
      }
      /* One frame per call: keep the rest of the bytes for the next call. */
      if (f->type == type) {
        for (ssize_t j = i + 1; j < n; j++) { proto_frame_t tmp; if (proto_decoder_push(&dec, buf[j], &tmp) == 1 && tmp.type == PROTO_TELEMETRY) { /* rare: two frames in one read */ *f = tmp; last_tel_cycle = tmp.u.telemetry.cycle; } }
        return 1;
      }
    }
  }
}

/* A cycle is 480 ms; allow 1.5 s for jitter of the emulator and the pty. */
#define TEL_TIMEOUT 1.5

static void expect_tel(proto_frame_t *f, const char *what) {
  if (!recv_frame(PROTO_TELEMETRY, TEL_TIMEOUT, f)) { printf("FAIL: no Telemetry (%s)\n", what); exit(1); }
}

int main(int argc, char **argv) {
  if (argc != 2) { fprintf(stderr, "usage: %s PORT\n", argv[0]); return 2; }
  fd = open(argv[1], O_RDWR | O_NOCTTY);
  if (fd < 0) { perror(argv[1]); return 1; }
  struct termios tio;
  tcgetattr(fd, &tio);
  cfmakeraw(&tio);
  cfsetspeed(&tio, B115200);
  tcsetattr(fd, TCSANOW, &tio);
  tcflush(fd, TCIOFLUSH);
  proto_decoder_init(&dec);
  proto_frame_t f;

  /* 1. handshake */
  int ok = 0;
  for (int attempt = 0; attempt < 6 && !ok; attempt++) {
    send_hello();
    ok = recv_frame(PROTO_MCU_HELLO, 0.5, &f);
  }
  if (!ok) { printf("FAIL: no McuHello\n"); return 1; }
  proto_mcu_hello_t h = f.u.mcu_hello;
  printf("McuHello: v%u fw 0x%04x pi_period %u us, %u periods, watchdog %u\n", h.protocol_version,
         h.firmware_version, h.pi_period_us, h.max_periods, h.watchdog_cycles);
  CHECK(h.protocol_version == PROTOCOL_VERSION && h.pi_period_us == 33000 && h.max_periods == 13 && h.watchdog_cycles == 2, "hello fields");
  printf("McuHello: %u counts per wheel turn, R %u um, 2L %u um, turn sign %d\n", h.counts_per_wheel_rev,
         h.wheel_radius_um, h.wheel_separation_um, h.turn_sign);
  CHECK(h.counts_per_wheel_rev == 576 && h.wheel_radius_um == 34000 && h.wheel_separation_um == 147000 &&
        h.turn_sign == PROTO_TURN_SIGN_CCW, "hello robot facts");
  expect_tel(&f, "stopped");
  CHECK(f.u.telemetry.status & PROTO_ST_STOPPED, "STOPPED before any Setpoint (status 0x%02x)", f.u.telemetry.status);
  CHECK(f.u.telemetry.n_periods == 13, "13 periods");
  /* This cycle's lag as scheduled: 51 ms minus how late the last period's end was handled. */
  CHECK(f.u.telemetry.lag_us > 50000 && f.u.telemetry.lag_us <= 51000, "lag_us %u ~ 51000", f.u.telemetry.lag_us);

  /* 2. closed loop */
  uint16_t sent = send_setpoint(3000, 3000);
  int in_tol = 0;
  long sum_r = 0, sum_l = 0;
  proto_telemetry_t prev;
  int have_prev = 0;
  for (int k = 0; k < 10; k++) {
    expect_tel(&f, "driving");
    proto_telemetry_t *t = &f.u.telemetry;
    if (have_prev) {
      /* counts of the 13 periods, back from mrad/s: n = w * T * 576 / 2pi */
      double per_r = 0, per_l = 0;
      for (int i = 0; i < t->n_periods; i++) { per_r += t->period[i].right; per_l += t->period[i].left; }
      per_r *= 1e-3 * 0.033 * 576 / 6.283185307; per_l *= 1e-3 * 0.033 * 576 / 6.283185307;
      int32_t dr = (int32_t)((uint32_t)t->count_right - (uint32_t)prev.count_right);
      int32_t dl = (int32_t)((uint32_t)t->count_left - (uint32_t)prev.count_left);
      CHECK(t->cycle - prev.cycle == 1, "cycle %u after %u", t->cycle, prev.cycle);
      CHECK(dr >= per_r - 0.5 && dl >= per_l - 0.5 && dr <= per_r * 1.3 + 5 && dl <= per_l * 1.3 + 5,
            "counts: +%d/+%d over a cycle whose periods hold %.1f/%.1f", dr, dl, per_r, per_l);
      if (k == 9) printf("counts: +%d/+%d over cycle %u, its 13 periods hold %.0f/%.0f (the lag the rest)\n", dr, dl, t->cycle, per_r, per_l);
    }
    prev = *t;
    have_prev = 1;
    CHECK(t->last_setpoint_seq == sent, "echo seq %u want %u", t->last_setpoint_seq, sent);
    CHECK(!(t->status & (PROTO_ST_STOPPED | PROTO_ST_WATCHDOG_TRIPPED | PROTO_ST_FAULT)), "status 0x%02x while driving", t->status);
    CHECK(t->setpoint.right == 3000 && t->setpoint.left == 3000, "setpoint in force");
    printf("cycle %u status 0x%02x periods r/l:", t->cycle, t->status);
    for (int i = 0; i < t->n_periods; i += 4) printf(" %d/%d", t->period[i].right, t->period[i].left);
    printf("\n");
    if (k >= 6) {
      for (int i = 0; i < t->n_periods; i++)
      {
        if (abs(t->period[i].right - 3000) <= 992 && abs(t->period[i].left - 3000) <= 992) in_tol++;
        sum_r += t->period[i].right; sum_l += t->period[i].left;
      }
    }
    sent = send_setpoint(3000, 3000);
  }
  /* One count is 330.6 mrad/s per 33 ms: single periods jitter by +-1..3
   * counts (quantisation + PI limit cycle); the mean must be on target. */
  CHECK(in_tol == 4 * 13, "tracking: %d of 52 periods within 3 counts of 3000 mrad/s", in_tol);
  CHECK(labs(sum_r - 52 * 3000) <= 52 * 100 && labs(sum_l - 52 * 3000) <= 52 * 100,
        "tracking: mean over 52 periods r %ld l %ld mrad/s, want 3000 +- 100", sum_r / 52, sum_l / 52);
  printf("tracking: mean of cycles 7-10: right %ld, left %ld mrad/s (setpoint 3000)\n", sum_r / 52, sum_l / 52);

  /* 3. silent host -> watchdog. The Setpoint just sent is latched at cycle c. */
  expect_tel(&f, "latch");
  uint32_t c = f.u.telemetry.cycle;
  CHECK(f.u.telemetry.last_setpoint_seq == sent && !(f.u.telemetry.status & PROTO_ST_WATCHDOG_TRIPPED), "cycle c drives");
  expect_tel(&f, "c+1");
  CHECK(f.u.telemetry.cycle == c + 1 && !(f.u.telemetry.status & (PROTO_ST_WATCHDOG_TRIPPED | PROTO_ST_STOPPED)) &&
        f.u.telemetry.setpoint.right == 3000, "cycle c+1 still drives (status 0x%02x)", f.u.telemetry.status);
  expect_tel(&f, "c+2");
  CHECK(f.u.telemetry.cycle == c + 2 && (f.u.telemetry.status & (PROTO_ST_WATCHDOG_TRIPPED | PROTO_ST_STOPPED)) ==
        (PROTO_ST_WATCHDOG_TRIPPED | PROTO_ST_STOPPED) && f.u.telemetry.setpoint.right == 0 && f.u.telemetry.setpoint.left == 0,
        "cycle c+2 tripped (cycle %u status 0x%02x)", f.u.telemetry.cycle, f.u.telemetry.status);
  printf("watchdog: cycle %u status 0x%02x, first/last period r %d .. %d\n", f.u.telemetry.cycle, f.u.telemetry.status,
         f.u.telemetry.period[0].right, f.u.telemetry.period[12].right);
  expect_tel(&f, "c+3");
  int zeros = 0;
  for (int i = 0; i < f.u.telemetry.n_periods; i++) zeros += f.u.telemetry.period[i].right == 0 && f.u.telemetry.period[i].left == 0;
  CHECK(zeros == 13 && (f.u.telemetry.status & PROTO_ST_WATCHDOG_TRIPPED), "cycle c+3: wheels stopped (%d/13 zero periods)", zeros);

  /* 4. recovery, then Stop */
  sent = send_setpoint(2000, -2000);
  expect_tel(&f, "recover");
  CHECK(f.u.telemetry.last_setpoint_seq == sent && !(f.u.telemetry.status & (PROTO_ST_WATCHDOG_TRIPPED | PROTO_ST_STOPPED)) &&
        f.u.telemetry.setpoint.right == 2000 && f.u.telemetry.setpoint.left == -2000, "recovered (status 0x%02x)", f.u.telemetry.status);
  uint16_t stop = send_stop();
  expect_tel(&f, "stop");
  CHECK(f.u.telemetry.last_setpoint_seq == stop && (f.u.telemetry.status & PROTO_ST_STOPPED), "Stop applied immediately");

  if (gaps) printf("Telemetry arrival interval at the host: mean %.1f ms, min %.1f, max %.1f (%d)\n", gap_sum / gaps * 1e3, gap_min * 1e3, gap_max * 1e3, gaps);
  printf("decoder: %u frames ok, %u bad crc\n", dec.frames_ok, dec.errors[PROTO_ERR_BAD_CRC]);
  printf("%s\n", failures ? "hil_host: FAILED" : "hil_host: PASSED");
  return failures ? 1 : 0;
}
