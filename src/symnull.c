/*
 * Null vector of a small symmetric positive semi-definite matrix (the normal
 * matrix A^T A of a homogeneous least-squares problem) by inverse iteration
 * on its Cholesky factor.  The linear methods accumulate A^T A directly --
 * a few dozen multiply-adds per homography instead of Givens rotations and a
 * Jacobi SVD -- and this recovers the smallest eigenvector and an estimate of
 * the second-smallest eigenvalue (the uniqueness gap) in a few hundred flops.
 */
#include "internal.h"

#define NMAX 6

/* Cholesky of m + shift I into lower-triangular l; 0 on a non-positive pivot. */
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
                l[i * n + i] = RSQRT(s);
            } else {
                l[i * n + j] = s / l[j * n + j];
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
        x[i] = s / l[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        ptcal_real s = x[i];
        for (int k = i + 1; k < n; k++)
            s -= l[k * n + i] * x[k];
        x[i] = s / l[i * n + i];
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

/* Smallest eigenvector of m (n x n, both triangles filled) from start x. */
static int smallest(const ptcal_real *m, int n, ptcal_real tr, ptcal_real *x)
{
    ptcal_real l[NMAX * NMAX];
#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
    ptcal_real shift = R_(1e-6) * tr;
#else
    ptcal_real shift = R_(1e-13) * tr;
#endif
    int ok = 0;
    for (int t = 0; t < 6 && !ok; t++, shift *= 100)
        ok = cholesky(m, n, shift, l);
    if (!ok)
        return 0;
    for (int it = 0; it < 4; it++)
        if (!inv_step(l, n, x))
            return 0;
    return 1;
}

int ptcal__psd_null(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *ratio)
{
    ptcal_real tr = 0;
    for (int i = 0; i < n; i++)
        tr += m[i * n + i];
    if (!(tr > 0) || !ptcal_isfinite_r(tr))
        return PTCAL_ERR_DEGENERATE;
    /* start: a fixed vector with no special alignment to any basis */
    for (int i = 0; i < n; i++)
        x[i] = R_(1.0) + R_(0.37) * (ptcal_real)i;
    if (!smallest(m, n, tr, x))
        return PTCAL_ERR_DEGENERATE;
    if (ratio) {
        /* deflate: lift the found direction to the top of the spectrum */
        ptcal_real d[NMAX * NMAX], y[NMAX];
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++)
                d[i * n + j] = m[i * n + j] + tr * x[i] * x[j];
        for (int i = 0; i < n; i++)
            y[i] = (i & 1) ? R_(1.0) : R_(-0.6);
        ptcal_real dot = 0;
        for (int i = 0; i < n; i++)
            dot += y[i] * x[i];
        for (int i = 0; i < n; i++)
            y[i] -= dot * x[i];
        if (n < 2 || !smallest(d, n, tr, y))
            *ratio = 0;
        else
            *ratio = rayleigh(d, n, y) / tr;
    }
    return PTCAL_OK;
}
