#!/bin/sh
# SPDX-License-Identifier: MIT
# The format check catches a file off the style, names it, and passes the
# tree as committed (host/tools/check_format.sh, run by make check).
set -u
root=$(cd "$(dirname "$0")/.." && pwd)
command -v clang-format >/dev/null || { echo "test_format: skipped (clang-format missing)"; exit 0; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
tar -C "$root" --exclude=./build --exclude=./.git -cf - .clang-format host/tools src include host/cli host/io \
    host/util host/harness host/tools drivers ports examples tests 2>/dev/null | tar -C "$tmp" -xf -
fail=0
sh "$tmp/host/tools/check_format.sh" > "$tmp/out" 2>&1 || { echo "[FAIL] test_format: the tree: $(cat "$tmp/out")"; fail=1; }
# a statement split over lines and an indent of 3: both off the style
printf 'static int planted(int a)\n{\n   return a +\n        1;\n}\n' >> "$tmp/src/lens/lens.c"
if sh "$tmp/host/tools/check_format.sh" > "$tmp/out" 2>&1; then
    echo "[FAIL] test_format: a planted misformat passed"; fail=1
elif ! grep -q "src/lens/lens.c" "$tmp/out"; then
    echo "[FAIL] test_format: the report does not name the file: $(cat "$tmp/out")"; fail=1
fi
[ $fail = 0 ] && echo "test_format: 2 passed, 0 failed" || { echo "test_format: failed"; exit 1; }
