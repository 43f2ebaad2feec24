/* SPDX-License-Identifier: MIT */
/*
 * Feature path for large motion (fallback and cross-check of the direct
 * aligner): grid-spread Shi-Tomasi corners, 256-bit BRIEF descriptors on
 * 3x3 box sums, mutual-nearest Hamming matching with a ratio test, RANSAC on
 * 4-point homographies, then a normalised DLT over the inliers, twice.
 * Everything lives in the caller's workspace (see ptcal__feature_bytes).
 */
#include "align/align_int.h"

#define CELL 16
#define PATCH 12      /* descriptor pairs within +-PATCH pixels */
#define BORDER 16     /* corners keep this far from the edges */
#define DESC_WORDS 8  /* 256 bits */

typedef struct corner {
    float x, y, score;
} corner;

size_t ptcal__feature_bytes(void)
{
    return 2 * PTCAL_FEAT_MAX * sizeof(corner) + 2 * PTCAL_FEAT_MAX * DESC_WORDS * sizeof(unsigned) +
           PTCAL_FEAT_MAX * 2 * sizeof(short) + PTCAL_FEAT_MAX + 64;
}

/* Shi-Tomasi response: the smaller eigenvalue of the structure tensor
 * summed over the window of radius r sampled every step pixels (central
 * differences, not halved). */
static float min_eig(const unsigned char *img, int st, int x, int y, int r, int step)
{
    float sxx = 0, syy = 0, sxy = 0;
    for (int dy = -r; dy <= r; dy += step)
        for (int dx = -r; dx <= r; dx += step) {
            const unsigned char *p = img + (size_t)(y + dy) * (size_t)st + (x + dx);
            float gx = (float)(p[1] - p[-1]), gy = (float)(p[st] - p[-st]);
            sxx += gx * gx;
            syy += gy * gy;
            sxy += gx * gy;
        }
    float t = 0.5f * (sxx + syy), d = 0.5f * (sxx - syy);
    return t - sqrtf(d * d + sxy * sxy);
}

float ptcal__cell_corner(const unsigned char *img, int st, int x0, int y0, int cell, int r, int step, int *bx,
                         int *by)
{
    float best = 0;
    *bx = *by = 0;
    for (int y = y0; y < y0 + cell; y += 2)
        for (int x = x0; x < x0 + cell; x += 2) {
            const float e = min_eig(img, st, x, y, r, step);
            if (e > best) {
                best = e;
                *bx = x;
                *by = y;
            }
        }
    return best;
}

/* Best corner per CELL x CELL cell (5x5 window). */
static int detect(const unsigned char *img, int w, int h, int st, corner *c)
{
    int n = 0;
    for (int cy = BORDER; cy + CELL <= h - BORDER && n < PTCAL_FEAT_MAX; cy += CELL)
        for (int cx = BORDER; cx + CELL <= w - BORDER && n < PTCAL_FEAT_MAX; cx += CELL) {
            int bx, by;
            const float best = ptcal__cell_corner(img, st, cx, cy, CELL, 2, 1, &bx, &by);
            /* ~ a gradient of 6 grey levels in every direction over the window */
            if (best > 25.0f * 36.0f) {
                c[n].x = (float)bx;
                c[n].y = (float)by;
                c[n].score = best;
                n++;
            }
        }
    return n;
}

static int box3(const unsigned char *img, int st, int x, int y)
{
    const unsigned char *p = img + (size_t)(y - 1) * (size_t)st + (x - 1);
    return p[0] + p[1] + p[2] + p[st] + p[st + 1] + p[st + 2] + p[2 * st] + p[2 * st + 1] + p[2 * st + 2];
}

/* BRIEF: the same 256 pseudo-random pairs for every call (fixed LCG). */
static void describe(const unsigned char *img, int st, const corner *c, int n, unsigned *d)
{
    for (int k = 0; k < n; k++) {
        unsigned s = 0x9e3779b9u;
        const int x = (int)c[k].x, y = (int)c[k].y;
        unsigned *o = &d[(size_t)k * DESC_WORDS];
        for (int wd = 0; wd < DESC_WORDS; wd++) {
            unsigned bits = 0;
            for (int b = 0; b < 32; b++) {
                int off[4];
                for (int i = 0; i < 4; i++) {
                    s = s * 1664525u + 1013904223u;
                    off[i] = (int)((s >> 16) % (2 * PATCH + 1)) - PATCH;
                }
                bits |= (unsigned)(box3(img, st, x + off[0], y + off[1]) < box3(img, st, x + off[2], y + off[3])) << b;
            }
            o[wd] = bits;
        }
    }
}

static int popcount32(unsigned v)
{
    v = v - ((v >> 1) & 0x55555555u);
    v = (v & 0x33333333u) + ((v >> 2) & 0x33333333u);
    return (int)((((v + (v >> 4)) & 0x0f0f0f0fu) * 0x01010101u) >> 24);
}

static int hamming(const unsigned *a, const unsigned *b)
{
    int s = 0;
    for (int i = 0; i < DESC_WORDS; i++)
        s += popcount32(a[i] ^ b[i]);
    return s;
}

/* nearest neighbour of descriptor i of set a in set b; *ratio_ok for the
 * Lowe-style ratio test (best < 0.8 second best) */
static int nearest(const unsigned *da, int i, const unsigned *db, int nb, int *dist, int *ratio_ok)
{
    int best = 1 << 30, second = 1 << 30, bj = -1;
    for (int j = 0; j < nb; j++) {
        int d = hamming(&da[(size_t)i * DESC_WORDS], &db[(size_t)j * DESC_WORDS]);
        if (d < best) {
            second = best;
            best = d;
            bj = j;
        } else if (d < second) {
            second = d;
        }
    }
    *dist = best;
    *ratio_ok = (float)best < 0.8f * (float)second;
    return bj;
}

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

static ptcal_real transfer2(const ptcal_real h[9], const float *m)
{
    ptcal_real z = h[6] * m[0] + h[7] * m[1] + h[8];
    if (!(RFABS(z) > R_(1e-12)))
        return R_(1e30);
    ptcal_real u = (h[0] * m[0] + h[1] * m[1] + h[2]) / z - m[2], v = (h[3] * m[0] + h[4] * m[1] + h[5]) / z - m[3];
    return u * u + v * v;
}

/* Normalised DLT over the flagged correspondences. */
static int dlt(const float (*pm)[4], const unsigned char *use, int n, ptcal_real h[9])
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
        const ptcal_real x = (pm[i][0] - ca[0]) * sa, y = (pm[i][1] - ca[1]) * sa;
        const ptcal_real u = (pm[i][2] - cb[0]) * sb, v = (pm[i][3] - cb[1]) * sb;
        const ptcal_real r[2][9] = {{x, y, 1, 0, 0, 0, -u * x, -u * y, -u}, {0, 0, 0, x, y, 1, -v * x, -v * y, -v}};
        for (int e = 0; e < 2; e++)
            for (int a = 0; a < 9; a++)
                for (int b = a; b < 9; b++)
                    nm[9 * a + b] += r[e][a] * r[e][b];
    }
    for (int a = 0; a < 9; a++)
        for (int b = 0; b < a; b++)
            nm[9 * a + b] = nm[9 * b + a];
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

/* RANSAC over nm correspondences (xa, ya, xb, yb) with the squared
 * transfer tolerance thr2, adaptive stopping at 99.9 % confidence, then a
 * normalised DLT over the inliers, re-selected, twice.  use receives the
 * inlier flags.  PTCAL_ERR_NO_CONVERGENCE when fewer than 12 (or a quarter)
 * agree. */
static int ransac(const float (*pm)[4], int nm, ptcal_real thr2, unsigned char *use, ptcal_real bh[9],
                  int *n_inliers)
{
    unsigned s = 12345u;
    int best = 0, iters = 1000;
    for (int it = 0; it < iters; it++) {
        int idx[4];
        for (int i = 0; i < 4; i++) {
            int again;
            do {
                s = s * 1664525u + 1013904223u;
                idx[i] = (int)((s >> 8) % (unsigned)nm);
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
        if (!h4((const float(*)[4])q, hh))
            continue;
        int cnt = 0;
        for (int k = 0; k < nm; k++)
            cnt += transfer2(hh, pm[k]) < thr2;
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
    if (best < 12 || best * 4 < nm)
        return PTCAL_ERR_NO_CONVERGENCE;
    *n_inliers = best;
    for (int round = 0; round < 2; round++) {
        int cnt = 0;
        for (int k = 0; k < nm; k++)
            cnt += use[k] = transfer2(bh, pm[k]) < thr2;
        ptcal_real hr[9];
        if (cnt < 12 || !dlt(pm, use, nm, hr))
            break;
        for (int i = 0; i < 9; i++)
            bh[i] = hr[i];
        *n_inliers = cnt;
    }
    for (int k = 0; k < nm; k++)
        use[k] = transfer2(bh, pm[k]) < thr2;
    return PTCAL_OK;
}

size_t ptcal_fit_homography_workspace_size(int n)
{
    return n >= 1 && n <= PTCAL_FIT_MAX_POINTS ? (size_t)n * (4u * sizeof(float) + 1u) + 16u : 0;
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
    float(*pm)[4] = (float(*)[4])work;
    unsigned char *use = (unsigned char *)(pm + n);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 4; j++) {
            const ptcal_real v = pts[4 * i + j];
            if (!(RFABS(v) < R_(1e7)))
                return v == v && v - v == v - v ? PTCAL_ERR_ARG : PTCAL_ERR_NONFINITE;
            pm[i][j] = (float)v;
        }
    ptcal_real hh[9];
    int ni = 0;
    const int st = ransac((const float(*)[4])pm, n, tol * tol, use, hh, &ni);
    if (st != PTCAL_OK)
        return (ptcal_status)st;
    for (int i = 0; i < 9; i++)
        h[i] = hh[i];
    if (inlier)
        for (int i = 0; i < n; i++)
            inlier[i] = use[i];
    if (n_inliers)
        *n_inliers = ni;
    return PTCAL_OK;
}

int ptcal__feature_h(const unsigned char *a, int sa, const unsigned char *b, int sb, int w, int h, void *work,
                     ptcal_real hout[9], int *n_inliers, int *n_matches)
{
    unsigned char *wp = (unsigned char *)work;
    corner *ca = (corner *)(void *)wp;
    corner *cb = ca + PTCAL_FEAT_MAX;
    unsigned *da = (unsigned *)(void *)(cb + PTCAL_FEAT_MAX);
    unsigned *db = da + PTCAL_FEAT_MAX * DESC_WORDS;
    float(*pm)[4] = (float(*)[4])(void *)ca; /* matches reuse the corner storage of a */
    short *mi = (short *)(void *)(db + PTCAL_FEAT_MAX * DESC_WORDS);
    unsigned char *use = (unsigned char *)(mi + 2 * PTCAL_FEAT_MAX);
    const int na = detect(a, w, h, sa, ca), nb = detect(b, w, h, sb, cb);
    if (na < 12 || nb < 12)
        return PTCAL_ERR_NO_TEXTURE;
    describe(a, sa, ca, na, da);
    describe(b, sb, cb, nb, db);
    /* mutual nearest neighbours passing the ratio test */
    int nm = 0;
    for (int i = 0; i < na; i++) {
        int d1, ok1, d2, ok2;
        int j = nearest(da, i, db, nb, &d1, &ok1);
        if (j < 0 || !ok1 || d1 > 64)
            continue;
        if (nearest(db, j, da, na, &d2, &ok2) != i)
            continue;
        mi[2 * nm] = (short)i;
        mi[2 * nm + 1] = (short)j;
        nm++;
    }
    *n_matches = nm;
    if (nm < 12)
        return PTCAL_ERR_NO_CONVERGENCE;
    /* the correspondences as (xa, ya, xb, yb): built in a's descriptor
     * space (no longer needed), then moved over the corner arrays */
    float(*tmp)[4] = (float(*)[4])(void *)da;
    for (int k = 0; k < nm; k++) {
        tmp[k][0] = ca[mi[2 * k]].x;
        tmp[k][1] = ca[mi[2 * k]].y;
        tmp[k][2] = cb[mi[2 * k + 1]].x;
        tmp[k][3] = cb[mi[2 * k + 1]].y;
    }
    for (int k = 0; k < nm; k++)
        for (int j = 0; j < 4; j++)
            pm[k][j] = tmp[k][j];
    /* RANSAC, 3 px at this level */
    ptcal_real bh[9];
    const int st = ransac((const float(*)[4])pm, nm, R_(9.0), use, bh, n_inliers);
    if (st != PTCAL_OK)
        return st;
    for (int i = 0; i < 9; i++)
        hout[i] = bh[i];
    return PTCAL_OK;
}
