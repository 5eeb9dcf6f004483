#!/bin/sh
# Hardware-in-the-loop test: the real firmware ELF on simavr (firmware/sim),
# driven by (A) test/hil_host.c and then (B) the workspace's serial-io.
# Run by `make -C firmware hil`. Exit 0 = passed. Takes about 25 s.
#
#   A. hil_host: handshake, closed-loop tracking of 3 rad/s, watchdog trip
#      after 2 silent cycles with the wheels measured at exactly 0, recovery,
#      immediate Stop (assertions listed in hil_host.c).
#   B. serial-io (Rust host): handshake succeeds ("linked to" on stderr,
#      facts mcu_hellos >= 1), >= 8 good frames in ~5 s, no bad frame after
#      the handshake, and its three Stop frames on SIGTERM reach the MCU.
#   C. runner measurements (emulated AVR time): PI period mean within
#      33000 +- 50 us and every period within +- 500 us; UART byte spacing
#      (see docs/firmware.md: simavr sends 11 bit times per byte); no bad MCU frame;
#      truth file lines `cycle x y theta` with consecutive cycles; motors at
#      PWM 0 and wheels at rest at the end (host silent -> watchdog/Stop).
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
REPO=$(cd "$HERE/.." && pwd)
BUILD=$HERE/build
WORK=$(mktemp -d /tmp/apfnav-hil.XXXXXX)
PTY=$WORK/mcu.pty
SIM_PID=
SIO_PID=
cleanup() {
  [ -n "$SIO_PID" ] && kill "$SIO_PID" 2>/dev/null || true
  [ -n "$SIM_PID" ] && kill "$SIM_PID" 2>/dev/null || true
  wait 2>/dev/null || true
  # serial-io's iceoryx2 namespace leaves its 4-byte node counter; nothing else runs in it.
  rm -f /dev/shm/apfnav_hil$$_* 2>/dev/null || true
}
trap cleanup EXIT INT TERM
fail() { echo "hil: FAIL: $*"; echo "hil: logs in $WORK"; exit 1; }

cc -std=gnu99 -Wall -Wextra -O1 -I"$HERE/apfnav_mega" -o "$BUILD/hil_host" \
   "$HERE/test/hil_host.c" "$HERE/apfnav_mega/protocol.c"
echo "hil: cargo build -p launcher"
(cd "$REPO" && cargo build -q -p launcher) || fail "cargo build -p launcher"
APF=${CARGO_TARGET_DIR:-$REPO/target}/debug/apf-nav

T0=$(date +%s.%N)
"$BUILD/apfnav-sim" --pty-link "$PTY" --stats "$WORK/sim.json" --truth "$WORK/truth.txt" \
  >"$WORK/sim.out" 2>"$WORK/sim.err" &
SIM_PID=$!
i=0; while [ ! -L "$PTY" ]; do i=$((i+1)); [ $i -gt 100 ] && fail "no pty symlink after 5 s"; sleep 0.05; done
echo "hil: runner up (pid $SIM_PID), pty $PTY -> $(readlink "$PTY"), $(python3 -c "import time;print('%.0f ms' % ((time.time()-$T0)*1000))") after start"

echo "hil: A. hil_host"
timeout 60 "$BUILD/hil_host" "$PTY" >"$WORK/hil_host.out" 2>&1 || { cat "$WORK/hil_host.out"; fail "hil_host"; }
grep -E "McuHello|tracking|watchdog:|interval|PASSED" "$WORK/hil_host.out" | sed 's/^/hil:   /'

echo "hil: B. serial-io"
"$APF" __process serial-io --namespace "hil$$" --scenario "$REPO/scenarios/paper.toml" --cycle 480ms \
  --set "port=\"$PTY\"" --facts "$WORK/serial-io.json" >"$WORK/serial-io.out" 2>"$WORK/serial-io.err" &
SIO_PID=$!
sleep 5
kill -TERM "$SIO_PID"
i=0; while kill -0 "$SIO_PID" 2>/dev/null; do i=$((i+1)); [ $i -gt 100 ] && fail "serial-io did not exit on SIGTERM"; sleep 0.05; done
wait "$SIO_PID" || true
SIO_PID=
grep -q "linked to" "$WORK/serial-io.err" || { cat "$WORK/serial-io.err"; fail "serial-io did not link"; }
sed 's/^/hil:   /' "$WORK/serial-io.err"
# Let the runner see the Stops and rewrite its stats (every second).
sleep 2.5

python3 - "$WORK" <<'PY' || fail "assertions"
import json, sys
w = sys.argv[1]
f = json.load(open(w + "/serial-io.json"))["counters"]
s = json.load(open(w + "/sim.json"))
bad = []
def check(ok, what):
    print("hil:   %s %s" % ("ok  " if ok else "FAIL", what))
    if not ok: bad.append(what)
check(f["mcu_hellos"] >= 1, "serial-io handshake (mcu_hellos %d)" % f["mcu_hellos"])
check(f["frames_good"] >= 8, "serial-io decoded %d good frames in 5 s (>= 8)" % f["frames_good"])
check(f["frames_bad"]["total"] == 0, "serial-io: no bad frame after the handshake (%d)" % f["frames_bad"]["total"])
check(f["stop_frames_sent"] == 3 and s["host_stops"] >= 1 + 3,
      "serial-io's 3 Stops on SIGTERM reached the MCU (MCU saw %d Stops in all)" % s["host_stops"])
p = s["pi_period_us"]
check(p["n"] > 100 and abs(p["mean"] - 33000) <= 50 and p["min"] >= 32500 and p["max"] <= 33500,
      "PI period %.1f us mean, %.1f..%.1f (n %d), emulated time" % (p["mean"], p["min"], p["max"], p["n"]))
b = s["uart_byte_gap_us"]
check(b["n"] > 500 and 84.0 <= b["mean"] <= 95.0,
      "UART byte spacing %.2f us mean (%.1f..%.1f), emulated time" % (b["mean"], b["min"], b["max"]))
check(s["mcu_bad_frames"] == 0 and s["host_bad_frames"] == 0, "no bad frame in either direction")
check(s["pwm"] == [0, 0] and s["wheel_rad_s"] == [0.0, 0.0] and s["last_status"] & 0x10,
      "motors stopped at the end: pwm %s, wheels %s, status 0x%02x" % (s["pwm"], s["wheel_rad_s"], s["last_status"]))
lines = [l.split() for l in open(w + "/truth.txt")]
cyc = [int(l[0]) for l in lines]
check(len(lines) >= 20 and all(len(l) == 4 for l in lines) and cyc == list(range(cyc[0], cyc[0] + len(cyc))),
      "truth file: %d lines `cycle x y theta`, consecutive cycles" % len(lines))
# How far the emulation fell behind wall time depends on the shared host, not on the firmware:
# reported, not asserted (a 700 ms stall was seen once on a loaded 2-core machine).
print("hil:   figure: emulation at most %.1f ms behind wall time" % s["max_behind_wall_ms"])
print("hil:   figures: PI period wall-clock %.1f us mean (%.1f..%.1f); lag gap %.1f us; Telemetry frame %.0f us wall mean"
      % (s["pi_period_wall_us"]["mean"], s["pi_period_wall_us"]["min"], s["pi_period_wall_us"]["max"],
         s["lag_gap_us"]["mean"], s["uart_frame_wall_us"]["mean"]))
sys.exit(1 if bad else 0)
PY
echo "hil: PASSED ($WORK)"
