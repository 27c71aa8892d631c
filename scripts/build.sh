#!/usr/bin/env bash
# Configures and builds Fulcrum into ./build (Release).
#   scripts/build.sh [--target NAME]... [extra cmake configure args]
# Always configured with the tests and benchmarks on (extra args may override), so that one
# ./build serves start.sh and test.sh in either order: a cache left with the tests off would
# make ctest run zero tests. --target builds only the named targets (start.sh: the console's
# fulcrum and web), else everything.
set -euo pipefail
cd "$(dirname "$0")/.."
targets=()
configure=()
while [ $# -gt 0 ]; do
  case "$1" in
    --target) [ $# -ge 2 ] || { echo "build.sh: --target needs a target name" >&2; exit 2; }
              targets+=("$2"); shift 2 ;;
    --target=*) targets+=("${1#--target=}"); shift ;;
    *) configure+=("$1"); shift ;;
  esac
done
# Ninja (scripts/install-deps.sh installs it). A ./build made earlier with another generator
# cannot be reconfigured in place: its cache goes, its objects are rebuilt (./data is not in it).
if [ -f build/CMakeCache.txt ] && ! grep -q '^CMAKE_GENERATOR:INTERNAL=Ninja$' build/CMakeCache.txt; then
  echo "build.sh: ./build was made with another generator; reconfiguring it for Ninja" >&2
  rm -rf build/CMakeCache.txt build/CMakeFiles
fi
cmake -G Ninja -S . -B build -DCMAKE_BUILD_TYPE=Release -DFULCRUM_BUILD_TESTS=ON -DFULCRUM_BUILD_BENCH=ON \
      ${configure[@]+"${configure[@]}"} >/dev/null
if [ ${#targets[@]} -gt 0 ]; then
  cmake --build build -j"$(nproc)" --target "${targets[@]}"
else
  cmake --build build -j"$(nproc)"
fi
