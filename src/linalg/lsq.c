/* SPDX-License-Identifier: MIT */
/*
 * Small dense least squares: a streaming Givens QR of [A | b] and an exact
 * bound-constrained solve by enumeration of active sets.
 */
#include "linalg/linalg_int.h"

#define LS_STRIDE (PTCAL_LSQ_MAX + 1)

ptcal_status ptcal_lsq_init(ptcal_lsq *ls, int n)
{
    if (!ls || n < 1 || n > PTCAL_LSQ_MAX)
        return PTCAL_ERR_ARG;
    ls->n = n;
    ls->rows = 0;
    for (int i = 0; i < LS_STRIDE * LS_STRIDE; i++)
        ls->r[i] = 0;
    return PTCAL_OK;
}

ptcal_status ptcal_lsq_add(ptcal_lsq *ls, const ptcal_real *a, ptcal_real b, ptcal_real w)
{
    if (!ls || !a || ls->n < 1 || ls->n > PTCAL_LSQ_MAX)
        return PTCAL_ERR_ARG;
    const int n = ls->n;
    ptcal_real row[LS_STRIDE];
    for (int j = 0; j < n; j++)
        row[j] = w * a[j];
    row[n] = w * b;
    for (int j = 0; j <= n; j++)
        if (!ptcal_isfinite_r(row[j]))
            return PTCAL_ERR_NONFINITE;
    for (int k = 0; k <= n; k++) {
        if (row[k] == 0)
            continue;
        ptcal_real *rk = &ls->r[LS_STRIDE * k];
        ptcal_real h = RHYPOT(rk[k], row[k]);
        ptcal_real c = rk[k] / h, s = row[k] / h;
        for (int j = k; j <= n; j++) {
            ptcal_real t = c * rk[j] + s * row[j];
            row[j] = -s * rk[j] + c * row[j];
            rk[j] = t;
        }
        row[k] = 0;
    }
    ls->rows++;
    return PTCAL_OK;
}

static ptcal_real default_rcond(void)
{
#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
    return R_(1e-4);
#else
    return R_(1e-9);
#endif
}

/* Minimise ||R[:, F] x_F - (R[:, n] - R[:, S] lower_S)|| over the free set F
 * (S = fixed): the free columns of the triangular factor plus the adjusted
 * right-hand side are re-triangularised by Givens rotations in one small
 * copy, then back-substituted.  PTCAL_OK with x (all n entries) and *res
 * filled, or PTCAL_ERR_DEGENERATE when the free columns are rank-deficient
 * (a pivot below rcond times the largest). */
static PTCAL_NOINLINE ptcal_status solve_face(const ptcal_lsq *ls, unsigned fixed, const ptcal_real *lower,
                                              ptcal_real rcond, ptcal_real *x, ptcal_real *res)
{
    const int n = ls->n, m = n + 1;
    int free_idx[PTCAL_LSQ_MAX], nf = 0;
    for (int j = 0; j < n; j++) {
        if (fixed & (1u << j))
            x[j] = lower[j];
        else
            free_idx[nf++] = j;
    }
    const int w = nf + 1; /* columns: free unknowns, then the rhs */
    ptcal_real t[LS_STRIDE * LS_STRIDE];
    for (int i = 0; i < m; i++) {
        const ptcal_real *ri = &ls->r[LS_STRIDE * i];
        ptcal_real rhs = ri[n];
        for (int j = 0; j < n; j++)
            if (fixed & (1u << j))
                rhs -= ri[j] * lower[j];
        for (int k = 0; k < nf; k++)
            t[i * w + k] = ri[free_idx[k]];
        t[i * w + nf] = rhs;
    }
    for (int k = 0; k < nf; k++)
        for (int i = k + 1; i < m; i++) {
            ptcal_real y = t[i * w + k];
            if (y == 0)
                continue;
            ptcal_real xk = t[k * w + k], h = RHYPOT(xk, y), c = xk / h, sn = y / h;
            for (int j = k; j < w; j++) {
                ptcal_real a = t[k * w + j], b = t[i * w + j];
                t[k * w + j] = c * a + sn * b;
                t[i * w + j] = -sn * a + c * b;
            }
        }
    ptcal_real dmax = 0;
    for (int k = 0; k < nf; k++)
        if (RFABS(t[k * w + k]) > dmax)
            dmax = RFABS(t[k * w + k]);
    for (int k = 0; k < nf; k++)
        if (!(RFABS(t[k * w + k]) > rcond * dmax))
            return PTCAL_ERR_DEGENERATE;
    for (int k = nf - 1; k >= 0; k--) {
        ptcal_real v = t[k * w + nf];
        for (int j = k + 1; j < nf; j++)
            v -= t[k * w + j] * x[free_idx[j]];
        x[free_idx[k]] = v / t[k * w + k];
    }
    ptcal_real rr = 0;
    for (int i = nf; i < m; i++)
        rr += t[i * w + nf] * t[i * w + nf];
    *res = RSQRT(rr);
    return PTCAL_OK;
}

ptcal_status ptcal_lsq_solve(const ptcal_lsq *ls, unsigned bounded, const ptcal_real *lower, ptcal_real rcond,
                             ptcal_real *x, ptcal_real *resid, unsigned *active)
{
    if (!ls || !x || ls->n < 1 || ls->n > PTCAL_LSQ_MAX)
        return PTCAL_ERR_ARG;
    const int n = ls->n;
    bounded &= (1u << n) - 1u;
    if (bounded && !lower)
        return PTCAL_ERR_ARG;
    if (rcond <= 0)
        rcond = default_rcond();
    ptcal_real cand[PTCAL_LSQ_MAX], best[PTCAL_LSQ_MAX], res, best_res = 0;
    unsigned best_set = 0;
    int have = 0;
    if (solve_face(ls, 0, lower, rcond, cand, &res) != PTCAL_OK)
        return PTCAL_ERR_DEGENERATE;
    /* every subset of the bounded unknowns, the empty one first */
    unsigned sub = 0;
    do {
        if (sub == 0 || solve_face(ls, sub, lower, rcond, cand, &res) == PTCAL_OK) {
            int feasible = 1;
            for (int j = 0; j < n; j++)
                if ((bounded & (1u << j)) && !(sub & (1u << j)) && cand[j] < lower[j])
                    feasible = 0;
            if (feasible && (!have || res < best_res)) {
                have = 1;
                best_res = res;
                best_set = sub;
                for (int j = 0; j < n; j++)
                    best[j] = cand[j];
            }
        }
        sub = (sub - bounded) & bounded;
    } while (sub != 0);
    if (!have)
        return PTCAL_ERR_DEGENERATE; /* unreachable: the all-fixed face is feasible */
    for (int j = 0; j < n; j++)
        x[j] = best[j];
    if (resid)
        *resid = best_res;
    if (active)
        *active = best_set;
    return PTCAL_OK;
}
