#!/bin/sh
# SPDX-License-Identifier: MIT
# Install what ptcal's build and tests need on Debian 12 (idempotent; root).
#   host/install-deps.sh          build + tests: gcc, make, cmocka, python3, pkg-config,
#                                 python3-opencv/-yaml/-serial/-cffi, clang (libFuzzer), the
#                                 arm-none-eabi toolchain, qemu, the RISC-V toolchain
#                                 with picolibc (make check's rv32imafc build: 115 MB
#                                 to fetch, 1.2 GB installed); on amd64 also the
#                                 arm64 cross build (gcc-aarch64-linux-gnu, the arm64
#                                 development packages through multiarch, qemu-user)
#   host/install-deps.sh --bench  also OpenCV (the benchmark's reference)
#   host/install-deps.sh --minimal  only what building and running on the
#                                 device needs (make, make install, ptcal rig
#                                 on a Pi): no test tools, no ARM toolchain,
#                                 no qemu, no RISC-V (about 2 GiB less)
set -e
device="build-essential pkg-config libv4l-dev libgpiod-dev libpng-dev libjpeg62-turbo-dev"
case "$1" in
    "" | --bench | --minimal) ;;
    *) echo "install-deps: unknown option '$1' (--bench, --minimal)" >&2; exit 2 ;;
esac
if [ "$1" = "--minimal" ]; then
    pkgs="$device"
else
    pkgs="$device libcmocka-dev python3 python3-opencv python3-yaml python3-serial python3-cffi clang libclang-rt-14-dev clang-format clang-tidy binutils gcc-arm-none-eabi binutils-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm gcc-riscv64-unknown-elf picolibc-riscv64-unknown-elf"
fi
# make test-arm64 (the Raspberry Pi build) from an amd64 machine: the
# cross compiler, the device libraries for arm64, and qemu-user to run it
cross64=""
if [ "$1" != "--minimal" ] && [ "$(dpkg --print-architecture)" = amd64 ]; then
    cross64="libv4l-dev:arm64 libgpiod-dev:arm64 libpng-dev:arm64 libjpeg62-turbo-dev:arm64"
    pkgs="$pkgs gcc-aarch64-linux-gnu qemu-user $cross64"
fi
if [ "$1" = "--bench" ]; then
    pkgs="$pkgs libopencv-dev g++ hugin-tools"
fi
missing=""
for p in $pkgs; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO=sudo
    echo "install-deps: installing$missing"
    if [ -n "$cross64" ] && ! dpkg --print-foreign-architectures | grep -qx arm64; then
        $SUDO dpkg --add-architecture arm64
    fi
    $SUDO apt-get update -q
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q $missing
fi
if [ "$1" != "--minimal" ] && ! command -v arm-none-eabi-gcc >/dev/null 2>&1; then
    echo "install-deps: note: arm-none-eabi-gcc not found; 'make check' skips the Cortex-M build" \
         "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi to add it)"
fi
