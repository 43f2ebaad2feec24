/* SPDX-License-Identifier: MIT */
/*
 * Feature path for large motion (fallback and cross-check of the direct
 * aligner), ORB-like: grid-spread Shi-Tomasi corners on up to three pyramid
 * levels (scale), an intensity-centroid orientation per corner (roll), and
 * a 256-bit BRIEF descriptor on 3x3 box sums steered by that orientation.
 * Binary comparisons are unchanged by any monotonic tone curve, which is
 * what auto exposure and phone tone mapping apply.  Mutual-nearest Hamming
 * matches with a ratio test, an orientation-consistency vote, RANSAC on
 * 4-point homographies that keep the image's orientation, then a
 * normalised DLT over the inliers, twice (homography.c).  Everything lives
 * in the caller's workspace (see ptcal__feature_bytes).
 */
#include "align/align_int.h"
#include "base/arena.h"

#define CELL 12
#define PATCH 12     /* descriptor pairs within a disc of radius PATCH */
#define ORIENT_R 12  /* intensity centroid over a disc of this radius */
#define BORDER 14    /* corners keep this far from the edges (PATCH + box + rounding) */
#define DESC_WORDS 8 /* 256 bits */
#define NPAIRS (32 * DESC_WORDS)
#define MIN_RESPONSE (9.0f * 36.0f) /* ~ a gradient of 3 grey levels in every direction */
#define ANGLE_BINS 36
#define MAX_HAMMING 96
/* Matching again under a first H (ptcal__feature_again): b's corners within
 * this many pixels of where it puts a's (a near object's parallax and a
 * compromise fit are a few to a dozen off), and RANSAC's squared bound for
 * those matches, which are many: 1.5 px, half the distance a near
 * object's parallax puts between two planes' matches */
#define AGAIN_RADIUS 24.0f
#define AGAIN_TOL2 R_(2.25)

typedef struct corner {
    float x, y, score, c, s; /* position (level-lf px), response, orientation cos/sin */
    int level;
} corner;

/* Corners of one image over the levels: at most the cells the grids hold,
 * capped. */
static int cells_of(int w, int h)
{
    const int nx = (w - 2 * BORDER) / CELL, ny = (h - 2 * BORDER) / CELL;
    return nx > 0 && ny > 0 ? nx * ny : 0;
}

int ptcal__feature_cap(int w, int h)
{
    long n = 0;
    for (int l = 0; l < PTCAL_FEAT_LEVELS; l++)
        n += cells_of(w >> l, h >> l);
    return n > PTCAL_FEAT_MAX ? PTCAL_FEAT_MAX : (int)n;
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

float ptcal__cell_corner(const unsigned char *img, int st, int x0, int y0, int cell, int stride, int r, int step,
                         int *bx, int *by)
{
    float best = 0;
    *bx = *by = 0;
    for (int y = y0; y < y0 + cell; y += stride)
        for (int x = x0; x < x0 + cell; x += stride) {
            const float e = min_eig(img, st, x, y, r, step);
            if (e > best) {
                best = e;
                *bx = x;
                *by = y;
            }
        }
    return best;
}

/* Orientation: the direction from the corner to its disc's intensity
 * centroid (Rosin; ORB). */
static void orient(const unsigned char *img, int st, int x, int y, float *c, float *s)
{
    float m10 = 0, m01 = 0;
    for (int dy = -ORIENT_R; dy <= ORIENT_R; dy++) {
        const unsigned char *row = img + (size_t)(y + dy) * (size_t)st + x;
        int half = 0;
        while ((half + 1) * (half + 1) + dy * dy <= ORIENT_R * ORIENT_R)
            half++;
        int sx = 0, sv = 0;
        for (int dx = -half; dx <= half; dx++) {
            sx += dx * row[dx];
            sv += row[dx];
        }
        m10 += (float)sx;
        m01 += (float)(dy * sv);
    }
    const float n = sqrtf(m10 * m10 + m01 * m01);
    if (n > 0) {
        *c = m10 / n;
        *s = m01 / n;
    } else {
        *c = 1;
        *s = 0;
    }
}

/* The vertex of the parabola through (-1, l), (0, c), (1, r), within half a
 * pixel; 0 where c is no maximum. */
static float parabola(float l, float c, float r)
{
    const float curv = l - 2 * c + r;
    if (!(curv < 0))
        return 0;
    const float o = 0.5f * (l - r) / curv;
    return o > 0.5f ? 0.5f : o < -0.5f ? -0.5f : o;
}

/* Best corner per cell at one level (5x5 window), appended to c[*n..cap). */
static void detect(const ptcal__fimg *im, int which, int level, int cap, corner *c, int *n)
{
    const unsigned char *img = which ? im->b : im->a;
    const int st = which ? im->sb : im->sa, w = im->w, h = im->h;
    for (int cy = BORDER; cy + CELL <= h - BORDER && *n < cap; cy += CELL)
        for (int cx = BORDER; cx + CELL <= w - BORDER && *n < cap; cx += CELL) {
            /* every pixel of the cell (a maximum sampled every second
             * pixel would not repeat between the views) */
            int bx, by;
            const float best = ptcal__cell_corner(img, st, cx, cy, CELL, 1, 2, 1, &bx, &by);
            if (best > MIN_RESPONSE) {
                corner *k = &c[*n];
                orient(img, st, bx, by, &k->c, &k->s);
                /* sub-pixel, per axis */
                float x =
                    (float)bx + parabola(min_eig(img, st, bx - 1, by, 2, 1), best, min_eig(img, st, bx + 1, by, 2, 1));
                float y =
                    (float)by + parabola(min_eig(img, st, bx, by - 1, 2, 1), best, min_eig(img, st, bx, by + 1, 2, 1));
                /* to level-lf pixels: x_{l-1} = 2 x_l + 1/2 */
                for (int l = level; l > 0; l--) {
                    x = 2 * x + 0.5f;
                    y = 2 * y + 0.5f;
                }
                k->x = x;
                k->y = y;
                k->score = best;
                k->level = level;
                (*n)++;
            }
        }
}

static int box3(const unsigned char *img, int st, int x, int y)
{
    const unsigned char *p = img + (size_t)(y - 1) * (size_t)st + (x - 1);
    return p[0] + p[1] + p[2] + p[st] + p[st + 1] + p[st + 2] + p[2 * st] + p[2 * st + 1] + p[2 * st + 2];
}

/* The BRIEF pattern: 256 pseudo-random pairs in the disc (base's LCG from
 * a fixed seed), the same for every call. */
static void make_pattern(signed char *pat)
{
    uint32_t s = 0x9e3779b9u;
    for (int k = 0; k < NPAIRS * 2; k++) {
        int x, y;
        do {
            x = (int)((ptcal__rand_next(&s) >> 16) % (2 * PATCH + 1)) - PATCH;
            y = (int)((ptcal__rand_next(&s) >> 16) % (2 * PATCH + 1)) - PATCH;
        } while (x * x + y * y > PATCH * PATCH);
        pat[2 * k] = (signed char)x;
        pat[2 * k + 1] = (signed char)y;
    }
}

static int iround(float v) { return v >= 0 ? (int)(v + 0.5f) : -(int)(0.5f - v); }

/* Steered BRIEF at each corner's own level. */
static void describe(const ptcal__fimg *lv, int which, const corner *c, int n, const signed char *pat, unsigned *d)
{
    for (int k = 0; k < n; k++) {
        const ptcal__fimg *im = &lv[c[k].level];
        const unsigned char *img = which ? im->b : im->a;
        const int st = which ? im->sb : im->sa;
        float fx = c[k].x, fy = c[k].y;
        for (int l = c[k].level; l > 0; l--) {
            fx = 0.5f * (fx - 0.5f);
            fy = 0.5f * (fy - 0.5f);
        }
        const int x = iround(fx), y = iround(fy);
        const float cs = c[k].c, sn = c[k].s;
        unsigned *o = &d[(size_t)k * DESC_WORDS];
        for (int wd = 0; wd < DESC_WORDS; wd++) {
            unsigned bits = 0;
            for (int b = 0; b < 32; b++) {
                const signed char *p = &pat[4 * (32 * wd + b)];
                const int x1 = x + iround(cs * p[0] - sn * p[1]), y1 = y + iround(sn * p[0] + cs * p[1]);
                const int x2 = x + iround(cs * p[2] - sn * p[3]), y2 = y + iround(sn * p[2] + cs * p[3]);
                bits |= (unsigned)(box3(img, st, x1, y1) < box3(img, st, x2, y2)) << b;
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

/* A Hamming distance and a corner's index in one int that orders by the
 * distance first: the index in the low PACK_BITS bits (every corner of a
 * PTCAL_FEAT_MAX budget), the distance (at most NPAIRS) above, all of it
 * below NO_MATCH, the "none yet" that any pair beats. */
#define PACK_BITS 11
#define PACK_INDEX ((1 << PACK_BITS) - 1)
#define NO_MATCH (1 << 20)
PTCAL__STATIC_ASSERT(PTCAL_FEAT_MAX - 1 <= PACK_INDEX, pack_holds_every_corner);
PTCAL__STATIC_ASSERT(((NPAIRS << PACK_BITS) | PACK_INDEX) < NO_MATCH, pack_stays_below_no_match);
static int pack(int d, int i) { return (d << PACK_BITS) | i; }

/* The nearest and second nearest distance so far, and the nearest's index. */
static void nearest_two(int d, int j, int *best, int *second, int *bj)
{
    if (d < *best) {
        *second = *best;
        *best = d;
        *bj = j;
    } else if (d < *second) {
        *second = d;
    }
}

/* Mutual nearest neighbours of the two descriptor sets in one pass over
 * the distance matrix, each passing a Lowe-style ratio test (best < 0.8
 * second best) and an absolute bound; mi receives the pairs. */
static int mutual_matches(const unsigned *da, int na, const unsigned *db, int nb, int *bestb, short *mi)
{
    /* bestb[j]: the nearest a of b's descriptor j, with distance (low 9
     * bits) and whether it passed the ratio test, packed */
    for (int j = 0; j < nb; j++)
        bestb[2 * j] = bestb[2 * j + 1] = NO_MATCH;
    int nm = 0;
    short *ai = mi; /* a's nearest b per a, kept in mi's second half until paired */
    for (int i = 0; i < na; i++) {
        int best = NO_MATCH, second = NO_MATCH, bj = -1;
        const unsigned *x = &da[(size_t)i * DESC_WORDS];
        for (int j = 0; j < nb; j++) {
            const int d = hamming(x, &db[(size_t)j * DESC_WORDS]);
            nearest_two(d, j, &best, &second, &bj);
            /* b's best and second: bestb[2j] = pack(d, i), bestb[2j+1] = second d */
            const int packed = pack(d, i);
            if (packed < bestb[2 * j]) {
                if ((bestb[2 * j] >> PACK_BITS) < bestb[2 * j + 1])
                    bestb[2 * j + 1] = bestb[2 * j] >> PACK_BITS;
                bestb[2 * j] = packed;
            } else if (d < bestb[2 * j + 1]) {
                bestb[2 * j + 1] = d;
            }
        }
        const int ok = bj >= 0 && best <= MAX_HAMMING && (float)best < PTCAL__RATIO_TEST * (float)second;
        ai[na + i] = (short)(ok ? bj : -1);
    }
    for (int i = 0; i < na; i++) {
        const int j = ai[na + i];
        if (j < 0)
            continue;
        const int bi = bestb[2 * j] & PACK_INDEX, bd = bestb[2 * j] >> PACK_BITS;
        if (bi != i || !((float)bd < PTCAL__RATIO_TEST * (float)bestb[2 * j + 1]))
            continue;
        mi[2 * nm] = (short)i;
        mi[2 * nm + 1] = (short)j;
        nm++;
    }
    return nm;
}

/* Keep the matches whose orientation change agrees with the majority's
 * (within +-3 bins of 10 degrees: a rotation's local roll varies little
 * over the overlap). */
static int orientation_vote(const corner *ca, const corner *cb, short *mi, int nm, unsigned char *bin, int *hist)
{
    for (int i = 0; i < ANGLE_BINS; i++)
        hist[i] = 0;
    for (int k = 0; k < nm; k++) {
        const corner *p = &ca[mi[2 * k]], *q = &cb[mi[2 * k + 1]];
        /* angle of q relative to p: atan2(sin(b - a), cos(b - a)) */
        const float d = atan2f(q->s * p->c - q->c * p->s, q->c * p->c + q->s * p->s);
        int b = (int)((d + 3.14159265f) * (float)ANGLE_BINS / 6.2831853f);
        b = b < 0 ? 0 : b >= ANGLE_BINS ? ANGLE_BINS - 1 : b;
        bin[k] = (unsigned char)b;
        hist[b]++;
    }
    int peak = 0, pv = -1;
    for (int b = 0; b < ANGLE_BINS; b++) {
        const int v = hist[(b + ANGLE_BINS - 1) % ANGLE_BINS] + hist[b] + hist[(b + 1) % ANGLE_BINS];
        if (v > pv) {
            pv = v;
            peak = b;
        }
    }
    int n = 0;
    for (int k = 0; k < nm; k++) {
        int d = bin[k] - peak;
        d = d < 0 ? -d : d;
        d = d > ANGLE_BINS / 2 ? ANGLE_BINS - d : d;
        if (d <= 3) {
            mi[2 * n] = mi[2 * k];
            mi[2 * n + 1] = mi[2 * k + 1];
            n++;
        }
    }
    return n;
}

/* The feature path's workspace (ptcal__feature_bytes): one layout for the
 * run and for the support check that reads its matches afterwards. */
typedef struct feat_work {
    corner *ca, *cb;
    unsigned *da, *db;
    short *mi;          /* matched pairs (a, b) */
    unsigned char *use; /* orientation bins, then the RANSAC inlier flags */
    signed char *pat;
    int *hist, *bestb; /* ANGLE_BINS, then 2 cap ints: b's nearest a */
    int *count;        /* the corners of a and of b */
    float (*pm)[4];    /* the matches (xa, ya, xb, yb) */
} feat_work;

/* The area's one description: each part's offset from its start (8
 * aligned), by a sizing pass over the parts in turn (the widest-aligned
 * first: no padding between them), and its total, ptcal__feature_bytes. */
typedef struct feat_offsets {
    size_t ca, cb, da, db, hist, bestb, count, pm, mi, use, pat, total;
} feat_offsets;

static size_t part(ptcal__arena *ar, size_t n, size_t align)
{
    (void)ptcal__take(ar, n, align);
    return ar->used - n; /* where it starts: the budget is far from saturating */
}

static feat_offsets offsets(int cap_)
{
    const size_t cap = (size_t)cap_;
    ptcal__arena ar = ptcal__arena_sizing();
    feat_offsets o;
    o.ca = part(&ar, cap * sizeof(corner), 4);
    o.cb = part(&ar, cap * sizeof(corner), 4);
    o.da = part(&ar, cap * DESC_WORDS * sizeof(unsigned), 4);
    o.db = part(&ar, cap * DESC_WORDS * sizeof(unsigned), 4);
    o.hist = part(&ar, ANGLE_BINS * sizeof(int), 4);
    o.bestb = part(&ar, 2 * cap * sizeof(int), 4);
    o.count = part(&ar, 2 * sizeof(int), 4);
    o.pm = part(&ar, cap * 4 * sizeof(float), 4);
    o.mi = part(&ar, 2 * cap * sizeof(short), 2);
    o.use = part(&ar, cap, 1);
    o.pat = part(&ar, NPAIRS * 4, 1);
    (void)ptcal__take(&ar, 64, 1); /* slack the published totals have always counted */
    o.total = ptcal__arena_size(&ar);
    return o;
}

size_t ptcal__feature_bytes(int cap) { return offsets(cap).total; }

static feat_work layout(void *work, int cap)
{
    unsigned char *base = (unsigned char *)work;
    const feat_offsets o = offsets(cap);
    feat_work f;
    f.ca = (corner *)(void *)(base + o.ca);
    f.cb = (corner *)(void *)(base + o.cb);
    f.da = (unsigned *)(void *)(base + o.da);
    f.db = (unsigned *)(void *)(base + o.db);
    f.mi = (short *)(void *)(base + o.mi);
    f.use = base + o.use;
    f.pat = (signed char *)(base + o.pat);
    f.hist = (int *)(void *)(base + o.hist);
    f.bestb = (int *)(void *)(base + o.bestb);
    f.count = (int *)(void *)(base + o.count);
    f.pm = (float(*)[4])(void *)(base + o.pm);
    return f;
}

/* The matched pairs (mi) as (xa, ya, xb, yb), for RANSAC and the fits. */
static void positions(const feat_work *f, int nm)
{
    for (int k = 0; k < nm; k++) {
        f->pm[k][0] = f->ca[f->mi[2 * k]].x;
        f->pm[k][1] = f->ca[f->mi[2 * k]].y;
        f->pm[k][2] = f->cb[f->mi[2 * k + 1]].x;
        f->pm[k][3] = f->cb[f->mi[2 * k + 1]].y;
    }
}

ptcal_status ptcal__feature_h(const ptcal__fimg *lv, int nlv, int cap, void *work, ptcal_real hout[9], int *n_inliers,
                              int *n_matches)
{
    const feat_work f = layout(work, cap);
    corner *ca = f.ca, *cb = f.cb;
    unsigned *da = f.da, *db = f.db;
    short *mi = f.mi;
    unsigned char *use = f.use;
    int *bestb = f.bestb;
    float(*pm)[4] = f.pm;
    /* corners: the finest level gets most of the budget */
    int na = 0, nb = 0;
    for (int l = 0; l < nlv && l < PTCAL_FEAT_LEVELS; l++) {
        const int last = l + 1 >= nlv || l + 1 >= PTCAL_FEAT_LEVELS;
        detect(&lv[l], 0, l, last ? cap : na + (cap - na) * 3 / 4, ca, &na);
        detect(&lv[l], 1, l, last ? cap : nb + (cap - nb) * 3 / 4, cb, &nb);
    }
    f.count[0] = na;
    f.count[1] = nb;
    if (na < 12 || nb < 12)
        return PTCAL_ERR_NO_TEXTURE;
    make_pattern(f.pat);
    describe(lv, 0, ca, na, f.pat, da);
    describe(lv, 1, cb, nb, f.pat, db);
    int nm = mutual_matches(da, na, db, nb, bestb, mi);
    nm = orientation_vote(ca, cb, mi, nm, use, f.hist);
    *n_matches = nm;
    if (nm < 12)
        return PTCAL_ERR_NO_CONVERGENCE;
    /* a's descriptors stay, for ptcal__feature_again */
    positions(&f, nm);
    /* RANSAC, 3 px at the finest feature level; an eighth of the matches
     * may carry it (large motion leaves many unmatched corners; the direct
     * path verifies what this starts) */
    ptcal_real bh[9];
    const ptcal_status st = ptcal__ransac((const float(*)[4])pm, nm, R_(9.0), 4000, 8, use, bh, n_inliers);
    if (st == PTCAL_OK) {
        /* the final fit from the finest level's inliers alone when they
         * suffice: the coarser corners are positioned 2-4x less finely */
        unsigned char *fine_use = (unsigned char *)bestb; /* b's nearest are done with */
        int fine = 0;
        for (int k = 0; k < nm; k++)
            fine += fine_use[k] = use[k] && ca[mi[2 * k]].level == 0 && cb[mi[2 * k + 1]].level == 0;
        ptcal_real hr[9];
        if (fine >= 16 && ptcal__dlt((const float(*)[4])pm, fine_use, nm, hr))
            for (int i = 0; i < 9; i++)
                bh[i] = hr[i];
    }
    if (st != PTCAL_OK)
        return st;
    for (int i = 0; i < 9; i++)
        hout[i] = bh[i];
    return PTCAL_OK;
}

int ptcal__feature_support(const void *work, int cap, int nm, const ptcal_real h[9], ptcal_real tol, int *n_in)
{
    const feat_offsets o = offsets(cap);
    const unsigned char *use = (const unsigned char *)work + o.use;
    /* the matches' (xa, ya, xb, yb), 4 floats each */
    const float *pm = (const float *)(const void *)((const unsigned char *)work + o.pm);
    int in = 0, ok = 0;
    for (int k = 0; k < nm; k++)
        if (use[k]) {
            in++;
            ok += ptcal__transfer2(h, pm + 4 * k) <= tol * tol;
        }
    *n_in = in;
    return ok;
}

/* The camera rotation's H (principal point at the frame's centre, square
 * pixels, focal length fl) that best carries the inlier matches' rays
 * (Horn's quaternion: the top eigenvector of a 4 x 4 symmetric matrix,
 * found as the null vector of n I - N); the inliers' mean squared transfer
 * error under it, or PTCAL__BIG. */
static ptcal_real rotation_h(const feat_work *f, int nm, ptcal_real fl, ptcal_real cx, ptcal_real cy, ptcal_real h[9])
{
    ptcal_real s[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    int n = 0;
    for (int k = 0; k < nm; k++) {
        if (!f->use[k])
            continue;
        const ptcal_real a[3] = {((ptcal_real)f->pm[k][0] - cx) / fl, ((ptcal_real)f->pm[k][1] - cy) / fl, 1};
        const ptcal_real b[3] = {((ptcal_real)f->pm[k][2] - cx) / fl, ((ptcal_real)f->pm[k][3] - cy) / fl, 1};
        const ptcal_real w = 1 / (RSQRT(a[0] * a[0] + a[1] * a[1] + 1) * RSQRT(b[0] * b[0] + b[1] * b[1] + 1));
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                s[3 * i + j] += w * a[i] * b[j];
        n++;
    }
    if (n < 4)
        return PTCAL__BIG;
    const ptcal_real xx = s[0], xy = s[1], xz = s[2], yx = s[3], yy = s[4], yz = s[5], zx = s[6], zy = s[7], zz = s[8];
    ptcal_real m[16] = {xx + yy + zz, yz - zy,      zx - xz,       xy - yx, /* Horn's N */
                        yz - zy,      xx - yy - zz, xy + yx,       zx + xz, /**/
                        zx - xz,      xy + yx,      -xx + yy - zz, yz + zy, /**/
                        xy - yx,      zx + xz,      yz + zy,       -xx - yy + zz};
    for (int i = 0; i < 16; i++)
        m[i] = (i % 5 == 0 ? (ptcal_real)n : 0) - m[i]; /* N's eigenvalues are at most n */
    ptcal_real q[4];
    if (ptcal_psd_null(m, 4, q, 0) != PTCAL_OK)
        return PTCAL__BIG;
    const ptcal_real w = q[0], x = q[1], y = q[2], z = q[3];
    const ptcal_real r[9] = {
        w * w + x * x - y * y - z * z, 2 * (x * y - w * z),           2 * (x * z + w * y),
        2 * (x * y + w * z),           w * w - x * x + y * y - z * z, 2 * (y * z - w * x),
        2 * (x * z - w * y),           2 * (y * z + w * x),           w * w - x * x - y * y + z * z};
    const ptcal_real kk[9] = {fl, 0, cx, 0, fl, cy, 0, 0, 1};
    const ptcal_real ki[9] = {1 / fl, 0, -cx / fl, 0, 1 / fl, -cy / fl, 0, 0, 1};
    ptcal_real t[9];
    ptcal_mat3_mul(kk, r, t);
    ptcal_mat3_mul(t, ki, h);
    ptcal_real e = 0;
    for (int k = 0; k < nm; k++)
        if (f->use[k])
            e += ptcal__transfer2(h, f->pm[k]);
    return e / (ptcal_real)n;
}

/* a's corners matched again under h (feature-level pixels): each against
 * b's within AGAIN_RADIUS of where h puts it (nearest, ratio test), and
 * kept when no other a is nearer that b.  The pairs in f->mi, their
 * inlier flags cleared; returns how many. */
static int match_again(const feat_work *f, int cap, const ptcal_real h[9])
{
    const int na = f->count[0], nb = f->count[1];
    const float r2 = AGAIN_RADIUS * AGAIN_RADIUS;
    /* b's best a within reach, packed (pack(distance, a)) as in
     * mutual_matches; a's best b in mi's second half until paired */
    for (int j = 0; j < nb; j++)
        f->bestb[j] = NO_MATCH;
    short *aj = f->mi + cap;
    for (int i = 0; i < na; i++) {
        aj[i] = -1;
        const ptcal_real x = (ptcal_real)f->ca[i].x, y = (ptcal_real)f->ca[i].y, z = h[6] * x + h[7] * y + h[8];
        if (!(z > 0))
            continue;
        const float u = (float)((h[0] * x + h[1] * y + h[2]) / z), v = (float)((h[3] * x + h[4] * y + h[5]) / z);
        int best = NO_MATCH, second = NO_MATCH, bj = -1;
        for (int j = 0; j < nb; j++) {
            const float du = f->cb[j].x - u, dv = f->cb[j].y - v;
            if (!(du * du + dv * dv <= r2))
                continue;
            const int d = hamming(&f->da[(size_t)i * DESC_WORDS], &f->db[(size_t)j * DESC_WORDS]);
            nearest_two(d, j, &best, &second, &bj);
            const int packed = pack(d, i);
            if (packed < f->bestb[j])
                f->bestb[j] = packed;
        }
        if (bj >= 0 && best <= MAX_HAMMING && (float)best < PTCAL__RATIO_TEST * (float)second)
            aj[i] = (short)bj;
    }
    /* the pairs whose b has no nearer a within reach (mi's pair k is
     * written at 2k + 1 <= 2i + 1 < cap + i: before aj's unread entries) */
    int nm = 0;
    for (int i = 0; i < na; i++)
        if (aj[i] >= 0 && (f->bestb[aj[i]] & PACK_INDEX) == i) {
            const short j = aj[i];
            f->mi[2 * nm] = (short)i;
            f->mi[2 * nm + 1] = j;
            nm++;
        }
    for (int k = 0; k < nm; k++)
        f->use[k] = 0;
    return nm;
}

/* The camera rotation's H through the inliers of f's nm matches into hr,
 * over focal lengths from a quarter to 4 widths of the w x hgt level (49
 * steps, then a golden-section search between the best one's
 * neighbours); its mean squared transfer error, PTCAL__BIG when no focal
 * length gives one. */
static ptcal_real rotation_start(const feat_work *f, int nm, int w, int hgt, ptcal_real hr[9])
{
    const ptcal_real cx = R_(0.5) * (ptcal_real)(w - 1), cy = R_(0.5) * (ptcal_real)(hgt - 1);
    const ptcal_real step = R_(1.0594631); /* 16^(1/48) */
    ptcal_real best = PTCAL__BIG, bf = 0, fl = R_(0.25) * (ptcal_real)w;
    for (int i = 0; i <= 48; i++, fl *= step) {
        const ptcal_real e = rotation_h(f, nm, fl, cx, cy, hr);
        if (e < best) {
            best = e;
            bf = fl;
        }
    }
    if (!(bf > 0))
        return best;
    /* one new evaluation a step: the kept inner point is the next one's */
    ptcal_real lo = bf / step, hi = bf * step;
    ptcal_real m1 = hi - R_(0.618034) * (hi - lo), m2 = lo + R_(0.618034) * (hi - lo);
    ptcal_real e1 = rotation_h(f, nm, m1, cx, cy, hr), e2 = rotation_h(f, nm, m2, cx, cy, hr);
    for (int it = 0; it < 24; it++)
        if (e1 < e2) {
            hi = m2;
            m2 = m1;
            e2 = e1;
            m1 = hi - R_(0.618034) * (hi - lo);
            e1 = rotation_h(f, nm, m1, cx, cy, hr);
        } else {
            lo = m1;
            m1 = m2;
            e1 = e2;
            m2 = lo + R_(0.618034) * (hi - lo);
            e2 = rotation_h(f, nm, m2, cx, cy, hr);
        }
    const ptcal_real e = rotation_h(f, nm, R_(0.5) * (lo + hi), cx, cy, hr);
    if (e < best) {
        best = e;
        bf = R_(0.5) * (lo + hi);
    }
    rotation_h(f, nm, bf, cx, cy, hr);
    return best;
}

ptcal_status ptcal__feature_again(void *work, int cap, const ptcal_real h[9], int w, int hgt, ptcal_real hout[9],
                                  int *n_inliers, int *n_matches)
{
    const feat_work f = layout(work, cap);
    const int nm = match_again(&f, cap, h);
    *n_matches = nm;
    if (nm < 12)
        return PTCAL_ERR_NO_CONVERGENCE;
    positions(&f, nm);
    ptcal_real hd[9];
    const ptcal_status st = ptcal__ransac((const float(*)[4])f.pm, nm, AGAIN_TOL2, 4000, 8, f.use, hd, n_inliers);
    if (st != PTCAL_OK)
        return st;
    /* the start: the camera rotation's H through those inliers.  An
     * 8-parameter fit of matches that cover part of the overlap
     * extrapolates: on a rendered 40 % overlap with a near object, 4.3 px
     * off over the overlap, where the rotation's H, whose few unknowns do
     * not bend, was 1.1 px off.  The DLT H when no rotation carries the
     * inliers within 2 bounds */
    ptcal_real hr[9];
    const int rot = rotation_start(&f, nm, w, hgt, hr) <= R_(4.0) * AGAIN_TOL2;
    for (int i = 0; i < 9; i++)
        hout[i] = rot ? hr[i] : hd[i];
    return PTCAL_OK;
}
