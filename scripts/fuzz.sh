#!/usr/bin/env bash
# Builds the libFuzzer target for the request parsers with clang and runs it for a fixed
# time (default 30 s) from the seed corpus. Exits non-zero on any crash or sanitizer report.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
cmake -S . -B build-fuzz -DFULCRUM_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=Debug >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target requests_fuzz
work="$(mktemp -d)"
cp fuzz/corpus/* "$work/"
build-fuzz/fuzz/requests_fuzz -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 "$work" 2>&1 | tail -n 15
rm -rf "$work"
