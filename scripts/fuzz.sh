#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs them for a fixed time: the request
# parsers for SECONDS (default 30 s), then the serial frame decoder for a quarter of it (at
# least 5 s), and the firmware's receive path as long. The request parsers run from the seed corpus (fuzz/corpus) with the field dictionary
# (fuzz/requests.dict). Exits non-zero on any finding: a crash, a sanitizer report, or an
# exception other than a named RequestError (fuzz/requests_fuzz.cpp).
#   scripts/fuzz.sh [SECONDS]
#   FULCRUM_FUZZ_JOBS=1          build with one job (default: nproc)
#   FULCRUM_FUZZ_BUILD_DIR=dir   build there (default: build-fuzz)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
jobs="${FULCRUM_FUZZ_JOBS:-$(nproc)}"
build="${FULCRUM_FUZZ_BUILD_DIR:-build-fuzz}"
if [ -f "$build/CMakeCache.txt" ] && ! grep -q '^CMAKE_GENERATOR:INTERNAL=Ninja$' "$build/CMakeCache.txt"; then
  rm -rf "$build/CMakeCache.txt" "$build/CMakeFiles"  # made with another generator: reconfigured for Ninja
fi
cmake -G Ninja -S . -B "$build" -DFULCRUM_FUZZ=ON -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=Debug >/dev/null
cmake --build "$build" -j"$jobs" --target requests_fuzz serial_frame_fuzz firmware_fuzz
work="$(mktemp -d)"
serial_work="$(mktemp -d)"
firmware_work="$(mktemp -d)"
trap 'rm -rf "$work" "$serial_work" "$firmware_work"' EXIT
cp fuzz/corpus/* "$work/"
"$build"/fuzz/requests_fuzz -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -dict=fuzz/requests.dict "$work" 2>&1 | tail -n 15
# The serial frame decoder (drivers/protocol): a quarter of the time, at least 5 s.
serial_seconds=$(( seconds / 4 > 5 ? seconds / 4 : 5 ))
"$build"/fuzz/serial_frame_fuzz -max_total_time="$serial_seconds" -timeout=10 -max_len=1024 -print_final_stats=1 \
    "$serial_work" 2>&1 | tail -n 6
# The firmware's receive path and tick (drivers/arduino/firmware_core), as long.
"$build"/fuzz/firmware_fuzz -max_total_time="$serial_seconds" -timeout=10 -max_len=2048 -print_final_stats=1 \
    "$firmware_work" 2>&1 | tail -n 6
