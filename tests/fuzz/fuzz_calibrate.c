/* SPDX-License-Identifier: MIT */
/* libFuzzer: ptcal_calibrate and ptcal_calibrate_robust on fuzzed
 * homographies and options.  Invariants: OK only with a finite K whose
 * focal lengths are positive; the result untouched on error; exact input
 * (every other run: true rotations of a known K) gives that K. */
#include <math.h>
#include <string.h>

#include "ptcal/ptcal.h"

static double take(const unsigned char **p, size_t *n)
{
    if (*n < 2)
        return 0;
    /* a signed 16-bit mantissa and a small exponent: values a real H has,
     * and extremes */
    const int m = (int)((*p)[0] | ((*p)[1] << 8)) - 32768, e = (*n > 2 ? (*p)[2] % 24 : 0) - 12;
    *p += *n > 2 ? 3 : 2;
    *n -= *n > 2 ? 3 : 2;
    return ldexp((double)m / 32768.0, e);
}

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    if (n < 4)
        return 0;
    const int nh = 1 + d[0] % 8, method = d[1] % 5, exact = d[3] & 1;
    ptcal_options o;
    ptcal_options_default(&o);
    o.method = (ptcal_method)method;
    o.constraints = d[2] & 7u;
    o.cx = 320;
    o.cy = 240;
    o.width = (d[3] & 2) ? 640 : 0;
    o.height = (d[3] & 2) ? 480 : 0;
    const unsigned char *p = d + 4;
    size_t left = n - 4;
    ptcal_real h[8 * 9];
    const double kt[5] = {500, 510, 0, 320, 240};
    for (int i = 0; i < nh; i++) {
        if (exact) {
            /* a rotation about a fuzzed axis by a fuzzed angle, through kt */
            double ax[3] = {take(&p, &left), take(&p, &left), take(&p, &left)};
            const double an = 0.05 + fabs(take(&p, &left));
            const double nn = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
            if (!(nn > 1e-3) || !(an < 3))
                return 0;
            for (int k = 0; k < 3; k++)
                ax[k] /= nn;
            const double c = cos(an), s = sin(an), t = 1 - c;
            const double r[9] = {c + ax[0] * ax[0] * t, ax[0] * ax[1] * t - ax[2] * s, ax[0] * ax[2] * t + ax[1] * s,
                                 ax[1] * ax[0] * t + ax[2] * s, c + ax[1] * ax[1] * t, ax[1] * ax[2] * t - ax[0] * s,
                                 ax[2] * ax[0] * t - ax[1] * s, ax[2] * ax[1] * t + ax[0] * s, c + ax[2] * ax[2] * t};
            const double k[9] = {kt[0], kt[2], kt[3], 0, kt[1], kt[4], 0, 0, 1};
            const double ki[9] = {1 / kt[0], 0, -kt[3] / kt[0], 0, 1 / kt[1], -kt[4] / kt[1], 0, 0, 1};
            double m[9];
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) {
                    m[3 * a + b] = 0;
                    for (int q = 0; q < 3; q++)
                        m[3 * a + b] += k[3 * a + q] * r[3 * q + b];
                }
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) {
                    double v = 0;
                    for (int q = 0; q < 3; q++)
                        v += m[3 * a + q] * ki[3 * q + b];
                    h[9 * i + 3 * a + b] = (ptcal_real)v;
                }
        } else {
            for (int j = 0; j < 9; j++)
                h[9 * i + j] = (ptcal_real)take(&p, &left);
        }
    }
    /* the single-homography functions on the first: untouched on error,
     * finite on OK */
    for (int ax = PTCAL_AXIS_X; ax <= PTCAL_AXIS_Z; ax++) {
        ptcal_real k1[9], kk[9], th = 7;
        memset(k1, 0x5a, sizeof k1);
        memcpy(kk, k1, sizeof k1);
        const ptcal_status st = ptcal_formula_family(h, (ptcal_axis)ax, &o, k1, &th);
        if (st != PTCAL_OK ? memcmp(k1, kk, sizeof k1) != 0 || th != 7 : !isfinite((double)th))
            __builtin_trap();
        for (int i = 0; st == PTCAL_OK && i < 9; i++)
            if (!isfinite((double)k1[i]))
                __builtin_trap();
    }
    {
        ptcal_real ang = 7, t3[3] = {7, 7, 7}, kf[9];
        ptcal_complex fv[3];
        if (ptcal_analyze(h, &o, &ang, t3, fv) == PTCAL_OK &&
            (!isfinite((double)ang) || !isfinite((double)t3[0]) || !isfinite((double)t3[1]) || !isfinite((double)t3[2])))
            __builtin_trap();
        if (ptcal_family_k(h, (ptcal_real)(0.5 + (d[2] >> 3)), kf) == PTCAL_OK)
            for (int i = 0; i < 9; i++)
                if (!isfinite((double)kf[i]))
                    __builtin_trap();
    }
    for (int robust = 0; robust < 2; robust++) {
        ptcal_result r, keep;
        memset(&r, 0x5a, sizeof r);
        keep = r;
        const ptcal_status st = robust ? ptcal_calibrate_robust(h, nh, &o, &r) : ptcal_calibrate(h, nh, &o, &r);
        if (st != PTCAL_OK) {
            if (memcmp(&r, &keep, sizeof r) != 0)
                __builtin_trap(); /* touched on error */
            continue;
        }
        for (int i = 0; i < 9; i++)
            if (!isfinite((double)r.K[i]))
                __builtin_trap();
        if (!(r.fx > 0) || !(r.fy > 0))
            __builtin_trap();
        /* exact rotations of kt, no constraint the truth breaks, two axes or
         * more: the true K (skew is 0, so every constraint holds but the pp) */
        if (exact && nh >= 3 && !(o.constraints & PTCAL_KNOWN_PP) && o.method == PTCAL_METHOD_HARTLEY &&
            !(o.constraints & PTCAL_SQUARE_PIXEL) && r.excluded == 0 && r.rms_rotation_error < 1e-6 &&
            sizeof(ptcal_real) == 8) {
            if (fabs((double)r.fx / kt[0] - 1) > 1e-3 || fabs((double)r.fy / kt[1] - 1) > 1e-3)
                __builtin_trap();
        }
    }
    return 0;
}
