#!/usr/bin/env bash
# The default mission over the `serial` link against mcu.py, a microcontroller
# written from docs/protocol.md alone. Exits with the host's exit code
# (0 = goal reached).
#
#   tests/mcu_from_the_protocol/run.sh [extra apf-nav args...]
#
# APF_NAV: the host binary (default: apf-nav on PATH, else target/release/apf-nav).
# MCU_ARGS: extra arguments for mcu.py (e.g. "-v", "--no-reset-on-open").
# WORK: a directory for the pty link, the MCU's log and the run (default: a new temp dir).
set -u
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
apf_nav="${APF_NAV:-$(command -v apf-nav || echo "$root/target/release/apf-nav")}"
work="${WORK:-$(mktemp -d /tmp/mcu-from-protocol.XXXXXX)}"
mkdir -p "$work"
pty="$work/mcu.pty"

# shellcheck disable=SC2086
python3 "$here/mcu.py" --link "$pty" ${MCU_ARGS:-} >"$work/mcu.out" 2>"$work/mcu.log" &
mcu_pid=$!
for _ in $(seq 100); do [ -L "$pty" ] && break; sleep 0.05; done
if [ ! -L "$pty" ]; then
  echo "run.sh: mcu.py did not create $pty" >&2; cat "$work/mcu.log" >&2
  kill "$mcu_pid" 2>/dev/null; exit 1
fi

cd "$root"   # apf-nav finds launch.toml here
"$apf_nav" --swap link=serial --set serial.port="\"$pty\"" --quiet \
  --max-duration 120s --out "$work/run" "$@"
rc=$?

kill -TERM "$mcu_pid" 2>/dev/null
wait "$mcu_pid" 2>/dev/null
echo "--- mcu.py ($work/mcu.log, last lines)"
tail -n 5 "$work/mcu.log"
echo "run.sh: host exit code $rc; run directory $work/run"
exit "$rc"
