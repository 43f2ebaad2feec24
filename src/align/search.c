/* SPDX-License-Identifier: MIT */
/*
 * The coarse translation search that starts the direct path at its top
 * level: the shift of B that correlates best with A's template points.
 */
#include "align/align_int.h"

/* Bilinear sample at (x, y), 0 <= x < w - 1, 0 <= y < h - 1 (checked by caller). */
ALIGN_HOT ptcal_real sample(const unsigned char *img, int stride, ptcal_real x, ptcal_real y)
{
    int ix = (int)x, iy = (int)y;
    ptcal_real fx = x - (ptcal_real)ix, fy = y - (ptcal_real)iy;
    const unsigned char *p = img + (size_t)iy * (size_t)stride + ix;
    ptcal_real t = (ptcal_real)p[0] + fx * ((ptcal_real)p[1] - (ptcal_real)p[0]);
    ptcal_real u = (ptcal_real)p[stride] + fx * ((ptcal_real)p[stride + 1] - (ptcal_real)p[stride]);
    return t + fy * (u - t);
}

/* The normalised cross-correlation of every (step sub)-th point with B
 * shifted by (dx, dy) top-level pixels (warped: the positions in B of every
 * step-th point from xy, or warped here when xy is 0); -2 when too few land
 * inside. */
static ptcal_real shift_ncc(const ptcal__level *lv, const ptcal_real hn[9], const pt_t *pts, int n, int step, int sub,
                            const pt_t *xy, int dx, int dy)
{
    ptcal_real sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    int cnt = 0;
    for (int i = 0, k = 0; i < n; i += step * sub, k += sub) {
        const pt_t *q = &pts[(size_t)i * PT_STRIDE];
        ptcal_real x, y;
        if (xy) {
            x = (ptcal_real)xy[2 * k];
            y = (ptcal_real)xy[2 * k + 1];
        } else if (!warp_point(lv, hn, q[0], q[1], &x, &y)) {
            continue;
        }
        x += (ptcal_real)dx;
        y += (ptcal_real)dy;
        if (!(x >= 0 && y >= 0 && x < (ptcal_real)(lv->w - 1) && y < (ptcal_real)(lv->h - 1)))
            continue;
        const ptcal_real va = (ptcal_real)q[2], vb = sample(lv->b, lv->sb, x, y);
        sa += va;
        sb += vb;
        saa += va * va;
        sbb += vb * vb;
        sab += va * vb;
        cnt++;
    }
    if (cnt < n / (step * sub) / 4 || cnt < 8)
        return -2;
    const ptcal_real c = (ptcal_real)cnt;
    const ptcal_real cov = sab - sa * sb / c, va = saa - sa * sa / c, vb = sbb - sb * sb / c;
    return (va > 0 && vb > 0) ? cov / RSQRT(va * vb) : -2;
}

/* Every step-th point warped by hn into xy (level pixels; a point behind
 * the camera never inside). */
static void warp_subset(const ptcal__level *lv, const ptcal_real hn[9], const pt_t *pts, int n, int step, pt_t *xy)
{
    for (int i = 0, k = 0; i < n; i += step, k++) {
        const pt_t *q = &pts[(size_t)i * PT_STRIDE];
        const ptcal_real z = hn[6] * (ptcal_real)q[0] + hn[7] * (ptcal_real)q[1] + hn[8];
        if (!(z > 0)) {
            xy[2 * k] = -1e9f; /* never inside */
            xy[2 * k + 1] = 0;
            continue;
        }
        const ptcal_real iz = R_(1.0) / z;
        xy[2 * k] = (pt_t)((hn[0] * (ptcal_real)q[0] + hn[1] * (ptcal_real)q[1] + hn[2]) * iz * lv->s + lv->c[0]);
        xy[2 * k + 1] = (pt_t)((hn[3] * (ptcal_real)q[0] + hn[4] * (ptcal_real)q[1] + hn[5]) * iz * lv->s + lv->c[1]);
    }
}

/* Coarse translation search at the top level: the shift (top-level pixels,
 * applied after the start warp) maximising the normalised cross-correlation
 * of a subset of the points.  The warp does not depend on the shift: each
 * point is warped once, into scratch (nscratch floats, the unused end of the
 * template area) when it has room. */
#define SEARCH_KEEP 3
PTCAL_NOINLINE void ptcal__coarse_search(const ptcal__level *lv, ptcal__gn_state *st, const pt_t *pts, int n,
                                         int radius, pt_t *scratch, size_t nscratch)
{
    const int step = n > 400 ? n / 400 : 1, m = (n + step - 1) / step;
    const int hoist = nscratch >= 2u * (size_t)m;
    if (hoist)
        warp_subset(lv, st->hn, pts, n, step, scratch);
    const pt_t *xy = hoist ? scratch : 0;
    /* every shift on about 48 of the points (enough to tell the peak from
     * the rest: a wrong shift's correlation over 48 points is within
     * +-0.15 of that of its structure; 8 a pixel of radius beyond 6, as
     * more shifts bring more chance peaks), then the SEARCH_KEEP best and
     * their eight neighbours on all of them: a quarter of the work of
     * scoring every shift on all, and no shift left out (a top level's
     * peak can be a pixel wide, which every second shift can miss) */
    const int want = radius > 6 ? 8 * radius : 48;
    const int sub = m > 2 * want ? m / want : 1;
    ptcal_real top[SEARCH_KEEP];
    int kx[SEARCH_KEEP], ky[SEARCH_KEEP];
    for (int k = 0; k < SEARCH_KEEP; k++) {
        top[k] = -3;
        kx[k] = ky[k] = 0;
    }
    for (int dy = -radius; dy <= radius; dy++)
        for (int dx = -radius; dx <= radius; dx++) {
            const ptcal_real c = shift_ncc(lv, st->hn, pts, n, step, sub, xy, dx, dy);
            int k = SEARCH_KEEP;
            while (k > 0 && c > top[k - 1])
                k--;
            if (k == SEARCH_KEEP)
                continue;
            for (int j = SEARCH_KEEP - 1; j > k; j--) {
                top[j] = top[j - 1];
                kx[j] = kx[j - 1];
                ky[j] = ky[j - 1];
            }
            top[k] = c;
            kx[k] = dx;
            ky[k] = dy;
        }
    ptcal_real best = -2;
    int bdx = 0, bdy = 0;
    for (int k = 0; k < SEARCH_KEEP; k++) {
        if (!(top[k] > -2))
            continue;
        for (int dy = ky[k] - 1; dy <= ky[k] + 1; dy++)
            for (int dx = kx[k] - 1; dx <= kx[k] + 1; dx++) {
                /* the kept shifts are often neighbours: score each once */
                int seen = 0;
                for (int j = 0; j < k; j++)
                    seen |= top[j] > -2 && (unsigned)(dx - kx[j] + 1) <= 2u && (unsigned)(dy - ky[j] + 1) <= 2u;
                if (seen)
                    continue;
                /* a kept shift was already scored on all points when sub is 1 */
                const ptcal_real c = sub == 1 && dx == kx[k] && dy == ky[k]
                                         ? top[k]
                                         : shift_ncc(lv, st->hn, pts, n, step, 1, xy, dx, dy);
                if (c > best) {
                    best = c;
                    bdx = dx;
                    bdy = dy;
                }
            }
    }
    /* hn <- T(d) hn with d in normalised units */
    const ptcal_real tx = (ptcal_real)bdx / lv->s, ty = (ptcal_real)bdy / lv->s;
    for (int c = 0; c < 3; c++) {
        st->hn[c] += tx * st->hn[6 + c];
        st->hn[3 + c] += ty * st->hn[6 + c];
    }
}
