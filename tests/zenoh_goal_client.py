#!/usr/bin/env python3
"""Goals from an independent Zenoh peer (PyPI eclipse-zenoh, not the project's code) to a live
held run whose bridge takes goals: `apf-nav --goals --swap zenoh=builtin --set mission.hold=true
--set 'zenoh.listen=["tcp/127.0.0.1:PORT"]' ...` in the background, then
`zenoh_goal_client.py ENDPOINT KEY_PREFIX STEP...`.

It connects to ENDPOINT, waits for the bridge's liveliness token, subscribes to
KEY_PREFIX/goal_status and KEY_PREFIX/telemetry (the true pose of a simulated link), and runs
the steps in order, each goal a request of its own id, built from the offsets of docs/zenoh.md:

  reach:X,Y            it must end `reached` (2), the true pose within 0.25 m
  preempt:X1,Y1:X2,Y2  the first; once it is active (1) for 1 s, the second (mode 0, replace):
                       the first must end `preempted` (3), the second `reached` within 0.25 m
  refuse:X,Y:CODE      it must end `refused` (4) with refusal CODE (a number: 1 not finite,
                       2 out of bounds, 3 inside an obstacle), the robot not moving for it;
                       X or Y may be `nan`

It prints one JSON line (each goal's final state and true error) and exits 0, or names the
failure and exits 1.
"""

import json
import math
import os
import struct
import sys
import threading
import time

import zenoh

GOAL_ENCODING = "application/octet-stream;apfnav.GoalSample.v1"
STATUS_SCHEMA = "apfnav.GoalStatusSample.v2"
TELEMETRY_SCHEMA = "apfnav.Telemetry.v3"
FINAL = {2, 3, 4, 5, 6, 7}
REACHED_WITHIN_M = 0.25
STILL_M = 0.01
TIMEOUT_S = 300


def fail(why):
    print(f"zenoh_goal_client: FAIL: {why}", file=sys.stderr, flush=True)
    # Not sys.exit: Zenoh's threads would keep the interpreter alive.
    os._exit(1)


def goal_bytes(goal_id, x, y):
    """A GoalSample (136 bytes): header zero, id @80, source 3 @88, mode 0 @92, x @96, y @104,
    heading unused, precision 0 (the scenario's) @128."""
    b = bytearray(136)
    struct.pack_into("<QII", b, 80, goal_id, 3, 0)
    struct.pack_into("<dd", b, 96, x, y)
    return bytes(b)


def point(text):
    x, y = text.split(",")
    return float(x), float(y)


class Peer:
    def __init__(self, endpoint, prefix):
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("listen/endpoints", "[]")
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(conf)
        self.prefix = prefix
        self.lock = threading.Lock()
        self.states = {}  # id -> [(state, refusal)]
        self.true_pose = None
        self.problems = []
        self.next_id = 1
        deadline = time.monotonic() + 120
        while not list(self.session.liveliness().get(f"{prefix}/bridge_alive")):
            if time.monotonic() > deadline:
                fail(f"{prefix}/bridge_alive never appeared")
            time.sleep(0.1)
        self.subs = [
            self.session.declare_subscriber(f"{prefix}/goal_status", self.on_status),
            self.session.declare_subscriber(f"{prefix}/telemetry", self.on_telemetry),
        ]
        self.publisher = self.session.declare_publisher(
            f"{prefix}/goal", encoding=zenoh.Encoding(GOAL_ENCODING))

    def on_status(self, sample):
        data = sample.payload.to_bytes()
        with self.lock:
            if STATUS_SCHEMA not in str(sample.encoding) or len(data) != 136:
                self.problems.append(f"goal_status: {sample.encoding}, {len(data)} bytes")
                return
            goal_id, source, state, refusal = struct.unpack_from("<QIII", data, 80)
            # A goal is (source, id): the scenario's own goals (source 0) count their ids too.
            if source == 3 or goal_id == 0:
                self.states.setdefault(goal_id, []).append((state, refusal))

    def on_telemetry(self, sample):
        data = sample.payload.to_bytes()
        if TELEMETRY_SCHEMA in str(sample.encoding) and len(data) == 448:
            with self.lock:
                self.true_pose = struct.unpack_from("<dd", data, 416)

    def send(self, x, y):
        goal_id = self.next_id
        self.next_id += 1
        self.publisher.put(goal_bytes(goal_id, x, y))
        return goal_id

    def wait(self, until, what):
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            with self.lock:
                if self.problems:
                    fail(self.problems[0])
                if until():
                    return
            if time.monotonic() > deadline:
                fail(f"{what}: not within {TIMEOUT_S} s; states {self.states}")
            time.sleep(0.02)

    def final(self, goal_id):
        self.wait(lambda: any(s in FINAL for s, _ in self.states.get(goal_id, [])),
                  f"goal {goal_id}'s outcome")
        with self.lock:
            return next(sr for sr in self.states[goal_id] if sr[0] in FINAL)

    def true_error(self, x, y):
        with self.lock:
            if self.true_pose is None:
                fail("no telemetry")
            return math.hypot(self.true_pose[0] - x, self.true_pose[1] - y)


def reached(peer, goal_id, x, y, results):
    state, refusal = peer.final(goal_id)
    if state != 2:
        fail(f"goal {goal_id} ({x}, {y}) ended in state {state} (refusal {refusal})")
    error = peer.true_error(x, y)
    results.append({"id": goal_id, "x_m": x, "y_m": y, "state": "reached",
                    "true_error_m": round(error, 4)})
    if error > REACHED_WITHIN_M:
        fail(f"goal {goal_id} reached {error:.3f} m from the true pose")


def main():
    if len(sys.argv) < 4:
        fail("usage: zenoh_goal_client.py ENDPOINT KEY_PREFIX STEP...")
    peer = Peer(sys.argv[1], sys.argv[2])
    peer.wait(lambda: peer.true_pose is not None, "the first telemetry")
    results = []
    for step in sys.argv[3:]:
        kind, *args = step.split(":")
        if kind == "reach":
            x, y = point(args[0])
            reached(peer, peer.send(x, y), x, y, results)
        elif kind == "preempt":
            (x1, y1), (x2, y2) = point(args[0]), point(args[1])
            first = peer.send(x1, y1)
            peer.wait(lambda: (1, 0) in peer.states.get(first, []), f"goal {first} active")
            time.sleep(1.0)
            second = peer.send(x2, y2)
            state, _ = peer.final(first)
            if state != 3:
                fail(f"goal {first} ended in state {state}, not preempted (3)")
            results.append({"id": first, "x_m": x1, "y_m": y1, "state": "preempted"})
            reached(peer, second, x2, y2, results)
        elif kind == "refuse":
            (x, y), code = point(args[0]), int(args[1])
            # The robot coasts a cycle or two after a goal ends: check against one at rest.
            for _ in range(60):
                with peer.lock:
                    before = peer.true_pose
                time.sleep(0.5)
                with peer.lock:
                    if math.hypot(peer.true_pose[0] - before[0], peer.true_pose[1] - before[1]) < 1e-4:
                        break
            else:
                fail("the robot never came to rest")
            with peer.lock:
                before = peer.true_pose
            goal_id = peer.send(x, y)
            state, refusal = peer.final(goal_id)
            if (state, refusal) != (4, code):
                fail(f"goal {goal_id} ({x}, {y}): state {state}, refusal {refusal}, not refused for {code}")
            time.sleep(2.0)
            with peer.lock:
                moved = math.hypot(peer.true_pose[0] - before[0], peer.true_pose[1] - before[1])
            if moved > STILL_M:
                fail(f"the robot moved {moved:.3f} m for refused goal {goal_id}")
            results.append({"id": goal_id, "state": "refused", "refusal": code,
                            "moved_m": round(moved, 4)})
        else:
            fail(f"unknown step {step!r}")
    for s in peer.subs:
        s.undeclare()
    peer.session.close()
    print(json.dumps({"goals": results}), flush=True)
    os._exit(0)


if __name__ == "__main__":
    main()
