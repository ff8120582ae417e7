#!/usr/bin/env bash
# Prepares, on this Debian machine, what scripts/gpu_check.sh needs on a GPU machine that cannot install packages:
# the header / small C++ libraries the build finds with find_package (nlohmann-json, CLI11, yaml-cpp, GoogleTest)
# unpacked from their Debian packages, and a copy of the parity fixtures (../shared beside the checkout does not
# travel to that machine). Everything goes into .gpu-deps/ (git-ignored, about 45 MB); gpu_check.sh uses it when
# it is there. With the device tool: run `bash scripts/gpu_check.sh` with carry [".gpu-deps"].
#
#   scripts/gpu_deps.sh            # SPADE_SHARED_DIR: fixtures parent (default ../shared)
set -euo pipefail
cd "$(dirname "$0")/.."
DEST=.gpu-deps
PACKAGES=(nlohmann-json3-dev libcli11-dev libyaml-cpp-dev libyaml-cpp0.7 libgtest-dev libgmock-dev)
SHARED=${SPADE_SHARED_DIR:-../shared}

rm -rf "$DEST"
mkdir -p "$DEST/debs" "$DEST/root"
# apt-get download writes into the current folder; as root it warns that _apt cannot write there, harmlessly.
(cd "$DEST/debs" && apt-get download "${PACKAGES[@]}" 2>&1 | grep -v "unsandboxed as root" || true)
for p in "${PACKAGES[@]}"; do
  ls "$DEST/debs/${p}"_*.deb >/dev/null 2>&1 || { echo "gpu_deps: could not download $p"; exit 1; }
done
for f in "$DEST"/debs/*.deb; do dpkg-deb -x "$f" "$DEST/root"; done
rm -rf "$DEST/debs"
FIXTURES="no fixtures (the parity tests will skip on the GPU machine)"
if [ -d "$SHARED/fixtures" ]; then
  mkdir -p "$DEST/shared"
  cp -r "$SHARED/fixtures" "$DEST/shared/"
  FIXTURES="the fixtures of $SHARED"
fi
echo "gpu_deps: $(du -sh "$DEST" | cut -f1) in $DEST: ${PACKAGES[*]}; $FIXTURES"
