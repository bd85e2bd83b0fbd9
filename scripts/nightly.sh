#!/usr/bin/env bash
# The nightly accuracy check (issue 8): builds tracemet if needed, runs a verification plan
# (default: the simulated step master, artefacts/plans/default_step_master.json) into a new
# time-stamped directory, appends every check to the history database and exits with
# `tracemet verify`'s code: 0 all pass, 1 a check failed, 6 inconclusive, 2-5 / 70 it could not
# run (docs/formats.md). The report is OUT_ROOT/<UTC time>/verification.html.
#
# usage: scripts/nightly.sh [--plan PLAN.json] [--history HISTORY.sqlite] [--out-root DIR]
#   defaults: the default plan, out/nightly/history.sqlite, out/nightly
#   (TRACEMET_NIGHTLY_HISTORY and TRACEMET_NIGHTLY_OUT override the two paths).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
plan="$root/artefacts/plans/default_step_master.json"
out_root="${TRACEMET_NIGHTLY_OUT:-$root/out/nightly}"
history="${TRACEMET_NIGHTLY_HISTORY:-}"
while [ $# -gt 0 ]; do
  case "$1" in
    --plan) plan="$2"; shift 2 ;;
    --history) history="$2"; shift 2 ;;
    --out-root) out_root="$2"; shift 2 ;;
    *) echo "nightly: unknown argument '$1' (see the head of $0)" >&2; exit 2 ;;
  esac
done
history="${history:-$out_root/history.sqlite}"  # after --out-root
# Installing packages needs root; a cron job on a prepared machine only builds.
if [ "$(id -u)" -eq 0 ]; then "$root/scripts/install-deps.sh" >/dev/null; fi
"$root/scripts/build.sh" >/dev/null
tm="${BUILD_DIR:-$root/build}/tools/tracemet"
mkdir -p "$out_root" "$(dirname "$history")"
out="$out_root/$(date -u +%Y%m%dT%H%M%SZ)"
set +e
"$tm" verify "$plan" --history "$history" --out "$out"
code=$?
set -e
echo "nightly: exit code $code; report $out/verification.html; history $history"
exit "$code"
