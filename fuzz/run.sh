#!/usr/bin/env bash
# Runs one libFuzzer target for a given time and prints its executions and crashes.
#   fuzz/run.sh TARGET SECONDS      e.g. fuzz/run.sh pickle 300   (TARGET: zip pickle safetensors npy pfm sparse
#                                   intrinsics lists train_config image_header, or fuzz_<name>)
# Memory: -rss_limit_mb=1024 and -malloc_limit_mb=256, so a parser that allocates from a declared size (a header
# saying 20000x20000 in an 8 kB input) is reported as a crash instead of passing unnoticed.
# Needs the targets built in build-fuzz (see fuzz/CMakeLists.txt). The seeds in fuzz/corpus/TARGET are read only;
# new inputs go to build-fuzz/corpus/TARGET, crashing inputs to build-fuzz/crashes/TARGET/. Runs at nice 10.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="${SPADE_FUZZ_BUILD:-$here/../build-fuzz}"
name="${1:?usage: run.sh TARGET SECONDS}"
name="${name#fuzz_}"
seconds="${2:?usage: run.sh TARGET SECONDS}"
exe="$build/fuzz/fuzz_$name"
[[ -x "$exe" ]] || { echo "no $exe: build the fuzz targets first (fuzz/CMakeLists.txt)" >&2; exit 2; }
work="$build/corpus/$name"
crashes="$build/crashes/$name"
mkdir -p "$work" "$crashes"
log="$build/fuzz_$name.log"
# Leaks are reported too (detect_leaks=1): a pickle cycle would show up as one.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
set +e
nice -n 10 "$exe" "$work" "$here/corpus/$name" -max_total_time="$seconds" -max_len=8192 -timeout=10 \
  -rss_limit_mb=1024 -malloc_limit_mb=256 -print_final_stats=1 -artifact_prefix="$crashes/" >"$log" 2>&1
rc=$?
set -e
execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
found=$(find "$crashes" -type f | wc -l)
echo "fuzz_$name: ${seconds}s, executions ${execs}, exit ${rc}, crash/leak/timeout files ${found} (in $crashes), log $log"
[[ $rc -eq 0 ]] || grep -m5 -E 'ERROR|SUMMARY|runtime error|uncaught|==[0-9]+==' "$log" || true
exit $rc
