"""Validates every message of a run's run.mcap that claims a Foxglove well-known schema
(`foxglove.*`) against the official JSON Schemas of the npm package @foxglove/schemas, an
independent check beside the logger's own tests. Also checks that log times are Unix-epoch
nanoseconds (within a day of now) and that the channels Foxglove users look for exist.

    python3 tests/validate_foxglove.py RUN_DIR SCHEMA_DIR [--require TOPIC ...]

SCHEMA_DIR holds <Name>.json per schema (as `.ci/run` extracts them from the npm package).
"""
import json
import sys
import time
from collections import Counter
from pathlib import Path

import jsonschema
from mcap.reader import make_reader

run, schema_dir = Path(sys.argv[1]), Path(sys.argv[2])
required = sys.argv[sys.argv.index("--require") + 1 :] if "--require" in sys.argv else []

validators = {}
counts = Counter()
raw = Counter()
first_log_time = None
with open(run / "run.mcap", "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        if first_log_time is None:
            first_log_time = message.log_time
        raw[channel.topic] += 1
        if schema is None or not schema.name.startswith("foxglove."):
            continue
        name = schema.name.split(".", 1)[1]
        if name not in validators:
            official = json.loads((schema_dir / f"{name}.json").read_text())
            validators[name] = jsonschema.Draft202012Validator(official)
        errors = sorted(validators[name].iter_errors(json.loads(message.data)), key=str)
        if errors:
            sys.exit(f"{channel.topic} ({schema.name}): {errors[0].message} at {list(errors[0].path)}")
        counts[channel.topic] += 1

missing = [t for t in required if counts[t] == 0]
if missing:
    sys.exit(f"run.mcap lacks Foxglove channels {missing}; has {dict(counts)}")
# The range sensor's scans: one foxglove.LaserScan per scan sample, in the robot frame /tf has.
if raw["apfnav/scan"] != counts["/scan"]:
    sys.exit(f"{raw['apfnav/scan']} scan samples but {counts['/scan']} /scan LaserScan messages")
now_ns = time.time_ns()
if first_log_time is None or abs(now_ns - first_log_time) > 86_400 * 10**9:
    sys.exit(f"log_time is not Unix-epoch nanoseconds near now: {first_log_time} vs {now_ns}")
print("Foxglove messages valid against @foxglove/schemas:", dict(counts))
