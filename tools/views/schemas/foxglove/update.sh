#!/usr/bin/env bash
# Refreshes the vendored official Foxglove JSON Schemas from the npm package @foxglove/schemas.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && npm pack --silent "@foxglove/schemas@${1:-2.1.0}" >/dev/null && tar xzf foxglove-schemas-*.tgz)
node -e '
const s = require(process.argv[1] + "/package/dist/jsonschema/index.js");
const fs = require("fs");
for (const n of ["FrameTransform", "PoseInFrame", "SceneUpdate", "LaserScan", "Grid"])
  fs.writeFileSync(process.argv[2] + "/" + n + ".json", JSON.stringify(s[n], null, 2) + "\n");
' "$tmp" "$here"
