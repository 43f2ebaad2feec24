#!/bin/sh
# SPDX-License-Identifier: MIT
# A program built for the other real type must not link against a library
# (the link-time check of types.h); one built for the same type must.
# Usage: test_abi.sh LIB.a REAL(double|float)
set -u
lib="$1" real="$2"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
here=$(dirname "$0")
printf '#include <ptcal/ptcal.h>\nint main(void) { return ptcal_real_size() == sizeof(ptcal_real) ? 0 : 1; }\n' > "$tmp/p.c"
same="" other="-DPTCAL_REAL_FLOAT=1"
[ "$real" = float ] && same="-DPTCAL_REAL_FLOAT=1" other=""
pass=0 fail=0
if cc $same -I"$here/../include" -o "$tmp/same" "$tmp/p.c" "$lib" -lm 2>"$tmp/e1" && "$tmp/same"; then
    pass=$((pass + 1))
else
    echo "[FAIL] abi: the same real type does not link: $(cat "$tmp/e1")"; fail=$((fail + 1))
fi
if cc $other -I"$here/../include" -o "$tmp/other" "$tmp/p.c" "$lib" -lm 2>"$tmp/e2"; then
    echo "[FAIL] abi: a program for the other real type linked"; fail=$((fail + 1))
elif grep -q "ptcal_abi_real_" "$tmp/e2"; then
    pass=$((pass + 1))
else
    echo "[FAIL] abi: the link failed for another reason: $(cat "$tmp/e2")"; fail=$((fail + 1))
fi
echo "abi: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
