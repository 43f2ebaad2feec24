/* SPDX-License-Identifier: MIT */
/*
 * The direct path's template points: A's best-textured pixels (by a
 * histogram of their gradients) among those a warp sends inside B.
 */
#include "align/align_int.h"

/* |dx| + |dy| of the central differences at p (stride st). */
ALIGN_HOT int grad_l1(const unsigned char *p, int st)
{
    const int gx = p[1] - p[-1], gy = p[st] - p[-st];
    return (gx < 0 ? -gx : gx) + (gy < 0 ? -gy : gy);
}

/* Overlap test for point selection: whether A's pixel (x, y) lands inside
 * B under hn, decided for its 4 x 4 block (the residuals test every point
 * exactly later); all of A when its corners all land inside (the image of
 * a rectangle in front is convex). */
static int are_corners_inside(const ptcal__level *lv, const ptcal_real hn[9])
{
    for (int k = 0; k < 4; k++) {
        const ptcal_real x = (k & 1) ? (ptcal_real)(lv->w - 1) : 0, y = (k & 2) ? (ptcal_real)(lv->h - 1) : 0;
        ptcal_real bx, by;
        if (!warp_point(lv, hn, (x - lv->c[0]) / lv->s, (y - lv->c[1]) / lv->s, &bx, &by))
            return 0;
    }
    return 1;
}

/* The part of A that hn sends inside B is the preimage of B's rectangle:
 * a convex quadrilateral when all of B's corners come from in front of A
 * (z > 0 under hn^-1).  Its corners in A's pixels; 0 when not convex. */
static int overlap_quad(const ptcal__level *lv, const ptcal_real hn[9], ptcal_real *qx, ptcal_real *qy)
{
    ptcal_real hi[9];
    if (ptcal_mat3_inverse(hn, hi) != PTCAL_OK)
        return 0;
    static const int order[4] = {0, 1, 3, 2}; /* around the rectangle */
    for (int k = 0; k < 4; k++) {
        const int c = order[k];
        const ptcal_real x = (c & 1) ? (ptcal_real)(lv->w - 1) : 0, y = (c & 2) ? (ptcal_real)(lv->h - 1) : 0;
        const ptcal_real u = (x - lv->c[0]) / lv->s, v = (y - lv->c[1]) / lv->s;
        const ptcal_real z = hi[6] * u + hi[7] * v + hi[8];
        if (!(z > 0))
            return 0;
        qx[k] = (hi[0] * u + hi[1] * v + hi[2]) / z * lv->s + lv->c[0];
        qy[k] = (hi[3] * u + hi[4] * v + hi[5]) / z * lv->s + lv->c[1];
        if (!ptcal_isfinite_r(qx[k]) || !ptcal_isfinite_r(qy[k]))
            return 0;
    }
    return 1;
}

/* Row y's span [*x0, *x1] inside the convex quadrilateral (empty: x0 > x1),
 * a pixel in from its edges. */
static void row_span(const ptcal_real *qx, const ptcal_real *qy, int y, int *x0, int *x1)
{
    ptcal_real lo = PTCAL__BIG, hi = -PTCAL__BIG;
    const ptcal_real fy = (ptcal_real)y;
    for (int k = 0; k < 4; k++) {
        const int j = (k + 1) & 3;
        const ptcal_real ya = qy[k], yb = qy[j];
        if ((fy < ya && fy < yb) || (fy > ya && fy > yb))
            continue;
        const ptcal_real x =
            ya == yb ? (qx[k] < qx[j] ? qx[k] : qx[j]) : qx[k] + (fy - ya) * (qx[j] - qx[k]) / (yb - ya);
        const ptcal_real x2 = ya == yb ? (qx[k] > qx[j] ? qx[k] : qx[j]) : x;
        lo = x < lo ? x : lo;
        hi = x2 > hi ? x2 : hi;
    }
    if (lo > hi) {
        *x0 = 1;
        *x1 = 0;
        return;
    }
    lo = lo + 1 < R_(-1e8) ? R_(-1e8) : lo + 1 > R_(1e8) ? R_(1e8) : lo + 1;
    hi = hi - 1 < R_(-1e8) ? R_(-1e8) : hi - 1 > R_(1e8) ? R_(1e8) : hi - 1;
    const int il = (int)lo, ih = (int)hi; /* towards zero, then to ceil / floor */
    *x0 = il + ((ptcal_real)il < lo);
    *x1 = ih - ((ptcal_real)ih > hi);
}

static int is_block_inside(const ptcal__level *lv, const ptcal_real hn[9], int x, int y)
{
    ptcal_real bx, by;
    const ptcal_real u = ((ptcal_real)((x & ~3) + 2) - lv->c[0]) / lv->s;
    const ptcal_real v = ((ptcal_real)((y & ~3) + 2) - lv->c[1]) / lv->s;
    return warp_point(lv, hn, u, v, &bx, &by);
}

/* Which of A's pixels hn sends inside B, row by row: all of them, a
 * convex quadrilateral's span, or (when B's preimage is not one) per 4 x 4
 * block. */
typedef struct overlap_mask {
    const ptcal__level *lv;
    const ptcal_real *hn;
    int mode; /* 0 all, 1 quadrilateral, 2 blocks */
    ptcal_real qx[4], qy[4];
    int y, x0, x1, in;
} overlap_mask;

static void mask_init(overlap_mask *m, const ptcal__level *lv, const ptcal_real hn[9])
{
    m->lv = lv;
    m->hn = hn;
    m->mode = are_corners_inside(lv, hn) ? 0 : overlap_quad(lv, hn, m->qx, m->qy) ? 1 : 2;
}

static void mask_row(overlap_mask *m, int y)
{
    m->y = y;
    if (m->mode == 1)
        row_span(m->qx, m->qy, y, &m->x0, &m->x1);
}

/* For x in increasing order along the row. */
ALIGN_HOT int mask_in(overlap_mask *m, int x)
{
    if (m->mode == 0)
        return 1;
    if (m->mode == 1)
        return x >= m->x0 && x <= m->x1;
    if (x == 2 || (x & 3) == 0)
        m->in = is_block_inside(m->lv, m->hn, x, m->y);
    return m->in;
}

/* Select up to max textured pixels of lv->a that land inside B under hn
 * (best gradients first, by a 64-bin histogram of |dx| + |dy|) and fill
 * their records: the budget goes to the overlap, however small. */
int ptcal__select_points(const ptcal__level *lv, const ptcal_real hn[9], int max, pt_t *pts, int *masked)
{
    overlap_mask mk;
    mask_init(&mk, lv, hn);
    unsigned hist[HIST_BINS];
    const unsigned char *a = lv->a;
    const int st = lv->sa;
    /* Candidates every second pixel each way when the level has far more
     * than the budget (neighbours' gradients are alike; a quarter of the
     * scans), every pixel when the lattice holds too few textured ones. */
    int step = (long)(lv->w - 4) * (long)(lv->h - 4) >= 16L * max ? 2 : 1;
    unsigned total;
    for (;;) {
        *masked = 0;
        total = 0;
        for (int i = 0; i < HIST_BINS; i++)
            hist[i] = 0;
        for (int y = 2; y < lv->h - 2; y += step) {
            mask_row(&mk, y);
            for (int x = 2; x < lv->w - 2; x += step) {
                const int in = mask_in(&mk, x);
                const int g = grad_l1(a + (size_t)y * (size_t)st + x, st);
                if (g >= MIN_GRADIENT && in) {
                    hist[g >> 3 < HIST_BINS ? g >> 3 : HIST_BINS - 1]++;
                    total++;
                } else if (g >= MIN_GRADIENT) {
                    (*masked)++;
                }
            }
        }
        if (step == 1 || total >= 2u * (unsigned)max)
            break;
        step = 1;
    }
    *masked *= step * step; /* in pixels of the level */
    /* threshold bin: the highest t with count(bins >= t) >= max */
    int t = HIST_BINS - 1;
    unsigned acc = hist[t];
    while (t > 0 && acc < (unsigned)max) {
        t--;
        acc += hist[t];
    }
    int n = 0;
    for (int pass = 0; pass < 2 && n < max; pass++)
        for (int y = 2; y < lv->h - 2 && n < max; y += step) {
            mask_row(&mk, y);
            for (int x = 2; x < lv->w - 2 && n < max; x += step) {
                const int in = mask_in(&mk, x);
                const unsigned char *p = a + (size_t)y * (size_t)st + x;
                const int g = grad_l1(p, st);
                if (g < MIN_GRADIENT || !in)
                    continue;
                const int gx = p[1] - p[-1], gy = p[st] - p[-st];
                int bin = g >> 3 < HIST_BINS ? g >> 3 : HIST_BINS - 1;
                /* pass 0: bins above the threshold; pass 1: the threshold bin */
                if (pass == 0 ? bin <= t : bin != t)
                    continue;
                pt_t *q = &pts[(size_t)n * PT_STRIDE];
                const ptcal_real u = ((ptcal_real)x - lv->c[0]) / lv->s, v = ((ptcal_real)y - lv->c[1]) / lv->s;
                /* gradient in normalised units: s * d/dx, central differences / 2 */
                const ptcal_real dx = R_(0.5) * lv->s * (ptcal_real)gx, dy = R_(0.5) * lv->s * (ptcal_real)gy;
                q[0] = (pt_t)(u);
                q[1] = (pt_t)(v);
                q[2] = (pt_t)((ptcal_real)p[0]);
                q[3] = (pt_t)(dx);
                q[4] = (pt_t)(dy);
                q[PT_RES] = (pt_t)(0);
                n++;
            }
        }
    return n;
}

/* Pixels of an image with a gradient of at least MIN_GRADIENT (up to cap). */
int ptcal__count_textured(const unsigned char *img, int w, int h, int st, int cap)
{
    int n = 0;
    for (int y = 2; y < h - 2 && n < cap; y++)
        for (int x = 2; x < w - 2; x++) {
            n += grad_l1(img + (size_t)y * (size_t)st + x, st) >= MIN_GRADIENT;
        }
    return n;
}
