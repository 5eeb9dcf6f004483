/*
 * apfnav_sim.c -- hardware-in-the-loop runner for the APF-nav firmware.
 *
 * Runs the real firmware ELF (firmware/build/apfnav_mega.elf) on simavr as an
 * atmega2560 at 16 MHz, paced to wall-clock time, with
 *   - UART0 on a pseudo-terminal (simavr's uart_pty part) and a symlink to
 *     its slave at --pty-link, so the host's serial-io opens it like a board;
 *   - the two motors and the robot simulated in closed loop: every 100 us of
 *     AVR time the runner reads the PWM duty (timer 3/4 compare registers, or
 *     the pin level when analogWrite() switched the pin to plain 0/255) and
 *     the direction pins, steps the motor model (dead zone 40/255, first
 *     order tau 60 ms, 12 rad/s at full PWM), integrates the pose
 *     (R = 0.034 m, 2L = 0.147 m) and drives quadrature edges into the
 *     encoder pins, which fire the firmware's external interrupts;
 *   - the true pose written per cycle to --truth as `cycle x_m y_m theta_rad`
 *     (the cycle number is the one of the MCU's own Telemetry frame, decoded
 *     from the UART0 output with the firmware's protocol.c);
 *   - measurements for the HIL test in --stats (JSON, rewritten every second
 *     and at exit): PI period from the firmware's PI_TICK_PIN, UART byte
 *     spacing, real-time lag of the emulation, host frames seen, motor state.
 *
 * The model is the one of processes/sim-robot (motor.rs, encoder.rs, robot.rs)
 * without noise. Exit with SIGTERM/SIGINT (or --max-seconds).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <libgen.h>
#include <limits.h>

#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_core.h"
#include "sim_irq.h"
#include "sim_cycle_timers.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "parts/uart_pty.h"

#include "config.h"
#include "protocol.h"

#define F_CPU_HZ 16000000ULL
#define PHYS_STEP_CYCLES 1600u /* 100 us */

/* atmega2560 data-space addresses (avr/iomxx0_1.h; IO8 + 0x20). */
#define A_PORTG 0x34
#define A_PORTH 0x102
#define A_PORTB 0x25
#define A_TCCR1A 0x80
#define A_OCR1AL 0x88
#define A_TCCR4A 0xA0
#define A_OCR4AL 0xA8
#define COM_A1 0x80

/* Robot model (processes/sim-robot defaults). */
static const double SPEED_FULL = 12.0, TAU = 0.060, DEAD = 40.0, PWM_FULL = 255.0;
static const double WHEEL_R = 0.034, WHEEL_SEP = 0.147;
static const double CPR = COUNTS_PER_WHEEL_REV;

typedef struct {
  double speed, angle;  /* rad/s, rad (wheel) */
  long emitted;         /* encoder count currently presented on the pins */
  int pwm;              /* signed, as read from the AVR */
  avr_irq_t *pin_a, *pin_b;
} wheel_t;

static avr_t *avr;
static uart_pty_t pty;
static wheel_t right_w, left_w;
static double pose_x, pose_y, pose_th;
static volatile sig_atomic_t quit = 0;
static FILE *truth;
static const char *stats_path, *pty_link;
static struct timespec wall0;

/* ---- measurements */
typedef struct { unsigned long n; double sum, min, max; } stat_t;
static void stat_add(stat_t *s, double v) {
  if (s->n == 0 || v < s->min) s->min = v;
  if (s->n == 0 || v > s->max) s->max = v;
  s->sum += v; s->n++;
}
static stat_t pi_period_us, pi_period_wall_us, lag_gap_us, byte_gap_us, frame_wall_us, behind_ms;
static uint64_t last_tick_cycle, last_byte_cycle;
static double last_tick_wall, frame_start_wall;
static int in_frame;
static proto_decoder_t mcu_dec, host_dec;
static proto_frame_t mcu_frame, host_frame;
static unsigned long telemetry_frames, mcu_hellos, host_frames[4], mcu_bad, host_bad;
static uint32_t last_cycle, last_status;
static int16_t last_setpoint_r, last_setpoint_l, last_meas_r, last_meas_l;
static double max_behind_s;
/* Resets: boot McuHellos (seq 0) seen, when the last came, and the largest
 * |PWM| the motors had before it and since it (the stall test: on before a
 * watchdog reset, off after it until a Setpoint). */
static unsigned long boot_hellos;
static double last_boot_sim_s;
static int pwm_max_before_boot, pwm_max_since_boot;

static double wall_now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (t.tv_sec - wall0.tv_sec) + (t.tv_nsec - wall0.tv_nsec) * 1e-9;
}
static double sim_now(void) { return (double)avr->cycle / F_CPU_HZ; }

/* ---- motor + robot */
static double steady(int pwm) {
  double m = fabs((double)pwm);
  if (m > PWM_FULL) m = PWM_FULL;
  if (m <= DEAD) return 0.0;
  return (pwm < 0 ? -1.0 : 1.0) * (m - DEAD) / (PWM_FULL - DEAD) * SPEED_FULL;
}

static int read_pwm(uint16_t tccr, uint16_t ocr, uint16_t port, int pwm_bit, uint16_t dport, int dir_bit) {
  /* analogWrite(): 1..254 connects the compare output (COMnA1); 0 and 255 are
   * plain digitalWrite()s of the pin. */
  int duty = (avr->data[tccr] & COM_A1) ? avr->data[ocr] : ((avr->data[port] >> pwm_bit) & 1) * 255;
  int fwd = (avr->data[dport] >> dir_bit) & 1;
  return fwd ? duty : -duty;
}

static void quad_set(wheel_t *w, long count) {
  /* Forward = A leads B: (A,B) = 11, 01, 00, 10 for count mod 4 (the
   * sequence 00, 10, 11, 01 started at 11, so that count 0 matches the idle
   * level of the firmware's pull-ups, which simavr applies to the pins). */
  static const uint8_t A[4] = {1, 0, 0, 1}, B[4] = {1, 1, 0, 0};
  int s = (int)(count & 3);
  avr_raise_irq(w->pin_a, A[s]);
  avr_raise_irq(w->pin_b, B[s]);
}

static void wheel_step(wheel_t *w, double dt) {
  double alpha = 1.0 - exp(-dt / TAU);
  w->speed += alpha * (steady(w->pwm) - w->speed);
  w->angle += w->speed * dt;
  /* One edge per step at most: at 12 rad/s that is 0.11 edges per 100 us, so
   * this never falls behind; it keeps the two pins from changing at once. */
  long target = (long)floor(w->angle / (2 * M_PI) * CPR);
  if (target > w->emitted) quad_set(w, ++w->emitted);
  else if (target < w->emitted) quad_set(w, --w->emitted);
}

static avr_cycle_count_t physics(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a; (void)param;
  const double dt = (double)PHYS_STEP_CYCLES / F_CPU_HZ;
  right_w.pwm = read_pwm(A_TCCR1A, A_OCR1AL, A_PORTB, 5, A_PORTG, 5);
  left_w.pwm = read_pwm(A_TCCR4A, A_OCR4AL, A_PORTH, 3, A_PORTH, 4);
  int m = abs(right_w.pwm) > abs(left_w.pwm) ? abs(right_w.pwm) : abs(left_w.pwm);
  if (m > pwm_max_since_boot) pwm_max_since_boot = m;
  wheel_step(&right_w, dt);
  wheel_step(&left_w, dt);
  double v = WHEEL_R * (right_w.speed + left_w.speed) / 2;
  double om = WHEEL_R * (right_w.speed - left_w.speed) / WHEEL_SEP;
  double mid = pose_th + 0.5 * om * dt;
  pose_x += v * dt * cos(mid);
  pose_y += v * dt * sin(mid);
  pose_th = atan2(sin(pose_th + om * dt), cos(pose_th + om * dt));
  return when + PHYS_STEP_CYCLES;
}

/* ---- hooks */
static void pi_tick_hook(avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq; (void)value; (void)param;
  double w = wall_now();
  static int ticks = 0;
  /* The first toggles are pinMode() and the first cycle start: no interval. */
  if (++ticks > 2) {
    double us = (double)(avr->cycle - last_tick_cycle) * 1e6 / F_CPU_HZ;
    /* Boundaries 33 ms apart inside a cycle; the 51 ms lag is the other gap. */
    if (us < 42000) { stat_add(&pi_period_us, us); stat_add(&pi_period_wall_us, (w - last_tick_wall) * 1e6); }
    else stat_add(&lag_gap_us, us);
  }
  last_tick_cycle = avr->cycle;
  last_tick_wall = w;
}

static void uart_out_hook(avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq; (void)param;
  uint8_t b = (uint8_t)value;
  double w = wall_now();
  if (in_frame) stat_add(&byte_gap_us, (double)(avr->cycle - last_byte_cycle) * 1e6 / F_CPU_HZ);
  else frame_start_wall = w;
  last_byte_cycle = avr->cycle;
  in_frame = b != 0;
  int r = proto_decoder_push(&mcu_dec, b, &mcu_frame);
  if (b == 0 && r != 0) stat_add(&frame_wall_us, (w - frame_start_wall) * 1e6);
  if (r < 0) mcu_bad++;
  if (r != 1) return;
  if (mcu_frame.type == PROTO_MCU_HELLO) mcu_hellos++;
  if (mcu_frame.type == PROTO_MCU_HELLO && mcu_frame.seq == 0) {
    boot_hellos++;
    last_boot_sim_s = sim_now();
    if (pwm_max_since_boot > pwm_max_before_boot) pwm_max_before_boot = pwm_max_since_boot;
    pwm_max_since_boot = 0;
  }
  if (mcu_frame.type != PROTO_TELEMETRY) return;
  const proto_telemetry_t *t = &mcu_frame.u.telemetry;
  telemetry_frames++;
  last_cycle = t->cycle;
  last_status = t->status;
  last_setpoint_r = t->setpoint.right;
  last_setpoint_l = t->setpoint.left;
  if (t->n_periods) { last_meas_r = t->period[t->n_periods - 1].right; last_meas_l = t->period[t->n_periods - 1].left; }
  if (truth) {
    fprintf(truth, "%u %.9f %.9f %.9f\n", t->cycle, pose_x, pose_y, pose_th);
    fflush(truth);
  }
}

static void uart_in_hook(avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq; (void)param;
  int r = proto_decoder_push(&host_dec, (uint8_t)value, &host_frame);
  if (r < 0) host_bad++;
  if (r == 1 && host_frame.type >= 1 && host_frame.type <= 3) host_frames[host_frame.type]++;
}

/* ---- stats */
static void put_stat(FILE *f, const char *name, const stat_t *s, const char *end) {
  fprintf(f, "  \"%s\": {\"n\": %lu, \"mean\": %.3f, \"min\": %.3f, \"max\": %.3f}%s\n", name, s->n,
          s->n ? s->sum / s->n : 0.0, s->min, s->max, end);
}

static void write_stats(void) {
  if (!stats_path) return;
  char tmp[PATH_MAX];
  snprintf(tmp, sizeof tmp, "%s.tmp", stats_path);
  FILE *f = fopen(tmp, "w");
  if (!f) return;
  double w = wall_now(), s = sim_now();
  fprintf(f, "{\n  \"sim_s\": %.6f,\n  \"wall_s\": %.6f,\n  \"max_behind_wall_ms\": %.3f,\n", s, w, max_behind_s * 1e3);
  put_stat(f, "pi_period_us", &pi_period_us, ",");
  put_stat(f, "pi_period_wall_us", &pi_period_wall_us, ",");
  put_stat(f, "lag_gap_us", &lag_gap_us, ",");
  put_stat(f, "uart_byte_gap_us", &byte_gap_us, ",");
  put_stat(f, "uart_frame_wall_us", &frame_wall_us, ",");
  fprintf(f, "  \"mcu_hellos\": %lu,\n  \"telemetry_frames\": %lu,\n  \"mcu_bad_frames\": %lu,\n", mcu_hellos,
          telemetry_frames, mcu_bad);
  fprintf(f, "  \"boot_hellos\": %lu,\n  \"last_boot_sim_s\": %.6f,\n  \"pwm_max_before_last_boot\": %d,\n"
          "  \"pwm_max_since_last_boot\": %d,\n", boot_hellos, last_boot_sim_s, pwm_max_before_boot,
          pwm_max_since_boot);
  fprintf(f, "  \"host_hellos\": %lu,\n  \"host_setpoints\": %lu,\n  \"host_stops\": %lu,\n  \"host_bad_frames\": %lu,\n",
          host_frames[1], host_frames[2], host_frames[3], host_bad);
  fprintf(f, "  \"last_cycle\": %u,\n  \"last_status\": %u,\n  \"last_setpoint\": [%d, %d],\n  \"last_measured\": [%d, %d],\n",
          last_cycle, last_status, last_setpoint_r, last_setpoint_l, last_meas_r, last_meas_l);
  fprintf(f, "  \"pwm\": [%d, %d],\n  \"wheel_rad_s\": [%.4f, %.4f],\n  \"encoder_counts\": [%ld, %ld],\n",
          right_w.pwm, left_w.pwm, right_w.speed, left_w.speed, right_w.emitted, left_w.emitted);
  fprintf(f, "  \"pose\": [%.6f, %.6f, %.6f]\n}\n", pose_x, pose_y, pose_th);
  fclose(f);
  rename(tmp, stats_path);
}

static void on_signal(int sig) {
  (void)sig;
  if (quit) _exit(1); /* second signal: give up at once */
  quit = 1;
}

static void usage(const char *argv0) {
  fprintf(stderr,
          "usage: %s --pty-link PATH [--elf FILE] [--truth FILE] [--stats FILE] [--max-seconds S]\n"
          "  --pty-link PATH   symlink to create to the UART0 pseudo-terminal (removed at exit)\n"
          "  --elf FILE        firmware (default: apfnav_mega.elf next to this program)\n"
          "  --truth FILE      true pose per MCU cycle: `cycle x_m y_m theta_rad`\n"
          "  --stats FILE      JSON measurements, rewritten every second and at exit\n"
          "  --max-seconds S   stop after S seconds of emulated time\n",
          argv0);
  exit(2);
}

int main(int argc, char **argv) {
  char elf_default[PATH_MAX];
  const char *elf = NULL, *truth_path = NULL;
  double max_seconds = 0;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    const char *v = i + 1 < argc ? argv[i + 1] : NULL;
    if (!strcmp(a, "--pty-link") && v) { pty_link = v; i++; }
    else if (!strcmp(a, "--elf") && v) { elf = v; i++; }
    else if (!strcmp(a, "--truth") && v) { truth_path = v; i++; }
    else if (!strcmp(a, "--stats") && v) { stats_path = v; i++; }
    else if (!strcmp(a, "--max-seconds") && v) { max_seconds = atof(v); i++; }
    else usage(argv[0]);
  }
  if (!pty_link) usage(argv[0]);
  if (!elf) {
    char self[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n < 0) { perror("readlink /proc/self/exe"); return 1; }
    self[n] = 0;
    snprintf(elf_default, sizeof elf_default, "%s/apfnav_mega.elf", dirname(self));
    elf = elf_default;
  }

  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(elf, &fw) != 0) { fprintf(stderr, "apfnav-sim: cannot read firmware %s\n", elf); return 1; }
  strcpy(fw.mmcu, "atmega2560");
  fw.frequency = F_CPU_HZ;
  avr = avr_make_mcu_by_name(fw.mmcu);
  if (!avr) { fprintf(stderr, "apfnav-sim: simavr has no atmega2560\n"); return 1; }
  avr_init(avr);
  avr_load_firmware(avr, &fw);
  avr->frequency = F_CPU_HZ;
  /* LOG_ERROR: simavr 1.6 warns "avr_timer_write_ocr mode 0 UNSUPPORTED" on
   * every OCR write of the mega's 16-bit timers; the runner reads OCR itself. */
  avr->log = LOG_ERROR;

  if (truth_path && !(truth = fopen(truth_path, "w"))) {
    fprintf(stderr, "apfnav-sim: creating truth file %s: %s\n", truth_path, strerror(errno));
    return 1;
  }
  proto_decoder_init(&mcu_dec);
  proto_decoder_init(&host_dec);

  /* Encoder pins (config.h): right A/B = pins 2/3 = PE4/PE5, left A/B =
   * pins 18/19 = PD3/PD2. Start at count 0 = both high. */
  right_w.pin_a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 4);
  right_w.pin_b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 5);
  left_w.pin_a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 3);
  left_w.pin_b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
  quad_set(&right_w, 0);
  quad_set(&left_w, 0);

  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 7), pi_tick_hook, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_out_hook, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), uart_in_hook, NULL);
  avr_cycle_timer_register(avr, PHYS_STEP_CYCLES, physics, NULL);

  uart_pty_init(avr, &pty);
  uart_pty_connect(&pty, '0');
  unlink(pty_link);
  if (symlink(pty.pty.slavename, pty_link) != 0) {
    fprintf(stderr, "apfnav-sim: symlink %s -> %s: %s\n", pty_link, pty.pty.slavename, strerror(errno));
    return 1;
  }
  fprintf(stderr, "apfnav-sim: %s on atmega2560 @ 16 MHz, UART0 at %s -> %s\n", elf, pty_link, pty.pty.slavename);

  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  signal(SIGPIPE, SIG_IGN);
  clock_gettime(CLOCK_MONOTONIC, &wall0);

  /* Pace to wall time: every 1 ms of AVR time, sleep off any lead. */
  const uint64_t check_every = F_CPU_HZ / 1000;
  uint64_t next_check = check_every;
  double next_stats = 1.0;
  int rc = 0;
  while (!quit) {
    int st = avr_run(avr);
    if (st == cpu_Done || st == cpu_Crashed) {
      fprintf(stderr, "apfnav-sim: AVR stopped (state %d) at %.3f s\n", st, sim_now());
      rc = 1;
      break;
    }
    if (avr->cycle < next_check) continue;
    next_check += check_every;
    double s = sim_now(), w = wall_now();
    double lead = s - w;
    if (lead > 0.0005) {
      struct timespec ts = {0, (long)(lead * 1e9)};
      nanosleep(&ts, NULL);
    } else if (-lead > max_behind_s && w > 0.5) {
      max_behind_s = -lead;
    }
    if (w >= next_stats) {
      next_stats += 1.0;
      stat_add(&behind_ms, lead < 0 ? -lead * 1e3 : 0);
      write_stats();
    }
    if (max_seconds > 0 && s >= max_seconds) break;
  }
  write_stats();
  if (truth) fclose(truth);
  /* No uart_pty_stop(): in simavr 1.6 it joins a thread blocked in select()
   * and can hang; the thread ends with the process. */
  unlink(pty_link);
  /* uart_pty also made /tmp/simavr-uart0; remove it only if it is ours. */
  char target[128];
  ssize_t tn = readlink("/tmp/simavr-uart0", target, sizeof target - 1);
  if (tn > 0) { target[tn] = 0; if (!strcmp(target, pty.pty.slavename)) unlink("/tmp/simavr-uart0"); }
  fflush(NULL);
  _exit(rc);
}
