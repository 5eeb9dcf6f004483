#!/bin/sh
# The hardware watchdog in simavr (`make -C firmware stall-test`): the test
# build of the firmware (-DTEST_STALL_AT_CYCLE=6) hangs its loop at the start
# right after cycle 6 started, the motors driven. Passes when
#   - the board resets (a second boot McuHello, seq 0) about HW_WATCHDOG_MS
#     after the last cycle that ran, and boots with its counters at 0;
#   - the motors were driven before the stall and are off (PWM 0) from the
#     reset on, while no Setpoint comes (the host stops sending at the reset);
#   - every Telemetry after the reset reports STOPPED with setpoint (0, 0).
# Usage: test/stall.sh RUNNER ELF. Takes about 10 s.
set -eu
SIM=$1
ELF=$2
HERE=$(cd "$(dirname "$0")" && pwd)
WORK=$(mktemp -d /tmp/apfnav-stall.XXXXXX)
PTY=$WORK/mcu.pty
SIM_PID=
cleanup() { [ -n "$SIM_PID" ] && kill "$SIM_PID" 2>/dev/null || true; wait 2>/dev/null || true; }
trap cleanup EXIT INT TERM
fail() { echo "stall: FAIL: $*"; echo "stall: logs in $WORK"; exit 1; }

"$SIM" --elf "$ELF" --pty-link "$PTY" --stats "$WORK/sim.json" >"$WORK/sim.out" 2>"$WORK/sim.err" &
SIM_PID=$!
i=0; while [ ! -L "$PTY" ]; do i=$((i+1)); [ $i -gt 100 ] && fail "no pty symlink after 5 s"; sleep 0.05; done
python3 "$HERE/stall_host.py" "$PTY" 8 >"$WORK/host.json" || fail "stall_host.py"
sleep 1.5   # the runner rewrites its stats every second
python3 - "$WORK/host.json" "$WORK/sim.json" <<'PY' || fail "checks (see above)"
import json, sys
host, sim = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
before, after = host["before"], host["after"]
print("stall: %d Telemetry before the reset (cycles %d..%d), %d after; %d setpoints sent" % (
    len(before), before[0]["cycle"], before[-1]["cycle"], len(after), host["setpoints"]))
print("stall: runner: boot hellos %d, last at %.3f s; PWM max %d before it, %d since" % (
    sim["boot_hellos"], sim["last_boot_sim_s"], sim["pwm_max_before_last_boot"], sim["pwm_max_since_last_boot"]))
bad = []
if not host["reset"] or sim["boot_hellos"] != 2: bad.append("no reset seen")
if before[-1]["cycle"] != 5: bad.append("the last cycle before the stall is %d, want 5" % before[-1]["cycle"])
if sim["pwm_max_before_last_boot"] < 50: bad.append("motors were not driven before the stall")
if sim["pwm_max_since_last_boot"] != 0: bad.append("motors driven after the reset")
if not after: bad.append("no Telemetry after the reset")
elif after[0]["cycle"] != 0 or after[0]["tick_ms"] > 100: bad.append("counters did not restart: %s" % after[0])
if any(t["status"] & 0x10 == 0 or tuple(t["setpoint"]) != (0, 0) for t in after): bad.append("not STOPPED after the reset")
# The hung cycle started 480 ms after the last one reported; the boot Hello follows 250 ms later.
stall_s = sim["last_boot_sim_s"] - (before[-1]["tick_ms"] + 480) / 1000.0
print("stall: reset %.0f ms after the hung cycle's start" % (stall_s * 1e3))
if not 0.2 < stall_s < 0.4: bad.append("reset %.3f s after the hang, want about 0.25 s" % stall_s)
for b in bad: print("stall: FAIL:", b)
sys.exit(1 if bad else 0)
PY
echo "stall: PASSED"
