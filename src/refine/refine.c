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
 * Workspace: per match the ray, the trial ray, the weight, the error and
 * the ray block of the build (8 + 31 reals); the reduced matrix; its block
 * mask; per frame the rotations, the trial rotations and the right-hand
 * side (which the solve turns into the step).
 */
#include "refine/refine_int.h"
#include "lens/lens_int.h"

#include <stddef.h>
#include <string.h>
#ifdef PTCAL_DEBUG_REFINE
#include <stdio.h>
#define DBG(...) fprintf(stderr, __VA_ARGS__)
#else
#define DBG(...) ((void)0)
#endif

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
/* median |e| / sigma of a match's error after its ray is fitted (chi with
 * two degrees of freedom, scaled by 1/sqrt 2): sqrt(ln 2) */
#define MEDIAN_TO_SIGMA R_(0.8325546)
/* A point must lie this far from the centre (of the half-diagonal) for the
 * distortion to be observable. */
#define MIN_DISTORTION_RADIUS R_(0.3)
/* The robust scale never goes below this (normalised units): exact data
 * leaves only rounding, which is no scale to judge outliers by. */
#define SIGMA_FLOOR (R_(1000.0) * PTCAL_REAL_EPSILON)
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
/* Levenberg-Marquardt's damping: where every fit starts, the factors after
 * an accepted and after a failed step (the floor lets it leave 0), and the
 * failed steps in a row that end a fit. */
#define LAMBDA_START R_(1e-3)
#define LAMBDA_DOWN R_(0.2)
#define LAMBDA_UP R_(10.0)
#define LAMBDA_FLOOR R_(1e-6)
#define MAX_DAMPS 12
/* A step whose largest component is below this changes nothing to working
 * precision: the fit has converged. */
#define STEP_TINY (R_(64.0) * PTCAL_REAL_EPSILON)
/* A match's |e|^2 below this: seen in both frames (errors() gives the
 * others PTCAL__BIG). */
#define SEEN_BELOW R_(1e29)
/* Focal-length scales of the probe starts (the first is K0 itself). */
#define NSTART 5
/* Each match's ray block (U^-1, g_d and E on the columns that reach the
 * reduced system) is kept from the build for the step's back substitution,
 * instead of evaluating the Jacobian again: a third of an iteration's work
 * for 31 reals a match, in both shapes (on a microcontroller the time is
 * scarcer than the 124 bytes a match). */
#define LC_CACHE (5 + 2 * (6 + PTCAL_P_COUNT))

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

static size_t al8(size_t n) { return (n + 7u) & ~(size_t)7u; }

size_t ptcal_refine_workspace_size(int frames, int n)
{
    if (frames < 2 || frames > MAXF || n < 1 || n > PTCAL_REFINE_MAX_MATCHES)
        return 0;
    const size_t nt = (size_t)(frames - 1) * 3u + PTCAL_P_COUNT;
    return al8((size_t)n * (8u + LC_CACHE) * sizeof(ptcal_real)) + al8(nt * nt * sizeof(ptcal_real)) +
           al8((size_t)frames * (size_t)frames) + al8((size_t)frames * 40u * sizeof(ptcal_real)) + 8u;
}

/* Everything one run works on. */
typedef struct state {
    const ptcal_match *m;
    int n, nf, na;           /* matches, frames, active intrinsics */
    int act[PTCAL_P_COUNT];  /* raw -> active index, -1 fixed */
    ptcal_real c0x, c0y, s0; /* normalisation */
    ptcal__cam cam, tcam;    /* current and trial intrinsics */
    ptcal_real reach;        /* the farthest point from the centre, over the half-diagonal */
    ptcal_real *rot, *trot;  /* nf x 9 (frame 0 unused) */
    ptcal_real *ray, *tray;  /* n x 3 */
    ptcal_real *w, *err;     /* n: weight, |e|^2 of the match (both frames) */
    ptcal_real *lcc;         /* n x LC_CACHE: the ray blocks of the last build */
    ptcal__bsys sys;
    ptcal_real *rhs;         /* nt */
    ptcal_real lambda;
    int iterations, max_iterations;
    ptcal_real tol;          /* relative cost decrease that ends an lm() */
    const ptcal_refine_options *opt;
} state;

static ptcal_real nu(const state *s, ptcal_real x) { return (x - s->c0x) / s->s0; }
static ptcal_real nv(const state *s, ptcal_real y) { return (y - s->c0y) / s->s0; }

/* |e|^2 of a match's four residuals. */
PTCAL_SHAPED_FN ptcal_real sq4(const ptcal_real e[4])
{
    ptcal_real v = 0;
    for (int r = 0; r < 4; r++)
        v += e[r] * e[r];
    return v;
}

/* Is match i's ray d seen by both its cameras under (cam, rot)?  If so, e
 * gets its four residuals. */
static int match_seen(const state *s, const ptcal__cam *cam, const ptcal_real *rot, const ptcal_real *d, int i,
                      ptcal_real e[4])
{
    const ptcal_match *mm = &s->m[i];
    return ptcal__observe(cam, mm->a ? rot + 9 * mm->a : 0, d, 0, nu(s, mm->xa), nv(s, mm->ya), e, 0, 0, 0) &&
           ptcal__observe(cam, rot + 9 * mm->b, d, 0, nu(s, mm->xb), nv(s, mm->yb), e + 2, 0, 0, 0);
}

/* One match linearised at the current parameters, in its own compact
 * columns: [w_a 3 | w_b 3 | c na] (w_a absent for the reference), each a
 * 4-row column of the Jacobian (a rotation's rows of the other frame zero)
 * with the reduced system's index.  Then the ray block: U = J_d^T W J_d
 * (damped) and its inverse, g_d, and per column E = J^T W J_d and g. */
typedef struct local {
    int n;                           /* columns */
    int gl[6 + PTCAL_P_COUNT];       /* their reduced-system indices */
    ptcal_real z[4 * (6 + PTCAL_P_COUNT)]; /* column c at 4 c */
    ptcal_real gt[6 + PTCAL_P_COUNT];
    /* the match's LC_CACHE reals: U^-1 ([0 1; 1 2]), g_d, then E (two a
     * column), which the step's back substitution reads again */
    ptcal_real *ui;
    ptcal_real e[4];
} local;

/* Match i's columns in the reduced system, in local's order; their count. */
static int columns(const state *s, int i, int *gl)
{
    const int fr[2] = {s->m[i].a, s->m[i].b};
    int n = 0;
    for (int o = 0; o < 2; o++)
        for (int c = 0; fr[o] && c < 3; c++)
            gl[n++] = 3 * (fr[o] - 1) + c;
    for (int k = 0; k < s->na; k++)
        gl[n++] = 3 * (s->nf - 1) + k;
    return n;
}

/* Match i linearised (local's comment); PTCAL_ERR_NOT_POSDEF when its ray
 * is behind a camera or its ray block is singular. */
static ptcal_status linearise(const state *s, int i, ptcal_real w, local *lc)
{
    const ptcal_match *mm = &s->m[i];
    const ptcal_real *d = s->ray + 3 * i;
    const int fr[2] = {mm->a, mm->b};
    const ptcal_real uv[4] = {nu(s, mm->xa), nv(s, mm->ya), nu(s, mm->xb), nv(s, mm->yb)};
    /* jd: the four residuals' rows on the ray's two tangent directions */
    ptcal_real t[6], jd[4][2], jq[2][2 * PTCAL_P_COUNT], jw[2][6];
    ptcal__tangent(d, t);
    for (int o = 0; o < 2; o++)
        if (!ptcal__observe(&s->cam, fr[o] ? s->rot + 9 * fr[o] : 0, d, t, uv[2 * o], uv[2 * o + 1], lc->e + 2 * o,
                            jd[2 * o], jw[o], jq[o]))
            return PTCAL_ERR_NOT_POSDEF;
    memset(lc->z, 0, sizeof lc->z);
    int n = 0;
    for (int o = 0; o < 2; o++)
        for (int c = 0; fr[o] && c < 3; c++, n++) {
            lc->z[4 * n + 2 * o] = jw[o][c];
            lc->z[4 * n + 2 * o + 1] = jw[o][3 + c];
        }
    for (int p = 0; p < PTCAL_P_COUNT; p++)
        if (s->act[p] >= 0)
            for (int r = 0; r < 4; r++)
                lc->z[4 * (n + s->act[p]) + r] += jq[r >> 1][7 * (r & 1) + p];
    n = lc->n = columns(s, i, lc->gl);
    const ptcal_real *e = lc->e;
    ptcal_real u00 = 0, u01 = 0, u11 = 0, g0 = 0, g1 = 0;
    for (int r = 0; r < 4; r++) {
        u00 += jd[r][0] * jd[r][0];
        u01 += jd[r][0] * jd[r][1];
        u11 += jd[r][1] * jd[r][1];
        g0 += jd[r][0] * e[r];
        g1 += jd[r][1] * e[r];
    }
    lc->ui[3] = w * g0;
    lc->ui[4] = w * g1;
    for (int c = 0; c < n; c++) {
        ptcal_real e0 = 0, e1 = 0, g = 0;
        for (int r = 0; r < 4; r++) {
            e0 += lc->z[4 * c + r] * jd[r][0];
            e1 += lc->z[4 * c + r] * jd[r][1];
            g += lc->z[4 * c + r] * e[r];
        }
        lc->ui[5 + 2 * c] = w * e0;
        lc->ui[6 + 2 * c] = w * e1;
        lc->gt[c] = w * g;
    }
    u00 *= w * (R_(1.0) + s->lambda);
    u11 *= w * (R_(1.0) + s->lambda);
    u01 *= w;
    const ptcal_real det = u00 * u11 - u01 * u01;
    if (!(det > RTINY))
        return PTCAL_ERR_NOT_POSDEF;
    lc->ui[0] = u11 / det;
    lc->ui[1] = -u01 / det;
    lc->ui[2] = u00 / det;
    return PTCAL_OK;
}

/* One pass over the matches at the current parameters.  Without dt: the
 * reduced system S = J_t^T W J_t - E U^-1 E^T, rhs = -(g_t - E U^-1 g_d)
 * (S damped by lambda); returns the weighted cost.  With dt (the step of
 * the reduced system): the trial parameters, each ray by back substitution
 * dd = U^-1 (-g_d - E^T dt); returns the trial's weighted cost.  -1 when a
 * ray is behind a camera or a point's block is singular. */
static ptcal_real pass(state *s, const ptcal_real *dt)
{
    const int nt = s->sys.n, nb = s->sys.nb, oc = 3 * (s->nf - 1);
    ptcal_real *a = s->sys.a;
    if (!dt) {
        memset(a, 0, (size_t)nt * (size_t)nt * sizeof *a);
        for (int i = 0; i < nb * nb; i++) /* diagonal and the intrinsics' row */
            s->sys.nz[i] = i % (nb + 1) == 0 || i >= (nb - 1) * nb;
        memset(s->rhs, 0, (size_t)nt * sizeof *s->rhs);
    } else {
        s->tcam = s->cam;
        for (int p = 0; p < PTCAL_P_COUNT; p++)
            if (s->act[p] >= 0)
                s->tcam.q[p] += dt[oc + s->act[p]];
        memcpy(s->trot, s->rot, 9 * (size_t)s->nf * sizeof *s->rot);
        for (int f = 1; f < s->nf; f++)
            ptcal__rotate(dt + 3 * (f - 1), s->trot + 9 * f);
    }
    ptcal_real cost = 0, e[4];
    for (int i = 0; i < s->n; i++) {
        const ptcal_real w = s->w[i], *d = s->ray + 3 * i;
        ptcal_real *td = s->tray + 3 * i, *cc = s->lcc + (size_t)i * (size_t)LC_CACHE;
        for (int k = 0; k < 3; k++)
            td[k] = d[k];
        if (!(w > 0)) /* 0: an outlier; -1: out of a probe's subset */
            continue;
        local lc;
        lc.ui = cc;
        if (!dt) {
            if (linearise(s, i, w, &lc) != PTCAL_OK)
                return -1;
            cost += w * sq4(lc.e);
            const int fa = s->m[i].a, fb = s->m[i].b;
            if (fa)
                s->sys.nz[(fb - 1) * nb + (fa - 1)] = 1;
            for (int pi = 0; pi < lc.n; pi++) {
                ptcal_real zp[4];
                for (int r = 0; r < 4; r++)
                    zp[r] = w * lc.z[4 * pi + r];
                /* (E U^-1) row p */
                const ptcal_real *ed = cc + 5;
                const ptcal_real eu0 = ed[2 * pi] * cc[0] + ed[2 * pi + 1] * cc[1];
                const ptcal_real eu1 = ed[2 * pi] * cc[1] + ed[2 * pi + 1] * cc[2];
                s->rhs[lc.gl[pi]] -= lc.gt[pi] - (eu0 * cc[3] + eu1 * cc[4]);
                ptcal_real *row = a + (size_t)lc.gl[pi] * (size_t)nt;
                for (int qi = 0; qi <= pi; qi++) {
                    ptcal_real v = -(eu0 * ed[2 * qi] + eu1 * ed[2 * qi + 1]);
                    for (int r = 0; r < 4; r++)
                        v += zp[r] * lc.z[4 * qi + r];
                    row[lc.gl[qi]] += v;
                }
            }
            continue;
        }
        /* the ray block, kept from the build */
        const ptcal_real *ui = cc, *ed = cc + 5;
        ptcal_real b0 = -ui[3], b1 = -ui[4];
        int gl[6 + PTCAL_P_COUNT];
        for (int c = 0, nc = columns(s, i, gl); c < nc; c++) {
            b0 -= ed[2 * c] * dt[gl[c]];
            b1 -= ed[2 * c + 1] * dt[gl[c]];
        }
        const ptcal_real d0 = ui[0] * b0 + ui[1] * b1, d1 = ui[1] * b0 + ui[2] * b1;
        ptcal_real t[6];
        ptcal__tangent(d, t);
        for (int k = 0; k < 3; k++)
            td[k] = d[k] + d0 * t[k] + d1 * t[3 + k];
        const ptcal_real in = R_(1.0) / ptcal_vec3_norm(td);
        for (int k = 0; k < 3; k++)
            td[k] *= in;
        if (!match_seen(s, &s->tcam, s->trot, td, i, e))
            return -1;
        cost += w * sq4(e);
    }
    if (!dt)
        for (int i = 0; i < nt; i++)
            a[(size_t)i * (size_t)nt + (size_t)i] *= R_(1.0) + s->lambda;
    return cost;
}

/* Take the trial: its camera, rotations and rays become the current ones. */
static void accept(state *s)
{
    ptcal_real *t = s->rot;
    s->cam = s->tcam;
    s->rot = s->trot;
    s->trot = t;
    t = s->ray;
    s->ray = s->tray;
    s->tray = t;
    s->lambda *= LAMBDA_DOWN;
}

/* Levenberg-Marquardt with the weights fixed, until the cost settles.
 * PTCAL_ERR_NOT_POSDEF when no step can be taken at all. */
static ptcal_status lm(state *s)
{
    const int nt = s->sys.n;
    int fails = 0;
    while (s->iterations < s->max_iterations) {
        if (s->opt->cancel && s->opt->cancel(s->opt->cancel_user))
            return PTCAL_ERR_CANCELLED;
        const ptcal_real cost = pass(s, 0);
        if (!(cost >= 0)) {
            DBG("build failed\n");
            return PTCAL_ERR_NOT_POSDEF;
        }
        ptcal_real *dt = s->rhs;
        const int factored = ptcal__bchol(&s->sys) == PTCAL_OK;
        if (factored) {
            ptcal__bsolve(&s->sys, dt);
            s->iterations++;
            DBG("it %d cost %.6e lambda %.2e q %.6f %.6f %.6f %.6f %.6f %.6f %.6f\n", s->iterations, (double)cost,
                (double)s->lambda, (double)s->cam.q[0], (double)s->cam.q[1], (double)s->cam.q[2], (double)s->cam.q[3],
                (double)s->cam.q[4], (double)s->cam.q[5], (double)s->cam.q[6]);
            ptcal_real step = 0;
            for (int i = 0; i < nt; i++)
                step = RFABS(dt[i]) > step ? RFABS(dt[i]) : step;
            const ptcal_real tc = pass(s, dt);
            const int better = tc >= 0 && tc <= cost;
            if (better)
                accept(s);
            /* settled: an accepted step that lowered the cost by less than
             * the tolerance, a trial no better (to the tolerance) than where
             * it started (a minimum to working precision), or a step too
             * small to change anything */
            if ((better ? cost - tc <= s->tol * cost : tc >= 0 && tc - cost <= s->tol * cost) || step <= STEP_TINY)
                return PTCAL_OK;
            if (better) {
                fails = 0;
                continue;
            }
        }
        /* no step (the damped system not positive definite), or a worse
         * one: more damping; MAX_DAMPS in a row end the fit */
        s->lambda = s->lambda * LAMBDA_UP + LAMBDA_FLOOR;
        if (++fails > MAX_DAMPS)
            return factored ? PTCAL_OK : PTCAL_ERR_NOT_POSDEF;
    }
    return PTCAL_OK;
}

/* |e|^2 of every match under the current parameters (a huge value for a
 * ray behind a camera), and the robust scale: the median of sqrt(err / 2)
 * over the rest, by bisection on the value (no sort, no buffer). */
static ptcal_real errors(state *s)
{
    ptcal_real lo = 0, hi = 0;
    int k = 0;
    for (int i = 0; i < s->n; i++) {
        ptcal_real e[4];
        /* a weight of -1: out of the probe's subset, left out */
        s->err[i] = s->w[i] >= 0 && match_seen(s, &s->cam, s->rot, s->ray + 3 * i, i, e)
                        ? sq4(e)
                        : PTCAL__BIG;
        if (s->err[i] < SEEN_BELOW) {
            hi = s->err[i] > hi ? s->err[i] : hi;
            k++;
        }
    }
    /* 32 halvings: 2e-10 of the largest squared error, 1e-4 of a median a
     * million times smaller (the scale only places the weights'
     * thresholds, at 1.5 and 3 of it) */
    for (int it = 0; it < 32 && k > 0; it++) {
        const ptcal_real mid = R_(0.5) * (lo + hi);
        int below = 0;
        for (int i = 0; i < s->n; i++)
            below += s->err[i] <= mid;
        if (2 * below >= k)
            hi = mid;
        else
            lo = mid;
    }
    const ptcal_real sig = RSQRT(R_(0.5) * hi) / MEDIAN_TO_SIGMA;
    return sig > SIGMA_FLOOR ? sig : SIGMA_FLOOR;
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
static int has_enough_points(const state *s)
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
static int is_one_axis(const state *s, ptcal_real min_axis_angle)
{
    ptcal_real sc[9] = {0};
    for (int f = 1; f < s->nf; f++) {
        const ptcal_real *r = s->rot + 9 * f;
        const ptcal_real ax[3] = {r[7] - r[5], r[2] - r[6], r[3] - r[1]};
        const ptcal_real l2 = ptcal_vec3_dot(ax, ax);
        for (int k = 0; l2 > 0 && k < 9; k++)
            sc[k] += ax[k / 3] * ax[k % 3] / l2;
    }
    return ptcal__one_axis(sc, min_axis_angle);
}

/* Set up: the active map, the normalisation, the start from K0 with its
 * focal lengths (and skew) scaled by fscale. */
static ptcal_status setup(state *s, const ptcal_real k0[9], const ptcal_real *h0, ptcal_real fscale)
{
    const ptcal_refine_options *o = s->opt;
    const unsigned cons = o->constraints;
    const int sq = (cons & PTCAL_SQUARE_PIXEL) != 0, zs = sq || (cons & PTCAL_ZERO_SKEW) != 0;
    const int pp = (cons & PTCAL_KNOWN_PP) != 0;
    /* which raw parameters are free (fy shares fx's under square pixels) */
    const int free_[PTCAL_P_COUNT] = {1, !sq, !zs, !pp, !pp, o->distortion >= PTCAL_DISTORTION_K1,
                                      o->distortion >= PTCAL_DISTORTION_K1K2};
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
        if (!ptcal__nearest_rotation(a, s->rot + 9 * f))
            return PTCAL_ERR_SINGULAR;
    }
    /* rays: the mean of the two back-projections R^T K0^-1 x */
    ptcal_real far = 0;
    for (int i = 0; i < s->n; i++) {
        const ptcal_match *mm = &s->m[i];
        ptcal_real *d = s->ray + 3 * i;
        d[0] = d[1] = d[2] = 0;
        for (int o2 = 0; o2 < 2; o2++) {
            const ptcal_real p[3] = {o2 ? mm->xb : mm->xa, o2 ? mm->yb : mm->ya, 1};
            const ptcal_real r2 = ptcal_sq(p[0] - s->c0x) + ptcal_sq(p[1] - s->c0y);
            far = r2 > far ? r2 : far;
            const ptcal_real *r = s->rot + 9 * (o2 ? mm->b : mm->a);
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


/* Workspace carving; the sizes follow ptcal_refine_workspace_size. */
static void carve(state *s, void *work)
{
    unsigned char *p = (unsigned char *)work;
    const size_t nt = (size_t)(s->nf - 1) * 3u + PTCAL_P_COUNT;
    ptcal_real *pm = (ptcal_real *)(void *)p;
    s->ray = pm;
    s->tray = pm + 3 * (size_t)s->n;
    s->w = pm + 6 * (size_t)s->n;
    s->err = pm + 7 * (size_t)s->n;
    s->lcc = pm + 8 * (size_t)s->n;
    p += al8((size_t)s->n * (8u + LC_CACHE) * sizeof(ptcal_real));
    s->sys.a = (ptcal_real *)(void *)p;
    p += al8(nt * nt * sizeof(ptcal_real));
    s->sys.nz = p;
    p += al8((size_t)s->nf * (size_t)s->nf);
    ptcal_real *pf = (ptcal_real *)(void *)p;
    s->rot = pf;
    s->trot = pf + 9 * (size_t)s->nf;
    s->rhs = pf + 18 * (size_t)s->nf;
}

/* Stage 1: Huber-weighted rounds until a round takes no step; stage 2
 * (hard): inliers only, until the inlier set is stable. */
static ptcal_status robust_fit(state *s, ptcal_real tau)
{
    int hard = 0;
    /* the damping carries over between rounds: each starts near the last
     * one's minimum, where Gauss-Newton converges fast */
    s->lambda = LAMBDA_START;
    for (int round = 0; round < 2 * ROUNDS; round++) {
        const ptcal_real sig = errors(s);
        int changed = 0;
        for (int i = 0; i < s->n; i++) {
            const ptcal_real rho = RSQRT(R_(0.5) * s->err[i]);
            const ptcal_real w = !(s->err[i] < SEEN_BELOW) ? 0
                                 : hard                  ? (rho <= tau * sig ? R_(1.0) : 0)
                                 : rho <= HUBER_K * sig  ? R_(1.0)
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
        const ptcal_status st = lm(s);
        if (st != PTCAL_OK || final)
            return st;
        if (hard || s->iterations - it0 <= 2 || round + 1 == ROUNDS)
            hard++;
    }
    return PTCAL_OK;
}

/* The normalised camera q in pixels: fx fy skew cx cy k1 k2 (p), and K. */
static void pixels(const state *s, const ptcal_real *q, ptcal_real p[PTCAL_P_COUNT], ptcal_real k[9])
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
static ptcal_status report(state *s, const ptcal_refine_options *o, unsigned char *inlier, ptcal_refine_result *res)
{
    const ptcal_real s0 = s->s0;
    /* fx fy skew cx cy k1 k2 in pixels (cx, cy offset by the centre) */
    ptcal_real p[PTCAL_P_COUNT], sg[PTCAL_P_COUNT], kk[9];
    pixels(s, s->cam.q, p, kk);
    /* the image corners' radius (at most), normalised */
    const ptcal_real ex = (R_(0.5) * o->width + RFABS(p[PTCAL_P_CX] - s->c0x)) / p[PTCAL_P_FX];
    const ptcal_real ey = (R_(0.5) * o->height + RFABS(p[PTCAL_P_CY] - s->c0y)) / p[PTCAL_P_FY];
    if (!(p[PTCAL_P_FX] > 0) || !(p[PTCAL_P_FY] > 0) || !ptcal__lens_monotonic(p[PTCAL_P_K1], p[PTCAL_P_K2], ex * ex + ey * ey))
        return PTCAL_ERR_NOT_POSDEF;
    /* the undamped reduced system at the solution: its last block's inverse
     * is the intrinsics' covariance (rays and rotations marginalised) */
    s->lambda = 0;
    const ptcal_real cost = pass(s, 0);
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
        match_seen(s, &s->cam, s->rot, s->ray + 3 * i, i, e);
        const int fr[2] = {s->m[i].a, s->m[i].b};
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
static ptcal_status check_observable(state *s, const ptcal_real k0[9], const ptcal_real *h0)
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
static ptcal_status probe(state *s)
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
    return lm(s);
}

/* Distortion biases the linear methods' focal length (+20 % at k1 = -0.1,
 * several times at -0.3), and from too long a focal length the iteration
 * can settle in a false minimum.  With a distortion model, probe starts at
 * shorter focal lengths and keep the one whose errors are smallest (robust
 * scale).  kstart gets the full fit's start: the K where the best probe
 * ended (most of the way already done; the lens starts again from zero),
 * or K0 when no probe ran or none ended.  The first probe starts from
 * check_observable's setup.  PTCAL_OK or PTCAL_ERR_CANCELLED. */
static ptcal_status probe_starts(state *s, const ptcal_real k0[9], const ptcal_real *h0, ptcal_real kstart[9])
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
        const ptcal_real sig = errors(s);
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
    state s;
    s.opt = opt;
    s.m = m;
    s.n = n;
    s.nf = frames;
    carve(&s, work);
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
