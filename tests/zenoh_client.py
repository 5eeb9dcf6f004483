#!/usr/bin/env python3
"""An independent Zenoh client (PyPI eclipse-zenoh, not the project's code) reading a live run.

Usage: zenoh_client.py RUN_DIR ENDPOINT READY_FILE [KEY_PREFIX]

Listens on ENDPOINT (e.g. tcp/127.0.0.1:17447), subscribes to KEY_PREFIX/telemetry (default
apfnav/robot) and then creates READY_FILE, so the run can be started with its bridge
connecting here (`zenoh.connect = [ENDPOINT]`, `zenoh.listen = []`) and every cycle is seen.
It decodes each sample from the offsets of docs/zenoh.md until the run's summary.json appears.
It checks the encoding's schema, the size, that the cycles it got are one contiguous run from
cycle 0 with no cycle twice and at least the run's cycles, and that the true pose (a simulated
link) decodes to finite numbers.
Exits 1 on any failure, naming it.
"""
import json
import math
import os
import struct
import sys
import threading
import time

import zenoh

TELEMETRY_SCHEMA = "apfnav.Telemetry.v3"
TELEMETRY_BYTES = 448


def fail(why):
    print(f"zenoh_client: FAIL: {why}")
    sys.exit(1)


def main():
    if len(sys.argv) < 4:
        fail("usage: zenoh_client.py RUN_DIR ENDPOINT READY_FILE [KEY_PREFIX]")
    run_dir, endpoint, ready = sys.argv[1], sys.argv[2], sys.argv[3]
    prefix = sys.argv[4] if len(sys.argv) > 4 else "apfnav/robot"
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    got = []
    problems = []
    lock = threading.Lock()

    def on_sample(sample):
        data = sample.payload.to_bytes()
        encoding = str(sample.encoding)
        with lock:
            if TELEMETRY_SCHEMA not in encoding:
                problems.append(f"encoding {encoding!r} does not name {TELEMETRY_SCHEMA}")
            if len(data) != TELEMETRY_BYTES:
                problems.append(f"{len(data)} bytes, not {TELEMETRY_BYTES}")
                return
            cycle, seq = struct.unpack_from("<QQ", data, 0)
            x, y, theta = struct.unpack_from("<ddd", data, 416)
            got.append((cycle, seq, x, y, theta))

    session = zenoh.open(conf)
    subscriber = session.declare_subscriber(f"{prefix}/telemetry", on_sample)
    open(ready, "w").close()
    deadline = time.time() + 120
    summary_path = os.path.join(run_dir, "summary.json")
    while not os.path.exists(summary_path):
        if time.time() > deadline:
            fail(f"{summary_path} did not appear within 120 s")
        time.sleep(0.1)
    time.sleep(0.5)
    subscriber.undeclare()
    session.close()
    with open(summary_path) as f:
        summary = json.load(f)
    if problems:
        fail(problems[0])
    if not got:
        fail("no telemetry sample received")
    cycles = [c for c, *_ in got]
    if len(set(cycles)) != len(cycles):
        fail(f"a cycle came twice: {cycles}")
    if cycles != list(range(cycles[0], cycles[0] + len(cycles))):
        fail(f"the cycles received are not one contiguous run: {cycles}")
    run_cycles = summary["cycles"]
    if cycles[0] != 0 or len(cycles) < run_cycles:
        fail(f"cycles {cycles[0]}..{cycles[-1]} received, not all of the run's {run_cycles}")
    if not all(math.isfinite(v) for _, _, *pose in got for v in pose):
        fail("a true pose is not finite")
    print(
        f"zenoh_client: {len(got)} telemetry samples, cycles {cycles[0]}..{cycles[-1]} "
        f"of a {run_cycles}-cycle run, last true pose ({got[-1][2]:.3f}, {got[-1][3]:.3f})"
    )


if __name__ == "__main__":
    main()
