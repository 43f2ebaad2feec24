#!/bin/sh
# SPDX-License-Identifier: MIT
# check_core.sh must fail on what the core may not use: a fortified libc
# call (__printf_chk, __memcpy_chk), the heap, stdio; and pass libm.
set -u
here=$(dirname "$0")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0 fail=0
try() { # name, expect (0 pass / 1 fail), C source
    printf '%s\n' "$3" > "$tmp/$1.c"
    cc -O2 -D_FORTIFY_SOURCE=2 -c "$tmp/$1.c" -o "$tmp/$1.o" && ar rcs "$tmp/$1.a" "$tmp/$1.o"
    sh "$here/../host/tools/check_core.sh" "$tmp/$1.a" > "$tmp/$1.out" 2>&1
    got=$?
    if [ "$got" -eq "$2" ]; then pass=$((pass + 1)); else
        echo "[FAIL] check_core: $1 exited $got, want $2: $(cat "$tmp/$1.out")"; fail=$((fail + 1)); fi
}
try libm 0 '#include <math.h>
double f(double x) { return sqrt(x) + atan2(x, 1); }'
try printf_chk 1 '#include <stdio.h>
void f(int x) { printf("%d\n", x); }'
try memcpy_chk 1 '#include <string.h>
void f(char *d, const char *s, unsigned long n) { char b[8]; memcpy(b, s, n); memcpy(d, b, 8); }'
try malloc 1 '#include <stdlib.h>
void *f(unsigned long n) { return malloc(n); }'
echo "check_core: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
