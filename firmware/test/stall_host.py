#!/usr/bin/env python3
"""Host for the hardware-watchdog test (test/stall.sh), written from docs/protocol.md v4.

Handshakes with the board on PORT, answers every Telemetry with a fresh Setpoint of 3 rad/s
on both wheels until the board resets (a boot McuHello, seq 0, after Telemetry flowed), then
sends nothing and watches the board for SECONDS in all. Prints one JSON line: what it saw
before and after the reset.
"""
import json, os, select, struct, sys, termios, time, tty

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

def uncobs(data):
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]; i += 1
        if code == 0 or i + code - 1 > len(data):
            return None
        out += data[i:i + code - 1]; i += code - 1
        if code != 0xFF and i < len(data):
            out.append(0)
    return bytes(out)

def frame(typ, seq, payload):
    c = cobs(struct.pack("<BHB", typ, seq, len(payload)) + payload) + bytes([0x80 | len(payload)])
    crc = crc16(c)
    return c + bytes([0x80 | (crc & 0x7F), 0x80 | ((crc >> 7) & 0x7F), 0x80 | (crc >> 14), 0])

def parse(f):
    """(type, seq, payload) of the bytes between two delimiters, or None."""
    if len(f) < 9 or any(b & 0x80 == 0 for b in f[-4:]) or (f[-4] & 0x7F) != len(f) - 9:
        return None
    crc = (f[-3] & 0x7F) | ((f[-2] & 0x7F) << 7) | ((f[-1] & 0x03) << 14)
    raw = uncobs(f[:-4]) if crc16(f[:-3]) == crc else None
    if raw is None or len(raw) != len(f) - 5 or raw[3] != len(f) - 9:
        return None
    return raw[0], raw[1] | raw[2] << 8, raw[4:]

def main():
    port, seconds = sys.argv[1], float(sys.argv[2])
    fd = os.open(port, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    termios.tcflush(fd, termios.TCIOFLUSH)
    seq = 0
    def send(typ, payload):
        nonlocal seq
        os.write(fd, frame(typ, seq, payload)); seq = (seq + 1) & 0xFFFF
    send(0x01, bytes([4]))
    buf, seen = bytearray(), {"before": [], "after": [], "reset": False, "setpoints": 0}
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if not select.select([fd], [], [], 0.1)[0]:
            continue
        for b in os.read(fd, 256):
            if b != 0:
                buf.append(b); continue
            f = parse(bytes(buf)); buf.clear()
            if f is None:
                continue
            typ, fseq, p = f
            if typ == 0x81 and fseq == 0 and seen["before"]:
                seen["reset"] = True
            if typ != 0x82:
                continue
            tick, cycle, _lag, status = struct.unpack_from("<IIIB", p)
            sp = struct.unpack_from("<hh", p, 15)
            (seen["after"] if seen["reset"] else seen["before"]).append(
                {"cycle": cycle, "tick_ms": tick, "status": status, "setpoint": sp})
            if not seen["reset"]:
                send(0x02, struct.pack("<hhI", 3000, 3000, cycle)); seen["setpoints"] += 1
    print(json.dumps(seen))

main()
