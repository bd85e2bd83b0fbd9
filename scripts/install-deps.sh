#!/usr/bin/env bash
# Installs every Debian package that tracemet's build, tests and benchmarks need.
# Idempotent: packages already present are skipped. Runs apt-get itself when root, otherwise
# prints the exact command to run.
set -euo pipefail

PACKAGES=(
  build-essential cmake ccache pkg-config
  libeigen3-dev          # linear algebra
  libceres-dev           # non-linear least squares (calibration)
  libboost-dev           # Boost.Math t-distribution quantiles (header-only)
  libopencv-dev          # images, filters, cv::projectPoints reference
  libcgal-dev            # AABB trees (mesh ray casting, closest points), exact flatness
  libpcl-dev             # the PCL ICP baseline of bench/bench_align (bench only)
  nlohmann-json3-dev     # JSON
  libssl-dev             # SHA-256 of every frame and input (libcrypto)
  libtbb-dev             # parallel frames
  libsqlite3-dev         # the verification history database (evaluate/verification_history.h)
  libgtest-dev libgmock-dev
  libbenchmark-dev
  python3-jsonschema     # the report's JSON Schema check in tests/reports (Debian /usr/bin/python3)
  chromium               # the report's PDF and the browser test (tests/reports, label browser)
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

cmd="apt-get install -y --no-install-recommends ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: missing packages: ${missing[*]}"
  echo "install-deps: run as root:  apt-get update && $cmd"
  exit 1
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
# shellcheck disable=SC2086
apt-get install -y -qq --no-install-recommends ${missing[*]} >/dev/null
echo "install-deps: done"
