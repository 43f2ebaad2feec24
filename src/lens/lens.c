/* SPDX-License-Identifier: MIT */
/* OpenCV's radial lens model in normalised coordinates, and its inverse:
 * what a host needs to undistort points, draw the distortion curve, or
 * track in undistorted coordinates. */
#include "base/real.h"
#include "lens/lens_int.h"

void ptcal_distort(ptcal_real k1, ptcal_real k2, const ptcal_real p[2], ptcal_real pd[2])
{
    const ptcal_real r2 = p[0] * p[0] + p[1] * p[1], g = 1 + r2 * (k1 + k2 * r2);
    pd[0] = p[0] * g;
    pd[1] = p[1] * g;
}

ptcal_status ptcal_undistort(ptcal_real k1, ptcal_real k2, const ptcal_real pd[2], ptcal_real p[2])
{
    /* Newton on the radius: rd = r (1 + k1 r^2 + k2 r^4), started at rd */
    const ptcal_real rd = RSQRT(pd[0] * pd[0] + pd[1] * pd[1]);
    if (!ptcal_isfinite_r(rd) || !ptcal_isfinite_r(k1) || !ptcal_isfinite_r(k2))
        return PTCAL_ERR_NONFINITE;
    ptcal_real r = rd;
    for (int it = 0; it < 30; it++) {
        const ptcal_real r2 = r * r, f = r * (1 + r2 * (k1 + k2 * r2)) - rd;
        const ptcal_real df = 1 + r2 * (3 * k1 + 5 * k2 * r2);
        if (!(df > R_(0.05)))
            return PTCAL_ERR_NO_CONVERGENCE; /* past the fold */
        const ptcal_real step = f / df;
        r -= step;
        if (RFABS(step) <= R_(4.0) * PTCAL_REAL_EPSILON * (r + PTCAL_REAL_EPSILON)) {
            const ptcal_real s = rd > 0 ? r / rd : 1;
            p[0] = pd[0] * s;
            p[1] = pd[1] * s;
            return PTCAL_OK;
        }
    }
    return PTCAL_ERR_NO_CONVERGENCE;
}

/* Does 1 + 3 k1 t + 5 k2 t^2 (the radius function's slope, t = r^2) stay
 * positive up to t_max?  A lens model that folds back is not a lens.  (A
 * convex slope is least at its vertex -3 k1 / (10 k2) clamped to the range,
 * any other at an end; t = 0 gives 1.) */
int ptcal__is_lens_monotonic(ptcal_real k1, ptcal_real k2, ptcal_real tmax)
{
    ptcal_real t = tmax;
    if (k2 > 0) {
        const ptcal_real tv = -3 * k1 / (10 * k2);
        t = tv < 0 ? 0 : tv < tmax ? tv : tmax;
    }
    return 1 + t * (3 * k1 + 5 * k2 * t) > 0;
}
