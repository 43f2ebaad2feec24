#!/bin/sh
# SPDX-License-Identifier: MIT
# check_format.sh - list the C sources whose formatting differs from
# .clang-format and exit 1 if there are any (make fmt rewrites them).
#   check_format.sh --list   print the files the style covers (make fmt's list)
# The style is clang-format 14's (Debian 12); another major version formats
# some constructs differently, so the check is skipped there unless
# FORMAT_STRICT=1.  CLANG_FORMAT names the binary (default clang-format).
set -u
cd "$(dirname "$0")/../.." || exit 2
files=$( (find src include host drivers ports examples -name '*.c' -o -name '*.h'; ls tests/*.c) | LC_ALL=C sort)
if [ "${1:-}" = "--list" ]; then
    echo "$files"
    exit 0
fi
cf=${CLANG_FORMAT:-clang-format}
if ! command -v "$cf" >/dev/null 2>&1; then
    echo "check_format: $cf not found (host/install-deps.sh installs it)" >&2
    exit 2
fi
major=$("$cf" --version | sed -n 's/.*version \([0-9]*\).*/\1/p')
if [ "$major" != 14 ] && [ "${FORMAT_STRICT:-0}" != 1 ]; then
    echo "check_format: skipped ($cf is version $major; the style is clang-format 14's)"
    exit 0
fi
# one run over every file; each file needing a change gets warnings
# "FILE:LINE:COL: warning: code should be clang-formatted"
bad=$("$cf" --style=file --dry-run $files 2>&1 | sed -n 's/^\([^:]*\):[0-9]*:[0-9]*: warning: code should be clang-formatted.*/\1/p' | uniq)
if [ -n "$bad" ]; then
    echo "check_format: $(echo "$bad" | wc -l) file(s) differ from .clang-format (make fmt):"
    echo "$bad" | sed 's/^/  /'
    exit 1
fi
echo "check_format: $(echo "$files" | wc -l) files formatted as .clang-format says"
