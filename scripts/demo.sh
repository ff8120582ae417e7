#!/usr/bin/env bash
# The main job on a fresh machine: installs what is missing (scripts/setup.sh), builds when needed
# (scripts/build.sh) and runs `spade demo`. Extra arguments go to `spade demo` (e.g. --out DIR, --weights FILE).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
BUILD_DIR=${SPADE_BUILD_DIR:-build}
exec "$BUILD_DIR/src/spade/exe/spade" demo "$@"
