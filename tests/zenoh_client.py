#!/usr/bin/env python3
"""An independent Zenoh client (PyPI eclipse-zenoh, not the project's code) reading a live run.

Usage: zenoh_client.py RUN_DIR ENDPOINT READY_FILE [KEY_PREFIX] [--route]

Listens on ENDPOINT (e.g. tcp/127.0.0.1:17447), subscribes to KEY_PREFIX/telemetry (default
apfnav/robot) and then creates READY_FILE, so the run can be started with its bridge
connecting here (`zenoh.connect = [ENDPOINT]`, `zenoh.listen = []`) and every cycle is seen.
It decodes each sample from the offsets of docs/zenoh.md until the run's summary.json appears.
It checks the encoding's schema, the size, that the cycles it got are one contiguous run from
cycle 0 with no cycle twice and at least the run's cycles, and that the true pose (a simulated
link) decodes to finite numbers. With --route (a run of the route variant) it also subscribes to
KEY_PREFIX/route and KEY_PREFIX/map and checks each sample's schema, that its length is the
documented one for its valid points or cells (104 + 16 n_points, 128 + width height), finite
points, cells in -1..100, and that the run's last map shows obstacles (100).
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
ROUTE_SCHEMA = "apfnav.RouteSample.v1"
MAP_SCHEMA = "apfnav.MapSample.v1"


def fail(why):
    print(f"zenoh_client: FAIL: {why}")
    sys.exit(1)


def main():
    route = "--route" in sys.argv
    args = [a for a in sys.argv if a != "--route"]
    if len(args) < 4:
        fail("usage: zenoh_client.py RUN_DIR ENDPOINT READY_FILE [KEY_PREFIX] [--route]")
    run_dir, endpoint, ready = args[1], args[2], args[3]
    prefix = args[4] if len(args) > 4 else "apfnav/robot"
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

    routes = []
    maps = []

    def on_route(sample):
        data = sample.payload.to_bytes()
        with lock:
            if ROUTE_SCHEMA not in str(sample.encoding):
                problems.append(f"route encoding {sample.encoding} does not name {ROUTE_SCHEMA}")
                return
            (n_points,) = struct.unpack_from("<I", data, 84)
            if len(data) != 104 + 16 * n_points:
                problems.append(f"a route of {n_points} points in {len(data)} bytes")
                return
            points = [struct.unpack_from("<dd", data, 104 + 16 * i) for i in range(n_points)]
            if not all(math.isfinite(v) for p in points for v in p):
                problems.append("a route point is not finite")
            routes.append(points)

    def on_map(sample):
        data = sample.payload.to_bytes()
        with lock:
            if MAP_SCHEMA not in str(sample.encoding):
                problems.append(f"map encoding {sample.encoding} does not name {MAP_SCHEMA}")
                return
            source, width, height, decimation = struct.unpack_from("<IIII", data, 80)
            cell_m = struct.unpack_from("<d", data, 112)[0]
            (occupied,) = struct.unpack_from("<I", data, 120)
            if len(data) != 128 + width * height or width > 160 or height > 160:
                problems.append(f"a {width} x {height} map in {len(data)} bytes")
                return
            cells = struct.unpack_from(f"<{width * height}b", data, 128)
            if any(c < -1 or c > 100 for c in cells) or not cell_m > 0:
                problems.append("a map cell outside -1..100 or a bad cell size")
            if sum(1 for c in cells if c == 100) != occupied:
                problems.append(f"occupied_cells {occupied} is not the cells at 100")
            maps.append((source, width, height, occupied))

    session = zenoh.open(conf)
    subscriber = session.declare_subscriber(f"{prefix}/telemetry", on_sample)
    extra = []
    if route:
        extra.append(session.declare_subscriber(f"{prefix}/route", on_route))
        extra.append(session.declare_subscriber(f"{prefix}/map", on_map))
    open(ready, "w").close()
    deadline = time.time() + 120
    summary_path = os.path.join(run_dir, "summary.json")
    while not os.path.exists(summary_path):
        if time.time() > deadline:
            fail(f"{summary_path} did not appear within 120 s")
        time.sleep(0.1)
    time.sleep(0.5)
    subscriber.undeclare()
    for sub in extra:
        sub.undeclare()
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
    if route:
        if not routes:
            fail("the route variant ran but no route came")
        if not maps:
            fail("the route variant ran but no map came")
        if maps[-1][3] == 0:
            fail(f"the last map shows no obstacle: {maps[-1]}")
        print(f"zenoh_client: {len(routes)} routes, {len(maps)} maps, the last {maps[-1]}")
    print(
        f"zenoh_client: {len(got)} telemetry samples, cycles {cycles[0]}..{cycles[-1]} "
        f"of a {run_cycles}-cycle run, last true pose ({got[-1][2]:.3f}, {got[-1][3]:.3f})"
    )


if __name__ == "__main__":
    main()
