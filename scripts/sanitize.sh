#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer run of the test suite (not part of CI): configures build-asan/
# (-DSPADE_SANITIZE=ON, RelWithDebInfo, no benchmarks), builds, runs the tests and prints a summary: tests run,
# failures, and the sanitizer reports found in the test logs. A full build takes about 25 minutes on 2 cores.
#
#   bash scripts/sanitize.sh              # every test
#   bash scripts/sanitize.sh 'eval_|io_'  # only tests matching a ctest -R regex (and only their targets built)
#
# Environment: SPADE_ASAN_BUILD_DIR (default build-asan), SPADE_JOBS (build jobs, default nproc),
# SPADE_TEST_JOBS (ctest -j, default 2), ASAN_OPTIONS / UBSAN_OPTIONS (defaults below), SPADE_SHARED_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${SPADE_ASAN_BUILD_DIR:-build-asan}
JOBS=${SPADE_JOBS:-$(nproc)}
REGEX=${1:-}

cmake -S . -B "$BUILD_DIR" -G Ninja -DSPADE_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DSPADE_BUILD_TESTS=ON -DSPADE_BUILD_BENCHMARKS=OFF
CTEST_SELECT=()
if [ -n "$REGEX" ]; then
  CTEST_SELECT=(-R "$REGEX")
  # Test names are their target names (cmake/SpadeModule.cmake, src/spade/exe/CMakeLists.txt).
  mapfile -t TARGETS < <(ctest --test-dir "$BUILD_DIR" -N "${CTEST_SELECT[@]}" | sed -n 's/^ *Test *#[0-9]*: *//p')
  if [ ${#TARGETS[@]} -eq 0 ]; then
    echo "sanitize: no test matches '$REGEX'" >&2
    exit 2
  fi
  echo "sanitize: building ${#TARGETS[@]} test target(s): ${TARGETS[*]}"
  cmake --build "$BUILD_DIR" -j "$JOBS" --target "${TARGETS[@]}"
else
  cmake --build "$BUILD_DIR" -j "$JOBS"
fi

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:halt_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
echo "sanitize: ASAN_OPTIONS=$ASAN_OPTIONS UBSAN_OPTIONS=$UBSAN_OPTIONS"
SUMMARY_LOG="$BUILD_DIR/sanitize_ctest.log"
set +e
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "${SPADE_TEST_JOBS:-2}" "${CTEST_SELECT[@]}" \
  --output-log "$SUMMARY_LOG"
CTEST_RC=$?
set -e

# Every test's full output is in LastTest.log (sections "N/M Testing: name" ... "Test Passed/Failed").
FULL_LOG="$BUILD_DIR/Testing/Temporary/LastTest.log"
echo
echo "=== sanitize summary ==="
grep -E '[0-9]+% tests passed' "$SUMMARY_LOG" || echo "no ctest result line (ctest exit status $CTEST_RC)"
RUN=$(grep -cE '^ *[0-9]+/[0-9]+ Test +#[0-9]+: ' "$SUMMARY_LOG" || true)
FAILED=$(grep -E '^ *[0-9]+/[0-9]+ Test +#[0-9]+: ' "$SUMMARY_LOG" | grep -cvE ' Passed |Skipped' || true)
SKIPPED=$(grep -E '^ *[0-9]+/[0-9]+ Test +#[0-9]+: ' "$SUMMARY_LOG" | grep -c 'Skipped' || true)
echo "tests run: $RUN, failed: $FAILED, skipped: $SKIPPED"
if [ -f "$FULL_LOG" ]; then
  ASAN=$(grep -c 'ERROR: AddressSanitizer' "$FULL_LOG" || true)
  UBSAN=$(grep -cE 'runtime error: ' "$FULL_LOG" || true)
  LSAN=$(grep -c 'ERROR: LeakSanitizer' "$FULL_LOG" || true)
  echo "sanitizer reports: AddressSanitizer $ASAN, UndefinedBehaviorSanitizer $UBSAN, LeakSanitizer $LSAN"
  if [ $((ASAN + UBSAN + LSAN)) -gt 0 ]; then
    echo "tests with reports:"
    awk '/^[0-9]+\/[0-9]+ Testing: /{test=$3}
         /ERROR: AddressSanitizer|runtime error: |ERROR: LeakSanitizer/{n[test]++}
         END{for (t in n) printf "  %s: %d\n", t, n[t]}' "$FULL_LOG" | sort
    echo "(details: $FULL_LOG)"
  fi
else
  echo "no $FULL_LOG: cannot count sanitizer reports"
  ASAN=0 UBSAN=0 LSAN=0
fi
if [ "$CTEST_RC" -ne 0 ] || [ $((ASAN + UBSAN + LSAN)) -gt 0 ]; then exit 1; fi
