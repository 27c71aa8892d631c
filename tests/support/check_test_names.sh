#!/usr/bin/env bash
# Fails when a Catch test name has a ';': catch_discover_tests splits the name there into two
# ctest entries that run nothing ("No test cases matched"). Reads the names each program lists
# (so a name split over two source lines is seen whole). Catch exits with the number of tests
# it listed, so a program is checked by what it prints, not by its status.
#   check_test_names.sh PROGRAM...
set -u
bad=0
for program in "$@"; do
  names="$("$program" --list-test-names-only)"
  if [ -z "$names" ]; then
    echo "check_test_names: $program listed no test names" >&2
    exit 2
  fi
  if found="$(grep -n ';' <<<"$names")"; then
    sed "s|^|$(basename "$program"): |" <<<"$found"
    bad=1
  fi
done
[ "$bad" -eq 0 ] || echo "check_test_names: a test name above has a ';'" >&2
exit "$bad"
