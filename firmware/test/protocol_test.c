/*
 * protocol_test.c -- the firmware's protocol.c against the Rust crate's
 * byte-exact test vectors (contracts/link-protocol/test-vectors.json).
 *
 * For every vector: the frame its description names is built here as a C
 * struct, encoded with proto_encode() and compared byte for byte with the
 * JSON's hex; then the JSON bytes are fed one at a time through the
 * firmware's byte decoder and must come back as exactly that struct. A vector
 * in the JSON that this file does not know fails the test, so new vectors
 * cannot be skipped silently. Plus: the CRC check value, the worked examples
 * of protocol.md section 11, each receiver error in validation order, and the
 * sequence-number rules of section 6.
 *
 * Exit status 0 = all passed, 1 = some failed.
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "protocol.h"
#include "test_vectors.h"

static int failures = 0, checks = 0;
#define CHECK(cond, ...) do { checks++; if (!(cond)) { failures++; \
  printf("FAIL %s:%d: ", __FILE__, __LINE__); printf(__VA_ARGS__); printf("\n"); } } while (0)

static void hexdump(const char *label, const uint8_t *b, size_t n) {
  printf("  %-9s", label);
  for (size_t i = 0; i < n; i++) printf("%02x", b[i]);
  printf("\n");
}

/* The frames the vectors describe (see each vector's "description"). */
static int expected_frame(const char *name, proto_frame_t *f) {
  memset(f, 0, sizeof *f);
  if (!strcmp(name, "host_hello")) {
    f->type = PROTO_HOST_HELLO; f->seq = 0; f->u.host_hello.protocol_version = 4;
  } else if (!strcmp(name, "mcu_hello")) {
    f->type = PROTO_MCU_HELLO; f->seq = 0;
    f->u.mcu_hello = (proto_mcu_hello_t){4, 0x0102, 33000, 13, 2, 576, 34000, 147000, PROTO_TURN_SIGN_CCW};
  } else if (!strcmp(name, "setpoint")) {
    f->type = PROTO_SETPOINT; f->seq = 0x1234; f->u.setpoint = (proto_setpoint_t){1500, -1500, 41};
  } else if (!strcmp(name, "stop")) {
    f->type = PROTO_STOP; f->seq = 0x0100;
  } else if (!strcmp(name, "telemetry_3_periods")) {
    proto_telemetry_t *t = &f->u.telemetry;
    f->type = PROTO_TELEMETRY; f->seq = 7;
    t->tick_ms = 123456; t->cycle = 42; t->lag_us = 90000; t->status = PROTO_ST_SATURATED_LEFT;
    t->last_setpoint_seq = 41; t->setpoint = (proto_speeds_t){1500, -1500}; t->n_periods = 3;
    t->count_right = 123456; t->count_left = -654321;
    t->period[0] = (proto_speeds_t){1480, -1510};
    t->period[1] = (proto_speeds_t){1502, -1499};
    t->period[2] = (proto_speeds_t){0, -32768};
  } else if (!strcmp(name, "telemetry_stopped")) {
    proto_telemetry_t *t = &f->u.telemetry;
    f->type = PROTO_TELEMETRY; f->seq = 65535;
    t->status = PROTO_ST_WATCHDOG_TRIPPED | PROTO_ST_STOPPED;
  } else if (!strcmp(name, "telemetry_13_periods")) {
    proto_telemetry_t *t = &f->u.telemetry;
    f->type = PROTO_TELEMETRY; f->seq = 0xFFFE;
    t->tick_ms = 4294967295u; t->cycle = 100000; t->lag_us = 90000; t->status = 0;
    t->last_setpoint_seq = (uint16_t)(99999 % 65536); t->setpoint = (proto_speeds_t){2000, 1000};
    t->count_right = INT32_MAX; t->count_left = INT32_MIN;
    t->n_periods = 13;
    for (int i = 0; i < 13; i++) t->period[i] = (proto_speeds_t){(int16_t)(1990 + i), (int16_t)(1010 - i)};
  } else {
    return 0;
  }
  return 1;
}

static int frames_equal(const proto_frame_t *a, const proto_frame_t *b) {
  if (a->type != b->type || a->seq != b->seq) return 0;
  switch (a->type) {
    case PROTO_HOST_HELLO: return a->u.host_hello.protocol_version == b->u.host_hello.protocol_version;
    case PROTO_SETPOINT: return a->u.setpoint.right == b->u.setpoint.right && a->u.setpoint.left == b->u.setpoint.left &&
                               a->u.setpoint.answers_cycle == b->u.setpoint.answers_cycle;
    case PROTO_STOP: return 1;
    case PROTO_MCU_HELLO: {
      const proto_mcu_hello_t *x = &a->u.mcu_hello, *y = &b->u.mcu_hello;
      return x->protocol_version == y->protocol_version && x->firmware_version == y->firmware_version &&
             x->pi_period_us == y->pi_period_us && x->max_periods == y->max_periods &&
             x->watchdog_cycles == y->watchdog_cycles && x->counts_per_wheel_rev == y->counts_per_wheel_rev &&
             x->wheel_radius_um == y->wheel_radius_um && x->wheel_separation_um == y->wheel_separation_um &&
             x->turn_sign == y->turn_sign;
    }
    case PROTO_TELEMETRY: {
      const proto_telemetry_t *x = &a->u.telemetry, *y = &b->u.telemetry;
      if (x->tick_ms != y->tick_ms || x->cycle != y->cycle || x->lag_us != y->lag_us || x->status != y->status ||
          x->last_setpoint_seq != y->last_setpoint_seq || x->setpoint.right != y->setpoint.right ||
          x->setpoint.left != y->setpoint.left || x->count_right != y->count_right ||
          x->count_left != y->count_left || x->n_periods != y->n_periods) return 0;
      for (int i = 0; i < x->n_periods; i++)
        if (x->period[i].right != y->period[i].right || x->period[i].left != y->period[i].left) return 0;
      return 1;
    }
  }
  return 0;
}

/* Feeds bytes through a fresh decoder; returns the last push result. */
static int feed(proto_decoder_t *d, const uint8_t *b, size_t n, proto_frame_t *f, int *n_results) {
  int last = 0;
  *n_results = 0;
  for (size_t i = 0; i < n; i++) {
    int r = proto_decoder_push(d, b[i], f);
    if (r != 0) { last = r; (*n_results)++; }
  }
  return last;
}

static void test_vectors(void) {
  for (int i = 0; i < N_TEST_VECTORS; i++) {
    const test_vector_t *v = &TEST_VECTORS[i];
    proto_frame_t want, got;
    int known = expected_frame(v->name, &want);
    CHECK(known, "vector %s is not known to protocol_test.c: add it", v->name);
    if (!known) continue;
    uint8_t out[PROTO_MAX_FRAME_LEN];
    size_t n = proto_encode(&want, out);
    int same = n == v->len && memcmp(out, v->bytes, n) == 0;
    CHECK(same, "encode %s differs (%s)", v->name, v->description);
    if (!same) { hexdump("expected", v->bytes, v->len); hexdump("got", out, n); }
    /* Wire length is raw + 2: COBS adds exactly one byte (section 2). */
    CHECK(n <= PROTO_MAX_FRAME_LEN, "%s longer than MAX_FRAME_LEN", v->name);

    proto_decoder_t d;
    proto_decoder_init(&d);
    int results;
    int r = feed(&d, v->bytes, v->len, &got, &results);
    CHECK(r == 1 && results == 1, "decode %s: result %d (%d results)", v->name, r, results);
    CHECK(r == 1 && frames_equal(&want, &got), "decode %s: fields differ", v->name);
    printf("ok  %-22s %2zu bytes on the wire\n", v->name, v->len);
  }
}

static void test_crc_and_examples(void) {
  CHECK(proto_crc16((const uint8_t *)"123456789", 9) == 0x29B1, "CRC check value");
  /* protocol.md section 11 */
  const uint8_t sp_wire[] = {0x0A, 0x02, 0x34, 0x12, 0x08, 0xDC, 0x05, 0x24, 0xFA, 0x29, 0x01, 0x01,
                             0x01, 0x88, 0xAC, 0xC3, 0x83, 0x00};
  const uint8_t stop_wire[] = {0x02, 0x03, 0x02, 0x01, 0x01, 0x80, 0xE3, 0xA6, 0x80, 0x00};
  proto_frame_t f;
  uint8_t out[PROTO_MAX_FRAME_LEN];
  memset(&f, 0, sizeof f);
  f.type = PROTO_SETPOINT; f.seq = 0x1234; f.u.setpoint = (proto_setpoint_t){1500, -1500, 41};
  CHECK(proto_encode(&f, out) == sizeof sp_wire && !memcmp(out, sp_wire, sizeof sp_wire), "worked example Setpoint");
  memset(&f, 0, sizeof f);
  f.type = PROTO_STOP; f.seq = 0x0100;
  CHECK(proto_encode(&f, out) == sizeof stop_wire && !memcmp(out, stop_wire, sizeof stop_wire), "worked example Stop");
  /* 16 periods: the longest frame is exactly MAX_FRAME_LEN; 17 is refused. */
  memset(&f, 0, sizeof f);
  f.type = PROTO_TELEMETRY; f.u.telemetry.n_periods = 16;
  CHECK(proto_encode(&f, out) == PROTO_MAX_FRAME_LEN && PROTO_MAX_FRAME_LEN == 102, "16-period Telemetry is 102 bytes");
  f.u.telemetry.n_periods = 17;
  CHECK(proto_encode(&f, out) == 0, "17 periods refused");
}

static void expect_error(const char *what, const uint8_t *wire, size_t n, proto_error_t e) {
  proto_decoder_t d;
  proto_frame_t f;
  int results;
  proto_decoder_init(&d);
  int r = feed(&d, wire, n, &f, &results);
  CHECK(r == -(int)e && results == 1 && d.errors[e] == 1, "%s: got %d, want %d", what, r, -(int)e);
}

/* Frame from COBS bytes c[0..n) with a correct trailer claiming N = plen. */
static size_t wire_from_cobs(const uint8_t *c, size_t n, uint8_t plen, uint8_t *out) {
  memcpy(out, c, n);
  out[n++] = 0x80 | plen;
  uint16_t crc = proto_crc16(out, n);
  out[n++] = 0x80 | (crc & 0x7F);
  out[n++] = 0x80 | ((crc >> 7) & 0x7F);
  out[n++] = 0x80 | (crc >> 14);
  out[n++] = 0;
  return n;
}

static void test_errors(void) {
  uint8_t raw[128], wire[256];
  const uint8_t sp_wire[] = {0x0A, 0x02, 0x34, 0x12, 0x08, 0xDC, 0x05, 0x24, 0xFA, 0x29, 0x01, 0x01,
                             0x01, 0x88, 0xAC, 0xC3, 0x83, 0x00};
  size_t n;
  /* each receiver check of section 3, in order */
  memset(wire, 0x55, 110); wire[110] = 0;
  expect_error("1 oversize", wire, 111, PROTO_ERR_OVERSIZE);
  const uint8_t shortf[] = {0x05, 0x11, 0x22, 0x33, 0x44, 0x80, 0x80, 0x80, 0x00};
  expect_error("2 truncated", shortf, sizeof shortf, PROTO_ERR_TRUNCATED);
  memcpy(wire, sp_wire, sizeof sp_wire); wire[16] = 0x84;
  expect_error("3 bad trailer", wire, sizeof sp_wire, PROTO_ERR_BAD_TRAILER);
  memcpy(wire, sp_wire, sizeof sp_wire); wire[13] = 0x89;
  expect_error("4 trailer length", wire, sizeof sp_wire, PROTO_ERR_LENGTH_MISMATCH);
  memcpy(wire, sp_wire, sizeof sp_wire); wire[5] = 0xDD;
  expect_error("5 bad CRC", wire, sizeof sp_wire, PROTO_ERR_BAD_CRC);
  memcpy(wire, sp_wire, sizeof sp_wire); wire[0] = 0x0F; /* code byte: CRC recomputed below */
  n = wire_from_cobs(wire, 13, 8, raw);
  expect_error("6 bad COBS", raw, n, PROTO_ERR_BAD_COBS);
  /* header len 5 while the frame carries 4 payload bytes */
  memcpy(raw, (const uint8_t[]){0x02, 0x01, 0x01, 0x05, 1, 2, 3, 4}, 8);
  n = proto_cobs_encode(raw, 8, wire);
  n = wire_from_cobs(wire, n, 4, raw);
  expect_error("7 header length", raw, n, PROTO_ERR_LENGTH_MISMATCH);
  memcpy(raw, (const uint8_t[]){0x42, 0x01, 0x01, 0x00}, 4);
  n = proto_frame_encode(raw, 4, wire);
  expect_error("8 unknown type", wire, n, PROTO_ERR_UNKNOWN_TYPE);
  memcpy(raw, (const uint8_t[]){0x02, 0x01, 0x01, 0x03, 1, 2, 3}, 7);
  n = proto_frame_encode(raw, 7, wire);
  expect_error("9 bad payload length", wire, n, PROTO_ERR_BAD_PAYLOAD_LENGTH);
  /* Hello payloads are "at least": a longer HostHello is accepted */
  memcpy(raw, (const uint8_t[]){0x01, 0x01, 0x01, 0x03, 2, 9, 9}, 7);
  n = proto_frame_encode(raw, 7, wire);
  {
    proto_decoder_t d; proto_frame_t f; int results;
    proto_decoder_init(&d);
    CHECK(feed(&d, wire, n, &f, &results) == 1 && f.u.host_hello.protocol_version == 2, "long HostHello accepted");
  }
  /* McuHello: of this version every field is required; a shorter one of
   * another version (the 9-byte v2 Hello) is parsed, so its version can be named */
  {
    proto_decoder_t d; proto_frame_t f; int results;
    const uint8_t v2_hello[] = {0x02, 0x81, 0x01, 0x07, 0x09, 0x02, 0x02, 0x01, 0x30, 0x75, 0x01, 0x03, 0x0D, 0x02,
                                0x89, 0xDB, 0x9B, 0x80, 0x00};
    proto_decoder_init(&d);
    CHECK(feed(&d, v2_hello, sizeof v2_hello, &f, &results) == 1 && f.type == PROTO_MCU_HELLO &&
          f.u.mcu_hello.protocol_version == 2 && f.u.mcu_hello.pi_period_us == 30000 &&
          f.u.mcu_hello.counts_per_wheel_rev == 0 && f.u.mcu_hello.turn_sign == 0, "v2 McuHello parsed, version 2");
    memcpy(raw, (const uint8_t[]){0x81, 0x00, 0x00, 21, 4}, 5);
    memset(raw + 5, 1, 20);
    n = proto_frame_encode(raw, 25, wire);
    expect_error("9 v4 McuHello of 21 bytes", wire, n, PROTO_ERR_BAD_PAYLOAD_LENGTH);
    /* a v2 Telemetry (20 + 4n bytes) is not a v3 one */
    memset(raw, 0, sizeof raw);
    raw[0] = 0x82; raw[3] = 24; raw[4 + 19] = 1;
    n = proto_frame_encode(raw, 28, wire);
    expect_error("9 v2-sized Telemetry", wire, n, PROTO_ERR_BAD_PAYLOAD_LENGTH);
  }
  /* every single-byte substitution of a Setpoint frame is rejected (section 4) */
  {
    int accepted = 0;
    for (size_t p = 0; p < sizeof sp_wire; p++)
      for (int v = 0; v < 256; v++) {
        if (v == sp_wire[p]) continue;
        proto_decoder_t d; proto_frame_t f;
        proto_decoder_init(&d);
        memcpy(wire, sp_wire, sizeof sp_wire); wire[p] = (uint8_t)v;
        /* followed by a delimiter, so a corrupted delimiter still ends it */
        wire[sizeof sp_wire] = 0;
        for (size_t i = 0; i <= sizeof sp_wire; i++)
          if (proto_decoder_push(&d, wire[i], &f) == 1) accepted++;
      }
    CHECK(accepted == 0, "single-byte substitutions accepted: %d", accepted);
  }
  /* resync after oversize, and an empty frame is ignored */
  {
    proto_decoder_t d; proto_frame_t f; int results;
    proto_decoder_init(&d);
    memset(wire, 0x55, 110); wire[110] = 0;
    feed(&d, wire, 111, &f, &results);
    CHECK(proto_decoder_push(&d, 0, &f) == 0, "empty frame ignored");
    CHECK(feed(&d, sp_wire, sizeof sp_wire, &f, &results) == 1 && f.seq == 0x1234, "resync after oversize");
  }
}

/* Cumulative counts (section 5.5): wrapping i32 differences across the wrap. */
static int32_t count_delta(int32_t prev, int32_t now) { return (int32_t)((uint32_t)now - (uint32_t)prev); }
static void test_counts(void) {
  CHECK(count_delta(INT32_MAX, INT32_MIN) == 1, "count wrap forward");
  CHECK(count_delta(INT32_MIN, INT32_MAX) == -1, "count wrap backward");
  CHECK(count_delta(INT32_MAX - 4, INT32_MIN + 5) == 10, "count wrap by 10");
  CHECK((uint32_t)0 - (uint32_t)0xFFFFFFFFu == 1u, "cycle gap across the wrap");
  proto_frame_t f, g;
  uint8_t out[PROTO_MAX_FRAME_LEN];
  memset(&f, 0, sizeof f);
  f.type = PROTO_TELEMETRY; f.seq = 1;
  f.u.telemetry.count_right = -1; f.u.telemetry.count_left = INT32_MIN; f.u.telemetry.n_periods = 2;
  size_t n = proto_encode(&f, out);
  CHECK(n == 28 + 8 + 10, "2-period Telemetry is 46 bytes (%zu)", n);
  proto_decoder_t d; int results;
  proto_decoder_init(&d);
  CHECK(feed(&d, out, n, &g, &results) == 1 && g.u.telemetry.count_right == -1 &&
        g.u.telemetry.count_left == INT32_MIN, "counts round trip");
}

static void test_seq(void) {
  proto_seq_tracker_t t;
  proto_seq_reset(&t);
  CHECK(proto_seq_classify(&t, 0xFFFF) == PROTO_SEQ_NEW, "first is new");
  CHECK(proto_seq_classify(&t, 0) == PROTO_SEQ_NEW, "wraps");
  CHECK(proto_seq_classify(&t, 0) == PROTO_SEQ_DUPLICATE, "duplicate");
  CHECK(proto_seq_classify(&t, 5) == PROTO_SEQ_NEW, "gap is new");
  CHECK(proto_seq_classify(&t, 4) == PROTO_SEQ_OUT_OF_ORDER, "older");
  /* restarted peer: 3 consecutive old seqs counting up -> resync on the third */
  proto_seq_reset(&t);
  proto_seq_classify(&t, 1000);
  CHECK(proto_seq_classify(&t, 0) == PROTO_SEQ_OUT_OF_ORDER, "resync 1");
  CHECK(proto_seq_classify(&t, 1) == PROTO_SEQ_OUT_OF_ORDER, "resync 2");
  CHECK(proto_seq_classify(&t, 2) == PROTO_SEQ_RESYNC, "resync 3");
  CHECK(proto_seq_classify(&t, 3) == PROTO_SEQ_NEW, "follows new numbering");
  CHECK(proto_seq_classify(&t, 0x8003) == PROTO_SEQ_OUT_OF_ORDER, "d = 32768 is older");
}

int main(void) {
  test_vectors();
  test_crc_and_examples();
  test_errors();
  test_counts();
  test_seq();
  printf("%s: %d checks, %d failed (%d test vectors)\n", failures ? "FAILED" : "PASSED", checks, failures,
         N_TEST_VECTORS);
  return failures ? 1 : 0;
}
