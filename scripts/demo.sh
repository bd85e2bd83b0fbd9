#!/usr/bin/env bash
# The embedded default, end to end: install what is missing, build, simulate a scan of the
# default step master, reconstruct it, evaluate it against its certificate, print the step
# heights against the truth, and end with the path of the HTML report.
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
echo "== reconstruct, evaluate against the certificate (MPE 1 um), report"
# Exit code 1 = a verdict that is not a pass: the demo still shows its outputs.
set +e
"$tm" scan "$out/scan" --calib "$out/scan/truth.json" \
  --artefact "$root/artefacts/certificates/sim_step_master_20_50_100_300um.json" --mpe-um 1 \
  --part "simulated step master" --out "$out/report"
scan_status=$?
set -e
if [ "$scan_status" -gt 1 ]; then exit "$scan_status"; fi
echo "== step heights against the simulator's truth"
"$tm" steps "$out/report/cloud.ply" --truth "$out/scan/truth.json" --out "$out/steps.json"
echo
echo "outputs:"
echo "  scan directory   $out/scan"
echo "  point cloud      $out/report/cloud.ply  (summary $out/report/cloud.json)"
echo "  step evaluation  $out/report/steps.json"
echo "  step heights     $out/steps.json  (against the truth)"
echo "  report           $out/report/report.json"
echo "  HTML report      $out/report/report.html"
