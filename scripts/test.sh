#!/usr/bin/env bash
# Fresh machine to passing tests: installs the dependencies, builds, runs the ctest suites.
# Extra arguments go to ctest (e.g. -L accuracy, -R stripe). Without arguments every suite runs
# except those labelled `slow` (statistical checks over many rendered data sets, ~25 min on two
# cores): run those with `scripts/test.sh -L slow`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
build="${BUILD_DIR:-$root/build}"
cd "$build"
if [ $# -eq 0 ]; then set -- -LE slow; fi
ctest --output-on-failure -j2 "$@"
