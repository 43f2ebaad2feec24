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
PTCAL_INLINE int cholesky(const ptcal_real *m, int n, ptcal_real shift, ptcal_real *l)
{
    PTCAL_UNROLL
    for (int i = 0; i < n; i++) {
        PTCAL_UNROLL
        for (int j = 0; j <= i; j++) {
            ptcal_real s = m[i * n + j] + (i == j ? shift : 0);
            PTCAL_UNROLL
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
    }
    return 1;
}

/* x <- (L L^T)^{-1} x and y <- (L L^T)^{-1} y together (two independent
 * chains: the second costs little extra latency). */
PTCAL_INLINE void solve2(const ptcal_real *l, int n, ptcal_real *x, ptcal_real *y)
{
    PTCAL_UNROLL
    for (int i = 0; i < n; i++) {
        ptcal_real s = x[i], t = y[i];
        PTCAL_UNROLL
        for (int k = 0; k < i; k++) {
            s -= l[i * n + k] * x[k];
            t -= l[i * n + k] * y[k];
        }
        x[i] = s * l[i * n + i];
        y[i] = t * l[i * n + i];
    }
    PTCAL_UNROLL
    for (int i = n - 1; i >= 0; i--) {
        ptcal_real s = x[i], t = y[i];
        PTCAL_UNROLL
        for (int k = i + 1; k < n; k++) {
            s -= l[k * n + i] * x[k];
            t -= l[k * n + i] * y[k];
        }
        x[i] = s * l[i * n + i];
        y[i] = t * l[i * n + i];
    }
}

/* Scale v to unit length; 0 if it vanished or overflowed. */
PTCAL_INLINE int unit(ptcal_real *v, int n)
{
    ptcal_real nn = 0;
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        nn += v[i] * v[i];
    if (!(nn > 0) || !ptcal_isfinite_r(nn))
        return 0;
    nn = R_(1.0) / RSQRT(nn);
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        v[i] *= nn;
    return 1;
}

/* y <- y - (y . x) x for unit x. */
PTCAL_INLINE void deflate(ptcal_real *y, const ptcal_real *x, int n)
{
    ptcal_real d = 0;
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        d += y[i] * x[i];
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        y[i] -= d * x[i];
}

#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
#define SHIFT R_(1e-6)
#define CONVERGED R_(1e-6)
#else
#define SHIFT R_(1e-13)
#define CONVERGED R_(1e-14)
#endif

/* Inverse iteration for the null vector x, and alongside it (same
 * triangular sweeps) for the next eigenvector y kept orthogonal to x: its
 * Rayleigh quotient estimates the second-smallest eigenvalue (an upper
 * estimate that is tight when that eigenvalue is small, the case it
 * guards). */
PTCAL_INLINE int psd_null_n(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *ratio)
{
    ptcal_real z = 0, tr = 0;
    PTCAL_UNROLL
    for (int i = 0; i < n * n; i++)
        z += m[i] - m[i];
    if (z != z)
        return PTCAL_ERR_NONFINITE;
    PTCAL_UNROLL
    for (int i = 0; i < n; i++)
        tr += m[i * n + i];
    if (!(tr > 0))
        return PTCAL_ERR_DEGENERATE;
    /* factor m + shift I (a larger shift if rounding left m indefinite) */
    ptcal_real l[NMAX * NMAX], shift = SHIFT * tr;
    PTCAL_UNROLL
    for (int i = 0; i < n * n; i++)
        l[i] = 0;
    int ok = 0;
    for (int t = 0; t < 6 && !ok; t++, shift *= 100)
        ok = cholesky(m, n, shift, l);
    if (!ok)
        return PTCAL_ERR_DEGENERATE;
    /* start vectors with no special alignment; stop once a step no longer
     * turns x (y gets at least two steps) */
    ptcal_real y[NMAX], prev[NMAX];
    PTCAL_UNROLL
    for (int i = 0; i < n; i++) {
        x[i] = prev[i] = R_(1.0) + R_(0.37) * (ptcal_real)i;
        y[i] = (i & 1) ? R_(1.0) : R_(-0.6);
    }
    int ygood = n >= 2;
    for (int it = 0; it < 8; it++) {
        PTCAL_UNROLL
        for (int i = 0; i < n; i++)
            prev[i] = x[i];
        solve2(l, n, x, y);
        if (!unit(x, n))
            return PTCAL_ERR_DEGENERATE;
        if (ygood) {
            deflate(y, x, n);
            ygood = unit(y, n);
        }
        ptcal_real d = 0;
        PTCAL_UNROLL
        for (int i = 0; i < n; i++)
            d += prev[i] * x[i];
        if (it > 0 && RFABS(d) > R_(1.0) - CONVERGED)
            break;
    }
    if (ratio) {
        *ratio = 0;
        if (ygood) {
            deflate(y, x, n);
            ptcal_real r = 0, yy = 0;
            PTCAL_UNROLL
            for (int i = 0; i < n; i++) {
                ptcal_real s = 0;
                PTCAL_UNROLL
                for (int j = 0; j < n; j++)
                    s += m[i * n + j] * y[j];
                r += y[i] * s;
                yy += y[i] * y[i];
            }
            *ratio = yy > 0 ? r / (yy * tr) : 0;
        }
    }
    return PTCAL_OK;
}

int ptcal_psd_null(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *ratio)
{
    if (!m || !x || n < 1 || n > NMAX)
        return PTCAL_ERR_ARG;
#if PTCAL_SPEED
    /* the sizes of the linear calibration methods, unrolled */
    switch (n) {
    case 6: return psd_null_n(m, 6, x, ratio);
    case 5: return psd_null_n(m, 5, x, ratio);
    case 4: return psd_null_n(m, 4, x, ratio);
    default: break;
    }
#endif
    return psd_null_n(m, n, x, ratio);
}
