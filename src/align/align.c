/* SPDX-License-Identifier: MIT */
/*
 * Direct image alignment: inverse-compositional Gauss-Newton (Baker and
 * Matthews 2004) for a homography with gain and bias, on A's best-textured
 * pixels, coarse to fine, robustly weighted.
 *
 * Coordinates.  Level l of the pyramid is the 2x2 box average of level l-1,
 * so with pixel centres at integers x_l = x_{l-1} / 2 - 1/4.  At each level
 * the warp is kept in normalised coordinates u = (x - c) / s, c the image
 * centre, s = max(w, h) / 2, where the 8 parameters of
 * dP = [[p0 p1 p2] [p3 p4 p5] [p6 p7 0]] are well scaled.
 *
 * Workspace layout: the solver's state (normal equations, factor, block
 * weights: off the stack, which a microcontroller keeps small), A's and
 * B's pyramid levels 1.. (level 0 is the caller's images), then the
 * template points (PT_STRIDE floats each), then the feature path's area.
 */
#include "align/align_int.h"
#include "ptcal/align.h"

/* The per-point helpers of the hot loops, inlined in every build: a call
 * per point and iteration is a fifth of those loops on a Cortex-M at -Os
 * (the aligner has no .text budget; the refinement does). */
#if defined(__GNUC__)
#define ALIGN_HOT static inline __attribute__((always_inline))
#else
#define ALIGN_HOT static inline
#endif

/* A template point: u, v (normalised), its grey value, its gradient
 * (dx, dy, normalised units) and the current residual.  The warp's
 * Jacobian is formed from these when the normal equations are (a few
 * multiplies, where storing it took 8 more floats a point). */
#define PT_STRIDE 6
#define PT_RES 5
/* Unknowns: 8 of the warp, then gain, bias, the tone curve's two and the
 * spatial gain's three. */
#define NP_MAX 15
/* Template point records are stored as float whatever the real type: half
 * the workspace of double, and ample precision for coordinates, grey
 * values and gradients; all sums are accumulated in ptcal_real. */
typedef float pt_t;
#define HIST_BINS 64
#define MIN_POINTS_L0 64
#define MIN_POINTS_TOP 24
#define MIN_GRADIENT 12 /* |dx| + |dy| of the central differences, grey levels x 2 */
/* Robust weights: Tukey's biweight and Huber's function at their usual
 * tuning constants (95 % efficiency on Gaussian residuals), in robust sigmas. */
#define TUKEY_C R_(4.685)
#define HUBER_K R_(1.345)
/* A point whose warp leaves B carries this residual instead of a sample. */
#define OUTSIDE_RESIDUAL 1e31f
#define IS_OUTSIDE(r) ((r) >= R_(1e30))
/* A point that lands on B's clipped (saturated or black) pixels carries
 * this one: inside, but it says nothing about the warp (a gain that
 * saturates B, as auto exposure does, would bias the fit). */
#define CLIPPED_RESIDUAL 1e29f
#define IS_UNUSABLE(r) ((r) >= R_(1e28))
#define CLIP_LO 2u
#define CLIP_HI 253u
/* A direct result whose overlap correlation is below this is checked
 * against an independent feature H (when the fallback is on). */
#define DOUBT_NCC R_(0.9)
/* The verification bound of a result that started from features (see
 * PTCAL_ALIGN_MIN_NCC): right ones of rendered hand-held frames score 0.77
 * and more, those locked onto a near object 0.53-0.63. */
#define FEATURE_MIN_NCC R_(0.7)
/* Quality report: an inlier's residual is within this many robust sigmas. */
#define INLIER_SIGMAS R_(2.5)
/* The converged result's next Gauss-Newton step may move a corner by at
 * most this many tolerances (plus a hundredth of a pixel). */
#define SETTLED_STEPS R_(20.0)

/* |dx| + |dy| of the central differences at p (stride st). */
ALIGN_HOT int grad_l1(const unsigned char *p, int st)
{
    const int gx = p[1] - p[-1], gy = p[st] - p[-st];
    return (gx < 0 ? -gx : gx) + (gy < 0 ? -gy : gy);
}

void ptcal_align_options_default(ptcal_align_options *opt)
{
    if (!opt)
        return;
    opt->levels = 0;
    opt->max_iterations = 40;
    opt->tol = R_(0.002);
    opt->initial = 0;
    opt->search = PTCAL_ALIGN_SEARCH_AUTO;
    opt->max_points = PTCAL_ALIGN_DEFAULT_POINTS;
    opt->photometric = 1;
    opt->fallback = 1;
    opt->cross_check = 0;
    opt->cancel = 0;
    opt->cancel_user = 0;
}

static size_t align8(size_t n) { return (n + 7u) & ~(size_t)7u; }
static size_t state_bytes(void); /* the direct path's state, first in the workspace */

static int auto_levels(int w, int h)
{
    int l = 1, s = w < h ? w : h;
    while (l < PTCAL_ALIGN_MAX_LEVELS && (s >> l) >= 32 && ((s >> (l - 1)) >= 64))
        l++;
    return l;
}

/* The feature path's finest level: half resolution when that is still
 * 160 px wide (the corners there are the most repeatable), else full; its
 * corner budget sizes the workspace. */
static int feature_level(int width) { return width / 2 >= 160 ? 1 : 0; }
static int feature_cap(int width, int height)
{
    const int lf = feature_level(width);
    return ptcal__feature_cap(width >> lf, height >> lf);
}

size_t ptcal_align_workspace_size(int width, int height, int max_points)
{
    if (width < 16 || height < 16 || max_points < 0 || width > 32768 || height > 32768)
        return 0;
    if (max_points == 0)
        max_points = PTCAL_ALIGN_DEFAULT_POINTS;
    size_t n = align8(state_bytes());
    int w = width, h = height;
    for (int l = 1; l < PTCAL_ALIGN_MAX_LEVELS; l++) {
        w /= 2;
        h /= 2;
        n = ptcal__sz_add(n, ptcal__sz_mul(2, ptcal__sz_al8(ptcal__sz_mul((size_t)w, (size_t)h))));
    }
    n = ptcal__sz_add(n, ptcal__sz_al8(ptcal__sz_mul((size_t)max_points, PT_STRIDE * sizeof(pt_t))));
    return ptcal__sz_done(ptcal__sz_add(n, align8(ptcal__feature_bytes(feature_cap(width, height))) + 8));
}

typedef struct level {
    int w, h, sa, sb; /* size, strides of a and b */
    const unsigned char *a, *b;
    ptcal_real c[2], s; /* normalisation: u = (x - c) / s */
} level;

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

static void downsample(const unsigned char *src, int sstride, unsigned char *dst, int dw, int dh)
{
    for (int y = 0; y < dh; y++) {
        const unsigned char *r0 = src + (size_t)(2 * y) * (size_t)sstride, *r1 = r0 + sstride;
        unsigned char *d = dst + (size_t)y * (size_t)dw;
        for (int x = 0; x < dw; x++)
            d[x] = (unsigned char)((r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1] + 2) >> 2);
    }
}

/* Warp a normalised point by hn into level pixel coordinates; 0 if outside. */
ALIGN_HOT int warp_point(const level *lv, const ptcal_real hn[9], ptcal_real u, ptcal_real v, ptcal_real *x,
                      ptcal_real *y)
{
    ptcal_real z = hn[6] * u + hn[7] * v + hn[8];
    if (!(z > 0))
        return 0;
    ptcal_real iz = R_(1.0) / z;
    *x = (hn[0] * u + hn[1] * v + hn[2]) * iz * lv->s + lv->c[0];
    *y = (hn[3] * u + hn[4] * v + hn[5]) * iz * lv->s + lv->c[1];
    return *x >= 0 && *y >= 0 && *x < (ptcal_real)(lv->w - 1) && *y < (ptcal_real)(lv->h - 1);
}

/* Overlap test for point selection: whether A's pixel (x, y) lands inside
 * B under hn, decided for its 4 x 4 block (the residuals test every point
 * exactly later); all of A when its corners all land inside (the image of
 * a rectangle in front is convex). */
static int all_inside(const level *lv, const ptcal_real hn[9])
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
static int overlap_quad(const level *lv, const ptcal_real hn[9], ptcal_real *qx, ptcal_real *qy)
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
    ptcal_real lo = R_(1e30), hi = R_(-1e30);
    const ptcal_real fy = (ptcal_real)y;
    for (int k = 0; k < 4; k++) {
        const int j = (k + 1) & 3;
        const ptcal_real ya = qy[k], yb = qy[j];
        if ((fy < ya && fy < yb) || (fy > ya && fy > yb))
            continue;
        const ptcal_real x = ya == yb ? (qx[k] < qx[j] ? qx[k] : qx[j]) : qx[k] + (fy - ya) * (qx[j] - qx[k]) / (yb - ya);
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

static int block_inside(const level *lv, const ptcal_real hn[9], int x, int y)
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
    const level *lv;
    const ptcal_real *hn;
    int mode; /* 0 all, 1 quadrilateral, 2 blocks */
    ptcal_real qx[4], qy[4];
    int y, x0, x1, in;
} overlap_mask;

static void mask_init(overlap_mask *m, const level *lv, const ptcal_real hn[9])
{
    m->lv = lv;
    m->hn = hn;
    m->mode = all_inside(lv, hn) ? 0 : overlap_quad(lv, hn, m->qx, m->qy) ? 1 : 2;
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
        m->in = block_inside(m->lv, m->hn, x, m->y);
    return m->in;
}

/* Select up to max textured pixels of lv->a that land inside B under hn
 * (best gradients first, by a 64-bin histogram of |dx| + |dy|) and fill
 * their records: the budget goes to the overlap, however small. */
static int select_points(const level *lv, const ptcal_real hn[9], int max, pt_t *pts, int *masked)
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
static int count_textured(const unsigned char *img, int w, int h, int st, int cap)
{
    int n = 0;
    for (int y = 2; y < h - 2 && n < cap; y++)
        for (int x = 2; x < w - 2; x++) {
            n += grad_l1(img + (size_t)y * (size_t)st + x, st) >= MIN_GRADIENT;
        }
    return n;
}

/* Cholesky of the n x n symmetric a (row-major; the lower triangle read
 * and overwritten by the factor L); 0 when a pivot is not above floor. */
int ptcal__spd_factor(int n, ptcal_real *a, ptcal_real floor)
{
    for (int i = 0; i < n; i++)
        for (int j = 0; j <= i; j++) {
            ptcal_real s = a[i * n + j];
            for (int k = 0; k < j; k++)
                s -= a[i * n + k] * a[j * n + k];
            if (i == j) {
                if (!(s > floor))
                    return 0;
                a[i * n + i] = RSQRT(s);
            } else {
                a[i * n + j] = s / a[j * n + j];
            }
        }
    return 1;
}

/* b = (L L^T)^-1 b for ptcal__spd_factor's L. */
void ptcal__spd_subst(int n, const ptcal_real *l, ptcal_real *b)
{
    for (int i = 0; i < n; i++) {
        ptcal_real s = b[i];
        for (int k = 0; k < i; k++)
            s -= l[i * n + k] * b[k];
        b[i] = s / l[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        ptcal_real s = b[i];
        for (int k = i + 1; k < n; k++)
            s -= l[k * n + i] * b[k];
        b[i] = s / l[i * n + i];
    }
}

/* Solve the SPD system m x = b (n x n, n <= NP_MAX) by Cholesky; 0 if not SPD. */
static int spd_solve(ptcal_real *m, int n, ptcal_real *b)
{
    if (!ptcal__spd_factor(n, m, 0))
        return 0;
    ptcal__spd_subst(n, m, b);
    return 1;
}

/* dp = (M + lambda diag M)^-1 rhs for the np x np normal matrix m (left
 * as it is; mm, np x np, receives the factor); 0 when the damped matrix is
 * not positive definite. */
static int solve_damped(const ptcal_real *m, const ptcal_real *rhs, int np, ptcal_real lambda, ptcal_real *dp,
                        ptcal_real *mm)
{
    for (int i = 0; i < np * np; i++)
        mm[i] = m[i];
    for (int i = 0; i < np; i++) {
        mm[i * np + i] *= R_(1.0) + lambda;
        dp[i] = rhs[i];
    }
    return spd_solve(mm, np, dp);
}

/* Robust scale: 1.4826 x the median |residual| of the inside points, from a
 * histogram of |r| in quarter grey levels (no sort, no buffer). */
static ptcal_real robust_scale(const pt_t *pts, int n)
{
    unsigned hist[HIST_BINS * 2];
    unsigned total = 0;
    for (int i = 0; i < HIST_BINS * 2; i++)
        hist[i] = 0;
    for (int i = 0; i < n; i++) {
        ptcal_real r = (ptcal_real)pts[(size_t)i * PT_STRIDE + PT_RES];
        if (!(r == r) || IS_UNUSABLE(r))
            continue;
        int b = (int)(RFABS(r) * R_(4.0));
        hist[b < HIST_BINS * 2 ? b : HIST_BINS * 2 - 1]++;
        total++;
    }
    unsigned acc = 0;
    int b = 0;
    while (b < HIST_BINS * 2 - 1 && acc + hist[b] < (total + 1) / 2)
        acc += hist[b++];
    ptcal_real med = ((ptcal_real)b + R_(0.5)) * R_(0.25);
    ptcal_real s = R_(1.4826) * med;
    return s < R_(0.5) ? R_(0.5) : s;
}

typedef struct gn_state {
    ptcal_real hn[9];
    ptcal_real gain, bias;
    ptcal_real c2, c3; /* tone curve: grey levels at t^2 and t^3, t = (A - 128) / 128 */
    ptcal_real su, sv, sr; /* spatial gain: A (su u + sv v + sr (u^2 + v^2)) */
    int spatial;           /* whether it is estimated (not: no work on it) */
} gn_state;

/* Unknowns for the photometric option: the warp's 8, then gain and bias
 * (2: a locked exposure), then the tone curve's two and the spatial gain's
 * three (1, the default). */
static int n_params(const ptcal_align_options *o)
{
    return o->photometric == 2 ? 10 : o->photometric ? NP_MAX : 8;
}

/* The photometric model at a template point q (A's value a at u, v):
 * B ~ gain A + bias + c2 t^2 + c3 t^3 + A s(u, v) with t = (A - 128) / 128
 * -- an affine exposure change bent by a gamma or an S-curve, as auto
 * exposure and tone mapping do -- and s = su u + sv v + sr (u^2 + v^2), a
 * smooth gain across the frame: vignetting darkens each frame towards its
 * own corners, so a scene point seen near A's corner and B's centre
 * changes by up to the lens's falloff (10-40 %), which no global tone
 * curve follows. */
static ptcal_real spatial_gain(const gn_state *st, const pt_t *q)
{
    if (!st->spatial)
        return 0;
    const ptcal_real u = (ptcal_real)q[0], v = (ptcal_real)q[1];
    return st->su * u + st->sv * v + st->sr * (u * u + v * v);
}

static ptcal_real tone_model(const gn_state *st, const pt_t *q)
{
    const ptcal_real a = (ptcal_real)q[2], t = (a - R_(128.0)) * R_(0.0078125);
    return (st->gain + spatial_gain(st, q)) * a + st->bias + (st->c2 + st->c3 * t) * t * t;
}

/* Its slope dB/dA, which scales A's gradients in the warp's Jacobian (kept
 * positive: a tone curve is monotonic). */
static ptcal_real tone_slope(const gn_state *st, const pt_t *q)
{
    const ptcal_real a = (ptcal_real)q[2], t = (a - R_(128.0)) * R_(0.0078125);
    const ptcal_real d =
        st->gain + spatial_gain(st, q) + (R_(2.0) * st->c2 + R_(3.0) * st->c3 * t) * t * R_(0.0078125);
    return d > R_(0.05) * st->gain ? d : R_(0.05) * st->gain;
}

/* One sweep: residuals of every point under st (stored in the records; a
 * huge value marks a point outside B).  Returns the number inside. */
static int residuals(const level *lv, const gn_state *st, pt_t *pts, int n)
{
    int inside = 0;
    for (int i = 0; i < n; i++) {
        pt_t *q = &pts[(size_t)i * PT_STRIDE];
        ptcal_real x, y;
        if (warp_point(lv, st->hn, q[0], q[1], &x, &y)) {
            /* the bilinear sample, unless one of its pixels is clipped */
            const int ix = (int)x, iy = (int)y;
            const unsigned char *p = lv->b + (size_t)iy * (size_t)lv->sb + ix;
            const unsigned p00 = p[0], p01 = p[1], p10 = p[lv->sb], p11 = p[lv->sb + 1];
            if (p00 - CLIP_LO > CLIP_HI - CLIP_LO || p01 - CLIP_LO > CLIP_HI - CLIP_LO ||
                p10 - CLIP_LO > CLIP_HI - CLIP_LO || p11 - CLIP_LO > CLIP_HI - CLIP_LO) {
                q[PT_RES] = CLIPPED_RESIDUAL; /* unsigned: below CLIP_LO wraps above the range */
            } else {
                const ptcal_real fx = x - (ptcal_real)ix, fy = y - (ptcal_real)iy;
                const ptcal_real t = (ptcal_real)p00 + fx * ((ptcal_real)p01 - (ptcal_real)p00);
                const ptcal_real u = (ptcal_real)p10 + fx * ((ptcal_real)p11 - (ptcal_real)p10);
                q[PT_RES] = (pt_t)(t + fy * (u - t) - tone_model(st, q));
            }
            inside++;
        } else {
            q[PT_RES] = OUTSIDE_RESIDUAL;
        }
    }
    return inside;
}

ALIGN_HOT ptcal_real weight(ptcal_real r, ptcal_real scale, int tukey)
{
    ptcal_real a = RFABS(r);
    if (tukey) {
        ptcal_real c = TUKEY_C * scale;
        if (a >= c)
            return 0;
        ptcal_real t = 1 - (a / c) * (a / c);
        return t * t;
    }
    ptcal_real k = HUBER_K * scale;
    return a <= k ? R_(1.0) : k / a;
}

/* Spatial robustness: the template points fall in a BLOCKS x BLOCKS grid
 * over the normalised image; a block whose mean (Tukey-capped) squared
 * residual is beyond BLOCK_RATIO times the median block's is weighted down
 * by (BLOCK_RATIO median / its own)^2.  A region that moves otherwise than
 * the rest -- a near object's parallax, a moving person -- is coherent in
 * space, which per-point weights cannot see at the coarse levels where it
 * is still within reach. */
#define BLOCKS 8
#define BLOCK_RATIO R_(4.0)

ALIGN_HOT int block_of(const pt_t *q)
{
    int bx = (int)(((ptcal_real)q[0] + 1) * (ptcal_real)(BLOCKS / 2)), by = (int)(((ptcal_real)q[1] + 1) * (ptcal_real)(BLOCKS / 2));
    bx = bx < 0 ? 0 : bx >= BLOCKS ? BLOCKS - 1 : bx;
    by = by < 0 ? 0 : by >= BLOCKS ? BLOCKS - 1 : by;
    return by * BLOCKS + bx;
}

static void block_weights(const pt_t *pts, int n, ptcal_real scale, ptcal_real *bw)
{
    ptcal_real e[BLOCKS * BLOCKS], sorted[BLOCKS * BLOCKS];
    int cnt[BLOCKS * BLOCKS];
    for (int c = 0; c < BLOCKS * BLOCKS; c++) {
        e[c] = 0;
        cnt[c] = 0;
        bw[c] = 1;
    }
    const ptcal_real cap = TUKEY_C * scale;
    for (int i = 0; i < n; i++) {
        const pt_t *q = &pts[(size_t)i * PT_STRIDE];
        const ptcal_real r = (ptcal_real)q[PT_RES];
        if (IS_UNUSABLE(r))
            continue;
        const ptcal_real a = RFABS(r) < cap ? RFABS(r) : cap;
        const int c = block_of(q);
        e[c] += a * a;
        cnt[c]++;
    }
    int m = 0;
    for (int c = 0; c < BLOCKS * BLOCKS; c++)
        if (cnt[c] >= 8) {
            e[c] /= (ptcal_real)cnt[c];
            ptcal_real v = e[c];
            int j = m++;
            for (; j > 0 && sorted[j - 1] > v; j--) /* insertion sort */
                sorted[j] = sorted[j - 1];
            sorted[j] = v;
        }
    if (m < 4)
        return; /* too few blocks to tell a region from the rest */
    const ptcal_real lim = BLOCK_RATIO * sorted[m / 2];
    for (int c = 0; c < BLOCKS * BLOCKS; c++)
        if (cnt[c] >= 8 && e[c] > lim && e[c] > 0) {
            const ptcal_real f = lim / e[c];
            bw[c] = f * f;
        }
}

/* Normal equations of the IC step over the inside points; returns the
 * weighted cost, fills m (10 x 10 or 8 x 8) and b. */
static ptcal_real normal_equations(const gn_state *st, const pt_t *pts, int n, ptcal_real scale,
                                   int tukey, const ptcal_real *bw, int np, ptcal_real *m, ptcal_real *b,
                                   ptcal_real *wsum)
{
    for (int i = 0; i < np * np; i++)
        m[i] = 0;
    for (int i = 0; i < np; i++)
        b[i] = 0;
    ptcal_real cost = 0, ws = 0;
    for (int i = 0; i < n; i++) {
        const pt_t *q = &pts[(size_t)i * PT_STRIDE];
        const ptcal_real r = (ptcal_real)q[PT_RES];
        if (IS_UNUSABLE(r))
            continue;
        const ptcal_real w = weight(r, scale, tukey) * (bw ? bw[block_of(q)] : R_(1.0));
        if (w == 0)
            continue;
        ptcal_real phi[NP_MAX];
        const ptcal_real a = (ptcal_real)q[2], slope = tone_slope(st, q), t = (a - R_(128.0)) * R_(0.0078125);
        {
            const ptcal_real u = (ptcal_real)q[0], v = (ptcal_real)q[1];
            const ptcal_real dx = slope * (ptcal_real)q[3], dy = slope * (ptcal_real)q[4], g = -(dx * u + dy * v);
            phi[0] = dx * u;
            phi[1] = dx * v;
            phi[2] = dx;
            phi[3] = dy * u;
            phi[4] = dy * v;
            phi[5] = dy;
            phi[6] = g * u;
            phi[7] = g * v;
        }
        phi[8] = a;
        phi[9] = 1;
        phi[10] = t * t;
        phi[11] = t * t * t;
        if (np == NP_MAX) {
            const ptcal_real u = (ptcal_real)q[0], v = (ptcal_real)q[1];
            phi[12] = a * u;
            phi[13] = a * v;
            phi[14] = a * (u * u + v * v);
        }
        for (int a = 0; a < np; a++) {
            const ptcal_real wa = w * phi[a];
            b[a] += wa * r;
            for (int c = a; c < np; c++)
                m[a * np + c] += wa * phi[c];
        }
        cost += w * r * r;
        ws += w;
    }
    for (int a = 0; a < np; a++)
        for (int c = 0; c < a; c++)
            m[a * np + c] = m[c * np + a];
    *wsum = ws;
    return cost;
}

/* hn <- hn (I + dP)^{-1}; returns the largest corner displacement (level px). */
static ptcal_real compose_inverse(const level *lv, ptcal_real hn[9], const ptcal_real *p)
{
    ptcal_real d[9] = {1 + p[0], p[1], p[2], p[3], 1 + p[4], p[5], p[6], p[7], 1}, di[9], t[9];
    if (ptcal_mat3_inverse(d, di) != PTCAL_OK)
        return R_(1e30);
    ptcal_mat3_mul(hn, di, t);
    for (int i = 0; i < 9; i++)
        hn[i] = t[i] / t[8];
    /* corner motion of the update, in the template: |(I + dP)^-1 x - x| */
    ptcal_real worst = 0;
    const ptcal_real cu = lv->c[0] / lv->s, cv = lv->c[1] / lv->s;
    for (int k = 0; k < 4; k++) {
        ptcal_real u = (k & 1) ? cu : -cu, v = (k & 2) ? cv : -cv;
        ptcal_real z = di[6] * u + di[7] * v + di[8];
        ptcal_real x = (di[0] * u + di[1] * v + di[2]) / z, y = (di[3] * u + di[4] * v + di[5]) / z;
        ptcal_real e = RHYPOT(x - u, y - v) * lv->s;
        if (!(e <= worst))
            worst = e;
    }
    return worst;
}

/* The normalised cross-correlation of every (step sub)-th point with B
 * shifted by (dx, dy) top-level pixels (warped: the positions in B of every
 * step-th point from xy, or warped here when xy is 0); -2 when too few land
 * inside. */
static ptcal_real shift_ncc(const level *lv, const ptcal_real hn[9], const pt_t *pts, int n, int step, int sub,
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

/* Coarse translation search at the top level: the shift (top-level pixels,
 * applied after the start warp) maximising the normalised cross-correlation
 * of a subset of the points.  The warp does not depend on the shift: each
 * point is warped once, into scratch (nscratch floats, the unused end of the
 * template area) when it has room. */
#define SEARCH_KEEP 3
static PTCAL_NOINLINE void coarse_search(const level *lv, gn_state *st, const pt_t *pts, int n, int radius,
                                         pt_t *scratch, size_t nscratch)
{
    const int step = n > 400 ? n / 400 : 1, m = (n + step - 1) / step;
    const int hoist = nscratch >= 2u * (size_t)m;
    if (hoist)
        for (int i = 0, k = 0; i < n; i += step, k++) {
            const pt_t *q = &pts[(size_t)i * PT_STRIDE];
            const ptcal_real z = st->hn[6] * (ptcal_real)q[0] + st->hn[7] * (ptcal_real)q[1] + st->hn[8];
            if (!(z > 0)) {
                scratch[2 * k] = -1e9f; /* never inside */
                scratch[2 * k + 1] = 0;
                continue;
            }
            const ptcal_real iz = R_(1.0) / z;
            scratch[2 * k] = (pt_t)((st->hn[0] * (ptcal_real)q[0] + st->hn[1] * (ptcal_real)q[1] + st->hn[2]) * iz *
                                        lv->s + lv->c[0]);
            scratch[2 * k + 1] = (pt_t)((st->hn[3] * (ptcal_real)q[0] + st->hn[4] * (ptcal_real)q[1] + st->hn[5]) *
                                            iz * lv->s + lv->c[1]);
        }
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

/* Pixel -> normalised (N H N^-1) or normalised -> pixel (N^-1 H N)
 * homography at a level, N = [[1/s, 0, -cx/s], [0, 1/s, -cy/s], [0, 0, 1]]. */
static void renormalise(const level *lv, const ptcal_real in[9], ptcal_real out[9], int to_pixels)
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
static void level_down(ptcal_real h[9], int up)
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

static int options_ok(const ptcal_align_options *o)
{
    if (o->levels < 0 || o->levels > PTCAL_ALIGN_MAX_LEVELS || o->max_iterations < 1 ||
        o->max_iterations > 1000 || !(o->tol > 0) || !ptcal_isfinite_r(o->tol) || o->search < PTCAL_ALIGN_SEARCH_AUTO ||
        o->search > 64 || o->max_points < 0 || o->max_points > 1000000)
        return 0;
    if (o->initial && !ptcal__finite9(o->initial))
        return 0;
    return 1;
}

/* Covariance of the 8 warp parameters, sigma^2 M^-1 with sigma^2 = cost /
 * (wsum - np), into cov (8 x 8); 0 when M is singular. */
static int warp_cov(const ptcal_real *m, int np, ptcal_real cost, ptcal_real wsum, ptcal_real *cov, ptcal_real *mm)
{
    const ptcal_real s2 = wsum > (ptcal_real)np ? cost / (wsum - (ptcal_real)np) : 0;
    for (int c = 0; c < 8; c++) {
        ptcal_real e[NP_MAX] = {0}, col[NP_MAX];
        e[c] = 1;
        if (!solve_damped(m, e, np, 0, col, mm))
            return 0;
        for (int r = 0; r < 8; r++)
            cov[8 * r + c] = s2 * col[r];
    }
    return 1;
}

/* RMS over the four image corners of their 1-sigma (pixels) under cov:
 * the variance of W(x; p) at the corners, template side. */
static ptcal_real corners_sigma(const level *l0, const ptcal_real *cov)
{
    ptcal_real acc = 0;
    const ptcal_real cu = l0->c[0] / l0->s, cv = l0->c[1] / l0->s;
    for (int k = 0; k < 4; k++) {
        ptcal_real u = (k & 1) ? cu : -cu, v = (k & 2) ? cv : -cv;
        ptcal_real ju[8] = {u, v, 1, 0, 0, 0, -u * u, -u * v}, jv[8] = {0, 0, 0, u, v, 1, -u * v, -v * v};
        for (int r = 0; r < 8; r++)
            for (int c = 0; c < 8; c++)
                acc += (ju[r] * ju[c] + jv[r] * jv[c]) * cov[8 * r + c];
    }
    return RSQRT(acc / 4) * l0->s;
}

static ptcal_real corner_sigma(const level *l0, const ptcal_real *m, int np, ptcal_real cost, ptcal_real wsum,
                               ptcal_real *mm)
{
    ptcal_real cov[64];
    return warp_cov(m, np, cost, wsum, cov, mm) ? corners_sigma(l0, cov) : 0;
}

/* Everything the direct path leaves for the quality report. */
typedef struct direct_out {
    gn_state st;
    ptcal_real hp[9]; /* level-0 pixels */
    int n, inside, total_it;
    ptcal_real m[NP_MAX * NP_MAX], rhs[NP_MAX], cost, wsum, scale, ncc;
    ptcal_real mm[NP_MAX * NP_MAX]; /* the solver's factor */
    ptcal_real bw[BLOCKS * BLOCKS]; /* the block weights of the result */
} direct_out;

static size_t state_bytes(void) { return sizeof(direct_out); }
/* PTCAL_ALIGN_WORKSPACE_SIZE counts 600 doubles for it */
typedef char ptcal__state_bound[sizeof(direct_out) <= 600u * sizeof(double) ? 1 : -1];

/* Photometric verification: the correlation of A's template values with
 * B's samples under the result, over every point inside B, weighted only
 * by the block weights (at most half the blocks are weighted down, so a
 * fit that explains a few points still scores low).  Monotonic tone
 * changes keep it high; a wrong warp brings it near 0. */
static ptcal_real overlap_ncc(const pt_t *pts, int n, const gn_state *st, const ptcal_real *bw)
{
    ptcal_real sw = 0, sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    for (int i = 0; i < n; i++) {
        const pt_t *q = &pts[(size_t)i * PT_STRIDE];
        const ptcal_real r = (ptcal_real)q[PT_RES];
        if (IS_UNUSABLE(r))
            continue;
        const ptcal_real w = bw[block_of(q)], va = (ptcal_real)q[2], vb = r + tone_model(st, q);
        sw += w;
        sa += w * va;
        sb += w * vb;
        saa += w * va * va;
        sbb += w * vb * vb;
        sab += w * va * vb;
    }
    if (!(sw > 1))
        return 0;
    const ptcal_real cov = sab - sa * sb / sw, va = saa - sa * sa / sw, vb = sbb - sb * sb / sw;
    return va > 0 && vb > 0 ? cov / RSQRT(va * vb) : 0;
}

/* The direct coarse-to-fine alignment from h0 (level-0 pixels, NULL for
 * identity) with a coarse search of the given radius at the first level. */
static int direct_align(const level *lv, int top, const ptcal_align_options *o, const ptcal_real *h0, int search,
                        pt_t *pts, int maxp, direct_out *d)
{
    /* start: the caller's guess or identity, carried to the first level
     * (top: the coarsest used) */
    ptcal_real *hp = d->hp;
    if (h0)
        for (int i = 0; i < 9; i++)
            hp[i] = h0[i] / h0[8];
    else
        ptcal_mat3_identity(hp);
    if (!ptcal__finite9(hp))
        return PTCAL_ERR_ARG;
    for (int l = 1; l <= top; l++)
        level_down(hp, 0);

    gn_state st;
    st.gain = 1;
    st.bias = 0;
    st.c2 = st.c3 = 0;
    st.su = st.sv = st.sr = 0;
    st.spatial = n_params(o) == NP_MAX;
    for (int c = 0; c < BLOCKS * BLOCKS; c++)
        d->bw[c] = 1;
    int total_it = 0, started = 0, n = 0, inside = 0;
    ptcal_real *m = d->m, *rhs = d->rhs, cost = 0, wsum = 0, scale = 1;
    const int np = n_params(o);
    for (int l = top; l >= 0; l--) {
        if (o->cancel && o->cancel(o->cancel_user))
            return PTCAL_ERR_CANCELLED;
        if (l < top)
            level_down(hp, 1);
        const level *cur = &lv[l];
        /* the finest level gets the full budget, each coarser one half */
        const int budget = (maxp >> l) > 4 * MIN_POINTS_TOP ? (maxp >> l) : 4 * MIN_POINTS_TOP;
        renormalise(cur, hp, st.hn, 0);
        int masked;
        n = select_points(cur, st.hn, budget < maxp ? budget : maxp, pts, &masked);
        if (n < (l == 0 ? MIN_POINTS_L0 : MIN_POINTS_TOP)) {
            if (l == 0 && masked >= MIN_POINTS_L0)
                return PTCAL_ERR_NO_OVERLAP; /* A has texture, but not where B sees it */
            if (l == 0)
                return PTCAL_ERR_NO_TEXTURE;
            continue; /* too little texture this coarse: start finer */
        }
        if (!started && search > 0)
            coarse_search(cur, &st, pts, n, search, pts + (size_t)n * PT_STRIDE,
                          (size_t)(maxp - n) * PT_STRIDE);
        started = 1;
        /* IRLS Gauss-Newton with a Levenberg-Marquardt safeguard: Huber
         * weights for the first iterations, then Tukey's biweight */
        ptcal_real lambda = 0, prev_cost = -1;
        gn_state prev = st;
        /* the robust scale follows the residuals while Huber's weights
         * bring them in, then stays fixed: with Tukey's weights a moving
         * scale changes the cost under the safeguard (it then oscillates
         * where a homography cannot follow the lens exactly) */
        int converged = 0, tukey = 0, frozen = 0;
        const ptcal_real *bwp = 0;
        for (int it = 0; it < o->max_iterations; it++) {
            total_it++;
            if ((it & 7) == 7 && o->cancel && o->cancel(o->cancel_user))
                return PTCAL_ERR_CANCELLED;
            if (it == 3) {
                tukey = 1;
                prev_cost = -1; /* a new cost function */
            }
            inside = residuals(cur, &st, pts, n);
            if (inside >= n / 4 && inside >= 16) {
                if (!frozen) {
                    scale = robust_scale(pts, n);
                    if (tukey) {
                        block_weights(pts, n, scale, d->bw);
                        bwp = d->bw;
                    }
                }
                frozen = tukey;
                cost = normal_equations(&st, pts, n, scale, tukey, bwp, np, m, rhs, &wsum);
            }
            const int worse = inside < n / 4 || inside < 16 || !(wsum > 0) ||
                              (prev_cost >= 0 && cost / wsum > R_(1.0001) * prev_cost);
            if (worse) {
                if (prev_cost < 0 && (inside < n / 4 || inside < 16 || !(wsum > 0)))
                    return PTCAL_ERR_NO_OVERLAP;
                if (prev_cost >= 0) {
                    /* undo the last step and damp */
                    st = prev;
                    lambda = lambda > 0 ? lambda * 10 : R_(1e-2);
                    if (lambda > R_(1e8))
                        break;
                    inside = residuals(cur, &st, pts, n);
                    if (!frozen)
                        scale = robust_scale(pts, n);
                    cost = normal_equations(&st, pts, n, scale, tukey, bwp, np, m, rhs, &wsum);
                }
            } else {
                lambda *= R_(0.1);
                prev_cost = cost / wsum;
                prev = st;
            }
            ptcal_real dp[NP_MAX];
            if (!solve_damped(m, rhs, np, lambda, dp, d->mm))
                return PTCAL_ERR_SINGULAR;
            ptcal_real move = compose_inverse(cur, st.hn, dp);
            if (np >= 10) {
                st.gain += dp[8];
                st.bias += dp[9];
            }
            if (np == NP_MAX) {
                st.c2 += dp[10];
                st.c3 += dp[11];
                st.su += dp[12];
                st.sv += dp[13];
                st.sr += dp[14];
            }
            if (!ptcal__finite9(st.hn) || !(move < R_(1e6)))
                return PTCAL_ERR_NO_CONVERGENCE;
            if (move < o->tol && it >= 4) {
                converged = 1;
                break;
            }
        }
        if (!converged && l == 0) {
            /* the last step of level 0 must at least be small */
            st = prev;
        }
        renormalise(cur, st.hn, hp, 1);
    }
    if (!started)
        return PTCAL_ERR_NO_TEXTURE;
    if (!ptcal__finite9(hp) || !ptcal_isfinite_r(st.gain) || !ptcal_isfinite_r(st.bias))
        return PTCAL_ERR_NO_CONVERGENCE;
    /* a gain far from 1 means B is explained by its bias, not by A */
    if (!(st.gain > R_(0.25) && st.gain < R_(4.0)))
        return PTCAL_ERR_NO_CONVERGENCE;

    /* final residuals and normal equations under the result, level 0 */
    inside = residuals(&lv[0], &st, pts, n);
    if (inside < n / 4 || inside < 16)
        return PTCAL_ERR_NO_OVERLAP;
    /* under the robust scale and block weights level 0 settled with (new
     * ones would be a new cost function, whose next step says nothing of
     * convergence: a near object half in a block moves its optimum) */
    cost = normal_equations(&st, pts, n, scale, 1, d->bw, np, m, rhs, &wsum);
    {
        /* converged means the next Gauss-Newton step is negligible */
        ptcal_real dp[NP_MAX];
        if (!solve_damped(m, rhs, np, 0, dp, d->mm))
            return PTCAL_ERR_SINGULAR;
        gn_state t = st;
        const ptcal_real fin = compose_inverse(&lv[0], t.hn, dp), lim = SETTLED_STEPS * o->tol + R_(0.01);
        /* negligible: within the tolerance, or within the estimate's own
         * uncertainty (a lens the homography cannot follow leaves a misfit
         * whose reweighting moves the optimum by about that much) */
        if (!(fin <= lim) && !(fin <= lim + R_(3.0) * corner_sigma(&lv[0], m, np, cost, wsum, d->mm)))
            return PTCAL_ERR_NO_CONVERGENCE;
    }
    d->ncc = overlap_ncc(pts, n, &st, d->bw);
    if (!(d->ncc >= (ptcal_real)PTCAL_ALIGN_MIN_NCC))
        return PTCAL_ERR_NO_CONVERGENCE; /* not verified: B does not show A under this warp */
    d->st = st;
    d->n = n;
    d->inside = inside;
    d->total_it = total_it;
    d->cost = cost;
    d->wsum = wsum;
    d->scale = scale;
    return PTCAL_OK;
}

/* Step 1: arguments, options and workspace. */
static ptcal_status align_validate(const ptcal_image *a, const ptcal_image *b, const ptcal_align_options *opt,
                                   const void *work, size_t work_size, const ptcal_real *h,
                                   ptcal_align_options *o, int *maxp)
{
    if (opt)
        *o = *opt;
    else
        ptcal_align_options_default(o);
    if (!a || !b || !h || !work || !a->data || !b->data || !options_ok(o))
        return PTCAL_ERR_ARG;
    if (a->width < 16 || a->height < 16 || a->stride < a->width || b->stride < b->width)
        return PTCAL_ERR_ARG;
    if (a->width != b->width || a->height != b->height)
        return PTCAL_ERR_SIZE;
    if (((size_t)work & 7u) != 0)
        return PTCAL_ERR_ARG;
    *maxp = o->max_points ? o->max_points : PTCAL_ALIGN_DEFAULT_POINTS;
    const size_t need = ptcal_align_workspace_size(a->width, a->height, *maxp);
    if (need == 0)
        return PTCAL_ERR_ARG;
    if (work_size < need)
        return PTCAL_ERR_WORKSPACE;
    return PTCAL_OK;
}

/* Both pyramids in the workspace (level 0 is the caller's images);
 * returns where the template points go. */
static pt_t *build_pyramids(const ptcal_image *a, const ptcal_image *b, int nl, void *work, level *lv)
{
    unsigned char *wp = (unsigned char *)work + align8(state_bytes());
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
        size_t sz = align8((size_t)lv[l].w * (size_t)lv[l].h);
        unsigned char *pa = wp, *pb = wp + sz;
        wp += 2 * sz;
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
    return (pt_t *)(void *)wp;
}

/* A homography a camera rotation makes keeps the orientation of the image
 * and, over the overlap, scales areas by (cos a / cos b)^3 for rays at
 * angles a, b from the two optical axes: within a factor 16 either way for
 * any lens up to a 120 degree diagonal field.  A converged warp that does
 * not (a mirrored or collapsed fit), or that keeps no grid point of A
 * inside B, is a false optimum, never a result.  Checked on a 9 x 9 grid. */
static int plausible(const level *l0, const ptcal_real *h)
{
    const ptcal_real det = ptcal_mat3_det(h);
    if (!(det > 0))
        return 0;
    int inside = 0;
    for (int gy = 0; gy < 9; gy++)
        for (int gx = 0; gx < 9; gx++) {
            const ptcal_real x = (ptcal_real)gx * (ptcal_real)(l0->w - 1) / 8, y = (ptcal_real)gy * (ptcal_real)(l0->h - 1) / 8;
            const ptcal_real z = h[6] * x + h[7] * y + h[8];
            if (!(z > 0))
                continue;
            const ptcal_real u = (h[0] * x + h[1] * y + h[2]) / z, v = (h[3] * x + h[4] * y + h[5]) / z;
            if (!(u >= 0 && v >= 0 && u <= (ptcal_real)(l0->w - 1) && v <= (ptcal_real)(l0->h - 1)))
                continue;
            /* d(u, v) / d(x, y) = det(H) / z^3 */
            const ptcal_real j = det / (z * z * z);
            if (!(j > R_(1.0) / R_(16.0) && j < R_(16.0)))
                return 0;
            inside++;
        }
    return inside > 0;
}

/* How the result was reached, for the quality report. */
typedef struct align_path {
    int path, f_in, f_match;
    ptcal_real agree;
} align_path;

/* Mean corner distance (level-0 px) between two homographies. */
static ptcal_real corner_distance(const level *l0, const ptcal_real *h1, const ptcal_real *h2)
{
    ptcal_real agree = 0;
    for (int k = 0; k < 4; k++) {
        ptcal_real x = (k & 1) ? (ptcal_real)(l0->w - 1) : 0, y = (k & 2) ? (ptcal_real)(l0->h - 1) : 0;
        ptcal_real z1 = h1[6] * x + h1[7] * y + h1[8], z2 = h2[6] * x + h2[7] * y + h2[8];
        agree += RHYPOT((h1[0] * x + h1[1] * y + h1[2]) / z1 - (h2[0] * x + h2[1] * y + h2[2]) / z2,
                        (h1[3] * x + h1[4] * y + h1[5]) / z1 - (h2[3] * x + h2[4] * y + h2[5]) / z2);
    }
    agree *= R_(0.25);
    return ptcal_isfinite_r(agree) ? agree : R_(1e9);
}

/* Whether the RANSAC inliers of the feature run in fwork support h (level
 * 0): half of them within 1.5 px of the feature level (their RANSAC
 * bound is 3 px; a correct H keeps most of them within a pixel, a fit a few
 * pixels off does not). */
static int supported(const ptcal_real *h, int lf, const void *fwork, int cap, const align_path *ap)
{
    ptcal_real hl[9];
    for (int i = 0; i < 9; i++)
        hl[i] = h[i];
    for (int l = 0; l < lf; l++)
        level_down(hl, 0);
    int in = 0;
    const int ok = ptcal__feature_support(fwork, cap, ap->f_match, hl, R_(1.5), &in);
    return in > 0 && 2 * ok >= in;
}

/* The direct fit from a feature H (level 0), from the feature level down
 * (the coarser levels would blend a near object's parallax into the
 * background's motion), verified: it must keep the consensus's support,
 * and correlate over the overlap as a right H does (RANSAC can lock onto
 * one plane of a scene with depth, a near object under parallax, whose H
 * its own inliers support; over the whole overlap such an H correlates
 * less). */
static ptcal_status from_features(const level *lv, int lf, const ptcal_align_options *o, const ptcal_real *hf,
                                  pt_t *pts, int maxp, direct_out *d, const void *fwork, int cap,
                                  const align_path *ap)
{
    ptcal_status st = (ptcal_status)direct_align(lv, lf, o, hf, 2, pts, maxp, d);
    if (st == PTCAL_OK && (!supported(d->hp, lf, fwork, cap, ap) || !(d->ncc >= FEATURE_MIN_NCC)))
        st = PTCAL_ERR_NO_CONVERGENCE;
    return st;
}

/* Step 2: the direct path; on failure (or when its result is doubtful and
 * the features contradict it) features for a start, then direct again from
 * the feature level; or a feature cross-check of a direct success. */
static ptcal_status align_run(const level *lv, int nl, const ptcal_align_options *o, pt_t *pts, int maxp,
                              direct_out *d, align_path *ap)
{
    ap->path = ap->f_in = ap->f_match = 0;
    ap->agree = -1;
    /* the automatic search: wide without a guess, the guess's own
     * uncertainty with one */
    const int search = o->search != PTCAL_ALIGN_SEARCH_AUTO ? o->search : o->initial ? 6 : 12;
    ptcal_status st = (ptcal_status)direct_align(lv, nl - 1, o, o->initial, search, pts, maxp, d);
    /* the feature levels: from feature_level() down, as far as the pyramid goes */
    int lf = feature_level(lv[0].w);
    if (lf >= nl)
        lf = nl - 1;
    ptcal__fimg fl[PTCAL_FEAT_LEVELS];
    int nfl = 0;
    for (int l = lf; l < nl && nfl < PTCAL_FEAT_LEVELS; l++, nfl++) {
        fl[nfl].a = lv[l].a;
        fl[nfl].b = lv[l].b;
        fl[nfl].sa = lv[l].sa;
        fl[nfl].sb = lv[l].sb;
        fl[nfl].w = lv[l].w;
        fl[nfl].h = lv[l].h;
    }
    const int cap = feature_cap(lv[0].w, lv[0].h);
    /* the feature work area follows the template points: the matches
     * outlive a direct run from them, to check its support */
    void *fwork = pts + (size_t)maxp * PT_STRIDE;
    const int doubtful = st == PTCAL_OK && o->fallback && d->ncc < DOUBT_NCC;
    if (!(((st == PTCAL_ERR_NO_CONVERGENCE || st == PTCAL_ERR_NO_OVERLAP) && o->fallback) || doubtful ||
          (st == PTCAL_OK && o->cross_check)))
        return st;
    ptcal_real hf[9], h1[9];
    if (ptcal__feature_h(fl, nfl, cap, fwork, h1, &ap->f_in, &ap->f_match) != PTCAL_OK)
        return st; /* no independent evidence: the direct result stands or falls alone */
    for (int i = 0; i < 9; i++)
        hf[i] = h1[i];
    for (int l = lf; l > 0; l--)
        level_down(hf, 1);
    if (st == PTCAL_OK) {
        ap->agree = corner_distance(&lv[0], d->hp, hf);
        if (!doubtful || supported(d->hp, lf, fwork, cap, ap))
            return st;
    }
    ap->path = 1;
    ap->agree = -1;
    st = from_features(lv, lf, o, hf, pts, maxp, d, fwork, cap, ap);
    /* not verified: RANSAC's consensus may mix a near object with the
     * background (a compromise the fit then carries to the near object);
     * once more from the matches again under it, through a rotation */
    if ((st == PTCAL_ERR_NO_CONVERGENCE || st == PTCAL_ERR_NO_OVERLAP) &&
        ptcal__feature_again(fwork, cap, h1, lv[lf].w, lv[lf].h, hf, &ap->f_in, &ap->f_match) == PTCAL_OK) {
        for (int l = lf; l > 0; l--)
            level_down(hf, 1);
        st = from_features(lv, lf, o, hf, pts, maxp, d, fwork, cap, ap);
    }
    return st;
}

/* Step 3: the quality report: inliers, photometric RMS, covariance sigma^2
 * M^-1 with sigma^2 = cost / (wsum - np), and the corners' uncertainty. */
static PTCAL_NOINLINE ptcal_status align_report(const level *lv, int nl, const ptcal_align_options *o,
                                                 const pt_t *pts, direct_out *d, const align_path *ap,
                                                 ptcal_align_quality *q)
{
    /* filled here, copied out whole: q untouched on error, and this frame
     * (the covariance) not on the stack under the feature path */
    ptcal_align_quality qb, *qq = &qb;
    const int n = d->n, np = n_params(o);
    const ptcal_real cost = d->cost, wsum = d->wsum, scale = d->scale;
    int inl = 0;
    for (int i = 0; i < n; i++) {
        ptcal_real r = (ptcal_real)pts[(size_t)i * PT_STRIDE + PT_RES];
        if (!IS_OUTSIDE(r) && RFABS(r) <= INLIER_SIGMAS * scale)
            inl++;
    }
    qq->rms = wsum > 0 ? RSQRT(cost / wsum) : 0;
    qq->overlap = (ptcal_real)d->inside / (ptcal_real)n;
    qq->points = n;
    qq->inliers = inl;
    qq->iterations = d->total_it;
    qq->levels = nl;
    qq->gain = d->st.gain;
    qq->bias = d->st.bias;
    qq->path = ap->path;
    qq->feature_inliers = ap->f_in;
    qq->feature_matches = ap->f_match;
    qq->feature_agreement = ap->agree;
    if (!warp_cov(d->m, np, cost, wsum, qq->cov, d->mm))
        return PTCAL_ERR_SINGULAR;
    qq->corner_sigma = corners_sigma(&lv[0], qq->cov);
    qq->ncc = d->ncc;
    *q = qb;
    return PTCAL_OK;
}

ptcal_status ptcal_align(const ptcal_image *a, const ptcal_image *b, const ptcal_align_options *opt, void *work,
                         size_t work_size, ptcal_real h[9], ptcal_align_quality *q)
{
    ptcal_align_options o;
    int maxp;
    ptcal_status st = align_validate(a, b, opt, work, work_size, h, &o, &maxp);
    if (st != PTCAL_OK)
        return st;
    const int nl = o.levels ? o.levels : auto_levels(a->width, a->height);
    level lv[PTCAL_ALIGN_MAX_LEVELS];
    pt_t *pts = build_pyramids(a, b, nl, work, lv);
    /* B must have texture too (aligning to a blank frame would let the
     * gain collapse to 0 and "explain" it) */
    if (count_textured(b->data, b->width, b->height, b->stride, MIN_POINTS_L0) < MIN_POINTS_L0)
        return PTCAL_ERR_NO_TEXTURE;
    direct_out *d = (direct_out *)work;
    align_path ap;
    if ((st = align_run(lv, nl, &o, pts, maxp, d, &ap)) != PTCAL_OK)
        return st;
    if (!plausible(&lv[0], d->hp))
        return PTCAL_ERR_NO_CONVERGENCE; /* a warp no camera rotation makes: not an H to report */
    if (q && (st = align_report(lv, nl, &o, pts, d, &ap, q)) != PTCAL_OK)
        return st;
    for (int i = 0; i < 9; i++)
        h[i] = d->hp[i];
    return PTCAL_OK;
}
