/*
 * Null vector of a small symmetric positive semi-definite matrix (the normal
 * matrix A^T A of a homogeneous least-squares problem) by inverse iteration
 * on its Cholesky factor.  The linear methods accumulate A^T A directly --
 * a few dozen multiply-adds per homography instead of Givens rotations and a
 * Jacobi SVD -- and this recovers the smallest eigenvector and an estimate of
 * the second-smallest eigenvalue (the uniqueness gap) in a few hundred flops.
 */
#include "internal.h"

#define NMAX 9

/* Cholesky of m + shift I into lower-triangular l (its diagonal holds the
 * pivots' reciprocals); 0 on a non-positive pivot. */
static int cholesky(const ptcal_real *m, int n, ptcal_real shift, ptcal_real *l)
{
    for (int i = 0; i < n; i++)
        for (int j = 0; j <= i; j++) {
            ptcal_real s = m[i * n + j] + (i == j ? shift : 0);
            for (int k = 0; k < j; k++)
                s -= l[i * n + k] * l[j * n + k];
            if (i == j) {
                if (!(s > 0))
                    return 0;
                l[i * n + i] = R_(1.0) / RSQRT(s); /* the reciprocal of the pivot */
            } else {
                l[i * n + j] = s * l[j * n + j];
            }
        }
    return 1;
}

/* x <- (L L^T)^{-1} x, then normalise; returns 0 if x vanished. */
static int inv_step(const ptcal_real *l, int n, ptcal_real *x)
{
    for (int i = 0; i < n; i++) {
        ptcal_real s = x[i];
        for (int k = 0; k < i; k++)
            s -= l[i * n + k] * x[k];
        x[i] = s * l[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        ptcal_real s = x[i];
        for (int k = i + 1; k < n; k++)
            s -= l[k * n + i] * x[k];
        x[i] = s * l[i * n + i];
    }
    ptcal_real nn = 0;
    for (int i = 0; i < n; i++)
        nn += x[i] * x[i];
    if (!(nn > 0) || !ptcal_isfinite_r(nn))
        return 0;
    nn = R_(1.0) / RSQRT(nn);
    for (int i = 0; i < n; i++)
        x[i] *= nn;
    return 1;
}

static ptcal_real rayleigh(const ptcal_real *m, int n, const ptcal_real *x)
{
    ptcal_real r = 0;
    for (int i = 0; i < n; i++) {
        ptcal_real s = 0;
        for (int j = 0; j < n; j++)
            s += m[i * n + j] * x[j];
        r += x[i] * s;
    }
    return r;
}

#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
#define SHIFT R_(1e-6)
#define CONVERGED R_(1e-6)
#else
#define SHIFT R_(1e-13)
#define CONVERGED R_(1e-14)
#endif

int ptcal_psd_null(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *ratio)
{
    if (!m || !x || n < 1 || n > NMAX)
        return PTCAL_ERR_ARG;
    ptcal_real z = 0;
    for (int i = 0; i < n * n; i++)
        z += m[i] - m[i];
    if (z != z)
        return PTCAL_ERR_NONFINITE;
    ptcal_real tr = 0;
    for (int i = 0; i < n; i++)
        tr += m[i * n + i];
    if (!(tr > 0))
        return PTCAL_ERR_DEGENERATE;
    /* factor m + shift I (a larger shift if rounding left m indefinite) */
    ptcal_real l[NMAX * NMAX], shift = SHIFT * tr;
    int ok = 0;
    for (int t = 0; t < 6 && !ok; t++, shift *= 100)
        ok = cholesky(m, n, shift, l);
    if (!ok)
        return PTCAL_ERR_DEGENERATE;
    /* inverse iteration from a vector with no special alignment; stop once
     * a step no longer turns it */
    for (int i = 0; i < n; i++)
        x[i] = R_(1.0) + R_(0.37) * (ptcal_real)i;
    ptcal_real prev[NMAX];
    for (int it = 0; it < 8; it++) {
        for (int i = 0; i < n; i++)
            prev[i] = x[i];
        if (!inv_step(l, n, x))
            return PTCAL_ERR_DEGENERATE;
        ptcal_real d = 0;
        for (int i = 0; i < n; i++)
            d += prev[i] * x[i];
        if (it > 0 && RFABS(d) > R_(1.0) - CONVERGED)
            break;
    }
    if (ratio) {
        /* second-smallest eigenvalue: the same inverse iteration kept
         * orthogonal to x, then its Rayleigh quotient (an upper estimate
         * that is tight when the eigenvalue is small, the case it guards) */
        ptcal_real y[NMAX];
        *ratio = 0;
        if (n >= 2) {
            for (int i = 0; i < n; i++)
                y[i] = (i & 1) ? R_(1.0) : R_(-0.6);
            int good = 1;
            for (int it = 0; it < 2 && good; it++) {
                ptcal_real d = 0;
                for (int i = 0; i < n; i++)
                    d += y[i] * x[i];
                for (int i = 0; i < n; i++)
                    y[i] -= d * x[i];
                good = inv_step(l, n, y);
            }
            if (good) {
                ptcal_real d = 0;
                for (int i = 0; i < n; i++)
                    d += y[i] * x[i];
                for (int i = 0; i < n; i++)
                    y[i] -= d * x[i];
                ptcal_real yy = 0;
                for (int i = 0; i < n; i++)
                    yy += y[i] * y[i];
                *ratio = yy > 0 ? rayleigh(m, n, y) / (yy * tr) : 0;
            }
        }
    }
    return PTCAL_OK;
}
