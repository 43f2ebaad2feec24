#!/bin/sh
# SPDX-License-Identifier: MIT
# The core for the other embedded targets, warning-free (-Werror), each
# with its .text size; and no double-precision helper (__aeabi_d*, or
# soft-double __*df3 on RISC-V) in any float build: the float core on a
# single-precision FPU must stay in hardware floats.
#   Cortex-M0+  (no FPU, soft float)       float
#   Cortex-M4F  (fpv4-sp-d16)              float   (make cross's build too)
#   Cortex-M7   (fpv5-d16, double in hw)   float and double
#   RISC-V rv32imafc (riscv64-unknown-elf-gcc + picolibc, when installed)
# Usage: tests/test_cross_targets.sh BUILDDIR
set -u
out=${1:-build/cross-targets}
here=$(cd "$(dirname "$0")/.." && pwd)
srcs=$(cd "$here" && ls src/*/*.c)
fail=0
build() { # name cc flags real
    name=$1 cc=$2 flags=$3 real=$4
    d="$out/$name"
    rm -rf "$d"
    mkdir -p "$d"
    def=""
    [ "$real" = float ] && def="-DPTCAL_REAL_FLOAT=1"
    for s in $srcs; do
        o="$d/$(echo "$s" | tr / _ | sed 's/\.c$/.o/')"
        if ! $cc -std=c99 -Wall -Wextra -Werror -Os $flags $def -DPTCAL_SPEED=0 -ffunction-sections -fdata-sections \
            -fno-math-errno -I"$here/include" -I"$here/src" -c "$here/$s" -o "$o" 2>"$d/err.txt"; then
            echo "[FAIL] cross $name ($real): $s: $(head -3 "$d/err.txt")"
            fail=1
            return
        fi
    done
    text=$(size -t "$d"/*.o 2>/dev/null | tail -1 | awk '{print $1}')
    [ -n "$text" ] || text=$(${cc%gcc}size -t "$d"/*.o | tail -1 | awk '{print $1}')
    dbl=""
    if [ "$real" = float ]; then
        dbl=$(${cc%gcc}nm -u "$d"/*.o | awk '{print $NF}' | grep -E '^__aeabi_(d|[fil]2d|d2)|^__(add|sub|mul|div)df3$|^__(extendsfdf2|truncdfsf2)$' | sort -u | tr '\n' ' ')
    fi
    if [ -n "$dbl" ]; then
        echo "[FAIL] cross $name ($real): double-precision helpers in a float build: $dbl"
        fail=1
    else
        echo "cross $name ($real, -Os): core .text $text bytes, warning-free$( [ "$real" = float ] && echo ", no double helpers")"
    fi
}
if command -v arm-none-eabi-gcc >/dev/null; then
    build m0plus arm-none-eabi-gcc "-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft" float
    build m4f arm-none-eabi-gcc "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16" float
    build m7 arm-none-eabi-gcc "-mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16" float
    build m7 arm-none-eabi-gcc "-mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16" double
else
    echo "cross: arm-none-eabi-gcc missing: the Cortex-M builds skipped (host/install-deps.sh installs it)"
fi
if command -v riscv64-unknown-elf-gcc >/dev/null && [ -d /usr/lib/picolibc/riscv64-unknown-elf ]; then
    build rv32imafc riscv64-unknown-elf-gcc "-march=rv32imafc -mabi=ilp32f --specs=picolibc.specs" float
else
    echo "cross: riscv64-unknown-elf-gcc with picolibc not installed: the RISC-V build skipped" \
         "(host/install-deps.sh installs gcc-riscv64-unknown-elf and picolibc-riscv64-unknown-elf: 1.2 GB)"
fi
exit $fail
