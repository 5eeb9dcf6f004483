/*
 * protocol.h -- the host <-> MCU link of docs/protocol.md, version 3
 * (COBS frame + 4-byte trailer: 0x80|N and the CRC-16 of the bytes as sent).
 *
 * Plain C99, no Arduino dependency: the same file is compiled into the
 * firmware, into the host-side test (firmware/test) that checks it byte for
 * byte against contracts/link-protocol/test-vectors.json, and into the simavr
 * runner (which uses the decoder to spot Telemetry frames for its truth file).
 *
 * Nothing here allocates or blocks; the decoder eats one byte at a time so the
 * sketch can feed it straight from Serial.read().
 */
#ifndef APFNAV_PROTOCOL_H
#define APFNAV_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The protocol version this file implements (config.h's PROTOCOL_VERSION must equal it). */
#define PROTO_VERSION        4u

/* Sizes of section 2. */
#define PROTO_MAX_PERIODS    16u  /* Telemetry carries at most 16 PI periods */
#define PROTO_HEADER_LEN     4u   /* type, seq (2), len */
#define PROTO_MAX_PAYLOAD    92u  /* Telemetry with 16 periods */
#define PROTO_MAX_RAW        96u  /* header + payload, what COBS encodes */
#define PROTO_TRAILER_LEN    4u   /* 0x80|N, then the CRC in 7+7+2 bits */
#define PROTO_MIN_FRAME      9u   /* shortest frame before the delimiter */
#define PROTO_MAX_COBS       101u /* longest frame before the 0x00 delimiter */
#define PROTO_MAX_FRAME_LEN  102u /* ... and with it: size every tx buffer so */

/* Payload sizes of section 5 (version 4). */
#define PROTO_SETPOINT_LEN   8u   /* speeds, then the Telemetry cycle it answers */
/* A Setpoint latched at the start of cycle c must answer cycle c - 1 or c - 2 (section 8). */
#define PROTO_MAX_SETPOINT_AGE 2u
#define PROTO_MCU_HELLO_LEN  22u  /* at least; a shorter one of another version is parsed as far as it goes */
#define PROTO_TELEMETRY_FIXED 28u /* + 4 per period; n_periods is byte 27 */
#define PROTO_TURN_SIGN_CCW  1    /* McuHello.turn_sign: right faster than left = counter-clockwise */

/* Message types of section 5. Bit 7 set = sent by the MCU. */
#define PROTO_HOST_HELLO     0x01u
#define PROTO_SETPOINT       0x02u
#define PROTO_STOP           0x03u
#define PROTO_MCU_HELLO      0x81u
#define PROTO_TELEMETRY      0x82u

/* Telemetry.status bits (section 5.5). */
#define PROTO_ST_WATCHDOG_TRIPPED 0x01u
#define PROTO_ST_SATURATED_RIGHT  0x02u
#define PROTO_ST_SATURATED_LEFT   0x04u
#define PROTO_ST_FAULT            0x08u
#define PROTO_ST_STOPPED          0x10u

/* Wheel speeds, i16 mrad/s, always right wheel first on the wire. */
typedef struct { int16_t right; int16_t left; } proto_speeds_t;

typedef struct { uint8_t protocol_version; } proto_host_hello_t;

/* Setpoint (version 4): the speeds, and the `cycle` of the Telemetry they answer. */
typedef struct {
  int16_t  right;
  int16_t  left;
  uint32_t answers_cycle;
} proto_setpoint_t;

/* Whether a Setpoint answering `answers_cycle` may be latched at the start of cycle
 * `cycle`: 1 or 2 cycles old (wrapping arithmetic). */
static inline int proto_setpoint_fresh(uint32_t cycle, uint32_t answers_cycle) {
  uint32_t age = cycle - answers_cycle;
  return age >= 1u && age <= PROTO_MAX_SETPOINT_AGE;
}

typedef struct {
  uint8_t  protocol_version;
  uint16_t firmware_version;
  uint32_t pi_period_us;
  uint8_t  max_periods;
  uint8_t  watchdog_cycles;
  /* version 3: the facts odometry needs */
  uint32_t counts_per_wheel_rev;  /* encoder counts per wheel turn (576) */
  uint32_t wheel_radius_um;       /* R, micrometres (34000) */
  uint32_t wheel_separation_um;   /* 2L, micrometres (147000) */
  int8_t   turn_sign;             /* PROTO_TURN_SIGN_CCW */
} proto_mcu_hello_t;

typedef struct {
  uint32_t tick_ms;
  uint32_t cycle;
  uint32_t lag_us;
  uint8_t  status;
  uint16_t last_setpoint_seq;
  proto_speeds_t setpoint;
  int32_t  count_right;           /* cumulative encoder counts, wrapping, at the end of the last period */
  int32_t  count_left;
  uint8_t  n_periods;
  proto_speeds_t period[PROTO_MAX_PERIODS];
} proto_telemetry_t;

/* One decoded (or to be encoded) frame. Stop has no payload. */
typedef struct {
  uint8_t  type;
  uint16_t seq;
  union {
    proto_host_hello_t host_hello;
    proto_setpoint_t   setpoint;
    proto_mcu_hello_t  mcu_hello;
    proto_telemetry_t  telemetry;
  } u;
} proto_frame_t;

/* Why a frame was discarded: section 3, "Receiver validation order". */
typedef enum {
  PROTO_OK = 0,
  PROTO_ERR_OVERSIZE,
  PROTO_ERR_TRUNCATED,
  PROTO_ERR_BAD_TRAILER,
  PROTO_ERR_LENGTH_MISMATCH,   /* trailer length (step 4) or header len (step 7) */
  PROTO_ERR_BAD_CRC,
  PROTO_ERR_BAD_COBS,
  PROTO_ERR_UNKNOWN_TYPE,
  PROTO_ERR_BAD_PAYLOAD_LENGTH,
  PROTO_ERR_COUNT
} proto_error_t;

/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor. */
uint16_t proto_crc16(const uint8_t *p, size_t n);

/* COBS exactly as the reference code of section 2. */
size_t proto_cobs_encode(const uint8_t *in, size_t n, uint8_t *out);
int    proto_cobs_decode(const uint8_t *in, size_t n, uint8_t *out);

/* Frames a raw frame raw[0..n) (header + payload, 4 <= n <= 88): COBS,
 * trailer, delimiter into out (n + 6 bytes). Returns the bytes to send. */
size_t proto_frame_encode(const uint8_t *raw, size_t n, uint8_t *out);

/* Builds the complete wire frame (COBS bytes, trailer, 0x00 delimiter) into out, which
 * must hold PROTO_MAX_FRAME_LEN bytes. Returns the number of bytes to send, or
 * 0 if the frame cannot be encoded (unknown type, more than 16 periods). */
size_t proto_encode(const proto_frame_t *f, uint8_t *out);

/* Validates and parses the n bytes received between two delimiters (without
 * the delimiter), in the order of section 3. */
proto_error_t proto_parse(const uint8_t *cobs, size_t n, proto_frame_t *f);

/* Byte-at-a-time receiver. "seen" counts bytes since the last delimiter even
 * past the buffer, so an oversize frame is recognised and skipped whole. */
typedef struct {
  uint8_t  buf[PROTO_MAX_COBS];
  uint8_t  len;
  uint16_t seen;
  uint32_t frames_ok;
  uint32_t errors[PROTO_ERR_COUNT];   /* indexed by proto_error_t */
} proto_decoder_t;

void proto_decoder_init(proto_decoder_t *d);
/* Returns 1 when byte completed a valid frame (stored in *f), -err when it
 * completed a bad one (counted, discard it), 0 otherwise (also for empty
 * frames, which are ignored). */
int  proto_decoder_push(proto_decoder_t *d, uint8_t byte, proto_frame_t *f);

/* Sequence numbers of section 6, including the RESYNC_RUN = 3 rule. */
typedef enum { PROTO_SEQ_NEW, PROTO_SEQ_DUPLICATE, PROTO_SEQ_OUT_OF_ORDER, PROTO_SEQ_RESYNC } proto_seq_class_t;
typedef struct {
  uint8_t  has_last, has_stale, stale_run;
  uint16_t last, stale_seq;
} proto_seq_tracker_t;

void proto_seq_reset(proto_seq_tracker_t *t);
proto_seq_class_t proto_seq_classify(proto_seq_tracker_t *t, uint16_t seq);
static inline int proto_seq_is_new(proto_seq_class_t c) {
  return c == PROTO_SEQ_NEW || c == PROTO_SEQ_RESYNC;
}

#ifdef __cplusplus
}
#endif
#endif /* APFNAV_PROTOCOL_H */
