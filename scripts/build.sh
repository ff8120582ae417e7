#!/usr/bin/env bash
# Configures and builds the project into build/ (Release, Ninja). Extra arguments go to cmake's configure step.
# SPADE_BUILD_TARGETS: build only these targets (space- or comma-separated, e.g. "spade"); default: everything
# (the libraries, the `spade` program, every test and benchmark).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${SPADE_BUILD_DIR:-build}
JOBS=${SPADE_JOBS:-$(nproc)}
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release "$@"
fi
TARGETS=()
if [ -n "${SPADE_BUILD_TARGETS:-}" ]; then
  read -r -a TARGETS <<< "${SPADE_BUILD_TARGETS//,/ }"
fi
if [ ${#TARGETS[@]} -gt 0 ]; then
  cmake --build "$BUILD_DIR" -j "$JOBS" --target "${TARGETS[@]}"
else
  cmake --build "$BUILD_DIR" -j "$JOBS"
fi
