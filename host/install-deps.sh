#!/bin/sh
# Install what ptcal's build and tests need on Debian 12 (idempotent; root).
#   host/install-deps.sh          build + tests: gcc, make, cmocka, python3, pkg-config,
#                                 python3-opencv/-yaml/-serial, the arm-none-eabi toolchain, qemu
#   host/install-deps.sh --bench  also OpenCV (the benchmark's reference)
set -e
pkgs="build-essential libcmocka-dev libv4l-dev libgpiod-dev libpng-dev libjpeg62-turbo-dev pkg-config python3 python3-opencv python3-yaml python3-serial binutils gcc-arm-none-eabi binutils-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"
if [ "$1" = "--bench" ]; then
    pkgs="$pkgs libopencv-dev g++"
fi
missing=""
for p in $pkgs; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO=sudo
    echo "install-deps: installing$missing"
    $SUDO apt-get update -q
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q $missing
fi
if ! command -v arm-none-eabi-gcc >/dev/null 2>&1; then
    echo "install-deps: note: arm-none-eabi-gcc not found; 'make check' skips the Cortex-M build" \
         "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi to add it)"
fi
