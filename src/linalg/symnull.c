/* SPDX-License-Identifier: MIT */
/*
 * Null vector of a small symmetric positive semi-definite matrix (the normal
 * matrix A^T A of a homogeneous least-squares problem) by inverse iteration
 * on its L D L^T factors.  The linear methods accumulate A^T A directly --
 * a few dozen multiply-adds per homography instead of Givens rotations and a
 * Jacobi SVD -- and this recovers the smallest eigenvector and an estimate of
 * the second-smallest eigenvalue (the uniqueness gap) in a few hundred flops.
 * L D L^T rather than Cholesky: no square root on the pivot chain, and unit
 * triangular sweeps.
 */
#include "linalg/linalg_int.h"

#define NMAX 9

/* m + shift I = L D L^T: l holds L's strict lower part (row-major, unit
 * diagonal implied) and, in its strict upper part, W = L D transposed
 * (l[k][i] = L[i][k] D[k], k < i); d holds the reciprocals of D.
 * PTCAL_ERR_NOT_POSDEF on a non-positive pivot.  Each sum ends with the newest pivot's term, so the
 * dependency chain from one pivot to the next is one division and a few
 * multiply-adds. */
PTCAL_SHAPED_FN ptcal_status ldlt(const ptcal_real *m, int n, ptcal_real shift, ptcal_real *l, ptcal_real *d)
{
    PTCAL_UNROLL
    for (int j = 0; j < n; j++) {
        ptcal_real piv = m[j * n + j] + shift;
        PTCAL_UNROLL
        for (int k = 0; k < j; k++) /* W_jk L_jk = W_jk^2 / D_k: the square is ready before 1 / D_k */
            piv -= (l[k * n + j] * l[k * n + j]) * d[k];
        if (!(piv > 0))
            return PTCAL_ERR_NOT_POSDEF;
        const ptcal_real r = R_(1.0) / piv;
        d[j] = r;
        PTCAL_UNROLL
        for (int i = j + 1; i < n; i++) {
            ptcal_real s = m[i * n + j];
            PTCAL_UNROLL
            for (int k = 0; k < j; k++)
                s -= l[k * n + i] * l[j * n + k];
            l[j * n + i] = s;
            l[i * n + j] = s * r;
        }
    }
    return PTCAL_OK;
}

/* x <- (L D L^T)^{-1} x and y <- (L D L^T)^{-1} y together (two independent
 * chains: the second costs little extra latency). */
PTCAL_SHAPED_FN void solve2(const ptcal_real *l, const ptcal_real *d, int n, ptcal_real *x, ptcal_real *y)
{
    PTCAL_UNROLL
    for (int i = 1; i < n; i++) {
        ptcal_real s = x[i], t = y[i];
        PTCAL_UNROLL
        for (int k = 0; k < i; k++) {
            s -= l[i * n + k] * x[k];
            t -= l[i * n + k] * y[k];
        }
        x[i] = s;
        y[i] = t;
    }
    PTCAL_UNROLL
    for (int i = 0; i < n; i++) {
        x[i] *= d[i];
        y[i] *= d[i];
    }
    PTCAL_UNROLL
    for (int i = n - 2; i >= 0; i--) {
        ptcal_real s = x[i], t = y[i];
        PTCAL_UNROLL
        for (int k = i + 1; k < n; k++) {
            s -= l[k * n + i] * x[k];
            t -= l[k * n + i] * y[k];
        }
        x[i] = s;
        y[i] = t;
    }
}

PTCAL_SHAPED_FN ptcal_real dot(const ptcal_real *a, const ptcal_real *b, int n)
{
#if !PTCAL_SPEED
    ptcal_real s = 0;
    for (int i = 0; i < n; i++)
        s += a[i] * b[i];
    return s;
#else
    /* two partial sums: half the dependent additions */
    ptcal_real s0 = 0, s1 = 0;
    PTCAL_UNROLL
    for (int i = 0; i + 1 < n; i += 2) {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
    }
    if (n & 1)
        s0 += a[n - 1] * b[n - 1];
    return s0 + s1;
#endif
}

/* 1 / |v|, or 0 if v vanished or overflowed. */
PTCAL_SHAPED_FN ptcal_real inv_norm(const ptcal_real *v, int n)
{
    const ptcal_real nn = dot(v, v, n);
    return nn > 0 && ptcal_isfinite_r(nn) ? R_(1.0) / RSQRT(nn) : 0;
}

/* Scale v to unit length; PTCAL_ERR_DEGENERATE if it vanished or
 * overflowed. */
PTCAL_SHAPED_FN ptcal_status unit(ptcal_real *v, int n)
{
    const ptcal_real f = inv_norm(v, n);
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        v[i] *= f;
    return f > 0 ? PTCAL_OK : PTCAL_ERR_DEGENERATE;
}

/* y <- y - (y . x) x / xx, xx = x . x. */
PTCAL_SHAPED_FN void deflate(ptcal_real *y, const ptcal_real *x, int n, ptcal_real xx)
{
    const ptcal_real c = dot(y, x, n) / xx;
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        y[i] -= c * x[i];
}

#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
#define SHIFT R_(1e-6)
#define CONVERGED R_(1e-6)
#else
#define SHIFT R_(1e-13)
#define CONVERGED R_(1e-14)
#endif

/* Inverse iteration for the null vector x, and alongside it (same
 * triangular sweeps) for the next eigenvector y kept orthogonal to x, whose
 * growth per sweep estimates the second-smallest eigenvalue (an upper
 * estimate that is tight when that eigenvalue is small, the case it
 * guards). */
#if PTCAL_SPEED && !defined(__clang__)
/* every entry of the arrays below is written before it is read (the
 * factorisation fills what the sweeps use); the unrolled copies hide that
 * from GCC's -Wmaybe-uninitialized */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
/* checked = 0: m is a sum of outer products A^T A computed by the caller, so
 * a finite trace bounds every entry (Cauchy-Schwarz) and one test serves. */
PTCAL_SHAPED_FN ptcal_status psd_null_n(const ptcal_real *m, int n, ptcal_real *xout, ptcal_real *ratio, int checked)
{
    ptcal_real x[NMAX]; /* local: the sweeps keep it in registers */
    ptcal_real z = 0, tr = 0;
    if (checked) {
        PTCAL_UNROLL
        for (int i = 0; i < n * n; i++)
            z += m[i] - m[i]; /* NaN if any entry is inf or NaN */
    }
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        tr += m[i * n + i];
    if (z != z || !ptcal_isfinite_r(tr))
        return PTCAL_ERR_NONFINITE;
    if (!(tr > 0))
        return PTCAL_ERR_DEGENERATE;
    /* factor m + shift I (a larger shift if rounding left m indefinite) */
    ptcal_real l[NMAX * NMAX], dr[NMAX], shift = SHIFT * tr;
    ptcal_status st = ldlt(m, n, shift, l, dr);
    for (int t = 0; t < 5 && st != PTCAL_OK; t++) {
        shift *= 100;
        st = ldlt(m, n, shift, l, dr);
    }
    if (st != PTCAL_OK)
        return PTCAL_ERR_DEGENERATE;
    /* Start vectors with no special alignment; stop once a step no longer
     * turns x (y gets at least two steps).  Each new iterate is scaled by
     * the reciprocal norm of the one it came from, which is computed while
     * the sweeps run, so no square root sits on the iteration's chain; the
     * turn is tested on squares.  y, unit and orthogonal to x before each
     * sweep, comes out as (m + shift I)^{-1} y less its x part: 1 / |y| is
     * then an upper estimate of the second-smallest eigenvalue plus the
     * shift, tight when that eigenvalue is small (the case it guards). */
    ptcal_real y[NMAX], prev[NMAX];
    PTCAL_UNROLL
    for (int i = 0; i < n; i++) {
        x[i] = R_(1.0) + R_(0.37) * (ptcal_real)i;
        y[i] = (i & 1) ? R_(1.0) : R_(-0.6);
    }
    int ygood = n >= 2;
    const ptcal_real keep = (R_(1.0) - CONVERGED) * (R_(1.0) - CONVERGED);
    for (int it = 0; it < 8; it++) {
        const ptcal_real sx = inv_norm(x, n), sy = ygood ? inv_norm(y, n) : 0;
        if (!(sx > 0))
            return PTCAL_ERR_DEGENERATE;
        ygood = sy > 0;
        PTCAL_UNROLL
        for (int i = 0; i < n; i++)
            prev[i] = x[i] * sx;
        solve2(l, dr, n, x, y);
        PTCAL_UNROLL
        for (int i = 0; i < n; i++) {
            x[i] *= sx;
            y[i] *= sy;
        }
        const ptcal_real xx = dot(x, x, n), d = dot(prev, x, n);
        if (ygood)
            deflate(y, x, n, xx);
        if (it > 0 && d * d > keep * xx)
            break;
    }
    if (unit(x, n) != PTCAL_OK)
        return PTCAL_ERR_DEGENERATE;
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        xout[i] = x[i];
    if (ratio) {
        const ptcal_real yy = ygood ? dot(y, y, n) : 0;
        *ratio = yy > 0 && ptcal_isfinite_r(yy) ? (R_(1.0) / RSQRT(yy) - shift) / tr : 0;
    }
    return PTCAL_OK;
}
#if PTCAL_SPEED && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

static ptcal_status psd_null(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *ratio, int checked)
{
    if (!m || !x || n < 1 || n > NMAX)
        return PTCAL_ERR_ARG;
#if PTCAL_SPEED
    /* the sizes of the linear calibration methods, unrolled */
    switch (n) {
    case 6: return psd_null_n(m, 6, x, ratio, checked);
    case 5: return psd_null_n(m, 5, x, ratio, checked);
    case 4: return psd_null_n(m, 4, x, ratio, checked);
    default: break;
    }
#endif
    return psd_null_n(m, n, x, ratio, checked);
}

ptcal_status ptcal_psd_null(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *gap)
{
    return psd_null(m, n, x, gap, 1);
}

ptcal_status ptcal__psd_null_ata(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *ratio)
{
    return psd_null(m, n, x, ratio, 0);
}
