#!/bin/sh
# SPDX-License-Identifier: MIT
# Every source, script and build file says its licence (LICENSE: MIT).
missing=$(find src include drivers host ports tests examples .ci Makefile -type f \
    \( -name '*.conf' -o -name '*.service' -o -name '*.c' -o -name '*.h' -o -name '*.cpp' -o -name '*.hpp' -o -name '*.py' -o -name '*.sh' \
       -o -name '*.ld' -o -name '*.map' -o -name '*.in' -o -name Makefile -o -name run \) \
    -exec grep -L 'SPDX-License-Identifier: MIT' {} +)
if [ -n "$missing" ]; then
    echo "[FAIL] spdx: no SPDX-License-Identifier in:"
    echo "$missing"
    exit 1
fi
[ -f LICENSE ] || { echo "[FAIL] spdx: no LICENSE file"; exit 1; }
echo "spdx: every source file carries its licence"
