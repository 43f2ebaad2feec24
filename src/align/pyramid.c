/* SPDX-License-Identifier: MIT */
/*
 * The aligner's image pyramid.  Level l is the 2x2 box average of level
 * l-1, so with pixel centres at integers x_l = x_{l-1} / 2 - 1/4.  At each
 * level the warp is kept in normalised coordinates u = (x - c) / s, c the
 * image centre, s = max(w, h) / 2, where the 8 parameters of
 * dP = [[p0 p1 p2] [p3 p4 p5] [p6 p7 0]] are well scaled.
 */
#include "align/align_int.h"

int ptcal__auto_levels(int w, int h)
{
    int l = 1, s = w < h ? w : h;
    while (l < PTCAL_ALIGN_MAX_LEVELS && (s >> l) >= 32 && ((s >> (l - 1)) >= 64))
        l++;
    return l;
}

static void downsample(const unsigned char *src, int sstride, unsigned char *dst, int dw, int dh)
{
    for (int y = 0; y < dh; y++) {
        const unsigned char *r0 = src + (size_t)(2 * y) * (size_t)sstride, *r1 = r0 + sstride;
        unsigned char *d = dst + (size_t)y * (size_t)dw;
        for (int x = 0; x < dw; x++)
            d[x] = (unsigned char)((r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1] + 2) >> 2);
    }
}

void ptcal__build_pyramids(const ptcal_image *a, const ptcal_image *b, int nl, unsigned char *const *lvl,
                           ptcal__level *lv)
{
    lv[0].w = a->width;
    lv[0].h = a->height;
    lv[0].sa = a->stride;
    lv[0].sb = b->stride;
    lv[0].a = a->data;
    lv[0].b = b->data;
    for (int l = 1; l < nl; l++) {
        lv[l].w = lv[l - 1].w / 2;
        lv[l].h = lv[l - 1].h / 2;
        lv[l].sa = lv[l].sb = lv[l].w;
        unsigned char *pa = lvl[2 * l], *pb = lvl[2 * l + 1];
        downsample(lv[l - 1].a, lv[l - 1].sa, pa, lv[l].w, lv[l].h);
        downsample(lv[l - 1].b, lv[l - 1].sb, pb, lv[l].w, lv[l].h);
        lv[l].a = pa;
        lv[l].b = pb;
    }
    for (int l = 0; l < nl; l++) {
        lv[l].c[0] = R_(0.5) * (ptcal_real)(lv[l].w - 1);
        lv[l].c[1] = R_(0.5) * (ptcal_real)(lv[l].h - 1);
        lv[l].s = R_(0.5) * (ptcal_real)(lv[l].w > lv[l].h ? lv[l].w : lv[l].h);
    }
}

/* Pixel -> normalised (N H N^-1) or normalised -> pixel (N^-1 H N)
 * homography at a level, N = [[1/s, 0, -cx/s], [0, 1/s, -cy/s], [0, 0, 1]]. */
void ptcal__renormalise(const ptcal__level *lv, const ptcal_real in[9], ptcal_real out[9], int to_pixels)
{
    const ptcal_real s = lv->s, cx = lv->c[0], cy = lv->c[1];
    const ptcal_real n[9] = {R_(1.0) / s, 0, -cx / s, 0, R_(1.0) / s, -cy / s, 0, 0, 1};
    const ptcal_real ni[9] = {s, 0, cx, 0, s, cy, 0, 0, 1};
    ptcal_real t[9];
    ptcal_mat3_mul(to_pixels ? ni : n, in, t);
    ptcal_mat3_mul(t, to_pixels ? n : ni, out);
    for (int i = 0; i < 9; i++)
        out[i] /= out[8];
}

/* Pixel homography of level l from level l-1's (and back): with
 * D = [[1/2, 0, -1/4], [0, 1/2, -1/4], [0, 0, 1]], H_l = D H_{l-1} D^-1. */
void ptcal__level_down(ptcal_real h[9], int up)
{
    ptcal_real d[9] = {R_(0.5), 0, R_(-0.25), 0, R_(0.5), R_(-0.25), 0, 0, 1};
    ptcal_real di[9] = {2, 0, R_(0.5), 0, 2, R_(0.5), 0, 0, 1}, t[9], o[9];
    if (up) {
        ptcal_mat3_mul(di, h, t);
        ptcal_mat3_mul(t, d, o);
    } else {
        ptcal_mat3_mul(d, h, t);
        ptcal_mat3_mul(t, di, o);
    }
    for (int i = 0; i < 9; i++)
        h[i] = o[i] / o[8];
}
