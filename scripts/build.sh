#!/usr/bin/env bash
# Configures and builds tracemet (Release) into ${BUILD_DIR:-build}. Used by test.sh and demo.sh.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${BUILD_DIR:-$root/build}"
# ccache keyed on paths relative to the checkout, so another clone on this machine reuses objects.
export CCACHE_BASEDIR="$root"
jobs="$(nproc 2>/dev/null || echo 2)"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build "$build" -j"$jobs"
