/*
 * protocol.c -- see protocol.h and docs/protocol.md (version 3). Plain C99.
 *
 * Everything is little-endian and written byte by byte, so the code gives the
 * same bytes on the 8-bit AVR and on the 64-bit host that runs the tests.
 */
#include "protocol.h"
#include <string.h>

uint16_t proto_crc16(const uint8_t *p, size_t n) {
  /* Bitwise on purpose: 16 bytes of table-free code, ~100 us for a Telemetry
   * frame on the AVR, well inside the 51 ms lag. Same step as avr-libc's
   * _crc_xmodem_update, but started from 0xFFFF (CCITT-FALSE, not XMODEM). */
  uint16_t crc = 0xFFFF;
  while (n--) {
    crc ^= (uint16_t)(*p++) << 8;
    for (uint8_t i = 0; i < 8; i++)
      crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  }
  return crc;
}

size_t proto_cobs_encode(const uint8_t *in, size_t n, uint8_t *out) {
  /* Raw frames are <= 96 bytes, so a piece never reaches 254 bytes and the
   * 0xFF code is never needed when encoding (section 2). */
  size_t code_at = 0, o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < n; i++) {
    if (in[i] == 0) { out[code_at] = code; code_at = o++; code = 1; }
    else { out[o++] = in[i]; code++; }
  }
  out[code_at] = code;
  return o;
}

int proto_cobs_decode(const uint8_t *in, size_t n, uint8_t *out) {
  size_t i = 0, o = 0;
  while (i < n) {
    uint8_t code = in[i++];
    if (code == 0 || i + code - 1 > n) return -1;
    for (uint8_t k = 1; k < code; k++) {
      if (in[i] == 0) return -1;
      out[o++] = in[i++];
    }
    if (code != 0xFF && i < n) out[o++] = 0;
  }
  return (int)o;
}

/* ------------------------------------------------ little-endian helpers */
static uint8_t *put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); return p + 2; }
static uint8_t *put32(uint8_t *p, uint32_t v) {
  p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
  return p + 4;
}
static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static uint32_t get32(const uint8_t *p) {
  return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

size_t proto_encode(const proto_frame_t *f, uint8_t *out) {
  uint8_t raw[PROTO_MAX_RAW];
  uint8_t *p = raw + PROTO_HEADER_LEN;
  raw[0] = f->type;
  put16(raw + 1, f->seq);
  switch (f->type) {
    case PROTO_HOST_HELLO:
      *p++ = f->u.host_hello.protocol_version;
      break;
    case PROTO_SETPOINT:
      p = put16(p, (uint16_t)f->u.setpoint.right);
      p = put16(p, (uint16_t)f->u.setpoint.left);
      p = put32(p, f->u.setpoint.answers_cycle);
      break;
    case PROTO_STOP:
      break;
    case PROTO_MCU_HELLO: {
      const proto_mcu_hello_t *h = &f->u.mcu_hello;
      *p++ = h->protocol_version;
      p = put16(p, h->firmware_version);
      p = put32(p, h->pi_period_us);
      *p++ = h->max_periods;
      *p++ = h->watchdog_cycles;
      p = put32(p, h->counts_per_wheel_rev);
      p = put32(p, h->wheel_radius_um);
      p = put32(p, h->wheel_separation_um);
      *p++ = (uint8_t)h->turn_sign;
      break;
    }
    case PROTO_TELEMETRY: {
      const proto_telemetry_t *t = &f->u.telemetry;
      if (t->n_periods > PROTO_MAX_PERIODS) return 0;
      p = put32(p, t->tick_ms);
      p = put32(p, t->cycle);
      p = put32(p, t->lag_us);
      *p++ = t->status;
      p = put16(p, t->last_setpoint_seq);
      p = put16(p, (uint16_t)t->setpoint.right);
      p = put16(p, (uint16_t)t->setpoint.left);
      p = put32(p, (uint32_t)t->count_right);
      p = put32(p, (uint32_t)t->count_left);
      *p++ = t->n_periods;
      for (uint8_t i = 0; i < t->n_periods; i++) {
        p = put16(p, (uint16_t)t->period[i].right);
        p = put16(p, (uint16_t)t->period[i].left);
      }
      break;
    }
    default:
      return 0;
  }
  size_t n = (size_t)(p - raw);
  raw[3] = (uint8_t)(n - PROTO_HEADER_LEN);
  return proto_frame_encode(raw, n, out);
}

size_t proto_frame_encode(const uint8_t *raw, size_t n, uint8_t *out) {
  size_t m = proto_cobs_encode(raw, n, out);       /* n + 1 bytes, no 0x00 */
  out[m++] = (uint8_t)(0x80 | (n - PROTO_HEADER_LEN)); /* payload length again */
  /* The CRC covers the bytes as sent (COBS + length byte), so a corrupted
   * COBS code byte can no longer slip through (protocol.md section 4). Every
   * trailer byte has bit 7 set: none can be mistaken for a delimiter. */
  uint16_t crc = proto_crc16(out, m);
  out[m++] = (uint8_t)(0x80 | (crc & 0x7F));
  out[m++] = (uint8_t)(0x80 | ((crc >> 7) & 0x7F));
  out[m++] = (uint8_t)(0x80 | (crc >> 14));
  out[m++] = 0x00;                                 /* the delimiter */
  return m;
}

proto_error_t proto_parse(const uint8_t *in, size_t n, proto_frame_t *f) {
  uint8_t raw[PROTO_MAX_COBS];
  /* The nine checks of section 3, in exactly this order. */
  if (n > PROTO_MAX_COBS) return PROTO_ERR_OVERSIZE;                 /* 1 */
  if (n < PROTO_MIN_FRAME) return PROTO_ERR_TRUNCATED;               /* 2 */
  const uint8_t *t = in + n - PROTO_TRAILER_LEN;
  if (!(t[0] & 0x80) || !(t[1] & 0x80) || !(t[2] & 0x80) || (t[3] & 0xFC) != 0x80)
    return PROTO_ERR_BAD_TRAILER;                                    /* 3 */
  size_t plen = n - PROTO_MIN_FRAME;
  if ((size_t)(t[0] & 0x7F) != plen) return PROTO_ERR_LENGTH_MISMATCH; /* 4 */
  uint16_t crc = (uint16_t)((t[1] & 0x7F) | ((uint16_t)(t[2] & 0x7F) << 7) | ((uint16_t)(t[3] & 0x03) << 14));
  if (proto_crc16(in, n - 3) != crc) return PROTO_ERR_BAD_CRC;       /* 5 */
  int m = proto_cobs_decode(in, n - PROTO_TRAILER_LEN, raw);
  if (m != (int)(n - 5)) return PROTO_ERR_BAD_COBS;                  /* 6 */
  if (raw[3] != plen) return PROTO_ERR_LENGTH_MISMATCH;              /* 7 */
  const uint8_t *p = raw + PROTO_HEADER_LEN;
  f->type = raw[0];
  f->seq = get16(raw + 1);
  switch (f->type) {
    case PROTO_HOST_HELLO:
      /* Hello payloads: "at least"; later versions may append fields. */
      if (plen < 1) return PROTO_ERR_BAD_PAYLOAD_LENGTH;
      f->u.host_hello.protocol_version = p[0];
      break;
    case PROTO_SETPOINT:
      if (plen != PROTO_SETPOINT_LEN) return PROTO_ERR_BAD_PAYLOAD_LENGTH;
      f->u.setpoint.right = (int16_t)get16(p);
      f->u.setpoint.left = (int16_t)get16(p + 2);
      f->u.setpoint.answers_cycle = get32(p + 4);
      break;
    case PROTO_STOP:
      if (plen != 0) return PROTO_ERR_BAD_PAYLOAD_LENGTH;
      break;
    case PROTO_MCU_HELLO: {
      /* Byte 0, the version, is frozen. A Hello of this version carries every field; one of
       * another version (e.g. the 9-byte v2 Hello) is parsed as far as it goes, the rest 0,
       * so that its version can be named and refused. */
      if (plen < 1 || (p[0] == PROTO_VERSION && plen < PROTO_MCU_HELLO_LEN))
        return PROTO_ERR_BAD_PAYLOAD_LENGTH;
      uint8_t full[PROTO_MCU_HELLO_LEN];
      memset(full, 0, sizeof full);
      memcpy(full, p, plen < PROTO_MCU_HELLO_LEN ? plen : PROTO_MCU_HELLO_LEN);
      proto_mcu_hello_t *h = &f->u.mcu_hello;
      h->protocol_version = full[0];
      h->firmware_version = get16(full + 1);
      h->pi_period_us = get32(full + 3);
      h->max_periods = full[7];
      h->watchdog_cycles = full[8];
      h->counts_per_wheel_rev = get32(full + 9);
      h->wheel_radius_um = get32(full + 13);
      h->wheel_separation_um = get32(full + 17);
      h->turn_sign = (int8_t)full[21];
      break;
    }
    case PROTO_TELEMETRY: {
      if (plen < PROTO_TELEMETRY_FIXED) return PROTO_ERR_BAD_PAYLOAD_LENGTH;
      uint8_t np = p[PROTO_TELEMETRY_FIXED - 1];
      if (np > PROTO_MAX_PERIODS || plen != PROTO_TELEMETRY_FIXED + 4u * np) return PROTO_ERR_BAD_PAYLOAD_LENGTH;
      proto_telemetry_t *t = &f->u.telemetry;
      t->tick_ms = get32(p);
      t->cycle = get32(p + 4);
      t->lag_us = get32(p + 8);
      t->status = p[12];
      t->last_setpoint_seq = get16(p + 13);
      t->setpoint.right = (int16_t)get16(p + 15);
      t->setpoint.left = (int16_t)get16(p + 17);
      t->count_right = (int32_t)get32(p + 19);
      t->count_left = (int32_t)get32(p + 23);
      t->n_periods = np;
      for (uint8_t i = 0; i < np; i++) {
        t->period[i].right = (int16_t)get16(p + PROTO_TELEMETRY_FIXED + 4 * i);
        t->period[i].left = (int16_t)get16(p + PROTO_TELEMETRY_FIXED + 2 + 4 * i);
      }
      break;
    }
    default:
      return PROTO_ERR_UNKNOWN_TYPE;
  }
  return PROTO_OK;
}

void proto_decoder_init(proto_decoder_t *d) { memset(d, 0, sizeof *d); }

int proto_decoder_push(proto_decoder_t *d, uint8_t byte, proto_frame_t *f) {
  if (byte != 0) {
    if (d->len < PROTO_MAX_COBS) d->buf[d->len++] = byte;
    if (d->seen < 0xFFFF) d->seen++;
    return 0;
  }
  /* A delimiter: whatever was collected is one frame; every 0x00 starts a new
   * one, which is how the receiver resynchronises after any error. */
  uint16_t seen = d->seen;
  uint8_t len = d->len;
  d->len = 0;
  d->seen = 0;
  if (seen == 0) return 0;            /* empty frame: ignored, not an error */
  proto_error_t e = seen > len ? PROTO_ERR_OVERSIZE : proto_parse(d->buf, len, f);
  if (e == PROTO_OK) { d->frames_ok++; return 1; }
  d->errors[e]++;
  return -(int)e;
}

void proto_seq_reset(proto_seq_tracker_t *t) { memset(t, 0, sizeof *t); }

proto_seq_class_t proto_seq_classify(proto_seq_tracker_t *t, uint16_t seq) {
  if (!t->has_last) {               /* first frame after a reset: always new */
    t->has_last = 1; t->last = seq; t->has_stale = 0;
    return PROTO_SEQ_NEW;
  }
  uint16_t d = (uint16_t)(seq - t->last);
  if (d == 0) return PROTO_SEQ_DUPLICATE;
  if (d < 0x8000u) {
    t->last = seq; t->has_stale = 0;
    return PROTO_SEQ_NEW;
  }
  /* Older: but three in a row counting up by one means the peer restarted and
   * its Hello was lost (RESYNC_RUN = 3): follow its new numbering. */
  uint8_t run = (t->has_stale && seq == (uint16_t)(t->stale_seq + 1)) ? (uint8_t)(t->stale_run + 1) : 1;
  if (run >= 3) {
    t->last = seq; t->has_stale = 0;
    return PROTO_SEQ_RESYNC;
  }
  t->has_stale = 1; t->stale_seq = seq; t->stale_run = run;
  return PROTO_SEQ_OUT_OF_ORDER;
}
