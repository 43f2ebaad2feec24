#!/bin/sh
# SPDX-License-Identifier: MIT
# make install into a staging DESTDIR, then build and run a program against
# the installed headers and library found through the installed ptcal.pc.
set -e
stage=$(mktemp -d)
sysinst=
cleanup() {
    rm -rf "$stage"
    if [ -n "$sysinst" ]; then
        make -s uninstall PREFIX=/usr/local >/dev/null 2>&1 || true
        ldconfig 2>/dev/null || true
    fi
}
trap cleanup EXIT
make -s install PREFIX=/usr/local DESTDIR="$stage" >/dev/null
pass=0
fail=0
check() {
    if [ -e "$stage/usr/local/$1" ]; then pass=$((pass + 1)); else echo "[FAIL] install: missing $1"; fail=$((fail + 1)); fi
}
for f in include/ptcal/ptcal.h include/ptcal/types.h include/ptcal/linalg.h include/ptcal/calib.h \
         include/ptcal/align.h include/ptcal/rig.h include/ptcal/drivers/maestro.h include/ptcal/drivers/v4l2cam.h \
         lib/libptcal.a lib/libptcal.so lib/libptcal.so.0 lib/libptcal.so.0.1.0 lib/libptcal_drivers.a \
         lib/libptcal_drivers.so lib/libptcal_drivers.so.0 \
         lib/pkgconfig/ptcal.pc lib/pkgconfig/ptcal-drivers.pc bin/ptcal bin/ptcal-render share/doc/ptcal/LICENSE share/man/man1/ptcal.1; do
    check "$f"
done
cat > "$stage/use.c" <<'C'
#include <ptcal/ptcal.h>
#include <stdio.h>
int main(void)
{
    /* pan 10 deg and tilt 8 deg of K = [[500, 0, 320], [0, 500, 240]] */
    const ptcal_real h[2][9] = {
        {0.87367291930537261, 0, 122.38723561965247, -0.083351125280126559, 1, 23.026220812570443,
         -0.00034729635533386067, 0, 1.0959425867190435},
        {1, 0.089070784614441872, -24.491206310163534, 0, 1.0570711572024019, -85.61929171063224, 0,
         0.00027834620192013091, 0.92346498028073898}};
    ptcal_result r;
    int st = ptcal_calibrate(h[0], 2, NULL, &r);
    if (st != PTCAL_OK) {
        printf("status %s\n", ptcal_strerror(st));
        return 1;
    }
    printf("%.3f %.3f %.3f %.3f\n", (double)r.fx, (double)r.fy, (double)r.cx, (double)r.cy);
    /* the true K: 500, 500, 320, 240 */
    return (r.fx > 499.9 && r.fx < 500.1 && r.fy > 499.9 && r.fy < 500.1 && r.cx > 319.9 && r.cx < 320.1 &&
            r.cy > 239.9 && r.cy < 240.1) ? 0 : 1;
}
C
export PKG_CONFIG_PATH="$stage/usr/local/lib/pkgconfig" PKG_CONFIG_SYSROOT_DIR="$stage"
if cc -o "$stage/use" "$stage/use.c" $(pkg-config --cflags ptcal) $(pkg-config --libs --static ptcal) \
    && LD_LIBRARY_PATH="$stage/usr/local/lib" "$stage/use" > "$stage/out"; then
    pass=$((pass + 1))
else
    echo "[FAIL] install: program against the installed library"; fail=$((fail + 1))
fi
# a program using a driver, through ptcal-drivers.pc
cat > "$stage/drv.c" <<'C'
#include <maestro.h>
int main(void)
{
    ptcal_maestro m;
    ptcal_maestro_config cfg;
    ptcal_maestro_config_default(&cfg);
    cfg.path = "/dev/nonexistent-maestro";
    /* no controller here: the driver must say so */
    return ptcal_maestro_open(&cfg, &m) == PTCAL_ERR_NO_DEVICE ? 0 : 1;
}
C
if cc -o "$stage/drv" "$stage/drv.c" $(pkg-config --cflags ptcal-drivers) $(pkg-config --libs --static ptcal-drivers) \
    && LD_LIBRARY_PATH="$stage/usr/local/lib" "$stage/drv"; then
    pass=$((pass + 1))
else
    echo "[FAIL] install: program against the installed drivers"; fail=$((fail + 1))
fi
# C++: every installed header links from C++ (extern "C"), core and drivers
cat > "$stage/use.cpp" <<'CPP'
#include <ptcal/ptcal.h>
#include <maestro.h>
#include <pca9685.h>
#include <stepper.h>
#include <v4l2cam.h>
#include <servo_map.h>
int main()
{
    ptcal_maestro_config cfg;
    ptcal_maestro_config_default(&cfg);
    cfg.path = "/dev/nonexistent-maestro";
    ptcal_maestro m;
    ptcal_options o;
    ptcal_options_default(&o);
    return ptcal_maestro_open(&cfg, &m) == PTCAL_ERR_NO_DEVICE && ptcal_strerror(PTCAL_OK)[0] ? 0 : 1;
}
CPP
if c++ -o "$stage/usecpp" "$stage/use.cpp" $(pkg-config --cflags ptcal-drivers) \
       $(pkg-config --libs --static ptcal-drivers) \
    && LD_LIBRARY_PATH="$stage/usr/local/lib" "$stage/usecpp"; then
    pass=$((pass + 1))
else
    echo "[FAIL] install: a C++ program against the installed headers"; fail=$((fail + 1))
fi
# the shared library exports the API only, none of the ptcal__ internals
if nm -D --defined-only "$stage/usr/local/lib/libptcal.so" | awk '{print $3}' | grep -q '^ptcal__'; then
    echo "[FAIL] install: libptcal.so exports internal ptcal__ symbols"; fail=$((fail + 1))
elif nm -D --defined-only "$stage/usr/local/lib/libptcal.so" | awk '{print $3}' | grep -q '^ptcal_calibrate$'; then
    pass=$((pass + 1))
else
    echo "[FAIL] install: libptcal.so does not export ptcal_calibrate"; fail=$((fail + 1))
fi
# the man page renders without a warning (where groff is installed)
if command -v groff >/dev/null; then
    if groff -man -ww -z "$stage/usr/local/share/man/man1/ptcal.1" 2>"$stage/man.err" && ! [ -s "$stage/man.err" ]; then
        pass=$((pass + 1))
    else
        echo "[FAIL] install: ptcal.1:"; cat "$stage/man.err"; fail=$((fail + 1))
    fi
fi
# A real prefix, as a user installs it (root: /usr/local, ldconfig run by
# make install): a C and a C++ program against both packages with plain
# `pkg-config --cflags --libs`, no --static and no LD_LIBRARY_PATH, and the
# Python binding from Debian's python3.  Uninstalled again afterwards; skipped
# when not root or when /usr/local already holds a ptcal.
if [ "$(id -u)" -eq 0 ] && ! [ -e /usr/local/lib/libptcal.so ] && ! [ -e /usr/local/include/ptcal ]; then
    unset PKG_CONFIG_PATH PKG_CONFIG_SYSROOT_DIR
    sysinst=1
    make -s install PREFIX=/usr/local >/dev/null
    for prog in use drv; do
        if cc -o "$stage/$prog-sys" "$stage/$prog.c" $(pkg-config --cflags --libs ptcal-drivers) && "$stage/$prog-sys" >/dev/null; then
            pass=$((pass + 1))
        else
            echo "[FAIL] install (/usr/local): $prog.c with plain pkg-config"; fail=$((fail + 1))
        fi
    done
    if c++ -o "$stage/usecpp-sys" "$stage/use.cpp" $(pkg-config --cflags --libs ptcal-drivers) && "$stage/usecpp-sys"; then
        pass=$((pass + 1))
    else
        echo "[FAIL] install (/usr/local): use.cpp with plain pkg-config"; fail=$((fail + 1))
    fi
    if (cd / && /usr/bin/python3 -c "
import numpy as np, ptcal
K = np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]])
def rot(ax, deg):
    a = np.radians(deg); ax = np.asarray(ax, float) / np.linalg.norm(ax)
    X = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    return np.eye(3) + np.sin(a) * X + (1 - np.cos(a)) * X @ X
hs = [K @ rot(ax, d) @ np.linalg.inv(K) for ax, d in (((0, 1, 0), 10), ((1, 0, 0), 8), ((0.2, 1, 0.1), -12))]
r = ptcal.calibrate(hs, 640, 480)
assert abs(r['fx'] - 500) < 0.01 and abs(r['cy'] - 240) < 0.01, r
"); then
        pass=$((pass + 1))
    else
        echo "[FAIL] install (/usr/local): the Python binding"; fail=$((fail + 1))
    fi
else
    echo "install: the /usr/local checks skipped (not root, or a ptcal already there)"
fi
echo "install: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
