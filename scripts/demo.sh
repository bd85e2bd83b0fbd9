#!/usr/bin/env bash
# The embedded default, end to end: install what is missing, build, simulate a scan of the
# default step master, reconstruct it, and print the step heights against the truth.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" >/dev/null
build="${BUILD_DIR:-$root/build}"
tm="$build/tools/tracemet"
out="${DEMO_OUT:-$root/out/demo}"
# Only a directory that an earlier demo made (it carries the marker) is cleared.
if [ -e "$out" ]; then
  if [ ! -f "$out/.tracemet-demo" ]; then
    echo "demo: $out exists and was not made by demo.sh; set DEMO_OUT to another path" >&2
    exit 2
  fi
  rm -rf "$out"
fi
mkdir -p "$out"
touch "$out/.tracemet-demo"

echo "== simulating the default step-master scan (seed 1)"
"$tm" simulate --out "$out/scan" --seed 1
echo "== reconstructing (gray-weighted centroid, calibration = simulator truth)"
"$tm" reconstruct "$out/scan" --calib "$out/scan/truth.json" --out "$out/cloud.ply"
echo "== step heights"
"$tm" steps "$out/cloud.ply" --truth "$out/scan/truth.json" --out "$out/steps.json"
echo
echo "outputs:"
echo "  scan directory   $out/scan"
echo "  point cloud      $out/cloud.ply  (summary $out/cloud.json)"
echo "  step heights     $out/steps.json"
