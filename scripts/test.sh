#!/usr/bin/env bash
# Installs what the project needs, builds it, and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
cd "${SPADE_BUILD_DIR:-build}"
ctest --output-on-failure -j "${SPADE_TEST_JOBS:-2}"
