/* SPDX-License-Identifier: MIT */
/*
 * Direct image alignment: inverse-compositional Gauss-Newton (Baker and
 * Matthews 2004) for a homography with gain and bias, on A's best-textured
 * pixels, coarse to fine, robustly weighted (pyramid.c has the levels'
 * coordinates).
 */
#include "align/align_int.h"

/* Robust weights: Tukey's biweight and Huber's function at their usual
 * tuning constants (95 % efficiency on Gaussian residuals), in robust sigmas. */
#define TUKEY_C R_(4.685)
#define HUBER_K R_(1.345)
/* A point that lands on B's clipped (saturated or black) pixels carries
 * this one: inside, but it says nothing about the warp (a gain that
 * saturates B, as auto exposure does, would bias the fit). */
#define CLIPPED_RESIDUAL 1e29f
#define IS_UNUSABLE(r) ((r) >= R_(1e28))
#define CLIP_LO 2u
#define CLIP_HI 253u
/* The converged result's next Gauss-Newton step may move a corner by at
 * most this many tolerances (plus a hundredth of a pixel). */
#define SETTLED_STEPS R_(20.0)

/* dp = (M + lambda diag M)^-1 rhs for the np x np normal matrix m (left
 * as it is; mm, np x np, receives the factor), by Cholesky;
 * PTCAL_ERR_SINGULAR when the damped matrix is not positive definite. */
static ptcal_status solve_damped(const ptcal_real *m, const ptcal_real *rhs, int np, ptcal_real lambda, ptcal_real *dp,
                                 ptcal_real *mm)
{
    for (int i = 0; i < np * np; i++)
        mm[i] = m[i];
    for (int i = 0; i < np; i++) {
        mm[i * np + i] *= R_(1.0) + lambda;
        dp[i] = rhs[i];
    }
    const ptcal_status st = ptcal__spd_factor(np, mm, 0);
    if (st != PTCAL_OK)
        return st;
    ptcal__spd_subst(np, mm, dp);
    return PTCAL_OK;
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

/* The photometric model at a template point q (A's value a at u, v):
 * B ~ gain A + bias + c2 t^2 + c3 t^3 + A s(u, v) with t = (A - 128) / 128
 * -- an affine exposure change bent by a gamma or an S-curve, as auto
 * exposure and tone mapping do -- and s = su u + sv v + sr (u^2 + v^2), a
 * smooth gain across the frame: vignetting darkens each frame towards its
 * own corners, so a scene point seen near A's corner and B's centre
 * changes by up to the lens's falloff (10-40 %), which no global tone
 * curve follows. */
static ptcal_real spatial_gain(const ptcal__gn_state *st, const pt_t *q)
{
    if (!st->spatial)
        return 0;
    const ptcal_real u = (ptcal_real)q[0], v = (ptcal_real)q[1];
    return st->su * u + st->sv * v + st->sr * (u * u + v * v);
}

static ptcal_real tone_model(const ptcal__gn_state *st, const pt_t *q)
{
    const ptcal_real a = (ptcal_real)q[2], t = (a - R_(128.0)) * R_(0.0078125);
    return (st->gain + spatial_gain(st, q)) * a + st->bias + (st->c2 + st->c3 * t) * t * t;
}

/* Its slope dB/dA, which scales A's gradients in the warp's Jacobian (kept
 * positive: a tone curve is monotonic). */
static ptcal_real tone_slope(const ptcal__gn_state *st, const pt_t *q)
{
    const ptcal_real a = (ptcal_real)q[2], t = (a - R_(128.0)) * R_(0.0078125);
    const ptcal_real d = st->gain + spatial_gain(st, q) + (R_(2.0) * st->c2 + R_(3.0) * st->c3 * t) * t * R_(0.0078125);
    return d > R_(0.05) * st->gain ? d : R_(0.05) * st->gain;
}

/* One sweep: residuals of every point under st (stored in the records; a
 * huge value marks a point outside B).  Returns the number inside. */
static int residuals(const ptcal__level *lv, const ptcal__gn_state *st, pt_t *pts, int n)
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
#define BLOCK_RATIO R_(4.0)

ALIGN_HOT int block_of(const pt_t *q)
{
    int bx = (int)(((ptcal_real)q[0] + 1) * (ptcal_real)(BLOCKS / 2));
    int by = (int)(((ptcal_real)q[1] + 1) * (ptcal_real)(BLOCKS / 2));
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
static ptcal_real normal_equations(const ptcal__gn_state *st, const pt_t *pts, int n, ptcal_real scale, int tukey,
                                   const ptcal_real *bw, int np, ptcal_real *m, ptcal_real *b, ptcal_real *wsum)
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
        phi[P_GAIN] = a;
        phi[P_BIAS] = 1;
        phi[P_TONE2] = t * t;
        phi[P_TONE3] = t * t * t;
        if (np == NP_MAX) {
            const ptcal_real u = (ptcal_real)q[0], v = (ptcal_real)q[1];
            phi[P_SPATIAL_U] = a * u;
            phi[P_SPATIAL_V] = a * v;
            phi[P_SPATIAL_R] = a * (u * u + v * v);
        }
        for (int j = 0; j < np; j++) {
            const ptcal_real wj = w * phi[j];
            b[j] += wj * r;
            for (int c = j; c < np; c++)
                m[j * np + c] += wj * phi[c];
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
static ptcal_real compose_inverse(const ptcal__level *lv, ptcal_real hn[9], const ptcal_real *p)
{
    ptcal_real d[9] = {1 + p[0], p[1], p[2], p[3], 1 + p[4], p[5], p[6], p[7], 1}, di[9], t[9];
    if (ptcal_mat3_inverse(d, di) != PTCAL_OK)
        return PTCAL__BIG;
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

/* Covariance of the 8 warp parameters, sigma^2 M^-1 with sigma^2 = cost /
 * (wsum - np), into cov (8 x 8); PTCAL_ERR_SINGULAR when M is. */
ptcal_status ptcal__warp_cov(const ptcal_real *m, int np, ptcal_real cost, ptcal_real wsum, ptcal_real *cov,
                             ptcal_real *mm)
{
    const ptcal_real s2 = wsum > (ptcal_real)np ? cost / (wsum - (ptcal_real)np) : 0;
    for (int c = 0; c < 8; c++) {
        ptcal_real e[NP_MAX] = {0}, col[NP_MAX];
        e[c] = 1;
        if (solve_damped(m, e, np, 0, col, mm) != PTCAL_OK)
            return PTCAL_ERR_SINGULAR;
        for (int r = 0; r < 8; r++)
            cov[8 * r + c] = s2 * col[r];
    }
    return PTCAL_OK;
}

/* RMS over the four image corners of their 1-sigma (pixels) under cov:
 * the variance of W(x; p) at the corners, template side. */
ptcal_real ptcal__corners_sigma(const ptcal__level *l0, const ptcal_real *cov)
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

static ptcal_real corner_sigma(const ptcal__level *l0, const ptcal_real *m, int np, ptcal_real cost, ptcal_real wsum,
                               ptcal_real *mm)
{
    ptcal_real cov[64];
    return ptcal__warp_cov(m, np, cost, wsum, cov, mm) == PTCAL_OK ? ptcal__corners_sigma(l0, cov) : 0;
}

/* PTCAL_ALIGN_WORKSPACE_SIZE counts 600 doubles for it */
typedef char ptcal__state_bound[sizeof(ptcal__direct_out) <= 600u * sizeof(double) ? 1 : -1];

/* Photometric verification: the correlation of A's template values with
 * B's samples under the result, over every point inside B, weighted only
 * by the block weights (at most half the blocks are weighted down, so a
 * fit that explains a few points still scores low).  Monotonic tone
 * changes keep it high; a wrong warp brings it near 0. */
static ptcal_real overlap_ncc(const pt_t *pts, int n, const ptcal__gn_state *st, const ptcal_real *bw)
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

/* Whether enough of the n points land inside B to go on: a quarter, and
 * at least 16. */
static int enough_inside(int inside, int n) { return inside >= n / 4 && inside >= 16; }

/* What the level loop carries from level to level and into the
 * verification. */
typedef struct gn_run {
    const ptcal_align_options *o;
    ptcal__direct_out *d;
    pt_t *pts;
    int np, n, inside, total_it;
    ptcal_real cost, wsum, scale;
} gn_run;

/* Solve the damped normal equations and apply the step to st: the warp by
 * inverse composition, the photometric terms by addition.  *move: the
 * largest corner displacement (level px). */
static ptcal_status gn_step(const gn_run *r, const ptcal__level *cur, ptcal_real lambda, ptcal__gn_state *st,
                            ptcal_real *move)
{
    ptcal_real dp[NP_MAX];
    const ptcal_status s = solve_damped(r->d->m, r->d->rhs, r->np, lambda, dp, r->d->mm);
    if (s != PTCAL_OK)
        return s;
    *move = compose_inverse(cur, st->hn, dp);
    if (r->np >= NP_EXPOSURE) {
        st->gain += dp[P_GAIN];
        st->bias += dp[P_BIAS];
    }
    if (r->np == NP_MAX) {
        st->c2 += dp[P_TONE2];
        st->c3 += dp[P_TONE3];
        st->su += dp[P_SPATIAL_U];
        st->sv += dp[P_SPATIAL_V];
        st->sr += dp[P_SPATIAL_R];
    }
    if (!ptcal__finite9(st->hn) || !(*move < R_(1e6)))
        return PTCAL_ERR_NO_CONVERGENCE;
    return PTCAL_OK;
}

/* IRLS Gauss-Newton at one level from st, with a Levenberg-Marquardt
 * safeguard: Huber weights for the first iterations, then Tukey's
 * biweight.  The robust scale follows the residuals while Huber's weights
 * bring them in, then stays fixed: with Tukey's weights a moving scale
 * changes the cost under the safeguard (it then oscillates where a
 * homography cannot follow the lens exactly).  last: level 0, whose last
 * step must at least be small. */
static ptcal_status gn_iterate(gn_run *r, const ptcal__level *cur, int last, ptcal__gn_state *st)
{
    const ptcal_align_options *o = r->o;
    ptcal_real lambda = 0, prev_cost = -1;
    ptcal__gn_state prev = *st;
    int converged = 0, tukey = 0, frozen = 0;
    const ptcal_real *bwp = 0;
    for (int it = 0; it < o->max_iterations; it++) {
        r->total_it++;
        if ((it & 7) == 7 && o->cancel && o->cancel(o->cancel_user))
            return PTCAL_ERR_CANCELLED;
        if (it == 3) {
            tukey = 1;
            prev_cost = -1; /* a new cost function */
        }
        r->inside = residuals(cur, st, r->pts, r->n);
        if (enough_inside(r->inside, r->n)) {
            if (!frozen) {
                r->scale = robust_scale(r->pts, r->n);
                if (tukey) {
                    block_weights(r->pts, r->n, r->scale, r->d->bw);
                    bwp = r->d->bw;
                }
            }
            frozen = tukey;
            r->cost = normal_equations(st, r->pts, r->n, r->scale, tukey, bwp, r->np, r->d->m, r->d->rhs, &r->wsum);
        }
        const int lost = !enough_inside(r->inside, r->n) || !(r->wsum > 0);
        if (lost || (prev_cost >= 0 && r->cost / r->wsum > R_(1.0001) * prev_cost)) {
            if (prev_cost < 0)
                return PTCAL_ERR_NO_OVERLAP; /* lost at the first step of a cost function */
            /* undo the last step and damp */
            *st = prev;
            lambda = lambda > 0 ? lambda * 10 : R_(1e-2);
            if (lambda > R_(1e8))
                break;
            r->inside = residuals(cur, st, r->pts, r->n);
            if (!frozen)
                r->scale = robust_scale(r->pts, r->n);
            r->cost = normal_equations(st, r->pts, r->n, r->scale, tukey, bwp, r->np, r->d->m, r->d->rhs, &r->wsum);
        } else {
            lambda *= R_(0.1);
            prev_cost = r->cost / r->wsum;
            prev = *st;
        }
        ptcal_real move;
        const ptcal_status s = gn_step(r, cur, lambda, st, &move);
        if (s != PTCAL_OK)
            return s;
        if (move < o->tol && it >= 4) {
            converged = 1;
            break;
        }
    }
    if (!converged && last)
        *st = prev;
    return PTCAL_OK;
}

/* Level l (cur): its template points (the finest level gets the full
 * budget, each coarser one half), the coarse search on the first level
 * that has enough of them (*started), then the iterations; hp, the warp in
 * the level's pixels, in and out.  A level too coarse for its texture is
 * left out (PTCAL_OK, hp unchanged); level 0 cannot be. */
static ptcal_status gn_level(gn_run *r, const ptcal__level *cur, int l, int search, int maxp, ptcal__gn_state *st,
                             ptcal_real hp[9], int *started)
{
    const int budget = (maxp >> l) > 4 * MIN_POINTS_TOP ? (maxp >> l) : 4 * MIN_POINTS_TOP;
    ptcal__renormalise(cur, hp, st->hn, 0);
    int masked;
    r->n = ptcal__select_points(cur, st->hn, budget < maxp ? budget : maxp, r->pts, &masked);
    if (r->n < (l == 0 ? MIN_POINTS_L0 : MIN_POINTS_TOP)) {
        if (l == 0 && masked >= MIN_POINTS_L0)
            return PTCAL_ERR_NO_OVERLAP; /* A has texture, but not where B sees it */
        if (l == 0)
            return PTCAL_ERR_NO_TEXTURE;
        return PTCAL_OK; /* too little texture this coarse: start finer */
    }
    if (!*started && search > 0)
        ptcal__coarse_search(cur, st, r->pts, r->n, search, r->pts + (size_t)r->n * PT_STRIDE,
                             (size_t)(maxp - r->n) * PT_STRIDE);
    *started = 1;
    const ptcal_status s = gn_iterate(r, cur, l == 0, st);
    if (s != PTCAL_OK)
        return s;
    ptcal__renormalise(cur, st->hn, hp, 1);
    return PTCAL_OK;
}

/* Whether the result has converged: the next Gauss-Newton step, under the
 * robust scale and block weights level 0 settled with (new ones would be a
 * new cost function, whose next step says nothing of convergence: a near
 * object half in a block moves its optimum), is negligible: within the
 * tolerance, or within the estimate's own uncertainty (a lens the
 * homography cannot follow leaves a misfit whose reweighting moves the
 * optimum by about that much). */
static ptcal_status gn_settled(gn_run *r, const ptcal__level *l0, const ptcal__gn_state *st)
{
    ptcal__direct_out *d = r->d;
    r->cost = normal_equations(st, r->pts, r->n, r->scale, 1, d->bw, r->np, d->m, d->rhs, &r->wsum);
    ptcal_real dp[NP_MAX];
    const ptcal_status s = solve_damped(d->m, d->rhs, r->np, 0, dp, d->mm);
    if (s != PTCAL_OK)
        return s;
    ptcal__gn_state t = *st;
    const ptcal_real fin = compose_inverse(l0, t.hn, dp), lim = SETTLED_STEPS * r->o->tol + R_(0.01);
    if (!(fin <= lim) && !(fin <= lim + R_(3.0) * corner_sigma(l0, d->m, r->np, r->cost, r->wsum, d->mm)))
        return PTCAL_ERR_NO_CONVERGENCE;
    return PTCAL_OK;
}

/* The result's checks at level 0 (d->hp its warp): finite, a gain that
 * shows A in B, enough points inside, settled, and verified by its
 * overlap correlation; then d filled for the report. */
static ptcal_status gn_verify(gn_run *r, const ptcal__level *l0, const ptcal__gn_state *st)
{
    ptcal__direct_out *d = r->d;
    if (!ptcal__finite9(d->hp) || !ptcal_isfinite_r(st->gain) || !ptcal_isfinite_r(st->bias))
        return PTCAL_ERR_NO_CONVERGENCE;
    /* a gain far from 1 means B is explained by its bias, not by A */
    if (!(st->gain > R_(0.25) && st->gain < R_(4.0)))
        return PTCAL_ERR_NO_CONVERGENCE;
    r->inside = residuals(l0, st, r->pts, r->n);
    if (!enough_inside(r->inside, r->n))
        return PTCAL_ERR_NO_OVERLAP;
    const ptcal_status s = gn_settled(r, l0, st);
    if (s != PTCAL_OK)
        return s;
    d->ncc = overlap_ncc(r->pts, r->n, st, d->bw);
    if (!(d->ncc >= (ptcal_real)PTCAL_ALIGN_MIN_NCC))
        return PTCAL_ERR_NO_CONVERGENCE; /* not verified: B does not show A under this warp */
    d->st = *st;
    d->n = r->n;
    d->inside = r->inside;
    d->total_it = r->total_it;
    d->cost = r->cost;
    d->wsum = r->wsum;
    d->scale = r->scale;
    return PTCAL_OK;
}

ptcal_status ptcal__direct_align(const ptcal__level *lv, int top, const ptcal_align_options *o, const ptcal_real *h0,
                                 int search, pt_t *pts, int maxp, ptcal__direct_out *d)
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
        ptcal__level_down(hp, 0);
    ptcal__gn_state st;
    st.gain = 1;
    st.bias = 0;
    st.c2 = st.c3 = 0;
    st.su = st.sv = st.sr = 0;
    st.spatial = ptcal__n_params(o) == NP_MAX;
    for (int c = 0; c < BLOCKS * BLOCKS; c++)
        d->bw[c] = 1;
    gn_run r;
    r.o = o;
    r.d = d;
    r.pts = pts;
    r.np = ptcal__n_params(o);
    r.n = r.inside = r.total_it = 0;
    r.cost = r.wsum = 0;
    r.scale = 1;
    int started = 0;
    for (int l = top; l >= 0; l--) {
        if (o->cancel && o->cancel(o->cancel_user))
            return PTCAL_ERR_CANCELLED;
        if (l < top)
            ptcal__level_down(hp, 1);
        const ptcal_status s = gn_level(&r, &lv[l], l, search, maxp, &st, hp, &started);
        if (s != PTCAL_OK)
            return s;
    }
    if (!started)
        return PTCAL_ERR_NO_TEXTURE;
    return gn_verify(&r, &lv[0], &st);
}
