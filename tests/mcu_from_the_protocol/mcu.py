#!/usr/bin/env python3
"""A microcontroller written from docs/protocol.md (version 4) alone.

It owns a pseudo-terminal pair, prints the slave's path (and links it at
--link), and behaves like the Arduino Mega of the document: it boots when the
host opens the port (the DTR auto-reset of section 1), sends `0x00` and its
boot McuHello, then runs 480 ms cycles of 13 PI periods of 33 ms plus a 51 ms
lag, sending one Telemetry per cycle and latching the host's Setpoints at cycle
starts.  Behind it sits a minimal robot: two wheels that follow the setpoint in
force with a first-order lag, and quadrature encoders whose cumulative counts
are integrated from the wheel angles (576 counts per wheel turn, positive
forward, section 5 "Wheel speed, count and sign conventions").

Standard library only.  Comments cite the section of protocol.md each piece
implements ("§7.3" = section 7, step 3).

    python3 mcu.py --link /tmp/mcu.pty            # run
    python3 mcu.py --self-test                    # check the codec against section 11
"""

import argparse
import math
import os
import select
import signal
import struct
import sys
import termios
import time
import tty

# ---------------------------------------------------------------------------
# Constants (§3, §5, §5.4 and the robot of §5 "Kinematics")
# ---------------------------------------------------------------------------

PROTOCOL_VERSION = 4
FIRMWARE_VERSION = 0x0102          # §5.4: opaque; major * 256 + minor

T_HOST_HELLO = 0x01                # §5 message table
T_SETPOINT = 0x02
T_STOP = 0x03
T_MCU_HELLO = 0x81
T_TELEMETRY = 0x82

MIN_FRAME_LEN = 9                  # §2: shortest frame before the delimiter
MAX_BEFORE_DELIM = 101             # §2: longest frame before the delimiter

# Status flags (§5.5)
WATCHDOG_TRIPPED = 0x01
SATURATED_RIGHT = 0x02
SATURATED_LEFT = 0x04
FAULT = 0x08
STOPPED = 0x10

MAX_SETPOINT_AGE_CYCLES = 2        # §8
RESYNC_RUN = 3                     # §6

# This robot (§5 "The robot of this project", §5.4 example, §5.5, §8)
COUNTS_PER_WHEEL_REV = 576
WHEEL_RADIUS_UM = 34_000
WHEEL_SEPARATION_UM = 147_000
TURN_SIGN = 1
PI_PERIOD_US = 33_000              # §11 McuHello example
N_PERIODS = 13                     # §5.5/§10: 13 periods
MAX_PERIODS = 13
CYCLE_US = 480_000                 # §8/§9: "480 ms cycle"; 13 x 33 ms + 51 ms lag
WATCHDOG_CYCLES = 2                # §9 default

# ---------------------------------------------------------------------------
# §4 CRC-16/CCITT-FALSE
# ---------------------------------------------------------------------------


def crc16_ccitt_false(data):
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


# ---------------------------------------------------------------------------
# §2 COBS and the frame (raw frame -> COBS -> length byte -> 3 CRC bytes -> 0x00)
# ---------------------------------------------------------------------------


def cobs_encode(raw):
    """§2 reference cobs_encode: n raw bytes (n <= 253) -> n + 1 bytes."""
    out = bytearray([0])
    code_at, code = 0, 1
    for b in raw:
        if b == 0:
            out[code_at] = code
            code_at = len(out)
            out.append(0)
            code = 1
        else:
            out.append(b)
            code += 1
    out[code_at] = code
    return bytes(out)


def cobs_decode(data):
    """§2 reference cobs_decode; None if malformed."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        i += 1
        if code == 0 or i + code - 1 > n:
            return None
        for _ in range(1, code):
            if data[i] == 0:
                return None
            out.append(data[i])
            i += 1
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


def frame_encode(msg_type, seq, payload):
    """§2 steps 1-5 and §3: the whole frame, delimiter included (N + 10 bytes)."""
    n = len(payload)
    raw = struct.pack("<BHB", msg_type, seq & 0xFFFF, n) + payload
    out = bytearray(cobs_encode(raw))
    out.append(0x80 | n)                              # length byte
    crc = crc16_ccitt_false(out)                      # over COBS bytes + length byte
    out += bytes([0x80 | (crc & 0x7F), 0x80 | ((crc >> 7) & 0x7F), 0x80 | (crc >> 14)])
    out.append(0x00)
    return bytes(out)


class BadFrame(Exception):
    """A frame discarded by one of the nine checks of §3 (the reason is its DecodeError name)."""


def frame_decode(buf):
    """§3 "Receiver validation order", steps 1-9: (type, seq, payload) or BadFrame."""
    n = len(buf)
    if n > MAX_BEFORE_DELIM:
        raise BadFrame("Oversize")                                   # step 1
    if n < MIN_FRAME_LEN:
        raise BadFrame("Truncated")                                  # step 2
    t = buf[n - 4:]
    if not (t[0] & 0x80 and t[1] & 0x80 and t[2] & 0x80) or (t[3] & 0xFC) != 0x80:
        raise BadFrame("BadTrailer")                                 # step 3
    if (t[0] & 0x7F) != n - 9:
        raise BadFrame("LengthMismatch")                             # step 4
    crc = (t[1] & 0x7F) | ((t[2] & 0x7F) << 7) | ((t[3] & 0x03) << 14)
    if crc16_ccitt_false(buf[:n - 3]) != crc:
        raise BadFrame("BadCrc")                                     # step 5
    raw = cobs_decode(buf[:n - 4])
    if raw is None or len(raw) != n - 5:
        raise BadFrame("BadCobs")                                    # step 6
    msg_type, seq, length = struct.unpack_from("<BHB", raw)
    if length != n - 9:
        raise BadFrame("LengthMismatch")                             # step 7
    payload = raw[4:]
    if msg_type not in (T_HOST_HELLO, T_SETPOINT, T_STOP, T_MCU_HELLO, T_TELEMETRY):
        raise BadFrame("UnknownType")                                # step 8
    ok = {                                                           # step 9
        T_SETPOINT: len(payload) == 8,
        T_STOP: len(payload) == 0,
        T_HOST_HELLO: len(payload) >= 1,
        T_MCU_HELLO: len(payload) >= (22 if payload[:1] == bytes([PROTOCOL_VERSION]) else 1),
        T_TELEMETRY: len(payload) >= 28 and payload[27] <= 16
        and len(payload) == 28 + 4 * payload[27],
    }[msg_type]
    if not ok:
        raise BadFrame("BadPayloadLength")
    return msg_type, seq, payload


class FrameReceiver:
    """§2: collect bytes up to each 0x00; more than 101 bytes is oversize, and
    everything up to and including the next 0x00 is discarded; empty frames
    are ignored; every 0x00 starts a new frame."""

    def __init__(self):
        self.buf = bytearray()
        self.oversize = False

    def reset(self):
        self.buf.clear()
        self.oversize = False

    def feed(self, data):
        """Yields (type, seq, payload) or a BadFrame for each frame completed."""
        for b in data:
            if b != 0:
                if not self.oversize:
                    self.buf.append(b)
                    if len(self.buf) > MAX_BEFORE_DELIM:
                        self.oversize = True
                        self.buf.clear()
                continue
            if self.oversize:
                self.oversize = False
                yield BadFrame("Oversize")
                continue
            if not self.buf:
                continue                      # empty frame (two 0x00 in a row)
            frame = bytes(self.buf)
            self.buf.clear()
            try:
                yield frame_decode(frame)
            except BadFrame as e:
                yield e


# ---------------------------------------------------------------------------
# §6 Sequence numbers: one tracker for Setpoint and Stop, with resynchronisation
# ---------------------------------------------------------------------------

NEW, DUPLICATE, OUT_OF_ORDER, RESYNC = "new", "duplicate", "out_of_order", "resync"


class SequenceTracker:
    def __init__(self):
        self.reset()

    def reset(self):
        """§6: a HostHello resets the tracker (and forgets any resync run); the
        first tracked frame after it is new whatever its seq."""
        self.last = None
        self.run_last = None
        self.run_len = 0

    def classify(self, seq):
        if self.last is None:
            self.last = seq
            self.run_len = 0
            return NEW
        d = (seq - self.last) % 65536
        if 1 <= d <= 32767:                      # new: ends any run
            self.last = seq
            self.run_len = 0
            self.run_last = None
            return NEW
        if d == 0:                               # duplicate of last: run untouched
            return DUPLICATE
        # out of order: extend the run only if exactly one more than the previous one
        if self.run_len > 0 and seq == (self.run_last + 1) % 65536:
            self.run_len += 1
        else:
            self.run_len = 1
        self.run_last = seq
        if self.run_len >= RESYNC_RUN:           # s, s+1, s+2: accepted as new
            self.last = seq
            self.run_len = 0
            self.run_last = None
            return RESYNC
        return OUT_OF_ORDER


# ---------------------------------------------------------------------------
# The robot behind the board: wheels and encoders (§5 conventions)
# ---------------------------------------------------------------------------


class Wheel:
    """A wheel whose speed follows its target with a first-order lag (tau), and
    an encoder whose cumulative count is floor(angle * 576 / 2 pi), positive
    forward (§5: "a wheel's count increases when it turns so that the robot
    moves forward")."""

    def __init__(self, tau_s, max_rad_s):
        self.tau = tau_s
        self.max = max_rad_s
        self.speed = 0.0        # rad/s, positive forward
        self.angle = 0.0        # rad, since boot
        self.target = 0.0

    def set_target(self, rad_s):
        """Returns True if the command saturated (the 'PI output hit its limit')."""
        self.target = max(-self.max, min(self.max, rad_s))
        return abs(rad_s) > self.max

    def advance(self, dt):
        if dt <= 0:
            return
        if self.tau <= 0:
            self.speed = self.target
            self.angle += self.speed * dt
            return
        a = math.exp(-dt / self.tau)
        # exact integral of w(t) = target + (w0 - target) e^(-t/tau)
        self.angle += self.target * dt + (self.speed - self.target) * self.tau * (1 - a)
        self.speed = self.target + (self.speed - self.target) * a

    def count(self):
        return math.floor(self.angle * COUNTS_PER_WHEEL_REV / (2 * math.pi))


def wrap_i32(x):
    """§5.5: the cumulative count is sent as the bits of a wrapping 32-bit counter."""
    x &= 0xFFFFFFFF
    return x - (1 << 32) if x & 0x80000000 else x


def sat_i16(x):
    return max(-32768, min(32767, x))


def counts_to_mrad_s(delta_counts, period_s):
    """§5: speed_mrad_s = round(counts * 2 pi * 1000 / (counts_per_rev * period_s)), saturated."""
    return sat_i16(round(delta_counts * 2 * math.pi * 1000 / (COUNTS_PER_WHEEL_REV * period_s)))


# ---------------------------------------------------------------------------
# The microcontroller
# ---------------------------------------------------------------------------


class Mcu:
    def __init__(self, master_fd, args):
        self.fd = master_fd
        self.args = args
        self.rx = FrameReceiver()
        self.log_enabled = args.verbose
        self.stats = dict(frames_good=0, frames_bad=0, host_hellos=0, setpoints_received=0,
                          setpoints_latched=0, setpoints_stale=0, setpoints_not_new=0,
                          stops=0, watchdog_trips=0, telemetry_sent=0, boots=0,
                          wrong_direction=0, bytes_dropped=0)
        self.bad_kinds = {}
        self.booted = False

    # -- output --------------------------------------------------------------

    def log(self, msg):
        if self.log_enabled:
            print(f"mcu: t={self.now():9.3f} {msg}", file=sys.stderr, flush=True)

    def now(self):
        """MCU time in seconds since boot (§5.6: every time in the protocol is MCU time)."""
        return time.monotonic() - self.t_boot if self.booted else 0.0

    def send(self, msg_type, payload):
        """§6: every frame the MCU sends consumes one sequence number."""
        frame = frame_encode(msg_type, self.seq, payload)
        self.seq = (self.seq + 1) & 0xFFFF
        self.write(frame)

    def write(self, data):
        # A UART never blocks the sender on a dead line: bytes the pty cannot
        # take (no host reading) are dropped, as bits sent into an open cable.
        try:
            os.write(self.fd, data)
        except BlockingIOError:
            self.stats["bytes_dropped"] += len(data)
        except OSError:
            self.stats["bytes_dropped"] += len(data)

    # -- boot (§7.2, §7.3, §7.1) ---------------------------------------------

    def boot(self):
        """Everything in RAM starts afresh, as at power-up (§7.1 "What a reset loses")."""
        self.booted = True
        self.t_boot = time.monotonic()
        self.stats["boots"] += 1
        self.seq = 0                      # §6: MCU starts at 0, boot McuHello has seq 0
        self.tracker = SequenceTracker()
        self.rx.reset()                   # §7.2: receiver starts empty
        self.cycle_counter = 0            # §8: first cycle after boot is 0
        self.slot = 0                     # index of the next cycle slot on the grid (§5.5)
        self.stopped = True               # §7.3: initialise in the stopped state
        self.status_wdt = False
        self.refused_host = False         # §7.6
        self.pending = None               # (right, left, answers_cycle, seq)
        self.latched = (0, 0)             # setpoint in force, mrad/s
        self.last_setpoint_seq = 0        # §5.5: 0 before any
        self.wdt_count = 0                # §9
        self.sat = 0
        self.fault = 0
        self.right = Wheel(self.args.tau, self.args.max_wheel_rad_s)
        self.left = Wheel(self.args.tau, self.args.max_wheel_rad_s)
        self.t_phys = 0.0
        # §2 / §7.3: one 0x00 to terminate whatever the receiver had, then the McuHello.
        self.write(b"\x00")
        self.send_mcu_hello()
        self.log("boot: McuHello seq 0 sent")
        self.start_cycle_at_slot()

    def send_mcu_hello(self):
        """§5.4: 22 bytes."""
        payload = struct.pack("<BHIBBIIIb", PROTOCOL_VERSION, FIRMWARE_VERSION, PI_PERIOD_US,
                              MAX_PERIODS, WATCHDOG_CYCLES, COUNTS_PER_WHEEL_REV,
                              WHEEL_RADIUS_UM, WHEEL_SEPARATION_UM, TURN_SIGN)
        assert len(payload) == 22
        self.send(T_MCU_HELLO, payload)

    # -- the robot -----------------------------------------------------------

    def physics_to(self, t):
        dt = t - self.t_phys
        if dt > 0:
            self.right.advance(dt)
            self.left.advance(dt)
            self.t_phys = t

    def drive(self, right_mrad_s, left_mrad_s):
        sr = self.right.set_target(right_mrad_s / 1000.0)
        sl = self.left.set_target(left_mrad_s / 1000.0)
        self.sat = (SATURATED_RIGHT if sr else 0) | (SATURATED_LEFT if sl else 0)

    def enter_stopped(self):
        """§8 "Stopped state": setpoints 0, PWM 0, pending setpoint discarded.
        With the PWM at 0 the wheels run down (here with the same time constant)."""
        self.stopped = True
        self.pending = None
        self.drive(0, 0)

    # -- cycles (§5.5 timeline, §8, §9) ---------------------------------------

    def slot_start(self, k):
        return k * CYCLE_US / 1e6

    def start_cycle_at_slot(self):
        """§8 "Cycle start", on the fixed grid of §5.5 "Stalls and overruns"."""
        now = self.now()
        missed = 0
        # a loop that comes back late resumes at the next slot boundary and
        # counts every slot it missed (they are cycles without a new Setpoint, §9)
        while self.slot_start(self.slot + 1) <= now:
            self.slot += 1
            missed += 1
        if missed:
            self.log(f"late by {missed} slot(s): counted, no Telemetry for them")
            self.cycle_counter = (self.cycle_counter + missed) & 0xFFFFFFFF
            for _ in range(missed):
                self.watchdog_tick()
        self.t0 = self.slot_start(self.slot)
        self.physics_to(self.t0)
        # millis() at t0 (§5.5: "t0 rounded down to a millisecond, plus however
        # late the MCU noticed the cycle start, tens of us"). The board's clock
        # is the cycle grid: a Python wake-up that comes late by a few ms is not
        # the board's lateness, and the host marks a clock step more than
        # 2 ms + 1 ms per cycle off as a stall (§12 "Stalls").
        self.tick_ms = int(self.t0 * 1000) & 0xFFFFFFFF
        self.this_cycle = self.cycle_counter                   # read, then increment (§8)
        self.cycle_counter = (self.cycle_counter + 1) & 0xFFFFFFFF
        self.check_pending()
        self.period = 0
        self.prev_counts = (self.right.count(), self.left.count())
        self.period_speeds = []

    def check_pending(self):
        """§8: latch the pending Setpoint only if this cycle - answers_cycle is 1 or 2."""
        p, self.pending = self.pending, None
        if p is not None:
            right, left, answers, seq = p
            age = (self.this_cycle - answers) & 0xFFFFFFFF
            if 1 <= age <= MAX_SETPOINT_AGE_CYCLES:
                self.latched = (right, left)
                self.last_setpoint_seq = seq
                self.stopped = False
                self.status_wdt = False
                self.wdt_count = 0
                self.drive(right, left)
                self.stats["setpoints_latched"] += 1
                return
            self.stats["setpoints_stale"] += 1
            self.log(f"cycle {self.this_cycle}: stale Setpoint seq {seq} (answers {answers}, age {age}) dropped")
        self.watchdog_tick()
        if self.stopped:
            self.latched = (0, 0)     # §8 "Stopped state": both setpoints 0

    def watchdog_tick(self):
        """§9: a cycle start without a new (fresh) Setpoint; the watchdog does not
        run while the MCU is stopped."""
        if self.stopped:
            return
        self.wdt_count += 1
        if self.wdt_count >= WATCHDOG_CYCLES:
            self.log(f"watchdog: {self.wdt_count} cycles without a setpoint, stopping")
            self.stats["watchdog_trips"] += 1
            self.enter_stopped()
            self.status_wdt = True
            self.latched = (0, 0)

    def next_deadline(self):
        if self.period < N_PERIODS:
            return self.t0 + (self.period + 1) * PI_PERIOD_US / 1e6
        return self.slot_start(self.slot + 1)

    def on_deadline(self):
        if self.period < N_PERIODS:
            t_end = self.t0 + (self.period + 1) * PI_PERIOD_US / 1e6
            # the encoders are read at the period's end (the hardware timer's
            # instant); the speeds are the §5 conversion of the period's counts
            self.physics_to(t_end)
            counts = (self.right.count(), self.left.count())
            dt = PI_PERIOD_US / 1e6
            self.period_speeds.append((counts_to_mrad_s(counts[0] - self.prev_counts[0], dt),
                                       counts_to_mrad_s(counts[1] - self.prev_counts[1], dt)))
            self.prev_counts = counts
            self.period += 1
            if self.period == N_PERIODS:
                self.send_telemetry(counts)
        else:
            self.slot += 1
            self.start_cycle_at_slot()

    def send_telemetry(self, counts):
        """§5.5: sent right after the cycle's last PI period, at the start of its lag."""
        # §5.5: lag_us = time from the last period's count read to the scheduled
        # next cycle start. The counts were read at the period's scheduled end
        # (on_deadline), so that is exactly cycle - n x T on this board's clock.
        t_read = self.t0 + N_PERIODS * PI_PERIOD_US / 1e6
        lag_us = round((self.slot_start(self.slot + 1) - t_read) * 1e6)
        status = (WATCHDOG_TRIPPED if self.status_wdt else 0) | self.sat | self.fault \
            | (STOPPED if self.stopped else 0)                        # STOPPED sampled now (§5.5)
        payload = struct.pack("<IIIBHhhiiB", self.tick_ms, self.this_cycle, lag_us, status,
                              self.last_setpoint_seq, self.latched[0], self.latched[1],
                              wrap_i32(counts[0]), wrap_i32(counts[1]), len(self.period_speeds))
        for r, l in self.period_speeds:
            payload += struct.pack("<hh", r, l)
        self.send(T_TELEMETRY, payload)
        self.stats["telemetry_sent"] += 1
        if self.this_cycle % self.args.log_every == 0:
            self.log(f"cycle {self.this_cycle}: Telemetry status 0x{status:02x} setpoint {self.latched} "
                     f"counts {counts} lag {lag_us} us")

    # -- reception (§5, §6, §7.6, §8) -------------------------------------------

    def on_bytes(self, data):
        now = self.now()
        self.physics_to(now)
        for item in self.rx.feed(data):
            if isinstance(item, BadFrame):
                # §3: discarded frames are counted, never acted upon, not answered
                self.stats["frames_bad"] += 1
                self.bad_kinds[str(item)] = self.bad_kinds.get(str(item), 0) + 1
                continue
            self.stats["frames_good"] += 1
            self.on_frame(*item)

    def on_frame(self, msg_type, seq, payload):
        if msg_type in (T_MCU_HELLO, T_TELEMETRY):
            # §5: wrong-direction frames are ignored, not passed to the tracker
            self.stats["wrong_direction"] += 1
            return
        if msg_type == T_HOST_HELLO:
            # §7.6: always reply; reset only the sequence tracker (§6: not classified)
            self.stats["host_hellos"] += 1
            self.tracker.reset()
            if payload[0] != PROTOCOL_VERSION:
                self.log(f"HostHello of protocol v{payload[0]}: host refused")
                self.refused_host = True
                self.enter_stopped()
            else:
                self.refused_host = False
            self.send_mcu_hello()
            self.log(f"HostHello seq {seq}: McuHello sent")
            return
        if msg_type == T_STOP:
            # §5.3/§8: obeyed immediately, whatever its seq and state; classified,
            # and only a new (or resynchronised) Stop is echoed
            self.stats["stops"] += 1
            cls = self.tracker.classify(seq)
            self.enter_stopped()
            if cls in (NEW, RESYNC):
                self.last_setpoint_seq = seq
            self.log(f"Stop seq {seq} ({cls})")
            return
        if msg_type == T_SETPOINT:
            self.stats["setpoints_received"] += 1
            if self.refused_host:
                return            # §7.6: ignored, not passed to the tracker
            cls = self.tracker.classify(seq)
            if cls not in (NEW, RESYNC):
                self.stats["setpoints_not_new"] += 1
                return
            right, left, answers = struct.unpack("<hhI", payload)
            self.pending = (right, left, answers, seq)   # §8: the newest wins

    # -- main loop -------------------------------------------------------------

    def run(self):
        poller = select.poll()
        poller.register(self.fd, select.POLLIN)
        port_open = False
        if not self.args.reset_on_open:
            self.boot()
        while True:
            timeout_ms = 20
            if self.booted:
                timeout_ms = max(0, min(20, (self.next_deadline() - self.now()) * 1000))
            events = poller.poll(timeout_ms)
            hup = any(ev & select.POLLHUP for _, ev in events)
            if self.args.reset_on_open:
                if hup:
                    if port_open:
                        self.log("port closed by the host")
                    port_open = False
                    time.sleep(0.01)      # nobody on the slave side: poll would spin
                elif not port_open:
                    # §1: opening the port asserts DTR and resets the board; the
                    # bootloader runs, bytes sent meanwhile are lost (§7.2)
                    port_open = True
                    print("mcu: port opened: reset, bootloader", file=sys.stderr, flush=True)
                    self.booted = False
                    t_end = time.monotonic() + self.args.boot_delay
                    while time.monotonic() < t_end:
                        if select.select([self.fd], [], [], max(0, t_end - time.monotonic()))[0]:
                            try:
                                os.read(self.fd, 4096)
                            except OSError:
                                pass
                    self.boot()
                    continue
            if self.booted:
                for _, ev in events:
                    if ev & select.POLLIN:
                        try:
                            data = os.read(self.fd, 4096)
                        except (BlockingIOError, OSError):
                            data = b""
                        if data:
                            # due deadlines first, so that events stay in time order
                            while self.next_deadline() <= self.now():
                                self.on_deadline()
                            self.on_bytes(data)
                while self.next_deadline() <= self.now():
                    self.on_deadline()

    def summary(self):
        s = dict(self.stats)
        s["bad_kinds"] = self.bad_kinds
        return s


# ---------------------------------------------------------------------------
# Self-test against the worked examples of §11 (wire bytes copied from the doc)
# ---------------------------------------------------------------------------


def self_test():
    h = bytes.fromhex
    assert crc16_ccitt_false(b"123456789") == 0x29B1                      # §4 check value
    sp = frame_encode(T_SETPOINT, 0x1234, struct.pack("<hhI", 1500, -1500, 41))
    assert sp == h("0A0234120 8DC0524FA29010101 88ACC38300".replace(" ", "")), sp.hex()
    assert frame_encode(T_STOP, 0x0100, b"") == h("0203020101 80E3A68000".replace(" ", ""))
    hello = struct.pack("<BHIBBIIIb", 4, 0x0102, 33000, 13, 2, 576, 34000, 147000, 1)
    assert frame_encode(T_MCU_HELLO, 0, hello) == h(
        "02810107160402 01E88001050D0240020103D08401 04383E020201 96BC918300".replace(" ", ""))
    tel0 = struct.pack("<IIIBHhhiiB", 0, 0, 0, 0x11, 0, 0, 0, 0, 0, 0)
    assert frame_encode(T_TELEMETRY, 0xFFFF, tel0) == h(
        "0582FFFF1C" + "01" * 11 + "0211" + "01" * 15 + "9CC0E88000")
    tel13 = struct.pack("<IIIBHhhiiB", 0xFFFFFFFF, 100000, 90000, 0, 34463, 2000, 1000,
                        2147483647, -2147483648, 13)
    for i in range(13):
        tel13 += struct.pack("<hh", 1990 + i, 1010 - i)
    wire13 = h("0C82FEFF50FFFFFFFFA0860104905F01010B9F86D007E803FFFFFF7F0101 37800D"
               .replace(" ", "") + "".join(struct.pack("<hh", 1990 + i, 1010 - i).hex()
                                           for i in range(13)) + "D0F1D18300")
    assert frame_encode(T_TELEMETRY, 0xFFFE, tel13) == wire13
    # decoding: every frame above round-trips; a single-byte change is rejected (§4)
    for f in (sp, wire13):
        msg = frame_decode(f[:-1])
        assert frame_encode(*msg) == f
        for p in range(len(f) - 1):
            g = bytearray(f[:-1])
            g[p] ^= 0x40
            try:
                frame_decode(bytes(g))
                raise AssertionError(f"corruption at {p} accepted")
            except BadFrame:
                pass
    # §6 tracker: resync after three consecutive out-of-order frames
    tr = SequenceTracker()
    assert tr.classify(1000) == NEW and tr.classify(1000) == DUPLICATE
    assert [tr.classify(s) for s in (5, 6, 7)] == [OUT_OF_ORDER, OUT_OF_ORDER, RESYNC]
    assert tr.classify(8) == NEW
    print("self-test: ok (section 11 vectors, section 4 check value, section 6 resync)")


def main():
    global CYCLE_US
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--link", help="also make a symlink to the pty slave at this path")
    ap.add_argument("--tau", type=float, default=0.05, help="wheel time constant, s (0 = instant)")
    ap.add_argument("--max-wheel-rad-s", type=float, default=20.0)
    ap.add_argument("--boot-delay", type=float, default=1.0,
                    help="bootloader time after the port is opened, s (section 1: about 1-2 s)")
    ap.add_argument("--no-reset-on-open", dest="reset_on_open", action="store_false",
                    help="boot at once and keep running (a board whose opening does not reset it)")
    ap.add_argument("--verbose", "-v", action="store_true")
    ap.add_argument("--log-every", type=int, default=10, help="log one Telemetry in N (with -v)")
    ap.add_argument("--self-test", action="store_true")
    ap.add_argument("--lag-us", type=int, default=CYCLE_US - N_PERIODS * PI_PERIOD_US,
                    help="the lag after the 13 periods, us (default 51000: a 480 ms cycle)")
    args = ap.parse_args()
    CYCLE_US = N_PERIODS * PI_PERIOD_US + args.lag_us
    if args.self_test:
        self_test()
        return 0

    master, slave = os.openpty()
    tty.setraw(slave)                       # raw 8N1 before any byte (§1)
    attrs = termios.tcgetattr(slave)
    attrs[4] = attrs[5] = termios.B115200   # nominal line rate (§1)
    termios.tcsetattr(slave, termios.TCSANOW, attrs)
    path = os.ttyname(slave)
    os.set_blocking(master, False)
    if args.reset_on_open:
        os.close(slave)                     # the host's opening is then seen as POLLHUP clearing
    if args.link:
        try:
            os.unlink(args.link)
        except FileNotFoundError:
            pass
        os.symlink(path, args.link)
    print(path, flush=True)

    mcu = Mcu(master, args)

    def on_term(signum, frame):
        print("mcu: " + " ".join(f"{k}={v}" for k, v in mcu.summary().items()), file=sys.stderr, flush=True)
        if args.link:
            try:
                os.unlink(args.link)
            except OSError:
                pass
        os._exit(0)

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, on_term)
    mcu.run()


if __name__ == "__main__":
    sys.exit(main())
