#!/bin/sh
# SPDX-License-Identifier: MIT
# The Raspberry Pi (arm64) build, as the README gives it: the core, the
# drivers and the CLI cross-compiled with Debian's aarch64-linux-gnu-gcc
# against the multiarch arm64 libraries, then run under qemu-user on the
# bundled data and checked against its truth.
#   sh tests/test_arm64.sh BUILD_DIR
set -e
B=${1:-build/arm64}
make -s CC=aarch64-linux-gnu-gcc AR=aarch64-linux-gnu-ar B="$B" all >/dev/null
fail=0
for f in "$B/ptcal" "$B/libptcal.so.0.1.0" "$B/libptcal_drivers.so.0.1.0" "$B/libptcal.a"; do
    case "$(file -b "$f")" in
        *"ARM aarch64"* | *"current ar archive"*) ;;
        *) echo "[FAIL] arm64: $f is $(file -b "$f")"; fail=1 ;;
    esac
done
if aarch64-linux-gnu-objdump -f "$B/libptcal.a" | grep -v "^$" | grep "file format" | grep -qv "elf64-littleaarch64"; then
    echo "[FAIL] arm64: libptcal.a holds objects of another architecture"; fail=1
fi
if ! command -v qemu-aarch64 >/dev/null; then
    echo "arm64: built; not run (qemu-aarch64 missing; host/install-deps.sh installs qemu-user)"
    exit $fail
fi
run() { LD_LIBRARY_PATH="$B" qemu-aarch64 -L / "$B/ptcal" "$@"; }
# the seed's camera from its exact homographies, and a rendered webcam
# sequence end to end (alignment, robust solve, refinement of k1 k2)
solve=$(run solve --size 752x582 host/data/seed_exact_752x582.txt)
frames=$(run frames host/data/seq_webcam)
version=$(run --version)
/usr/bin/python3 - "$solve" "$frames" "$version" <<'PY' || fail=1
import json, sys
s, f, v = json.loads(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3]
truth = (931.954, 987.688, -0.98802, 386.005, 271.862)
got = (s["fx"], s["fy"], s["skew"], s["cx"], s["cy"])
err_s = max(abs(a - b) for a, b in zip(got, truth))
t = f["truth"]
err_f = max(abs(f[k] - t[k]) / t["fx"] for k in ("fx", "fy", "cx", "cy")) * 100
err_k1 = abs(f["distortion"][0] - t["distortion"][0])
ok = err_s < 1e-6 and err_f < 1.0 and err_k1 < 0.01
print("arm64 (qemu-user): %s; solve exact error %.2g px, frames seq_webcam error %.3f %% of f, k1 off by %.4f: %s"
      % (v.strip(), err_s, err_f, err_k1, "ok" if ok else "FAIL"))
sys.exit(0 if ok else 1)
PY
exit $fail
