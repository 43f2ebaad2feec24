/* SPDX-License-Identifier: MIT */
/* The refinement's Levenberg-Marquardt fit: each match linearised, its ray
 * eliminated (Schur complement) into the reduced system [rotations |
 * intrinsics], the damped step from the block Cholesky and the trial, with
 * each ray updated by back substitution; and the robust scale of the
 * errors. */
#include "refine/state.h"

#include <string.h>
#ifdef PTCAL_DEBUG_REFINE
#include <stdio.h>
#define DBG(...) fprintf(stderr, __VA_ARGS__)
#else
#define DBG(...) ((void)0)
#endif

/* median |e| / sigma of a match's error after its ray is fitted (chi with
 * two degrees of freedom, scaled by 1/sqrt 2): sqrt(ln 2) */
#define MEDIAN_TO_SIGMA R_(0.8325546)
/* The robust scale never goes below this (normalised units): exact data
 * leaves only rounding, which is no scale to judge outliers by. */
#define SIGMA_FLOOR (R_(1000.0) * PTCAL_REAL_EPSILON)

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
int ptcal__refine_seen(const ptcal__rstate *s, const ptcal__cam *cam, const ptcal_real *rot, const ptcal_real *d, int i,
                       ptcal_real e[4])
{
    const ptcal_match *mm = &s->m[i];
    const int *fr = &mm->a;         /* a b */
    const ptcal_real *xy = &mm->xa; /* xa ya xb yb */
    for (int o = 0; o < 2; o++) {
        const ptcal_real u = ptcal__nu(s, xy[2 * o]), v = ptcal__nv(s, xy[2 * o + 1]);
        if (!ptcal__observe(cam, fr[o] ? rot + 9 * fr[o] : 0, d, 0, u, v, e + 2 * o, 0, 0, 0))
            return 0;
    }
    return 1;
}

/* One match linearised at the current parameters, in its own compact
 * columns: [w_a 3 | w_b 3 | c na] (w_a absent for the reference), each a
 * 4-row column of the Jacobian (a rotation's rows of the other frame zero)
 * with the reduced system's index.  Then the ray block: U = J_d^T W J_d
 * (damped) and its inverse, g_d, and per column E = J^T W J_d and g. */
typedef struct local {
    int n;                                 /* columns */
    int gl[6 + PTCAL_P_COUNT];             /* their reduced-system indices */
    ptcal_real z[4 * (6 + PTCAL_P_COUNT)]; /* column c at 4 c */
    ptcal_real gt[6 + PTCAL_P_COUNT];
    /* the match's LC_CACHE reals: U^-1 ([0 1; 1 2]), g_d, then E (two a
     * column), which the step's back substitution reads again */
    ptcal_real *ui;
    ptcal_real e[4];
} local;

/* Match i's columns in the reduced system, in local's order; their count. */
static int columns(const ptcal__rstate *s, int i, int *gl)
{
    const int *fr = &s->m[i].a; /* a b */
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
static ptcal_status linearise(const ptcal__rstate *s, int i, ptcal_real w, local *lc)
{
    const ptcal_match *mm = &s->m[i];
    const ptcal_real *d = s->ray + 3 * i;
    const int *fr = &mm->a;         /* a b */
    const ptcal_real *xy = &mm->xa; /* xa ya xb yb */
    ptcal_real uv[4];
    for (int k = 0; k < 4; k++)
        uv[k] = k & 1 ? ptcal__nv(s, xy[k]) : ptcal__nu(s, xy[k]);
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
ptcal_real ptcal__refine_pass(ptcal__rstate *s, const ptcal_real *dt)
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
        if (!ptcal__refine_seen(s, &s->tcam, s->trot, td, i, e))
            return -1;
        cost += w * sq4(e);
    }
    if (!dt)
        for (int i = 0; i < nt; i++)
            a[(size_t)i * (size_t)nt + (size_t)i] *= R_(1.0) + s->lambda;
    return cost;
}

/* Take the trial: its camera, rotations and rays become the current ones. */
static void accept(ptcal__rstate *s)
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
ptcal_status ptcal__refine_lm(ptcal__rstate *s)
{
    const int nt = s->sys.n;
    int fails = 0;
    while (s->iterations < s->max_iterations) {
        if (s->opt->cancel && s->opt->cancel(s->opt->cancel_user))
            return PTCAL_ERR_CANCELLED;
        const ptcal_real cost = ptcal__refine_pass(s, 0);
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
            const ptcal_real tc = ptcal__refine_pass(s, dt);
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
ptcal_real ptcal__refine_errors(ptcal__rstate *s)
{
    ptcal_real lo = 0, hi = 0;
    int k = 0;
    for (int i = 0; i < s->n; i++) {
        ptcal_real e[4];
        /* a weight of -1: out of the probe's subset, left out */
        s->err[i] = s->w[i] >= 0 && ptcal__refine_seen(s, &s->cam, s->rot, s->ray + 3 * i, i, e) ? sq4(e) : PTCAL__BIG;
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
