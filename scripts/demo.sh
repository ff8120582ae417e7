#!/usr/bin/env bash
# The main job on a fresh machine: installs what is missing (scripts/setup.sh), builds the `spade` program when
# needed (scripts/build.sh, that target only: no tests) and runs `spade demo`. Extra arguments go to `spade demo`
# (e.g. --out DIR, --weights FILE).
# Outputs go to ./spade_demo in the folder this script is called from (or to --out DIR). Weights are looked for in
# $SPADE_MODELS_DIR, else ./models of that folder, else models/ of the repository.
set -euo pipefail
CALLER_DIR=$(pwd)
cd "$(dirname "$0")/.."
REPO_DIR=$(pwd)
bash scripts/setup.sh
SPADE_BUILD_TARGETS=${SPADE_BUILD_TARGETS:-spade} bash scripts/build.sh
BUILD_DIR=${SPADE_BUILD_DIR:-build}
case "$BUILD_DIR" in /*) ;; *) BUILD_DIR="$REPO_DIR/$BUILD_DIR" ;; esac
if [ -z "${SPADE_MODELS_DIR:-}" ] && [ ! -d "$CALLER_DIR/models" ] && [ -d "$REPO_DIR/models" ]; then
  export SPADE_MODELS_DIR="$REPO_DIR/models"
fi
cd "$CALLER_DIR"
case " $* " in
  *" --out "* | *" --out="*) ;;
  *) echo "demo: writing to $CALLER_DIR/spade_demo (--out DIR to choose)" ;;
esac
# Without weights the demo runs offline on the weight-free methods; it prints the one command that fetches them.
if [ -z "$("$BUILD_DIR/src/spade/exe/spade" models 2>/dev/null | grep -m1 'present:')" ]; then
  echo "demo: no pretrained weights found; fetch them (once) with:"
  echo "  $BUILD_DIR/src/spade/exe/spade models download all"
fi
exec "$BUILD_DIR/src/spade/exe/spade" demo "$@"
