/* SPDX-License-Identifier: MIT */
/*
 * ptcal_calibrate_robust: the linear methods over the homographies that
 * agree.  Every pair proposes a K; the one that makes the most homographies
 * rotations wins; K again from all of those, until the set settles.
 */
#include "calib/calib_int.h"

/* ||Q^T Q - I||_F for Q = K^-1 H K scaled to det 1; huge when undefined. */
static ptcal_real rotation_error(const ptcal_real ki[9], const ptcal_real k[9], const ptcal_real h[9])
{
    ptcal_real t[9], q[9];
    ptcal_mat3_mul(ki, h, t);
    ptcal_mat3_mul(t, k, q);
    const ptcal_real d = ptcal_mat3_det(q);
    if (!(d > RTINY) || !ptcal__finite9(q))
        return PTCAL__BIG;
    const ptcal_real sc = R_(1.0) / RCBRT(d);
    ptcal_real e = 0;
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) {
            ptcal_real v = -(ptcal_real)(a == b);
            for (int r = 0; r < 3; r++)
                v += q[3 * r + a] * q[3 * r + b] * sc * sc;
            e += v * v;
        }
    return RSQRT(e);
}

/* The usable homographies consistent with K (bits), and how many.  The tolerance
 * is three times the median error under K, at least 0.02 (homographies
 * chained through other frames, or bent a little by a lens, are that far
 * from rotations; a wrong one is much farther): robust to the outliers,
 * scaled to the inliers' own noise. */
static int consensus(const ptcal_real *h, int n, const ptcal_real k[9], unsigned long usable, unsigned long *set)
{
    ptcal_real ki[9], err[PTCAL_MAX_HOMOGRAPHIES] = {0}, tmp[PTCAL_MAX_HOMOGRAPHIES] = {0};
    if (ptcal_mat3_inverse(k, ki) != PTCAL_OK)
        return 0;
    for (int i = 0; i < n; i++)
        tmp[i] = err[i] = rotation_error(ki, k, h + 9 * i);
    for (int i = 1; i < n; i++) /* insertion sort for the median */
        for (int j = i; j > 0 && tmp[j] < tmp[j - 1]; j--) {
            const ptcal_real t = tmp[j];
            tmp[j] = tmp[j - 1];
            tmp[j - 1] = t;
        }
    ptcal_real tol = R_(3.0) * tmp[n / 2];
    tol = tol > R_(0.02) ? tol : R_(0.02);
    int c = 0;
    *set = 0;
    for (int i = 0; i < n; i++)
        if (err[i] <= tol && (usable & (1ul << i))) {
            *set |= 1ul << i;
            c++;
        }
    return c;
}

/* K from the homographies in set (packed), or an error. */
static ptcal_status solve_set(const ptcal_real *h, int n, unsigned long set, const ptcal_options *o, ptcal_result *r)
{
    ptcal_real sub[PTCAL_MAX_HOMOGRAPHIES][9];
    int m = 0;
    for (int i = 0; i < n; i++)
        if (set & (1ul << i)) {
            for (int j = 0; j < 9; j++)
                sub[m][j] = h[9 * i + j];
            m++;
        }
    return ptcal_calibrate(sub[0], m, o, r);
}

ptcal_status ptcal_calibrate_robust(const ptcal_real *h, int n, const ptcal_options *opt, ptcal_result *res)
{
    if (!h || !res || n < 3 || n > PTCAL_MAX_HOMOGRAPHIES)
        return ptcal_calibrate(h, n, opt, res);
    ptcal_options o;
    if (opt)
        o = *opt;
    else
        ptcal_options_default(&o);
    /* known-axis methods name an axis per homography: keep those aligned
     * with the subsets */
    if (o.axes)
        return ptcal_calibrate(h, n, &o, res);
    ptcal_result r;
    ptcal_status first = PTCAL_OK;
    int best = 0;
    unsigned long bset = 0, usable = 0;
    /* a homography that is no rotation on its own (stationary, eigenvalues
     * off the unit circle, not finite) is left out before any vote: it is
     * consistent with every K or with none */
    for (int i = 0; i < n; i++) {
        const ptcal_status s1 = ptcal_analyze(h + 9 * i, &o, 0, 0, 0);
        if (s1 == PTCAL_OK)
            usable |= 1ul << i;
        else if (first == PTCAL_OK)
            first = s1;
    }
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++) {
            const unsigned long pair = (1ul << i) | (1ul << j);
            if ((pair & usable) != pair)
                continue;
            const ptcal_status st = solve_set(h, n, pair, &o, &r);
            if (st != PTCAL_OK) {
                if (first == PTCAL_OK)
                    first = st;
                continue;
            }
            unsigned long set;
            const int c = consensus(h, n, r.K, usable, &set);
            if (c > best) {
                best = c;
                bset = set;
            }
        }
    if (best < 2)
        return first != PTCAL_OK ? first : PTCAL_ERR_DEGENERATE;
    /* refit on the consensus until it settles */
    ptcal_status st = PTCAL_ERR_DEGENERATE;
    for (int round = 0; round < 4; round++) {
        st = solve_set(h, n, bset, &o, &r);
        if (st != PTCAL_OK)
            return st;
        unsigned long set;
        if (consensus(h, n, r.K, usable, &set) < 2 || set == bset)
            break;
        bset = set;
    }
    if ((st = solve_set(h, n, bset, &o, &r)) != PTCAL_OK)
        return st;
    /* spread the used homographies' diagnostics back to their indices */
    ptcal_motion mo[PTCAL_MAX_HOMOGRAPHIES];
    for (int i = 0, k = 0; i < n; i++) {
        if (bset & (1ul << i)) {
            mo[i] = r.motion[k++];
        } else {
            ptcal_motion z = {0, {0, 0, 0}, 0, PTCAL_AXIS_AUTO, PTCAL_OK};
            const ptcal_status s1 = ptcal_analyze(h + 9 * i, &o, 0, 0, 0);
            z.status = s1 != PTCAL_OK ? s1 : PTCAL_ERR_INCONSISTENT;
            mo[i] = z;
        }
    }
    for (int i = 0; i < n; i++)
        r.motion[i] = mo[i];
    r.n = n;
    r.excluded = ~bset & (n >= 32 ? ~0ul : (1ul << n) - 1); /* unsigned long: 32 bits at least */
    *res = r;
    return PTCAL_OK;
}
