/* SPDX-License-Identifier: MIT */
/*
 * Patch tracking for the refinement's correspondences: grid-spread
 * Shi-Tomasi patches of A, each found in B by inverse-compositional
 * Lucas-Kanade on its translation, gain and bias, warped by the aligned H's
 * local affine map, on level 1 then level 0 of a box pyramid.
 *
 * Level 1 is the 2 x 2 box average, with pixel centres x_1 = x_0 / 2 - 1/4
 * (as in the aligner).  Workspace: A's and B's level 1, then the patch
 * template, its gradients and the warped offsets, (2r + 1)^2 floats each.
 */
#include "align/align_int.h"
#include "base/arena.h"

#define MIN_EIG_GREY 3.0f /* the texture a patch needs: gradients of ~3 grey levels both ways (noise gives ~1) */
#define MIN_RADIUS 2
#define MAX_RADIUS 15
#define FIELD_TERMS 10 /* the second pass's cubic field (below) */

void ptcal_track_options_default(ptcal_track_options *o)
{
    if (!o)
        return;
    o->max_points = 300;
    o->radius = 7;
    o->max_iterations = 30;
    o->max_shift = R_(12.0);
    o->min_ncc = R_(0.95);
    o->field_pass = 1;
    o->cancel = 0;
    o->cancel_user = 0;
}

/* The workspace, one description for the size query and the carve: A's
 * and B's level 1, the patch template, its two gradients, the template's
 * grid with a one-pixel rim (the gradients' neighbours), and the second
 * pass's normal matrix. */
typedef struct track_work {
    unsigned char *pa, *pb;
    float *t, *gx, *gy, *grid;
    ptcal_real *fit;
} track_work;

static PTCAL_NOINLINE track_work track_layout(ptcal__arena *ar, int width, int height, int radius)
{
    const size_t side = 2u * (size_t)radius + 1u, lv = ptcal__sz_mul((size_t)(width / 2), (size_t)(height / 2));
    track_work w;
    w.pa = (unsigned char *)ptcal__take(ar, lv, 8);
    w.pb = (unsigned char *)ptcal__take(ar, lv, 8);
    w.t = (float *)ptcal__take(ar, side * side * sizeof(float), 8);
    w.gx = (float *)ptcal__take(ar, side * side * sizeof(float), 4);
    w.gy = (float *)ptcal__take(ar, side * side * sizeof(float), 4);
    w.grid = (float *)ptcal__take(ar, (side + 2u) * (side + 2u) * sizeof(float), 4);
    w.fit = (ptcal_real *)ptcal__take(ar, FIELD_TERMS * FIELD_TERMS * sizeof(ptcal_real), 8);
    (void)ptcal__take(ar, 8, 8); /* slack the published totals have always counted */
    return w;
}

size_t ptcal_track_workspace_size(int width, int height, int radius)
{
    if (radius == 0)
        radius = 7;
    if (!ptcal__frame_size_ok(width, height) || radius < MIN_RADIUS || radius > MAX_RADIUS)
        return 0;
    ptcal__arena ar = ptcal__arena_sizing();
    (void)track_layout(&ar, width, height, radius);
    return ptcal__arena_size(&ar);
}

typedef struct img {
    const unsigned char *p;
    int w, h, st;
} img;

/* Bilinear sample; the caller keeps (x, y) within [0, w - 1) x [0, h - 1). */
static ptcal_real at(const img *m, ptcal_real x, ptcal_real y)
{
    const int ix = (int)x, iy = (int)y;
    const ptcal_real fx = x - (ptcal_real)ix, fy = y - (ptcal_real)iy;
    const unsigned char *q = m->p + (size_t)iy * (size_t)m->st + ix;
    const ptcal_real t = (ptcal_real)q[0] + fx * ((ptcal_real)q[1] - (ptcal_real)q[0]);
    const ptcal_real u = (ptcal_real)q[m->st] + fx * ((ptcal_real)q[m->st + 1] - (ptcal_real)q[m->st]);
    return t + fy * (u - t);
}

static int is_inside(const img *m, ptcal_real x, ptcal_real y, ptcal_real margin)
{
    return x >= margin && y >= margin && x < (ptcal_real)(m->w - 1) - margin && y < (ptcal_real)(m->h - 1) - margin;
}

/* H and its local affine map (d x_b / d x_a) at (x, y); 0 when the point
 * maps to infinity. */
static int map(const ptcal_real h[9], ptcal_real x, ptcal_real y, ptcal_real *u, ptcal_real *v, ptcal_real m[4])
{
    const ptcal_real z = h[6] * x + h[7] * y + h[8];
    if (!(RFABS(z) > R_(1e-9)))
        return 0;
    const ptcal_real iz = R_(1.0) / z;
    *u = (h[0] * x + h[1] * y + h[2]) * iz;
    *v = (h[3] * x + h[4] * y + h[5]) * iz;
    m[0] = (h[0] - *u * h[6]) * iz;
    m[1] = (h[1] - *u * h[7]) * iz;
    m[2] = (h[3] - *v * h[6]) * iz;
    m[3] = (h[4] - *v * h[7]) * iz;
    return 1;
}

/* The patch of A at (ca, cb), bilinear at a non-integer centre, into t,
 * and its central-difference gradients into gx, gy (grid: the samples
 * with a one-pixel rim); 0 when it does not fit inside A. */
static int patch_template(const img *a, ptcal_real ca, ptcal_real cb, int r, float *t, float *gx, float *gy,
                          float *grid)
{
    const int side = 2 * r + 1, gs = side + 2;
    if (!is_inside(a, ca - (ptcal_real)r - 1, cb - (ptcal_real)r - 1, 0) ||
        !is_inside(a, ca + (ptcal_real)r + 1, cb + (ptcal_real)r + 1, 0))
        return 0;
    {
        /* every template sample is the centre plus whole pixels: one set
         * of bilinear weights for the grid (rim included), then the
         * gradients as its central differences */
        const int x0 = (int)ca - r - 1, y0 = (int)cb - r - 1;
        const ptcal_real fx = ca - (ptcal_real)(int)ca, fy = cb - (ptcal_real)(int)cb;
        for (int j = 0; j < gs; j++) {
            const unsigned char *q = a->p + (size_t)(y0 + j) * (size_t)a->st + x0;
            float *row = grid + j * gs;
            if (fx == 0 && fy == 0) { /* level 0's whole-pixel centres */
                for (int i = 0; i < gs; i++)
                    row[i] = (float)q[i];
                continue;
            }
            for (int i = 0; i < gs; i++) {
                const ptcal_real t0 = (ptcal_real)q[i] + fx * ((ptcal_real)q[i + 1] - (ptcal_real)q[i]);
                const ptcal_real t1 =
                    (ptcal_real)q[i + a->st] + fx * ((ptcal_real)q[i + a->st + 1] - (ptcal_real)q[i + a->st]);
                row[i] = (float)(t0 + fy * (t1 - t0));
            }
        }
        for (int k = 0, j = 1; j <= side; j++)
            for (int i = 1; i <= side; i++, k++) {
                const float *c = grid + j * gs + i;
                t[k] = c[0];
                gx[k] = 0.5f * (c[1] - c[-1]);
                gy[k] = 0.5f * (c[gs] - c[-gs]);
            }
    }
    return 1;
}

/* The correlation of B's patch at (u, v) under the warp m with the
 * template t. */
static ptcal_real patch_ncc(const img *b, ptcal_real u, ptcal_real v, const ptcal_real m[4], int r, const float *t)
{
    const int side = 2 * r + 1, np = side * side;
    ptcal_real sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    for (int k = 0; k < np; k++) {
        const ptcal_real dx = (ptcal_real)(k % side - r), dy = (ptcal_real)(k / side - r);
        const ptcal_real bv = at(b, u + m[0] * dx + m[1] * dy, v + m[2] * dx + m[3] * dy), av = t[k];
        sa += av;
        sb += bv;
        saa += av * av;
        sbb += bv * bv;
        sab += av * bv;
    }
    const ptcal_real n = (ptcal_real)np, va = saa - sa * sa / n, vb = sbb - sb * sb / n;
    return va > 0 && vb > 0 ? (sab - sa * sb / n) / RSQRT(va * vb) : 0;
}

/* The lower triangle of (gx, gy, t, 1)'s normal matrix over the np
 * template samples, into h1 (4 x 4). */
static void template_normal(const float *t, const float *gx, const float *gy, int np, ptcal_real h1[16])
{
    ptcal_real sxx = 0, sxy = 0, syy = 0, sxt = 0, syt = 0, stt = 0, sx = 0, sy = 0, st = 0;
    for (int k = 0; k < np; k++) { /* nine sums in registers, not a 4 x 4 loop nest through memory */
        const ptcal_real x = (ptcal_real)gx[k], y = (ptcal_real)gy[k], z = (ptcal_real)t[k];
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        sxt += x * z;
        syt += y * z;
        stt += z * z;
        sx += x;
        sy += y;
        st += z;
    }
    const ptcal_real m[16] = {sxx, 0, 0, 0, sxy, syy, 0, 0, sxt, syt, stt, 0, sx, sy, st, (ptcal_real)np};
    for (int k = 0; k < 16; k++)
        h1[k] = m[k];
}

/* The patch of A at (ca, cb: level coordinates) found in B starting at
 * (*u, *v), warped by m; the template and its gradients go in t, gx, gy.
 * 1 when it converged (a step below sqrt(eps2) px) inside B; then its
 * correlation with the template in *ncc, unless ncc is 0 (a coarse level,
 * whose result only starts the next). */
static int lk(const img *a, const img *b, ptcal_real ca, ptcal_real cb, const ptcal_real m[4], int r, int iters,
              ptcal_real eps2, float *t, float *gx, float *gy, float *grid, ptcal_real *u, ptcal_real *v,
              ptcal_real *ncc)
{
    const int side = 2 * r + 1, np = side * side;
    if (!patch_template(a, ca, cb, r, t, gx, gy, grid))
        return 0;
    ptcal_real g = 1, o = 0;
    /* the warp's reach from the centre, for the inside test */
    const ptcal_real reach = (RFABS(m[0]) + RFABS(m[1]) + RFABS(m[2]) + RFABS(m[3])) * (ptcal_real)r + 1;
    /* The Jacobian is (g gx, g gy, t, 1): its normal matrix is D H1 D with
     * D = diag(g, g, 1, 1) and H1 that of (gx, gy, t, 1), which depends on
     * the template alone (inverse compositional): formed once. */
    ptcal_real h1[16];
    template_normal(t, gx, gy, np, h1);
    for (int it = 0; it < iters; it++) {
        if (!is_inside(b, *u, *v, reach))
            return 0;
        ptcal_real hh[16], rhs[4];
        const ptcal_real dg[4] = {g, g, 1, 1};
        for (int p = 0; p < 4; p++)
            for (int q = 0; q <= p; q++)
                hh[4 * p + q] = dg[p] * dg[q] * h1[4 * p + q];
        ptcal_real rx = 0, ry = 0, rt = 0, r1 = 0;
        for (int k = 0, ky = -r; ky <= r; ky++) {
            /* along the row by m's first column */
            ptcal_real x = *u - m[0] * (ptcal_real)r + m[1] * (ptcal_real)ky;
            ptcal_real y = *v - m[2] * (ptcal_real)r + m[3] * (ptcal_real)ky;
            for (int kx = -r; kx <= r; kx++, k++, x += m[0], y += m[2]) {
                /* at(b, x, y), written out: the call is a fifth of this
                 * loop where the build does not inline it (-Os) */
                const int ix = (int)x, iy = (int)y;
                const ptcal_real fx = x - (ptcal_real)ix, fy = y - (ptcal_real)iy;
                const unsigned char *q = b->p + (size_t)iy * (size_t)b->st + ix;
                const ptcal_real t0 = (ptcal_real)q[0] + fx * ((ptcal_real)q[1] - (ptcal_real)q[0]);
                const ptcal_real t1 = (ptcal_real)q[b->st] + fx * ((ptcal_real)q[b->st + 1] - (ptcal_real)q[b->st]);
                const ptcal_real res = t0 + fy * (t1 - t0) - (g * (ptcal_real)t[k] + o);
                rx += (ptcal_real)gx[k] * res;
                ry += (ptcal_real)gy[k] * res;
                rt += (ptcal_real)t[k] * res;
                r1 += res;
            }
        }
        rhs[0] = g * rx;
        rhs[1] = g * ry;
        rhs[2] = rt;
        rhs[3] = r1;
        if (ptcal__spd_factor(4, hh, R_(1e-9) * (hh[0] + hh[5] + 1)) != PTCAL_OK)
            return 0;
        ptcal__spd_subst(4, hh, rhs);
        /* inverse compositional: the template moved by d, the warp by -m d */
        const ptcal_real du = m[0] * rhs[0] + m[1] * rhs[1], dv = m[2] * rhs[0] + m[3] * rhs[1];
        *u -= du;
        *v -= dv;
        g += rhs[2];
        o += rhs[3];
        if (!ptcal_isfinite_r(*u + *v + g + o) || !(g > R_(0.2) && g < R_(5.0)))
            return 0;
        if (du * du + dv * dv < eps2) {
            if (!is_inside(b, *u, *v, reach))
                return 0;
            if (!ncc)
                return 1;
            *ncc = patch_ncc(b, *u, *v, m, r, t);
            return 1;
        }
    }
    return 0;
}

/* Level 0 of the patch at A's (x, y) from (*u, *v) under m, kept as a
 * patch is kept: converged inside B, within max_shift of H's prediction
 * (hu, hv), correlating at least min_ncc. */
static int level0(const img *a0, const img *b0, ptcal_real x, ptcal_real y, const ptcal_real m[4], ptcal_real hu,
                  ptcal_real hv, const ptcal_track_options *o, int r, float *t, float *gx, float *gy, float *grid,
                  ptcal_real *u, ptcal_real *v)
{
    ptcal_real c;
    return lk(a0, b0, x, y, m, r, o->max_iterations, R_(1e-4), t, gx, gy, grid, u, v, &c) && c >= o->min_ncc &&
           (*u - hu) * (*u - hu) + (*v - hv) * (*v - hv) <= o->max_shift * o->max_shift;
}

/* ---- the second pass ----
 *
 * H's local affine map m is not the frame pair's: a lens's distortion
 * changes the magnification between A and B by a few per cent across the
 * frame, which one homography cannot carry.  A patch fitted with the wrong
 * local map is off by the mismatch times the offset of its texture from
 * its centre: a few hundredths of a pixel, the same way for neighbouring
 * patches, which the refinement reads as a weaker lens and a longer focal
 * length (+0.45 % at k1 = -0.12 on a photograph's texture; emulated M4F rig,
 * 30 scenes).  The tracked points themselves measure the true map: their
 * deviation from H, fitted by a cubic field over the frame, has the
 * Jacobian H lacks.  Each patch is tracked once more at level 0 under H's
 * map plus the field's, from where it was found. */

/* the least points for the field's ten terms (three a term) */
#define FIELD_MIN_POINTS 30
/* a point farther than this from the field (parallax, a moving object, a
 * wrong track) is left out of the second fit and keeps its first result */
#define FIELD_MAX_RESIDUAL R_(0.5)
/* the field may change the local map by at most this (of its scale) */
#define FIELD_MAX_CHANGE R_(0.1)

/* The monomials of (x, y) up to degree three, and their derivatives. */
static void field_terms(ptcal_real x, ptcal_real y, ptcal_real f[FIELD_TERMS], ptcal_real fx[FIELD_TERMS],
                        ptcal_real fy[FIELD_TERMS])
{
    const ptcal_real t[FIELD_TERMS] = {1, x, y, x * x, x * y, y * y, x * x * x, x * x * y, x * y * y, y * y * y};
    const ptcal_real dx[FIELD_TERMS] = {0, 1, 0, 2 * x, y, 0, 3 * x * x, 2 * x * y, y * y, 0};
    const ptcal_real dy[FIELD_TERMS] = {0, 0, 1, 0, x, 2 * y, 0, x * x, 2 * x * y, 3 * y * y};
    for (int k = 0; k < FIELD_TERMS; k++) {
        f[k] = t[k];
        if (fx) {
            fx[k] = dx[k];
            fy[k] = dy[k];
        }
    }
}

typedef struct field {
    ptcal_real cx, cy, sc;      /* normalised coordinates: (x - cx) sc */
    ptcal_real cu[FIELD_TERMS]; /* the deviation from H in u and v */
    ptcal_real cv[FIELD_TERMS];
} field;

/* The field's deviation (du, dv) at A's (x, y), and its Jacobian j (per
 * pixel, row-major). */
static void field_at(const field *fd, ptcal_real x, ptcal_real y, ptcal_real *du, ptcal_real *dv, ptcal_real j[4])
{
    ptcal_real f[FIELD_TERMS], fx[FIELD_TERMS], fy[FIELD_TERMS];
    field_terms((x - fd->cx) * fd->sc, (y - fd->cy) * fd->sc, f, fx, fy);
    ptcal_real a = 0, b = 0, ax = 0, ay = 0, bx = 0, by = 0;
    for (int k = 0; k < FIELD_TERMS; k++) {
        a += fd->cu[k] * f[k];
        b += fd->cv[k] * f[k];
        ax += fd->cu[k] * fx[k];
        ay += fd->cu[k] * fy[k];
        bx += fd->cv[k] * fx[k];
        by += fd->cv[k] * fy[k];
    }
    *du = a;
    *dv = b;
    j[0] = ax * fd->sc;
    j[1] = ay * fd->sc;
    j[2] = bx * fd->sc;
    j[3] = by * fd->sc;
}

/* Least squares of the points' deviation from H: every point (round 0),
 * then those within FIELD_MAX_RESIDUAL of the first fit.  nm: the
 * FIELD_TERMS^2 normal matrix's room.  0 when it is not determined. */
static int field_fit(field *fd, const ptcal_real h[9], const ptcal_real *pts, int n, ptcal_real *nm)
{
    for (int round = 0; round < 2; round++) {
        ptcal_real ru[FIELD_TERMS], rv[FIELD_TERMS];
        int used = 0;
        for (int k = 0; k < FIELD_TERMS * FIELD_TERMS; k++)
            nm[k] = 0;
        for (int k = 0; k < FIELD_TERMS; k++)
            ru[k] = rv[k] = 0;
        for (int i = 0; i < n; i++) {
            const ptcal_real *q = pts + 4 * i;
            ptcal_real hu, hv, m[4], f[FIELD_TERMS];
            if (!map(h, q[0], q[1], &hu, &hv, m))
                continue;
            const ptcal_real eu = q[2] - hu, ev = q[3] - hv;
            field_terms((q[0] - fd->cx) * fd->sc, (q[1] - fd->cy) * fd->sc, f, 0, 0);
            if (round) {
                ptcal_real du = 0, dv = 0;
                for (int k = 0; k < FIELD_TERMS; k++) {
                    du += fd->cu[k] * f[k];
                    dv += fd->cv[k] * f[k];
                }
                if ((eu - du) * (eu - du) + (ev - dv) * (ev - dv) > FIELD_MAX_RESIDUAL * FIELD_MAX_RESIDUAL)
                    continue;
            }
            for (int p = 0; p < FIELD_TERMS; p++) {
                for (int c = 0; c <= p; c++)
                    nm[FIELD_TERMS * p + c] += f[p] * f[c];
                ru[p] += f[p] * eu;
                rv[p] += f[p] * ev;
            }
            used++;
        }
        if (used < FIELD_MIN_POINTS)
            return 0;
        /* a light ridge: points in part of the frame leave the far terms
         * to it instead of to noise (the field is used where they are) */
        for (int p = 0; p < FIELD_TERMS; p++)
            nm[FIELD_TERMS * p + p] += R_(1e-3) * (ptcal_real)used;
        const ptcal_real pivot_min = R_(1e-9) * (nm[0] + nm[FIELD_TERMS + 1] + 1);
        if (ptcal__spd_factor(FIELD_TERMS, nm, pivot_min) != PTCAL_OK)
            return 0;
        ptcal__spd_subst(FIELD_TERMS, nm, ru);
        ptcal__spd_subst(FIELD_TERMS, nm, rv);
        for (int k = 0; k < FIELD_TERMS; k++) {
            fd->cu[k] = ru[k];
            fd->cv[k] = rv[k];
        }
    }
    return 1;
}

/* Level 0 for the n points level 1 found (in place, compacted): each
 * under H's map plus the field's where the field describes the point,
 * else under H's alone; kept as the first pass keeps a patch (converged
 * inside B, within max_shift of H, correlating).  *kept: how many. */
static PTCAL_NOINLINE ptcal_status field_pass(const img *a0, const img *b0, const ptcal_real h[9],
                                              const ptcal_track_options *o, int r, float *t, float *gx, float *gy,
                                              float *grid, ptcal_real *nm, ptcal_real *pts, int n, int *kept)
{
    field fd;
    fd.cx = R_(0.5) * (ptcal_real)a0->w;
    fd.cy = R_(0.5) * (ptcal_real)a0->h;
    fd.sc = R_(2.0) / (ptcal_real)(a0->w > a0->h ? a0->w : a0->h);
    const int have = n >= FIELD_MIN_POINTS && field_fit(&fd, h, pts, n, nm);
    int out = 0;
    for (int i = 0; i < n; i++) {
        if ((i & 15) == 15 && o->cancel && o->cancel(o->cancel_user))
            return PTCAL_ERR_CANCELLED;
        const ptcal_real *q = pts + 4 * i;
        ptcal_real hu, hv, m[4], u = q[2], v = q[3];
        if (!map(h, q[0], q[1], &hu, &hv, m))
            continue;
        if (have) {
            ptcal_real du, dv, j[4];
            field_at(&fd, q[0], q[1], &du, &dv, j);
            const ptcal_real eu = q[2] - hu - du, ev = q[3] - hv - dv;
            const ptcal_real lim = FIELD_MAX_CHANGE * (RFABS(m[0]) + RFABS(m[3]));
            if (eu * eu + ev * ev <= FIELD_MAX_RESIDUAL * FIELD_MAX_RESIDUAL &&
                RFABS(j[0]) + RFABS(j[1]) + RFABS(j[2]) + RFABS(j[3]) <= lim)
                for (int k = 0; k < 4; k++)
                    m[k] += j[k];
        }
        if (!level0(a0, b0, q[0], q[1], m, hu, hv, o, r, t, gx, gy, grid, &u, &v))
            continue;
        ptcal_real *w = pts + 4 * out++;
        w[0] = q[0];
        w[1] = q[1];
        w[2] = u;
        w[3] = v;
    }
    *kept = out;
    return PTCAL_OK;
}

/* Whether H sends A's (x, y) in front of B and inside it. */
static int is_mapped_inside(const ptcal_real h[9], const img *b, ptcal_real x, ptcal_real y)
{
    ptcal_real u, v, m[4];
    return h[6] * x + h[7] * y + h[8] > 0 && map(h, x, y, &u, &v, m) && is_inside(b, u, v, 0);
}

static void half(const unsigned char *src, int sst, unsigned char *dst, int dw, int dh)
{
    for (int y = 0; y < dh; y++) {
        const unsigned char *r0 = src + (size_t)(2 * y) * (size_t)sst, *r1 = r0 + sst;
        for (int x = 0; x < dw; x++)
            dst[(size_t)y * (size_t)dw + x] =
                (unsigned char)((r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1] + 2) >> 2);
    }
}

/* The grid cell's side: about max_points cells over the part of A that
 * H maps into B (counted on a 16 x 16 grid: a large rotation leaves only a
 * fraction), no smaller than a patch (side + 2); 0 when none of A lands
 * in B. */
static int cell_side(const ptcal_real h[9], const img *b0, int max_points, int side)
{
    const int w = b0->w, hh = b0->h;
    int in_b = 0;
    for (int iy = 0; iy < 16; iy++)
        for (int ix = 0; ix < 16; ix++)
            in_b += is_mapped_inside(h, b0, ((ptcal_real)ix + R_(0.5)) * (ptcal_real)w / 16,
                                     ((ptcal_real)iy + R_(0.5)) * (ptcal_real)hh / 16);
    if (in_b == 0)
        return 0;
    const int cell =
        (int)RSQRT((ptcal_real)w * (ptcal_real)hh * (ptcal_real)in_b / (R_(256.0) * (ptcal_real)max_points));
    return cell < side + 2 ? side + 2 : cell;
}

/* The arguments, the options (into *o: the caller's or the defaults) and
 * the workspace. */
static ptcal_status track_validate(const ptcal_image *a, const ptcal_image *b, const ptcal_real h[9],
                                   const ptcal_track_options *opt, const void *work, size_t work_size,
                                   const ptcal_real *pts, int cap, const int *n, ptcal_track_options *o)
{
    if (opt)
        *o = *opt;
    else
        ptcal_track_options_default(o);
    if (!a || !b || !h || !work || !pts || !n || cap < 0 || !a->data || !b->data || ((size_t)work & 7u) ||
        o->max_points < 1 || o->max_points > 100000 || o->radius < MIN_RADIUS || o->radius > MAX_RADIUS ||
        o->max_iterations < 1 || o->max_iterations > 1000 || !(o->max_shift > 0 && o->max_shift < 1000) ||
        !(o->min_ncc >= -1 && o->min_ncc <= 1) || (o->field_pass != 0 && o->field_pass != 1) || !ptcal__finite9(h) ||
        a->stride < a->width || b->stride < b->width)
        return PTCAL_ERR_ARG;
    if (a->width != b->width || a->height != b->height)
        return PTCAL_ERR_SIZE;
    const size_t need = ptcal_track_workspace_size(a->width, a->height, o->radius);
    if (need == 0)
        return PTCAL_ERR_ARG;
    if (work_size < need)
        return PTCAL_ERR_WORKSPACE;
    return PTCAL_OK;
}

ptcal_status ptcal_track(const ptcal_image *a, const ptcal_image *b, const ptcal_real h[9],
                         const ptcal_track_options *opt, void *work, size_t work_size, ptcal_real *pts, int cap, int *n)
{
    ptcal_track_options o;
    const ptcal_status vs = track_validate(a, b, h, opt, work, work_size, pts, cap, n, &o);
    if (vs != PTCAL_OK)
        return vs;
    const int w = a->width, hh = a->height, r = o.radius, side = 2 * r + 1;
    ptcal__arena ar = ptcal__arena_carving(work, work_size);
    const track_work tw = track_layout(&ar, w, hh, r);
    unsigned char *pa = tw.pa, *pb = tw.pb;
    float *t = tw.t, *gx = tw.gx, *gy = tw.gy, *grid = tw.grid;
    ptcal_real *fit = tw.fit;
    /* the levels */
    const int w1 = w / 2, h1 = hh / 2;
    half(a->data, a->stride, pa, w1, h1);
    half(b->data, b->stride, pb, w1, h1);
    const img a0 = {a->data, w, hh, a->stride}, b0 = {b->data, w, hh, b->stride};
    const img a1 = {pa, w1, h1, w1}, b1 = {pb, w1, h1, w1};
    const int cell = cell_side(h, &b0, o.max_points, side);
    if (cell == 0) {
        *n = 0;
        return PTCAL_OK;
    }
    const int border = 2 * r + 4; /* level 1 needs r + 2 of its own pixels */
    int found = 0;
    for (int cy = border; cy + cell <= hh - border && found < cap; cy += cell) {
        if (o.cancel && o.cancel(o.cancel_user))
            return PTCAL_ERR_CANCELLED; /* n untouched; pts may hold the rows done */
        for (int cx = border; cx + cell <= w - border && found < cap; cx += cell) {
            /* the patch's own window, every second pixel; per sample, in
             * grey levels (half differences: the raw response over 4) */
            int bx, by;
            /* a cell whose centre H sends outside B has nothing to track */
            if (!is_mapped_inside(h, &b0, (ptcal_real)(cx + cell / 2), (ptcal_real)(cy + cell / 2)))
                continue;
            /* candidates on a 4 x 4 lattice of the cell (every second
             * pixel at most): any well-textured spot tracks, the best one
             * of every pixel is not worth 4-20 times the work */
            const int every = cell / 4 > 2 ? cell / 4 : 2;
            const float best = ptcal__cell_corner(a0.p, a0.st, cx, cy, cell, every, r, 2, &bx, &by) /
                               (4.0f * (float)((r + 1) * (r + 1)));
            if (!(best > MIN_EIG_GREY * MIN_EIG_GREY))
                continue;
            ptcal_real u0, v0, m[4];
            if (!map(h, (ptcal_real)bx, (ptcal_real)by, &u0, &v0, m))
                continue;
            /* level 1, then level 0 from its result */
            ptcal_real u = R_(0.5) * u0 - R_(0.25), v = R_(0.5) * v0 - R_(0.25);
            /* level 1 to a twentieth of its pixel: level 0 takes it from there */
            if (!lk(&a1, &b1, R_(0.5) * (ptcal_real)bx - R_(0.25), R_(0.5) * (ptcal_real)by - R_(0.25), m, r,
                    o.max_iterations, R_(0.0025), t, gx, gy, grid, &u, &v, 0))
                continue;
            u = 2 * u + R_(0.5);
            v = 2 * v + R_(0.5);
            /* with the field pass, level 0 waits for the field */
            if (!o.field_pass &&
                !level0(&a0, &b0, (ptcal_real)bx, (ptcal_real)by, m, u0, v0, &o, r, t, gx, gy, grid, &u, &v))
                continue;
            pts[4 * found] = (ptcal_real)bx;
            pts[4 * found + 1] = (ptcal_real)by;
            pts[4 * found + 2] = u;
            pts[4 * found + 3] = v;
            found++;
        }
    }
    if (o.field_pass) {
        const ptcal_status fs = field_pass(&a0, &b0, h, &o, r, t, gx, gy, grid, fit, pts, found, &found);
        if (fs != PTCAL_OK)
            return fs; /* n untouched; pts hold level 1's points, in part level 0's */
    }
    *n = found;
    return PTCAL_OK;
}
