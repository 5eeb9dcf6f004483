"""Reads a run's run.mcap with the Python `mcap` package (an independent reader) and checks
that each channel holds one message per sample its publisher sent, per summary.json.

    python3 tests/read_mcap.py RUN_DIR
"""
import json
import sys
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader

run = Path(sys.argv[1])
summary = json.loads((run / "summary.json").read_text())
counts = Counter()
with open(run / "run.mcap", "rb") as f:
    for _schema, channel, message in make_reader(f).iter_messages():
        counts[channel.topic] += 1
        json.loads(message.data)  # every message is JSON
procs = summary["processes"]
expected = {
    "apfnav/telemetry": procs["link"]["facts"]["counters"]["cycles"] + 1,
    "apfnav/pose": procs["odometry"]["facts"]["counters"]["processed"],
    "apfnav/setpoint": procs["planner"]["facts"]["counters"]["processed"],
    "/world": 1,
}
with open(run / "run.mcap", "rb") as f:
    attachments = [a.name for a in make_reader(f).iter_attachments()]
if not any(a.endswith("launch.toml") for a in attachments) or not any(
    a.endswith("paper.toml") or a.endswith("scenario.toml") for a in attachments
):
    sys.exit(f"run.mcap lacks the launch file or the scenario as attachments: {attachments}")
bad = {k: (counts[k], v) for k, v in expected.items() if counts[k] != v}
print("run.mcap channels:", dict(counts))
if bad:
    sys.exit(f"message counts differ (found, expected): {bad}")
print("run.mcap: message counts match the processes' counters")
