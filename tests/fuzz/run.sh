#!/bin/sh
# SPDX-License-Identifier: MIT
# make fuzz: every harness for SECONDS each over its committed seeds (the
# new inputs go to BUILD/corpus, never into the tree).  One line:
#   fuzz: H harnesses, E executions, C crashes
# and exit 1 on a crash, its reproducer left as BUILD/crash-NAME-*.
# Usage: tests/fuzz/run.sh BUILD SECONDS NAME...
B=$1
S=$2
shift 2
here=$(dirname "$0")
h=0
e=0
c=0
for name in "$@"; do
    mkdir -p "$B/corpus/$name"
    h=$((h + 1))
    # the refinement's cost grows with the matches, and 30 of them reach
    # all of its paths: 1 KiB inputs keep that harness near 10^6 an hour
    len=
    [ "$name" = matches ] && len=-max_len=1024
    if "$B/fuzz_$name" $len -max_total_time="$S" -print_final_stats=1 -artifact_prefix="$B/crash-$name-" \
        "$B/corpus/$name" "$here/corpus/$name" > "$B/$name.log" 2>&1; then
        :
    else
        c=$((c + 1))
        echo "fuzz: $name crashed; the reproducer and the log: $B/crash-$name-* $B/$name.log" >&2
        tail -30 "$B/$name.log" >&2
    fi
    runs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]*\).*/\1/p' "$B/$name.log" | tail -1)
    e=$((e + ${runs:-0}))
done
echo "fuzz: $h harnesses, $e executions, $c crashes"
[ "$c" -eq 0 ]
