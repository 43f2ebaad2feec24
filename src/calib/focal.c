/* SPDX-License-Identifier: MIT */
/*
 * The focal length from single homographies (Szeliski and Shum, "Creating
 * full view panoramic image mosaics", 1997): with square pixels, zero skew
 * and a known principal point, H ~ K R K^-1 with K = diag(f, f, 1) after
 * moving the principal point to the origin, and R's orthonormal rows and
 * columns give f^2 from ratios of H's entries.  Unlike the linear methods
 * this needs no second axis: one pan fixes f.  It is the start a panorama
 * tool makes when the linear DIAC is not positive definite; the refinement
 * decides the rest.
 */
#include "calib/calib_int.h"

/* One of the two estimates of a side (v1 from the zero dot product, v2
 * from the equal norms, d1 and d2 their denominators): the better
 * conditioned of the positive ones, as f^2; 0 for none. */
static ptcal_real pick_f2(ptcal_real n1, ptcal_real d1, ptcal_real n2, ptcal_real d2)
{
    const ptcal_real v1 = d1 != 0 ? n1 / d1 : 0, v2 = d2 != 0 ? n2 / d2 : 0;
    const int ok1 = v1 > 0 && ptcal_isfinite_r(v1), ok2 = v2 > 0 && ptcal_isfinite_r(v2);
    if (ok1 && ok2)
        return RFABS(d1) > RFABS(d2) ? v1 : v2;
    return ok1 ? v1 : ok2 ? v2 : 0;
}

/* Rotations whose denominators fall below this share of H's scale carry
 * no focal information (a roll about the optical axis, no motion). */
#define FOCAL_MIN_DENOM R_(1e-9)

ptcal_status ptcal_focal_from_homography(const ptcal_real h[9], ptcal_real cx, ptcal_real cy, ptcal_real scale,
                                         ptcal_real *f)
{
    if (!h || !f || !(scale > 0))
        return PTCAL_ERR_ARG;
    if (!ptcal__finite9(h) || !ptcal_isfinite_r(cx) || !ptcal_isfinite_r(cy) || !ptcal_isfinite_r(scale))
        return PTCAL_ERR_NONFINITE;
    /* g = S^-1 T^-1 H T S: the principal point at the origin, coordinates
     * in units of `scale`, so every entry is O(1) in float too. */
    const ptcal_real is = R_(1.0) / scale, u = cx * is, v = cy * is;
    ptcal_real g[9];
    for (int r = 0; r < 3; r++) {
        const ptcal_real a = h[3 * r] * scale, b = h[3 * r + 1] * scale, c = h[3 * r + 2];
        /* row r of H S T': T' = [1 0 u; 0 1 v; 0 0 1] */
        g[3 * r] = a;
        g[3 * r + 1] = b;
        g[3 * r + 2] = a * u + b * v + c;
    }
    for (int c = 0; c < 3; c++) {
        g[c] = (g[c] - cx * g[6 + c]) * is;
        g[3 + c] = (g[3 + c] - cy * g[6 + c]) * is;
    }
    ptcal_real m = 0;
    for (int i = 0; i < 9; i++)
        m = RFABS(g[i]) > m ? RFABS(g[i]) : m;
    if (!(m > 0))
        return PTCAL_ERR_SINGULAR;
    for (int i = 0; i < 9; i++)
        g[i] /= m;
    const ptcal_real tiny = FOCAL_MIN_DENOM;
    /* f of the source frame (x_b ~ H x_a: frame a), from R's rows */
    ptcal_real d1 = g[0] * g[3] + g[1] * g[4], d2 = g[0] * g[0] + g[1] * g[1] - g[3] * g[3] - g[4] * g[4];
    const ptcal_real fa2 =
        pick_f2(-g[2] * g[5], RFABS(d1) > tiny ? d1 : 0, g[5] * g[5] - g[2] * g[2], RFABS(d2) > tiny ? d2 : 0);
    /* f of the destination frame, from R's columns */
    d1 = g[6] * g[7];
    d2 = (g[7] - g[6]) * (g[7] + g[6]);
    const ptcal_real fb2 =
        pick_f2(-(g[0] * g[1] + g[3] * g[4]), RFABS(d1) > tiny * tiny ? d1 : 0,
                g[0] * g[0] + g[3] * g[3] - g[1] * g[1] - g[4] * g[4], RFABS(d2) > tiny * tiny ? d2 : 0);
    ptcal_real f2;
    if (fa2 > 0 && fb2 > 0)
        f2 = RSQRT(fa2 * fb2); /* one camera: the geometric mean of both sides */
    else if (fa2 > 0 || fb2 > 0)
        f2 = fa2 > 0 ? fa2 : fb2;
    else
        return PTCAL_ERR_DEGENERATE;
    const ptcal_real fr = RSQRT(f2) * scale;
    if (!ptcal_isfinite_r(fr) || !(fr > 0))
        return PTCAL_ERR_DEGENERATE;
    *f = fr;
    return PTCAL_OK;
}

/* Sift a[i] down the max-heap a[0..n). */
static void sift(ptcal_real *a, int i, int n)
{
    for (;;) {
        int c = 2 * i + 1;
        if (c >= n)
            return;
        if (c + 1 < n && a[c + 1] > a[c])
            c++;
        if (!(a[c] > a[i]))
            return;
        const ptcal_real t = a[c];
        a[c] = a[i];
        a[i] = t;
        i = c;
    }
}

ptcal_status ptcal_focal_median(const ptcal_real *h, int n, ptcal_real cx, ptcal_real cy, ptcal_real scale,
                                ptcal_real *scratch, ptcal_real *f, int *used)
{
    if (!h || !f || !scratch || n < 1 || !(scale > 0))
        return PTCAL_ERR_ARG;
    if (!ptcal_isfinite_r(cx) || !ptcal_isfinite_r(cy) || !ptcal_isfinite_r(scale))
        return PTCAL_ERR_NONFINITE;
    for (int i = 0; i < n; i++)
        if (!ptcal__finite9(h + 9 * i))
            return PTCAL_ERR_NONFINITE;
    /* A field of view from about 0.1 to 179 degrees across `scale` pixels. */
    const ptcal_real lo = R_(0.005) * scale, hi = R_(1000.0) * scale;
    int k = 0;
    for (int i = 0; i < n; i++) {
        ptcal_real fi = 0;
        if (ptcal_focal_from_homography(h + 9 * i, cx, cy, scale, &fi) == PTCAL_OK && fi >= lo && fi <= hi)
            scratch[k++] = fi;
    }
    if (k == 0)
        return PTCAL_ERR_DEGENERATE;
    /* heap sort (O(k log k), in place), then the lower median */
    for (int i = k / 2 - 1; i >= 0; i--)
        sift(scratch, i, k);
    for (int end = k - 1; end > 0; end--) {
        const ptcal_real t = scratch[0];
        scratch[0] = scratch[end];
        scratch[end] = t;
        sift(scratch, 0, end);
    }
    *f = scratch[(k - 1) / 2];
    if (used)
        *used = k;
    return PTCAL_OK;
}
