#!/bin/sh
# SPDX-License-Identifier: MIT
# check_core.sh LIB.a - the core must not allocate, do I/O, or need anything
# but libm: list the archive's external references and fail on any other.
set -e
lib="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
nm -u "$lib" | awk 'NF {print $NF}' | grep -v ':$' | sort -u > "$tmp/undef"
nm --defined-only "$lib" | awk 'NF == 3 {print $3}' | sort -u > "$tmp/def"
comm -23 "$tmp/undef" "$tmp/def" > "$tmp/ext"
forbidden='^(malloc|calloc|realloc|free|printf|fprintf|sprintf|snprintf|vprintf|vfprintf|puts|putchar|fputs|fgets|fopen|fclose|fread|fwrite|stdout|stderr|exit|abort|open|read|write|close|ioctl|mmap)$'
# an allow-list, names spelled out: a fortified libc call (__printf_chk,
# __memcpy_chk) must not slip through a pattern
allowed='^(sqrtf?|fabsf?|atan2f?|cosf?|sinf?|sincosf?|cbrtf?|hypotf?|acosf?|log1pf?|memcpy|memmove|memset|_GLOBAL_OFFSET_TABLE_|__stack_chk_fail)$'
bad=$(grep -E "$forbidden" "$tmp/ext" | tr '\n' ' ')
if [ -n "$bad" ]; then
    echo "check: core references heap/stdio/OS symbols: $bad"
    exit 1
fi
other=$(grep -Ev "$allowed" "$tmp/ext" | tr '\n' ' ')
if [ -n "$other" ]; then
    echo "check: core references symbols outside libm: $other"
    exit 1
fi
echo "check: core external references: $(tr '\n' ' ' < "$tmp/ext")(libm only; no heap, no stdio)"
