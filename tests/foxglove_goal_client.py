#!/usr/bin/env python3
"""Goals clicked the way Foxglove sends them, from an independent client (PyPI `websockets`, not
the Foxglove SDK), against a live held run with the bridge taking goals:
`apf-nav --goals --swap foxglove=builtin --set mission.hold=true --out DIR ...` in the
background, then `foxglove_goal_client.py DIR STEP...`.

It waits for DIR/foxglove.addr, connects (`foxglove.sdk.v1`), checks that the server declares
clientPublish with the JSON encoding, subscribes to /goal_status and /true/pose, advertises
/goal_pose as geometry_msgs/msg/PoseStamped (JSON), and runs the steps in order:

  reach:X,Y            publish a goal; it must end `reached`, the true pose within 0.25 m
  preempt:X1,Y1:X2,Y2  publish the first; once it is active for 1 s, the second: the first must
                       end `preempted`, the second `reached` within 0.25 m
  refuse:X,Y:REFUSAL   publish a goal; it must end `refused` with REFUSAL (e.g.
                       inside_obstacle, out_of_bounds), and the robot must not move for it

A goal's states are found on /goal_status by its source (foxglove) and coordinates. It prints
one JSON line (each goal's final state and true error) and exits 0, or names the failure and
exits 1.
"""

import json
import math
import struct
import sys
import time
from pathlib import Path

from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
REACHED_WITHIN_M = 0.25
STILL_M = 0.01
TIMEOUT_S = 300


def fail(why):
    print(f"foxglove_goal_client: FAIL: {why}", file=sys.stderr)
    sys.exit(1)


def pose_stamped(x, y, yaw=0.0):
    return json.dumps({
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "world"},
        "pose": {
            "position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
        },
    }).encode()


def point(text):
    x, y = text.split(",")
    return float(x), float(y)


class Session:
    def __init__(self, ws, subs):
        self.ws = ws
        self.subs = subs  # subscription id -> topic
        self.true_pose = None
        self.states = []  # /goal_status messages, in order

    def publish(self, x, y):
        self.ws.send(b"\x01" + struct.pack("<I", 1) + pose_stamped(x, y))

    def pump(self, until, what):
        deadline = time.monotonic() + TIMEOUT_S
        while not until():
            if time.monotonic() > deadline:
                fail(f"{what}: not within {TIMEOUT_S} s; states so far {self.states}")
            frame = self.ws.recv(timeout=TIMEOUT_S)
            if isinstance(frame, str):
                m = json.loads(frame)
                if m.get("op") == "status" and m.get("level", 0) >= 2:
                    fail(f"the server refused a message: {m}")
                continue
            if len(frame) < 13 or frame[0] != 1:
                continue
            (sub,) = struct.unpack_from("<I", frame, 1)
            v = json.loads(frame[13:])
            if self.subs.get(sub) == "/true/pose":
                p = v["pose"]["position"]
                self.true_pose = (p["x"], p["y"])
            elif self.subs.get(sub) == "/goal_status":
                self.states.append(v)

    def state_of(self, x, y, final=None):
        for s in reversed(self.states):
            if s["source"] == "foxglove" and abs(s["x_m"] - x) < 1e-9 and abs(s["y_m"] - y) < 1e-9:
                if final is None or s["final"] == final:
                    return s
        return None

    def wait_final(self, x, y):
        self.pump(lambda: self.state_of(x, y, final=True) is not None, f"the goal ({x}, {y})")
        return self.state_of(x, y, final=True)

    def true_error(self, x, y):
        if self.true_pose is None:
            fail("no /true/pose message")
        return math.hypot(self.true_pose[0] - x, self.true_pose[1] - y)


def at_rest(session):
    """Waits until the true pose stops changing (the robot coasts a cycle or two after a goal
    ends), so that what a refused goal is checked against is a robot at rest."""
    for _ in range(60):
        before = session.true_pose
        until = time.monotonic() + 0.5
        session.pump(lambda: time.monotonic() > until, "half a second")
        if math.hypot(session.true_pose[0] - before[0], session.true_pose[1] - before[1]) < 1e-4:
            return
    fail("the robot never came to rest")


def reached(session, x, y, results):
    s = session.wait_final(x, y)
    if s["state"] != "reached":
        fail(f"the goal ({x}, {y}) ended {s['state']} ({s['reason']})")
    error = session.true_error(x, y)
    results.append({"x_m": x, "y_m": y, "state": "reached", "true_error_m": round(error, 4)})
    if error > REACHED_WITHIN_M:
        fail(f"the goal ({x}, {y}) reached {error:.3f} m from the true pose")


def main():
    if len(sys.argv) < 3:
        fail("usage: foxglove_goal_client.py RUN_DIR STEP...")
    run_dir = Path(sys.argv[1])
    deadline = time.monotonic() + 600
    while not (run_dir / "foxglove.addr").exists():
        if time.monotonic() > deadline:
            fail("the bridge's address never appeared")
        time.sleep(0.05)
    uri = f"ws://{(run_dir / 'foxglove.addr').read_text().strip()}"
    results = []
    with connect(uri, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=60) as ws:
        info = json.loads(ws.recv(timeout=60))
        if "clientPublish" not in info.get("capabilities", []):
            fail(f"no clientPublish: {info}")
        if "json" not in info.get("supportedEncodings", []):
            fail(f"no JSON encoding: {info}")
        channels = {}
        while not {"/goal_status", "/true/pose"} <= set(channels):
            m = json.loads(ws.recv(timeout=60))
            if m.get("op") == "advertise":
                channels.update({c["topic"]: c["id"] for c in m["channels"]})
        subs = {0: "/goal_status", 1: "/true/pose"}
        ws.send(json.dumps({
            "op": "subscribe",
            "subscriptions": [{"id": i, "channelId": channels[t]} for i, t in subs.items()],
        }))
        ws.send(json.dumps({"op": "advertise", "channels": [{
            "id": 1, "topic": "/goal_pose", "encoding": "json",
            "schemaName": "geometry_msgs/msg/PoseStamped",
        }]}))
        session = Session(ws, subs)
        session.pump(lambda: session.true_pose is not None, "the first /true/pose")
        for step in sys.argv[2:]:
            kind, *args = step.split(":")
            if kind == "reach":
                x, y = point(args[0])
                session.publish(x, y)
                reached(session, x, y, results)
            elif kind == "preempt":
                (x1, y1), (x2, y2) = point(args[0]), point(args[1])
                session.publish(x1, y1)
                session.pump(lambda: (session.state_of(x1, y1) or {}).get("state") == "active",
                             f"the goal ({x1}, {y1}) active")
                until = time.monotonic() + 1.0
                session.pump(lambda: time.monotonic() > until, "a second")
                session.publish(x2, y2)
                first = session.wait_final(x1, y1)
                if first["state"] != "preempted":
                    fail(f"the first goal ({x1}, {y1}) ended {first['state']}, not preempted")
                results.append({"x_m": x1, "y_m": y1, "state": "preempted"})
                reached(session, x2, y2, results)
            elif kind == "refuse":
                (x, y), refusal = point(args[0]), args[1]
                at_rest(session)
                before = session.true_pose
                session.publish(x, y)
                s = session.wait_final(x, y)
                if s["state"] != "refused" or s["refusal"] != refusal or not s["reason"]:
                    fail(f"the goal ({x}, {y}): {s}, not refused for {refusal}")
                until = time.monotonic() + 2.0
                session.pump(lambda: time.monotonic() > until, "two seconds")
                moved = math.hypot(session.true_pose[0] - before[0], session.true_pose[1] - before[1])
                if moved > STILL_M:
                    fail(f"the robot moved {moved:.3f} m for a refused goal")
                results.append({"x_m": x, "y_m": y, "state": "refused", "refusal": refusal,
                                "reason": s["reason"], "moved_m": round(moved, 4)})
            else:
                fail(f"unknown step {step!r}")
    print(json.dumps({"goals": results}))


if __name__ == "__main__":
    main()
