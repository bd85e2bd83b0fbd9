#!/usr/bin/env bash
# Fresh machine to passing tests: installs the dependencies, builds, runs every ctest suite.
# Extra arguments go to ctest (e.g. -L accuracy, -R stripe).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
build="${BUILD_DIR:-$root/build}"
cd "$build"
ctest --output-on-failure -j2 "$@"
