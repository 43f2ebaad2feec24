/* SPDX-License-Identifier: MIT */
/*
 * ptcal_refine: maximum-likelihood refinement of K, distortion, the
 * rotations and the rays by Levenberg-Marquardt with the rays eliminated
 * (Schur complement) and the reduced system solved by a block Cholesky.
 *
 * Units.  Pixels are normalised, u~ = (u - c0) / s0 with c0 the image
 * centre and s0 = (width + height) / 2, so the intrinsics and residuals are
 * O(1) in both real types.  The unknowns of the reduced system are ordered
 * [w_1 .. w_{F-1} | c]: three rotation parameters a frame, then the active
 * intrinsics c (a map from the raw seven under the constraints and model).
 *
 * Workspace: layout() below, the one description of it.
 */
#include "refine/state.h"
#include "lens/lens_int.h"
#include "base/arena.h"

#include <stddef.h>
#include <string.h>
#define MAXF PTCAL_REFINE_MAX_FRAMES
/* report() zeroes R, frame_rms_px and frame_points as one run */
typedef char ptcal__refine_layout[offsetof(ptcal_refine_result, frame_rms_px) > offsetof(ptcal_refine_result, R) &&
                                          offsetof(ptcal_refine_result, frame_points) >
                                              offsetof(ptcal_refine_result, frame_rms_px)
                                      ? 1
                                      : -1];
/* report() copies fx .. cy and k1 k2 as runs of the parameters */
PTCAL__STATIC_ASSERT(offsetof(ptcal_refine_result, cy) == offsetof(ptcal_refine_result, fx) + 4 * sizeof(ptcal_real) &&
                         offsetof(ptcal_refine_result, k2) == offsetof(ptcal_refine_result, k1) + sizeof(ptcal_real) &&
                         PTCAL_P_FX == 0 && PTCAL_P_CY == 4 && PTCAL_P_K2 == PTCAL_P_K1 + 1,
                     refine_result_runs);
/* Huber's threshold (robust sigmas) of the first stage. */
#define HUBER_K R_(1.5)
/* A point must lie this far from the centre (of the half-diagonal) for the
 * distortion to be observable. */
#define MIN_DISTORTION_RADIUS R_(0.3)
/* Matches a frame needs, and how many outer (reweighting) rounds each
 * stage may take. */
#define MIN_FRAME_MATCHES 4
/* The relative cost decrease that ends the rounds before the last, and the
 * last (near the minimum the parameters' error goes like its square root:
 * 1e-10 leaves them a few 1e-4 of their sigma off with a thousand
 * residuals; float stops at its precision). */
#define LOOSE_TOL R_(1e-4)
#define FINAL_TOL (R_(1000.0) * PTCAL_REAL_EPSILON > R_(1e-10) ? R_(1000.0) * PTCAL_REAL_EPSILON : R_(1e-10))
/* Iterations of a probe from one start: enough to rank the starts (the
 * full fit goes on from the best one's end). */
#define PROBE_ITERATIONS 8
/* The probe starts fit and score about this many matches (every k-th),
 * and at least PROBE_PER_FRAME a frame: enough to tell the basins apart,
 * an eighth of the work of 250 */
#define PROBE_MATCHES 32
#define PROBE_PER_FRAME 8
#define ROUNDS 6
/* Focal-length scales of the probe starts (the first is K0 itself). */
#define NSTART 5

void ptcal_refine_options_default(ptcal_refine_options *opt)
{
    if (!opt)
        return;
    memset(opt, 0, sizeof *opt); /* no constraints, sizes, cancel */
    opt->distortion = PTCAL_DISTORTION_K1K2;
    opt->max_iterations = 300;
    opt->outlier_sigmas = R_(3.0);
    opt->min_axis_angle = R_(1.0) * RPI / R_(180.0);
}

/* lo <= x <= hi (false for NaN). */
static PTCAL_NOINLINE int is_in(ptcal_real x, ptcal_real lo, ptcal_real hi) { return x >= lo && x <= hi; }

/* 0 unless all n values are finite (x - x is NaN for NaN and inf). */
static PTCAL_NOINLINE ptcal_real nonfinite(const ptcal_real *v, int n)
{
    ptcal_real z = 0;
    for (int k = 0; k < n; k++)
        z += v[k] - v[k];
    return z;
}

/* Checks of the input that need no iteration. */
static ptcal_status check_input(const ptcal_match *m, int n, int frames, const ptcal_real k0[9], const ptcal_real *h0,
                                const ptcal_refine_options *o)
{
    if ((unsigned)o->distortion > (unsigned)PTCAL_DISTORTION_K1K2 ||
        (o->constraints & ~(PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL | PTCAL_KNOWN_PP)) || !is_in(o->width, 16, R_(1e6)) ||
        !is_in(o->height, 16, R_(1e6)) || o->max_iterations < 1 || o->max_iterations > 100000 ||
        !is_in(o->outlier_sigmas, 2, 100) || !is_in(o->min_axis_angle, 0, R_(0.99)))
        return PTCAL_ERR_ARG;
    ptcal_real z = nonfinite(k0, 9) + nonfinite(h0, 9 * (frames - 1)) + nonfinite(&o->cx, 2);
    for (int i = 0; i < n; i++) {
        /* 0 <= a < b < frames (unsigned: a negative one is huge) */
        if ((unsigned)m[i].a >= (unsigned)m[i].b || (unsigned)m[i].b >= (unsigned)frames)
            return PTCAL_ERR_ARG;
        z += nonfinite(&m[i].xa, 4); /* xa ya xb yb */
    }
    if (z != 0)
        return PTCAL_ERR_NONFINITE;
    if (!(k0[0] > 0) || !(k0[4] > 0) || !(k0[8] > 0))
        return PTCAL_ERR_SINGULAR;
    return PTCAL_OK;
}

/* Has every frame enough matches (with nonzero weight), and are there
 * more observations than unknowns? */
static int has_enough_points(const ptcal__rstate *s)
{
    int cnt[MAXF] = {0}, used = 0;
    for (int i = 0; i < s->n; i++)
        if (s->w[i] > 0) {
            cnt[s->m[i].a]++;
            cnt[s->m[i].b]++;
            used++;
        }
    for (int f = 1; f < s->nf; f++)
        if (cnt[f] < MIN_FRAME_MATCHES)
            return 0;
    /* 4 observations a match, 2 of them for its ray */
    return 2 * used >= 3 * (s->nf - 1) + s->na + 1;
}

/* Are all rotation axes within min_axis_angle of one axis?  (The test of
 * ptcal_calibrate, on the rotations' own axes.) */
static int is_one_axis(const ptcal__rstate *s, ptcal_real min_axis_angle)
{
    ptcal_real sc[9] = {0};
    for (int f = 1; f < s->nf; f++) {
        const ptcal_real *r = s->rot + 9 * f;
        const ptcal_real ax[3] = {r[7] - r[5], r[2] - r[6], r[3] - r[1]};
        const ptcal_real l2 = ptcal_vec3_dot(ax, ax);
        for (int k = 0; l2 > 0 && k < 9; k++)
            sc[k] += ax[k / 3] * ax[k % 3] / l2;
    }
    return ptcal__is_one_axis(sc, min_axis_angle);
}

/* Set up: the active map, the normalisation, the start from K0 with its
 * focal lengths (and skew) scaled by fscale. */
static ptcal_status setup(ptcal__rstate *s, const ptcal_real k0[9], const ptcal_real *h0, ptcal_real fscale)
{
    const ptcal_refine_options *o = s->opt;
    const unsigned cons = o->constraints;
    const int sq = (cons & PTCAL_SQUARE_PIXEL) != 0, zs = sq || (cons & PTCAL_ZERO_SKEW) != 0;
    const int pp = (cons & PTCAL_KNOWN_PP) != 0;
    /* which raw parameters are free (fy shares fx's under square pixels) */
    const int free_[PTCAL_P_COUNT] = {
        1, !sq, !zs, !pp, !pp, o->distortion >= PTCAL_DISTORTION_K1, o->distortion >= PTCAL_DISTORTION_K1K2};
    int na = 0;
    for (int k = 0; k < PTCAL_P_COUNT; k++)
        s->act[k] = free_[k] ? na++ : -1;
    if (sq)
        s->act[PTCAL_P_FY] = 0;
    s->na = na;
    /* frames - 1 rotation blocks and the intrinsics */
    s->sys.nb = s->nf;
    s->sys.n = 3 * (s->nf - 1) + na;
    s->c0x = R_(0.5) * (o->width - 1);
    s->c0y = R_(0.5) * (o->height - 1);
    s->s0 = R_(0.5) * (o->width + o->height);
    ptcal_real *q = s->cam.q;
    const ptcal_real kk = R_(1.0) / (k0[8] * s->s0);
    ptcal_real k0s[9]; /* K0 with its focal lengths (and skew) scaled */
    for (int k = 0; k < 9; k++)
        k0s[k] = k0[k] * (k == 0 || k == 1 || k == 4 ? fscale : R_(1.0));
    k0 = k0s;
    const ptcal_real raw[5] = {k0[0], k0[4], zs ? 0 : k0[1], pp ? o->cx * k0[8] : k0[2], pp ? o->cy * k0[8] : k0[5]};
    for (int k = 0; k < 5; k++)
        q[k] = raw[k] * kk;
    q[PTCAL_P_CX] -= s->c0x / s->s0;
    q[PTCAL_P_CY] -= s->c0y / s->s0;
    if (sq)
        q[PTCAL_P_FX] = q[PTCAL_P_FY] = R_(0.5) * (q[PTCAL_P_FX] + q[PTCAL_P_FY]);
    q[PTCAL_P_K1] = q[PTCAL_P_K2] = 0;
    /* rotations: the nearest rotation to K0^-1 H K0 */
    ptcal_real ki[9];
    if (ptcal_mat3_inverse(k0, ki) != PTCAL_OK)
        return PTCAL_ERR_SINGULAR;
    ptcal_mat3_identity(s->rot);
    for (int f = 1; f < s->nf; f++) {
        ptcal_real t[9], a[9];
        ptcal_mat3_mul(ki, h0 + 9 * (f - 1), t);
        ptcal_mat3_mul(t, k0, a);
        if (ptcal__nearest_rotation(a, s->rot + 9 * f) != PTCAL_OK)
            return PTCAL_ERR_SINGULAR; /* its only error */
    }
    /* rays: the mean of the two back-projections R^T K0^-1 x */
    ptcal_real far = 0;
    for (int i = 0; i < s->n; i++) {
        const ptcal_match *mm = &s->m[i];
        ptcal_real *d = s->ray + 3 * i;
        d[0] = d[1] = d[2] = 0;
        const ptcal_real *xy = &mm->xa; /* xa ya xb yb */
        for (int o2 = 0; o2 < 2; o2++) {
            const ptcal_real p[3] = {xy[2 * o2], xy[2 * o2 + 1], 1};
            const ptcal_real r2 = ptcal_sq(p[0] - s->c0x) + ptcal_sq(p[1] - s->c0y);
            far = r2 > far ? r2 : far;
            const ptcal_real *r = s->rot + 9 * (&mm->a)[o2]; /* a b */
            ptcal_real nr[3], rt[9];
            for (int k = 0; k < 3; k++)
                nr[k] = ptcal_vec3_dot(ki + 3 * k, p);
            ptcal_mat3_transpose(r, rt);
            const ptcal_real in = R_(1.0) / ptcal_vec3_norm(nr);
            for (int k = 0; k < 3; k++)
                d[k] += in * ptcal_vec3_dot(rt + 3 * k, nr);
        }
        const ptcal_real l = ptcal_vec3_norm(d);
        if (!(l > 0))
            return PTCAL_ERR_SINGULAR;
        for (int k = 0; k < 3; k++)
            d[k] /= l;
        s->w[i] = 1;
    }
    s->reach = RSQRT(far / (R_(0.25) * (o->width * o->width + o->height * o->height)));
    return PTCAL_OK;
}


/* The workspace, described once: the sizing pass (s NULL) totals it, the
 * carving pass (into a buffer of at least that size) sets s's pointers.
 * Per match the ray, the trial ray, the weight, the error and the ray
 * block (8 + LC_CACHE reals); the reduced matrix (nt x nt); its block mask
 * (frames x frames); per frame the rotations, the trial rotations and the
 * right-hand side (9 + 9 reals, and nt), and room the layout no longer
 * uses: the sizes stay as published (the startup routine's workspace
 * figures are built on them). */
static void layout(ptcal__arena *a, int matches, int frames, ptcal__rstate *s)
{
    const size_t r = sizeof(ptcal_real), n = (size_t)matches, nf = (size_t)frames;
    const size_t nt = (nf - 1u) * 3u + PTCAL_P_COUNT;
    ptcal_real *pm = (ptcal_real *)ptcal__take(a, n * (8u + LC_CACHE) * r, 8);
    ptcal_real *sa = (ptcal_real *)ptcal__take(a, nt * nt * r, 8);
    unsigned char *nz = (unsigned char *)ptcal__take(a, nf * nf, 8);
    ptcal_real *pf = (ptcal_real *)ptcal__take(a, 40u * nf * r + 8u, 8);
    if (!s)
        return;
    s->ray = pm;
    s->tray = pm + 3u * n;
    s->w = pm + 6u * n;
    s->err = pm + 7u * n;
    s->lcc = pm + 8u * n;
    s->sys.a = sa;
    s->sys.nz = nz;
    s->rot = pf;
    s->trot = pf + 9u * nf;
    s->rhs = pf + 18u * nf;
}

size_t ptcal_refine_workspace_size(int frames, int n)
{
    if (frames < 2 || frames > MAXF || n < 1 || n > PTCAL_REFINE_MAX_MATCHES)
        return 0;
    ptcal__arena a = ptcal__arena_sizing();
    layout(&a, n, frames, NULL);
    return ptcal__arena_size(&a);
}

/* Stage 1: Huber-weighted rounds until a round takes no step; stage 2
 * (hard): inliers only, until the inlier set is stable. */
static ptcal_status robust_fit(ptcal__rstate *s, ptcal_real tau)
{
    int hard = 0;
    /* the damping carries over between rounds: each starts near the last
     * one's minimum, where Gauss-Newton converges fast */
    s->lambda = LAMBDA_START;
    for (int round = 0; round < 2 * ROUNDS; round++) {
        const ptcal_real sig = ptcal__refine_errors(s);
        int changed = 0;
        for (int i = 0; i < s->n; i++) {
            const ptcal_real rho = RSQRT(R_(0.5) * s->err[i]);
            const ptcal_real w = !(s->err[i] < SEEN_BELOW) ? 0
                                 : hard                    ? (rho <= tau * sig ? R_(1.0) : 0)
                                 : rho <= HUBER_K * sig    ? R_(1.0)
                                                           : HUBER_K * sig / rho;
            changed |= w != s->w[i];
            s->w[i] = w;
        }
        if (hard && !has_enough_points(s))
            return PTCAL_ERR_TOO_FEW_POINTS;
        /* the inlier set settled: one last fit to working precision */
        const int final = hard > 1 && !changed;
        const int it0 = s->iterations;
        s->tol = final ? FINAL_TOL : LOOSE_TOL;
        const ptcal_status st = ptcal__refine_lm(s);
        if (st != PTCAL_OK || final)
            return st;
        if (hard || s->iterations - it0 <= 2 || round + 1 == ROUNDS)
            hard++;
    }
    return PTCAL_OK;
}

/* The normalised camera q in pixels: fx fy skew cx cy k1 k2 (p), and K. */
static void pixels(const ptcal__rstate *s, const ptcal_real *q, ptcal_real p[PTCAL_P_COUNT], ptcal_real k[9])
{
    for (int i = 0; i < PTCAL_P_COUNT; i++)
        p[i] = i < PTCAL_P_K1 ? q[i] * s->s0 : q[i];
    p[PTCAL_P_CX] += s->c0x;
    p[PTCAL_P_CY] += s->c0y;
    k[0] = p[PTCAL_P_FX];
    k[1] = p[PTCAL_P_SKEW];
    k[2] = p[PTCAL_P_CX];
    k[3] = k[6] = k[7] = 0;
    k[4] = p[PTCAL_P_FY];
    k[5] = p[PTCAL_P_CY];
    k[8] = 1;
}

/* The result: K in pixels, the covariance of the intrinsics, the RMS
 * errors.  PTCAL_ERR_NOT_POSDEF when the result is not a camera. */
static ptcal_status report(ptcal__rstate *s, const ptcal_refine_options *o, unsigned char *inlier,
                           ptcal_refine_result *res)
{
    const ptcal_real s0 = s->s0;
    /* fx fy skew cx cy k1 k2 in pixels (cx, cy offset by the centre) */
    ptcal_real p[PTCAL_P_COUNT], sg[PTCAL_P_COUNT], kk[9];
    pixels(s, s->cam.q, p, kk);
    /* the image corners' radius (at most), normalised */
    const ptcal_real ex = (R_(0.5) * o->width + RFABS(p[PTCAL_P_CX] - s->c0x)) / p[PTCAL_P_FX];
    const ptcal_real ey = (R_(0.5) * o->height + RFABS(p[PTCAL_P_CY] - s->c0y)) / p[PTCAL_P_FY];
    if (!(p[PTCAL_P_FX] > 0) || !(p[PTCAL_P_FY] > 0) ||
        !ptcal__is_lens_monotonic(p[PTCAL_P_K1], p[PTCAL_P_K2], ex * ex + ey * ey))
        return PTCAL_ERR_NOT_POSDEF;
    /* the undamped reduced system at the solution: its last block's inverse
     * is the intrinsics' covariance (rays and rotations marginalised) */
    s->lambda = 0;
    const ptcal_real cost = ptcal__refine_pass(s, 0);
    if (!(cost >= 0) || ptcal__bchol(&s->sys) != PTCAL_OK)
        return PTCAL_ERR_NOT_POSDEF;
    int nin = 0;
    for (int i = 0; i < s->n; i++)
        nin += s->w[i] > 0;
    const int dof = 2 * nin - 3 * (s->nf - 1) - s->na;
    const ptcal_real s2 = dof > 0 ? cost / (ptcal_real)dof : 0;
    ptcal_real dg[PTCAL_P_COUNT], z = cost - cost;
    ptcal__blast_inverse_diag(&s->sys, dg);
    for (int k = 0; k < PTCAL_P_COUNT; k++) {
        const int a = s->act[k];
        sg[k] = a >= 0 ? RSQRT(s2 * dg[a]) * (k < PTCAL_P_K1 ? s0 : R_(1.0)) : 0;
        z += (sg[k] - sg[k]) + (p[k] - p[k]);
    }
    if (z != 0) /* a non-finite value: not a result */
        return PTCAL_ERR_NOT_POSDEF;
    /* nothing fails from here: fill the caller's result */
    memcpy(&res->fx, p, 5 * sizeof *p); /* fx fy skew cx cy */
    memcpy(&res->k1, p + PTCAL_P_K1, 2 * sizeof *p);
    memcpy(res->sigma, sg, sizeof sg);
    memcpy(res->K, kk, sizeof kk);
    /* RMS per frame and overall (2-D errors, pixels); the sums go in
     * frame_rms_px first */
    ptcal_real all = 0;
    /* frames past the last: zero (R, frame_rms_px, frame_points: one run
     * of the struct) */
    memset(res->R, 0, (size_t)((char *)(res->frame_points + MAXF) - (char *)res->R));
    memcpy(res->R, s->rot, 9 * (size_t)s->nf * sizeof(ptcal_real));
    for (int i = 0; i < s->n; i++) {
        if (inlier)
            inlier[i] = s->w[i] > 0;
        if (!(s->w[i] > 0))
            continue;
        ptcal_real e[4];
        ptcal__refine_seen(s, &s->cam, s->rot, s->ray + 3 * i, i, e);
        const int *fr = &s->m[i].a; /* a b */
        for (int o2 = 0; o2 < 2; o2++) {
            const ptcal_real e2 = e[2 * o2] * e[2 * o2] + e[2 * o2 + 1] * e[2 * o2 + 1];
            res->frame_rms_px[fr[o2]] += e2;
            res->frame_points[fr[o2]]++;
            all += e2;
        }
    }
    res->rms_px = RSQRT(all / (ptcal_real)(2 * nin)) * s0;
    for (int f = 0; f < MAXF; f++)
        if (res->frame_points[f] > 0)
            res->frame_rms_px[f] = RSQRT(res->frame_rms_px[f] / (ptcal_real)res->frame_points[f]) * s0;
    res->frames = s->nf;
    res->n = s->n;
    res->inliers = nin;
    res->iterations = s->iterations;
    return PTCAL_OK;
}

/* The checks that need the start (setup from K0): the rotations' axes,
 * the matches a frame, the points' reach for a distortion model. */
static ptcal_status check_observable(ptcal__rstate *s, const ptcal_real k0[9], const ptcal_real *h0)
{
    const ptcal_refine_options *o = s->opt;
    const ptcal_status st = setup(s, k0, h0, R_(1.0));
    if (st != PTCAL_OK)
        return st;
    if (!(o->constraints & PTCAL_SQUARE_PIXEL) && is_one_axis(s, o->min_axis_angle))
        return PTCAL_ERR_ONE_AXIS;
    if (!has_enough_points(s))
        return PTCAL_ERR_TOO_FEW_POINTS;
    if (o->distortion != PTCAL_DISTORTION_NONE && s->reach < MIN_DISTORTION_RADIUS)
        return PTCAL_ERR_DISTORTION;
    return PTCAL_OK;
}

/* A probe: a few iterations from the set-up start on a strided subset,
 * enough to rank the starts (the full fit starts again from setup, every
 * match weighted). */
static ptcal_status probe(ptcal__rstate *s)
{
    const int n = s->n, pf = PROBE_PER_FRAME * (s->nf - 1), pm = pf > PROBE_MATCHES ? pf : PROBE_MATCHES;
    const int step = n > pm ? n / pm : 1;
    for (int i = 0; i < n; i++)
        if (i % step)
            s->w[i] = -1;
    s->iterations = 0;
    s->max_iterations = PROBE_ITERATIONS;
    s->lambda = LAMBDA_START;
    s->tol = LOOSE_TOL;
    return ptcal__refine_lm(s);
}

/* Distortion biases the linear methods' focal length (+20 % at k1 = -0.1,
 * several times at -0.3), and from too long a focal length the iteration
 * can settle in a false minimum.  With a distortion model, probe starts at
 * shorter focal lengths and keep the one whose errors are smallest (robust
 * scale).  kstart gets the full fit's start: the K where the best probe
 * ended (most of the way already done; the lens starts again from zero),
 * or K0 when no probe ran or none ended.  The first probe starts from
 * check_observable's setup.  PTCAL_OK or PTCAL_ERR_CANCELLED. */
static ptcal_status probe_starts(ptcal__rstate *s, const ptcal_real k0[9], const ptcal_real *h0, ptcal_real kstart[9])
{
    static const ptcal_real scales[NSTART] = {1, R_(0.7), R_(0.5), R_(0.35), R_(0.25)};
    const int nstart = s->opt->distortion != PTCAL_DISTORTION_NONE ? NSTART : 0;
    ptcal_real best = PTCAL__BIG, p[PTCAL_P_COUNT];
    int pick = 0;
    memcpy(kstart, k0, 9 * sizeof *k0);
    for (int k = 0; k < nstart; k++) {
        /* a start too far from a camera (no rotation near K0^-1 H K0): skip it */
        if (k > 0 && setup(s, k0, h0, scales[k]) != PTCAL_OK)
            continue;
        const ptcal_status st = probe(s);
        if (st == PTCAL_ERR_CANCELLED)
            return st;
        if (st != PTCAL_OK)
            continue;
        const ptcal_real sig = ptcal__refine_errors(s);
        if (sig < best) {
            best = sig;
            pick = k;
            pixels(s, s->cam.q, p, kstart);
        } else if (k > pick + 1) {
            /* past the best start and getting worse: the error over the
             * scales has one valley, the rest would only climb it */
            break;
        }
    }
    return PTCAL_OK;
}

ptcal_status ptcal_refine(const ptcal_match *m, int n, int frames, const ptcal_real k0[9], const ptcal_real *h0,
                          const ptcal_refine_options *opt, void *work, size_t work_size, unsigned char *inlier,
                          ptcal_refine_result *res)
{
    if (!m || !k0 || !h0 || !opt || !work || !res || ((size_t)work & 7u) || n < 1 || frames < 2)
        return PTCAL_ERR_ARG;
    if (frames > MAXF || n > PTCAL_REFINE_MAX_MATCHES)
        return PTCAL_ERR_CAPACITY;
    ptcal_status st = check_input(m, n, frames, k0, h0, opt);
    if (st != PTCAL_OK)
        return st;
    if (work_size < ptcal_refine_workspace_size(frames, n))
        return PTCAL_ERR_WORKSPACE;
    if (frames == 2 && !(opt->constraints & PTCAL_SQUARE_PIXEL))
        return PTCAL_ERR_FRAMES;
    ptcal__rstate s;
    s.opt = opt;
    s.m = m;
    s.n = n;
    s.nf = frames;
    ptcal__arena a = ptcal__arena_carving(work, work_size); /* it fits: checked above */
    layout(&a, n, frames, &s);
    ptcal_real kstart[9];
    if ((st = check_observable(&s, k0, h0)) != PTCAL_OK || (st = probe_starts(&s, k0, h0, kstart)) != PTCAL_OK ||
        (st = setup(&s, kstart, h0, R_(1.0))) != PTCAL_OK)
        return st;
    s.iterations = 0;
    s.max_iterations = opt->max_iterations;
    if ((st = robust_fit(&s, opt->outlier_sigmas)) != PTCAL_OK)
        return st;
    return report(&s, opt, inlier, res);
}
