#!/usr/bin/env bash
# Fresh machine to passing tests: installs the dependencies, builds, runs the ctest suites.
# Extra arguments go to ctest (e.g. -L accuracy, -R stripe). Without arguments every suite runs
# except those labelled `slow` (statistical checks over many rendered data sets, ~25 min on two
# cores, plus ~1 h for the uncertainty validation of the default plan): run those with
# `scripts/test.sh -L slow`. The default run ends with `tracemet verify` of the default plan
# (exit code 1 / 6 when a check fails / is inconclusive).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
build="${BUILD_DIR:-$root/build}"
cd "$build"
default_run=0
if [ $# -eq 0 ]; then set -- -LE slow; default_run=1; fi
ctest --output-on-failure -j2 "$@"
# The default run ends with the quick verification plan (issue 8): a change that breaks the
# accuracy of the simulated system fails here even if every unit test passes.
if [ "$default_run" -eq 1 ]; then
  echo "== verification plan (artefacts/plans/default_step_master.json)"
  rm -rf "$build/verify-check"
  mkdir -p "$build/verify-check"
  "$build/tools/tracemet" verify "$root/artefacts/plans/default_step_master.json" \
    --history "$build/verify-check/history.sqlite" --out "$build/verify-check/run"
fi
