/* SPDX-License-Identifier: MIT */
/*
 * Homographies from point correspondences: 4-point solutions, RANSAC over
 * them (adaptive stopping, orientation kept), the normalised DLT over the
 * inliers; the feature path's and ptcal_fit_homography's.
 */
#include "align/align_int.h"
#include "base/arena.h"

/* Homography from 4 correspondences (h33 = 1), Gaussian elimination. */
static int h4(const float (*p)[4], ptcal_real h[9])
{
    ptcal_real m[8][9];
    for (int i = 0; i < 4; i++) {
        const ptcal_real x = p[i][0], y = p[i][1], u = p[i][2], v = p[i][3];
        ptcal_real r0[9] = {x, y, 1, 0, 0, 0, -u * x, -u * y, u};
        ptcal_real r1[9] = {0, 0, 0, x, y, 1, -v * x, -v * y, v};
        for (int j = 0; j < 9; j++) {
            m[2 * i][j] = r0[j];
            m[2 * i + 1][j] = r1[j];
        }
    }
    for (int c = 0; c < 8; c++) {
        int piv = c;
        for (int r = c + 1; r < 8; r++)
            if (RFABS(m[r][c]) > RFABS(m[piv][c]))
                piv = r;
        if (!(RFABS(m[piv][c]) > R_(1e-9)))
            return 0;
        for (int j = 0; j < 9; j++) {
            ptcal_real t = m[c][j];
            m[c][j] = m[piv][j];
            m[piv][j] = t;
        }
        for (int r = 0; r < 8; r++) {
            if (r == c)
                continue;
            ptcal_real f = m[r][c] / m[c][c];
            for (int j = c; j < 9; j++)
                m[r][j] -= f * m[c][j];
        }
    }
    for (int i = 0; i < 8; i++)
        h[i] = m[i][8] / m[i][i];
    h[8] = 1;
    return ptcal__finite9(h);
}

ptcal_real ptcal__transfer2(const ptcal_real h[9], const float *m)
{
    ptcal_real z = h[6] * m[0] + h[7] * m[1] + h[8];
    if (!(RFABS(z) > R_(1e-12)))
        return PTCAL__BIG;
    ptcal_real u = (h[0] * m[0] + h[1] * m[1] + h[2]) / z - m[2], v = (h[3] * m[0] + h[4] * m[1] + h[5]) / z - m[3];
    return u * u + v * v;
}

/* Normalised DLT over the flagged correspondences. */
/* One normalised correspondence (x, y) -> (u, v) into the DLT's normal
 * matrix: its two rows' products, upper triangle only. */
static void dlt_add(ptcal_real nm[81], ptcal_real x, ptcal_real y, ptcal_real u, ptcal_real v)
{
    const ptcal_real r[2][9] = {{x, y, 1, 0, 0, 0, -u * x, -u * y, -u}, {0, 0, 0, x, y, 1, -v * x, -v * y, -v}};
    for (int e = 0; e < 2; e++)
        for (int a = 0; a < 9; a++)
            for (int b = a; b < 9; b++)
                nm[9 * a + b] += r[e][a] * r[e][b];
}

/* The lower triangle from the upper. */
static void dlt_mirror(ptcal_real nm[81])
{
    for (int a = 0; a < 9; a++)
        for (int b = 0; b < a; b++)
            nm[9 * a + b] = nm[9 * b + a];
}

int ptcal__dlt(const float (*pm)[4], const unsigned char *use, int n, ptcal_real h[9])
{
    ptcal_real ca[2] = {0, 0}, cb[2] = {0, 0}, sa = 0, sb = 0;
    int k = 0;
    for (int i = 0; i < n; i++)
        if (use[i]) {
            ca[0] += pm[i][0];
            ca[1] += pm[i][1];
            cb[0] += pm[i][2];
            cb[1] += pm[i][3];
            k++;
        }
    if (k < 4)
        return 0;
    for (int j = 0; j < 2; j++) {
        ca[j] /= (ptcal_real)k;
        cb[j] /= (ptcal_real)k;
    }
    for (int i = 0; i < n; i++)
        if (use[i]) {
            sa += RHYPOT(pm[i][0] - ca[0], pm[i][1] - ca[1]);
            sb += RHYPOT(pm[i][2] - cb[0], pm[i][3] - cb[1]);
        }
    if (!(sa > 0) || !(sb > 0))
        return 0;
    sa = R_(1.41421356) * (ptcal_real)k / sa;
    sb = R_(1.41421356) * (ptcal_real)k / sb;
    ptcal_real nm[81];
    for (int i = 0; i < 81; i++)
        nm[i] = 0;
    for (int i = 0; i < n; i++) {
        if (!use[i])
            continue;
        dlt_add(nm, (pm[i][0] - ca[0]) * sa, (pm[i][1] - ca[1]) * sa, (pm[i][2] - cb[0]) * sb, (pm[i][3] - cb[1]) * sb);
    }
    dlt_mirror(nm);
    ptcal_real hn[9];
    if (ptcal_psd_null(nm, 9, hn, 0) != PTCAL_OK)
        return 0;
    /* h = Tb^-1 hn Ta */
    ptcal_real ta[9] = {sa, 0, -sa * ca[0], 0, sa, -sa * ca[1], 0, 0, 1};
    ptcal_real tbi[9] = {R_(1.0) / sb, 0, cb[0], 0, R_(1.0) / sb, cb[1], 0, 0, 1}, t[9];
    ptcal_mat3_mul(tbi, hn, t);
    ptcal_mat3_mul(t, ta, h);
    if (!(RFABS(h[8]) > 0))
        return 0;
    for (int i = 0; i < 9; i++)
        h[i] /= h[8];
    return ptcal__finite9(h);
}

/* A camera rotation keeps the image's orientation: at the four sample
 * points the warp is in front (z > 0) with a positive Jacobian. */
static int keeps_orientation(const ptcal_real h[9], const float (*q)[4])
{
    const ptcal_real det = ptcal_mat3_det(h);
    for (int i = 0; i < 4; i++) {
        const ptcal_real z = h[6] * q[i][0] + h[7] * q[i][1] + h[8];
        if (!(z > 0) || !(det > 0))
            return 0;
    }
    return 1;
}

/* RANSAC over nm correspondences (xa, ya, xb, yb) with the squared
 * transfer tolerance thr2, adaptive stopping at 99.9 % confidence (at most
 * max_iters samples), then a normalised DLT over the inliers, re-selected,
 * twice.  use receives the inlier flags.  PTCAL_ERR_NO_CONVERGENCE when
 * fewer than 12 (or 1/min_den of the matches) agree. */
ptcal_status ptcal__ransac(const float (*pm)[4], int nm, ptcal_real thr2, int max_iters, int min_den,
                           unsigned char *use, ptcal_real bh[9], int *n_inliers)
{
    uint32_t s = 12345u;
    int best = 0, iters = max_iters;
    for (int it = 0; it < iters; it++) {
        int idx[4];
        for (int i = 0; i < 4; i++) {
            int again;
            do {
                idx[i] = (int)((ptcal__rand_next(&s) >> 8) % (uint32_t)nm);
                again = 0;
                for (int j = 0; j < i; j++)
                    again |= idx[j] == idx[i];
            } while (again);
        }
        float q[4][4];
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 4; j++)
                q[i][j] = pm[idx[i]][j];
        ptcal_real hh[9];
        if (!h4((const float(*)[4])q, hh) || !keeps_orientation(hh, (const float(*)[4])q))
            continue;
        int cnt = 0;
        for (int k = 0; k < nm; k++)
            cnt += ptcal__transfer2(hh, pm[k]) < thr2;
        if (cnt > best) {
            best = cnt;
            for (int i = 0; i < 9; i++)
                bh[i] = hh[i];
            const ptcal_real wr = (ptcal_real)cnt / (ptcal_real)nm, w4 = wr * wr * wr * wr;
            if (w4 > R_(0.999999))
                iters = it + 1;
            else {
                ptcal_real need = R_(-6.9077553) / RLOG1P(-w4); /* log(1 - 0.999) / log(1 - w^4) */
                if (need < (ptcal_real)iters)
                    iters = (int)need + 1;
            }
        }
    }
    if (best < 12 || best * min_den < nm)
        return PTCAL_ERR_NO_CONVERGENCE;
    *n_inliers = best;
    for (int round = 0; round < 2; round++) {
        int cnt = 0;
        for (int k = 0; k < nm; k++)
            cnt += use[k] = ptcal__transfer2(bh, pm[k]) < thr2;
        ptcal_real hr[9];
        if (cnt < 12 || !ptcal__dlt(pm, use, nm, hr))
            break;
        for (int i = 0; i < 9; i++)
            bh[i] = hr[i];
        *n_inliers = cnt;
    }
    for (int k = 0; k < nm; k++)
        use[k] = ptcal__transfer2(bh, pm[k]) < thr2;
    return PTCAL_OK;
}

/* ptcal_fit_homography's workspace, one description for the size query
 * and the carve: the correspondences as floats, the inlier flags. */
typedef struct fit_work {
    float (*pm)[4];
    unsigned char *use;
} fit_work;

static PTCAL_NOINLINE fit_work fit_layout(ptcal__arena *ar, int n)
{
    fit_work w;
    w.pm = (float(*)[4])ptcal__take(ar, (size_t)n * 4u * sizeof(float), 8);
    w.use = (unsigned char *)ptcal__take(ar, (size_t)n, 1);
    (void)ptcal__take(ar, 16, 1); /* slack the published totals have always counted */
    return w;
}

size_t ptcal_fit_homography_workspace_size(int n)
{
    if (n < 1 || n > PTCAL_FIT_MAX_POINTS)
        return 0;
    ptcal__arena ar = ptcal__arena_sizing();
    (void)fit_layout(&ar, n);
    return ptcal__arena_size(&ar);
}

ptcal_status ptcal_fit_homography(const ptcal_real *pts, int n, ptcal_real tol, void *work, size_t work_size,
                                  ptcal_real h[9], unsigned char *inlier, int *n_inliers)
{
    if (!pts || !work || !h || n < 1 || n > PTCAL_FIT_MAX_POINTS || ((size_t)work & 7u) || !(tol > 0) ||
        !ptcal_isfinite_r(tol))
        return PTCAL_ERR_ARG;
    if (work_size < ptcal_fit_homography_workspace_size(n))
        return PTCAL_ERR_WORKSPACE;
    if (n < 12)
        return PTCAL_ERR_TOO_FEW_POINTS;
    ptcal__arena ar = ptcal__arena_carving(work, work_size);
    const fit_work fw = fit_layout(&ar, n);
    float(*pm)[4] = fw.pm;
    unsigned char *use = fw.use;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 4; j++) {
            const ptcal_real v = pts[4 * i + j];
            if (!(RFABS(v) < R_(1e7)))
                return v == v && v - v == v - v ? PTCAL_ERR_ARG : PTCAL_ERR_NONFINITE;
            pm[i][j] = (float)v;
        }
    ptcal_real hh[9];
    int ni = 0;
    const ptcal_status st = ptcal__ransac((const float(*)[4])pm, n, tol * tol, 1000, 4, use, hh, &ni);
    if (st != PTCAL_OK)
        return st;
    for (int i = 0; i < 9; i++)
        h[i] = hh[i];
    if (inlier)
        for (int i = 0; i < n; i++)
            inlier[i] = use[i];
    if (n_inliers)
        *n_inliers = ni;
    return PTCAL_OK;
}


/* The same normalised DLT as ptcal__dlt, over every point and in
 * ptcal_real (no float storage: exact data give h to rounding), with the
 * null space's dimension checked: with no RANSAC behind it nothing else
 * would catch a degenerate set. */
ptcal_status ptcal_fit_homography_dlt(const ptcal_real *pts, int n, ptcal_real h[9])
{
    if (!pts || !h || n < 1 || n > PTCAL_FIT_MAX_POINTS)
        return PTCAL_ERR_ARG;
    ptcal_real ca[2] = {0, 0}, cb[2] = {0, 0}, sa = 0, sb = 0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 4; j++) {
            const ptcal_real v = pts[4 * i + j];
            if (!(RFABS(v) < R_(1e7)))
                return v == v && v - v == v - v ? PTCAL_ERR_ARG : PTCAL_ERR_NONFINITE;
        }
    if (n < 4)
        return PTCAL_ERR_TOO_FEW_POINTS;
    for (int i = 0; i < n; i++) {
        ca[0] += pts[4 * i];
        ca[1] += pts[4 * i + 1];
        cb[0] += pts[4 * i + 2];
        cb[1] += pts[4 * i + 3];
    }
    for (int j = 0; j < 2; j++) {
        ca[j] /= (ptcal_real)n;
        cb[j] /= (ptcal_real)n;
    }
    for (int i = 0; i < n; i++) {
        sa += RHYPOT(pts[4 * i] - ca[0], pts[4 * i + 1] - ca[1]);
        sb += RHYPOT(pts[4 * i + 2] - cb[0], pts[4 * i + 3] - cb[1]);
    }
    if (!(sa > 0) || !(sb > 0))
        return PTCAL_ERR_DEGENERATE;
    sa = R_(1.41421356) * (ptcal_real)n / sa;
    sb = R_(1.41421356) * (ptcal_real)n / sb;
    ptcal_real nm[81];
    for (int i = 0; i < 81; i++)
        nm[i] = 0;
    for (int i = 0; i < n; i++) {
        dlt_add(nm, (pts[4 * i] - ca[0]) * sa, (pts[4 * i + 1] - ca[1]) * sa, (pts[4 * i + 2] - cb[0]) * sb,
                (pts[4 * i + 3] - cb[1]) * sb);
    }
    dlt_mirror(nm);
    ptcal_real hn[9], gap = 0;
    if (ptcal_psd_null(nm, 9, hn, &gap) != PTCAL_OK)
        return PTCAL_ERR_DEGENERATE;
    /* a second null direction (3 of 4 points on a line, all on one line):
     * its eigenvalue sits at rounding level; a well-spread set of 4
     * normalised points has the second-smallest above 1e-4 of the trace */
    if (!(gap > R_(100.0) * PTCAL_REAL_EPSILON))
        return PTCAL_ERR_DEGENERATE;
    ptcal_real ta[9] = {sa, 0, -sa * ca[0], 0, sa, -sa * ca[1], 0, 0, 1};
    ptcal_real tbi[9] = {R_(1.0) / sb, 0, cb[0], 0, R_(1.0) / sb, cb[1], 0, 0, 1}, t[9], hh[9];
    ptcal_mat3_mul(tbi, hn, t);
    ptcal_mat3_mul(t, ta, hh);
    if (!(RFABS(hh[8]) > 0))
        return PTCAL_ERR_DEGENERATE;
    for (int i = 0; i < 9; i++)
        hh[i] /= hh[8];
    if (!ptcal__finite9(hh))
        return PTCAL_ERR_DEGENERATE;
    for (int i = 0; i < 9; i++)
        h[i] = hh[i];
    return PTCAL_OK;
}
