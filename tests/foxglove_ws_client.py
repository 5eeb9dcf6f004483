#!/usr/bin/env python3
"""An independent Foxglove WebSocket client (PyPI `websockets`, not the Foxglove SDK) against a
live run of the bridge: `apf-nav --swap foxglove=builtin --set foxglove.wait_for_client=true
--out DIR ...` started in the background, then `foxglove_ws_client.py DIR [--route]`.

It waits for DIR/foxglove.addr, connects with the `foxglove.sdk.v1` subprotocol (the SDK's name
for foxglove.websocket.v1), checks serverInfo (read-only: no publish/services/parameters) and the
advertised channels and schemas, subscribes to every channel, and reads until the bridge closes
at the run's end. Each /tf and pose message is put in the cycle of the sample the bridge sent just
before it (apfnav/telemetry or apfnav/pose, which carry header.cycle); every cycle of the run must
have one of each. Every message of every channel is validated against the JSON schema its
channel advertised (for the Foxglove topics, the official schemas vendored in tools/views). Then
it compares its counts with the bridge's own (summary.json). With `--route` (a run of the route
variant) it also expects the route and the map: at least one `/map` foxglove.Grid, each in the
world frame with `row_stride * rows` bytes of INT8 occupancy decoding to -1..100, its cells the
ones of the apfnav/map sample sent just before it, and obstacles (100) in the last one. Exit 1 on
any failure.
"""

import base64
import json
import struct
import sys
import time
from pathlib import Path

import jsonschema
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
EXPECTED = {
    "/tf": "foxglove.FrameTransform",
    "/odometry/pose": "foxglove.PoseInFrame",
    "/true/pose": "foxglove.PoseInFrame",
    "/scene": "foxglove.SceneUpdate",
    "/world": "apfnav.World.v1",
    "/scan": "foxglove.LaserScan",
    "/goal_status": "apfnav.GoalStatus.v1",
    "/map": "foxglove.Grid",
    "apfnav/telemetry": None,
    "apfnav/pose": None,
    "apfnav/setpoint": None,
    "apfnav/cycle_report": None,
    "apfnav/command": None,
    "apfnav/scan": None,
    "apfnav/goal": None,
    "apfnav/goal_status": None,
    "apfnav/route": None,
    "apfnav/map": None,
}


def fail(why):
    print(f"foxglove_ws_client: FAIL: {why}", file=sys.stderr)
    sys.exit(1)


def wait_for(path, what, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if time.monotonic() > deadline:
            fail(f"{what} ({path}) did not appear within {timeout_s} s")
        time.sleep(0.05)


def check_grid(grid, sample):
    """A /map grid: in the world frame, INT8 occupancy, the cells of its map sample."""
    if sample is None:
        fail("a /map grid came before any apfnav/map sample")
    if grid["frame_id"] != "world":
        fail(f"/map in frame {grid['frame_id']!r}")
    if grid["fields"] != [{"name": "occupancy", "offset": 0, "type": 2}]:
        fail(f"/map fields {grid['fields']}")
    data = base64.b64decode(grid["data"])
    width, height = grid["column_count"], sample["height"]
    if grid["cell_stride"] != 1 or grid["row_stride"] != width or len(data) != width * height:
        fail(f"/map: {len(data)} bytes for {width} x {height} cells")
    cells = [b - 256 if b > 127 else b for b in data]
    if any(c < -1 or c > 100 for c in cells):
        fail("/map: a cell outside -1..100")
    if cells != sample["cells"] or width != sample["width"]:
        fail("/map: its cells are not the ones of the map sample before it")
    if abs(grid["cell_size"]["x"] - sample["cell_m"]) > 1e-12:
        fail(f"/map: cell size {grid['cell_size']} for {sample['cell_m']} m")


def main():
    if len(sys.argv) not in (2, 3) or (len(sys.argv) == 3 and sys.argv[2] != "--route"):
        fail("usage: foxglove_ws_client.py RUN_DIR [--route]")
    run_dir = Path(sys.argv[1])
    route = len(sys.argv) == 3
    # Generous: the launcher may still be building or starting on a loaded machine.
    wait_for(run_dir / "foxglove.addr", "the bridge's address", 600)
    address = (run_dir / "foxglove.addr").read_text().strip()
    uri = f"ws://{address}"
    with connect(uri, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=60) as ws:
        if ws.subprotocol != SUBPROTOCOL:
            fail(f"negotiated {ws.subprotocol!r}")
        info = json.loads(ws.recv(timeout=60))
        if info.get("op") != "serverInfo":
            fail(f"first message: {info}")
        caps = set(info.get("capabilities", []))
        if caps & {"clientPublish", "services", "parameters", "parametersSubscribe"}:
            fail(f"not read-only: capabilities {caps}")
        channels = {}
        while len(channels) < len(EXPECTED):
            m = json.loads(ws.recv(timeout=60))
            if m.get("op") == "advertise":
                for c in m["channels"]:
                    channels[c["topic"]] = c
        if set(channels) != set(EXPECTED):
            fail(f"advertised {sorted(channels)}, expected {sorted(EXPECTED)}")
        for topic, schema_name in EXPECTED.items():
            c = channels[topic]
            if c["encoding"] != "json" or c["schemaEncoding"] != "jsonschema":
                fail(f"{topic}: {c['encoding']} / {c['schemaEncoding']}")
            if schema_name and c["schemaName"] != schema_name:
                fail(f"{topic}: schema {c['schemaName']}")
            json.loads(c["schema"])
        topics = list(EXPECTED)
        validators = {t: jsonschema.Draft202012Validator(json.loads(channels[t]["schema"])) for t in topics}
        ws.send(json.dumps({
            "op": "subscribe",
            "subscriptions": [{"id": i, "channelId": channels[t]["id"]} for i, t in enumerate(topics)],
        }))
        received = {t: 0 for t in topics}
        per_cycle = {k: set() for k in ("tf base_link", "tf base_link_estimate", "/true/pose", "/odometry/pose")}
        telemetry_cycle = pose_cycle = None
        map_sample = None
        grids = []
        while True:
            try:
                frame = ws.recv(timeout=120)
            except Exception:  # closed by the bridge at the run's end
                break
            if isinstance(frame, str) or len(frame) < 13 or frame[0] != 1:
                continue
            (sub_id,) = struct.unpack_from("<I", frame, 1)
            topic = topics[sub_id]
            v = json.loads(frame[13:])
            received[topic] += 1
            errors = sorted(validators[topic].iter_errors(v), key=str)
            if errors:
                fail(f"{topic}: message does not match its advertised schema: {errors[0].message}")
            if topic == "apfnav/telemetry":
                telemetry_cycle = v["header"]["cycle"]
            elif topic == "apfnav/pose":
                pose_cycle = v["header"]["cycle"]
            elif topic == "apfnav/map":
                map_sample = v
            elif topic == "/map":
                check_grid(v, map_sample)
                grids.append(v)
            elif topic == "/true/pose":
                per_cycle["/true/pose"].add(telemetry_cycle)
            elif topic == "/odometry/pose":
                per_cycle["/odometry/pose"].add(pose_cycle)
            elif topic == "/tf":
                if v["child_frame_id"] == "base_link":
                    per_cycle["tf base_link"].add(telemetry_cycle)
                else:
                    per_cycle["tf base_link_estimate"].add(pose_cycle)

    wait_for(run_dir / "summary.json", "summary.json", 120)
    summary = json.loads((run_dir / "summary.json").read_text())
    cycles = summary["cycles"]
    if summary["end_reason"] != "goal_reached" or cycles < 20:
        fail(f"the run: {summary['end_reason']} after {cycles} cycles")
    for name, seen in per_cycle.items():
        missing = [c for c in range(1, cycles - 1) if c not in seen]
        if missing:
            fail(f"{name}: no message in cycles {missing}")
    counters = summary["processes"]["foxglove"]["facts"]["counters"]
    if route:
        if received["apfnav/route"] < 1:
            fail("the route variant ran but no route came")
        if not grids:
            fail("the route variant ran but no /map grid came")
        last = base64.b64decode(grids[-1]["data"])
        if not any(b == 100 for b in last):
            fail("the last /map shows no obstacle")
        if received["/map"] != received["apfnav/map"]:
            fail(f"{received['/map']} /map grids for {received['apfnav/map']} map samples")
    for topic in ("/tf", "/odometry/pose", "apfnav/telemetry", "apfnav/pose"):
        if counters["sent_by_topic"][topic] != received[topic]:
            fail(f"{topic}: bridge sent {counters['sent_by_topic'][topic]}, client got {received[topic]}")
    print(
        f"foxglove_ws_client: ok: {uri}, {cycles} cycles, every cycle had /tf and both poses; "
        f"received {received['/tf']} /tf, {received['/odometry/pose']} /odometry/pose, "
        f"{received['apfnav/telemetry']} telemetry, {received['/map']} /map; "
        f"bridge missed {counters['missed']}"
    )


if __name__ == "__main__":
    main()
