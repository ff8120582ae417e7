#!/usr/bin/env bash
# Prepares, on this Debian machine, what scripts/gpu_check.sh needs on a GPU machine that cannot install packages:
#   * the header / small C++ libraries the build finds with find_package (nlohmann-json, CLI11, yaml-cpp,
#     GoogleTest), unpacked from their Debian packages into .gpu-deps/root;
#   * a copy of the parity fixtures and FLSea's sparse CSVs (../shared beside the checkout does not travel to that
#     machine);
#   * for the streaming figure with stereo (`spade stream`): OpenCV 4.6's core, imgproc, flann, features2d and
#     calib3d libraries and headers with the libraries they load (TBB, reference BLAS/LAPACK, libGLX), without
#     imgcodecs (whose codec libraries come to ~220 MB), as .gpu-deps/opencv.tar.gz with a small
#     OpenCVConfig.cmake; the build then uses SPADE_WITH_OPENCV_IMGCODECS=OFF and reads PPM images;
#   * the Middlebury Motorcycle pair of python3-skimage as PPM (.gpu-deps/stereo/{left,right}/motorcycle.ppm).
# Everything goes into .gpu-deps/ (git-ignored, about 58 MB; the device tool carries at most 64 MiB with the
# working tree); gpu_check.sh uses what is there. With the device tool: run `bash scripts/gpu_check.sh` with
# carry [".gpu-deps"].
#
#   scripts/gpu_deps.sh            # SPADE_SHARED_DIR: fixtures parent (default ../shared)
#   SPADE_GPU_DEPS_OPENCV=0 scripts/gpu_deps.sh   # without the OpenCV subset (no streaming figure)
set -euo pipefail
cd "$(dirname "$0")/.."
DEST=.gpu-deps
PACKAGES=(nlohmann-json3-dev libcli11-dev libyaml-cpp-dev libyaml-cpp0.7 libgtest-dev libgmock-dev)
SHARED=${SPADE_SHARED_DIR:-../shared}

# Downloads Debian packages and unpacks them into $1/root (their files under usr/), without installing them.
unpack_packages() {
  local dir=$1
  shift
  mkdir -p "$dir/debs" "$dir/root"
  # apt-get download writes into the current folder; as root it warns that _apt cannot write there, harmlessly.
  (cd "$dir/debs" && apt-get download "$@" 2>&1 | grep -v "unsandboxed as root" || true)
  for p in "$@"; do
    ls "$dir/debs/${p}"_*.deb >/dev/null 2>&1 || { echo "gpu_deps: could not download $p"; exit 1; }
  done
  for f in "$dir"/debs/*.deb; do dpkg-deb -x "$f" "$dir/root"; done
  rm -rf "$dir/debs"
}

rm -rf "$DEST"
unpack_packages "$DEST" "${PACKAGES[@]}"
FIXTURES="no fixtures (the parity tests will skip on the GPU machine)"
if [ -d "$SHARED/fixtures" ]; then
  mkdir -p "$DEST/shared"
  cp -r "$SHARED/fixtures" "$DEST/shared/"
  FIXTURES="the fixtures of $SHARED"
  # geometry_sparse_raster_test reads one FLSea sparse CSV (the frames' images are left behind: 41 MB).
  if [ -d "$SHARED/data/flsea/sparse_csv" ]; then
    mkdir -p "$DEST/shared/data/flsea"
    cp -r "$SHARED/data/flsea/sparse_csv" "$DEST/shared/data/flsea/"
    FIXTURES="$FIXTURES and FLSea's sparse CSVs"
  fi
fi

OPENCV="no OpenCV subset"
if [ "${SPADE_GPU_DEPS_OPENCV:-1}" != 0 ]; then
  # Runtime libraries OpenCV's core loads (readelf -d: TBB, libblas.so.3, liblapack.so.3, libGLX) and theirs; the
  # C/C++ runtime and zlib are on every machine. Reference BLAS/LAPACK: OpenCV calls them only for large matrix
  # products and decompositions, not in SIFT matching.
  CV_PACKAGES=(libopencv-core406 libopencv-imgproc406 libopencv-flann406 libopencv-features2d406 libopencv-calib3d406
               libopencv-core-dev libopencv-imgproc-dev libopencv-flann-dev libopencv-features2d-dev
               libopencv-calib3d-dev libtbb12 libblas3 liblapack3 libgfortran5 libquadmath0 libglx0 libglvnd0
               libx11-6 libxcb1 libxau6 libxdmcp6 libbsd0 libmd0)
  CV_TMP=$(mktemp -d)
  trap 'rm -rf "$CV_TMP"' EXIT
  unpack_packages "$CV_TMP" "${CV_PACKAGES[@]}"
  LIB="$CV_TMP/root/usr/lib/x86_64-linux-gnu"
  find "$CV_TMP/root" -name '*.a' -delete  # static copies of the OpenCV modules: half the size, not linked
  rm -rf "$CV_TMP/root/usr/share"
  # Debian reaches BLAS/LAPACK through update-alternatives links, which dpkg-deb -x does not make.
  ln -s blas/libblas.so.3 "$LIB/libblas.so.3"
  ln -s lapack/liblapack.so.3 "$LIB/liblapack.so.3"
  CV_VERSION=$(ls "$LIB"/libopencv_core.so.4.* | sed 's/.*libopencv_core\.so\.//')
  mkdir -p "$LIB/cmake/opencv4"
  # Debian's own OpenCVConfig.cmake lists every module of the full install and fails on the missing ones.
  cat >"$LIB/cmake/opencv4/OpenCVConfig.cmake" <<CMAKE
# OpenCV $CV_VERSION core, imgproc, flann, features2d and calib3d from Debian's packages, unpacked by
# scripts/gpu_deps.sh (no imgcodecs): imported targets opencv_<module>, OpenCV_LIBS and OpenCV_INCLUDE_DIRS.
get_filename_component(_spade_cv_usr "\${CMAKE_CURRENT_LIST_DIR}/../../../.." ABSOLUTE)
set(_spade_cv_lib "\${_spade_cv_usr}/lib/x86_64-linux-gnu")
set(_spade_cv_modules core imgproc flann features2d calib3d)
foreach(_c IN LISTS OpenCV_FIND_COMPONENTS)
  if(NOT _c IN_LIST _spade_cv_modules)
    set(OpenCV_FOUND FALSE)
    set(OpenCV_NOT_FOUND_MESSAGE "the OpenCV of scripts/gpu_deps.sh has no \${_c} (only \${_spade_cv_modules}): configure with -DSPADE_WITH_OPENCV_IMGCODECS=OFF")
    return()
  endif()
endforeach()
set(OpenCV_VERSION $CV_VERSION)
set(OpenCV_INCLUDE_DIRS "\${_spade_cv_usr}/include/opencv4")
set(OpenCV_LIBS "")
foreach(_m IN LISTS _spade_cv_modules)
  if(NOT TARGET opencv_\${_m})
    add_library(opencv_\${_m} SHARED IMPORTED)
    set_target_properties(opencv_\${_m} PROPERTIES
      IMPORTED_LOCATION "\${_spade_cv_lib}/libopencv_\${_m}.so.$CV_VERSION"
      INTERFACE_INCLUDE_DIRECTORIES "\${OpenCV_INCLUDE_DIRS}"
      INTERFACE_LINK_OPTIONS "LINKER:-rpath-link,\${_spade_cv_lib}")
  endif()
  list(APPEND OpenCV_LIBS opencv_\${_m})
endforeach()
set(OpenCV_FOUND TRUE)
CMAKE
  cat >"$LIB/cmake/opencv4/OpenCVConfigVersion.cmake" <<CMAKE
set(PACKAGE_VERSION $CV_VERSION)
set(PACKAGE_VERSION_COMPATIBLE FALSE)
if(PACKAGE_FIND_VERSION_MAJOR EQUAL 4 AND NOT PACKAGE_FIND_VERSION VERSION_GREATER PACKAGE_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
endif()
CMAKE
  tar -C "$CV_TMP/root" -czf "$DEST/opencv.tar.gz" .
  OPENCV="OpenCV $CV_VERSION subset ($(du -sh "$DEST/opencv.tar.gz" | cut -f1) packed)"
fi

STEREO="no stereo pair (python3-skimage or numpy missing)"
SKIMAGE=/usr/lib/python3/dist-packages/skimage/data
if [ -f "$SKIMAGE/motorcycle_left.png" ]; then
  mkdir -p "$DEST/stereo/left" "$DEST/stereo/right"
  # Binary PPM (P6), which the build without OpenCV's codecs reads (io/pnm.h).
  if /usr/bin/python3 - "$SKIMAGE" "$DEST/stereo" <<'PY'
import sys
import numpy as np
import skimage.io
src, dst = sys.argv[1], sys.argv[2]
for side in ("left", "right"):
    rgb = skimage.io.imread(f"{src}/motorcycle_{side}.png")[:, :, :3].astype(np.uint8)
    with open(f"{dst}/{side}/motorcycle.ppm", "wb") as f:
        f.write(b"P6\n%d %d\n255\n" % (rgb.shape[1], rgb.shape[0]) + rgb.tobytes())
PY
  then STEREO="the Middlebury Motorcycle pair as PPM"; else rm -rf "$DEST/stereo"; fi
fi
echo "gpu_deps: $(du -sh "$DEST" | cut -f1) in $DEST: ${PACKAGES[*]}; $FIXTURES; $OPENCV; $STEREO"
