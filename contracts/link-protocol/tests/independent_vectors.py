#!/usr/bin/env python3
"""Independent encoder for the fixed test vectors of tests/vectors.rs (protocol version 4).

Written from docs/protocol.md alone (struct packing, bitwise CRC-16/CCITT-FALSE, a separate
COBS encoder), not from the crate. Prints each vector as a Rust byte array; with the path of
test-vectors.json as argument it also checks that file's hex against this encoder.

    python3 contracts/link-protocol/tests/independent_vectors.py contracts/link-protocol/test-vectors.json
"""
import json, struct, sys

def crc16(data):
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc

def cobs(raw):
    out, block = bytearray(), bytearray()
    for b in raw:
        if b == 0:
            out.append(len(block) + 1); out += block; block = bytearray()
        else:
            block.append(b)
    out.append(len(block) + 1); out += block
    return bytes(out)

def frame(typ, seq, payload):
    raw = struct.pack("<BHB", typ, seq, len(payload)) + payload
    c = cobs(raw) + bytes([0x80 | len(payload)])
    crc = crc16(c)
    return c + bytes([0x80 | (crc & 0x7F), 0x80 | ((crc >> 7) & 0x7F), 0x80 | (crc >> 14), 0])

def telemetry(tick, cycle, lag, status, lss, sp, counts, periods):
    p = struct.pack("<IIIBHhhiiB", tick, cycle, lag, status, lss, sp[0], sp[1], counts[0], counts[1], len(periods))
    for r, l in periods:
        p += struct.pack("<hh", r, l)
    return p

VECTORS = {
    "host_hello": frame(0x01, 0, bytes([4])),
    "mcu_hello": frame(0x81, 0, struct.pack("<BHIBBIIIb", 4, 0x0102, 33000, 13, 2, 576, 34000, 147000, 1)),
    "setpoint": frame(0x02, 0x1234, struct.pack("<hhI", 1500, -1500, 41)),
    "stop": frame(0x03, 0x0100, b""),
    "telemetry_3_periods": frame(0x82, 7, telemetry(123456, 42, 90000, 0x04, 41, (1500, -1500), (123456, -654321),
                                                    [(1480, -1510), (1502, -1499), (0, -32768)])),
    "telemetry_stopped": frame(0x82, 0xFFFF, telemetry(0, 0, 0, 0x11, 0, (0, 0), (0, 0), [])),
    "telemetry_13_periods": frame(0x82, 0xFFFE, telemetry(0xFFFFFFFF, 100000, 90000, 0, 99999 % 65536, (2000, 1000),
                                                          (2**31 - 1, -2**31), [(1990 + i, 1010 - i) for i in range(13)])),
}

for name, b in VECTORS.items():
    rows = [", ".join("0x%02X" % x for x in b[i:i + 16]) for i in range(0, len(b), 16)]
    print("const %s: [u8; %d] = [\n    %s,\n];" % (name.upper(), len(b), ",\n    ".join(rows)))

if len(sys.argv) > 1:
    bad = 0
    for v in json.load(open(sys.argv[1])):
        ok = VECTORS.get(v["name"]) == bytes.fromhex(v["hex"])
        bad += not ok
        print("%s %s" % ("ok  " if ok else "DIFF", v["name"]), file=sys.stderr)
    sys.exit(1 if bad else 0)
