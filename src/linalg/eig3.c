/* SPDX-License-Identifier: MIT */
/*
 * Eigen-decomposition of a real 3x3 matrix.
 *
 * The matrix is first shifted by its mean eigenvalue tr/3 and scaled to unit
 * Frobenius norm: for a rotation-induced homography at a small angle the
 * three eigenvalues cluster at 1, and after the shift they are O(theta)
 * apart relative to the shifted matrix, so the characteristic cubic and the
 * eigenvector cross products keep their relative accuracy.  The depressed
 * cubic is solved by Cardano's formula without cancellation (one real root)
 * or the trigonometric form (three real roots), the roots are polished by
 * Newton's method, and each eigenvector is the best-conditioned column of a
 * product of shifted matrices (Cayley-Hamilton): real arithmetic only.
 */
#include "linalg/linalg_int.h"

static ptcal_complex cplx(ptcal_real re, ptcal_real im)
{
    ptcal_complex c = {re, im};
    return c;
}

/* Squared magnitude. */
static ptcal_real cabs2(ptcal_complex a) { return a.re * a.re + a.im * a.im; }

/* Scale v to unit Hermitian norm with its largest component real positive. */
static void normalise_phase(ptcal_complex v[3])
{
    int big = 0;
    ptcal_real b2 = cabs2(v[0]);
    for (int i = 1; i < 3; i++)
        if (cabs2(v[i]) > b2) {
            b2 = cabs2(v[i]);
            big = i;
        }
    ptcal_real n2 = cabs2(v[0]) + cabs2(v[1]) + cabs2(v[2]);
    /* multiply by conj(v[big]) / (|v[big]| |v|) */
    ptcal_real f = R_(1.0) / RSQRT(b2 * n2);
    ptcal_complex ph = cplx(v[big].re * f, -v[big].im * f);
    for (int i = 0; i < 3; i++)
        v[i] = ptcal_c_mul(v[i], ph);
    v[big].im = 0;
}

/* m = (b - z1 I)(b - z2 I) for real shifts; out = m */
static void shifted_product(const ptcal_real b[9], ptcal_real z1, ptcal_real z2, ptcal_real out[9])
{
    ptcal_real x[9], y[9];
    for (int i = 0; i < 9; i++)
        x[i] = y[i] = b[i];
    for (int i = 0; i < 3; i++) {
        x[4 * i] -= z1;
        y[4 * i] -= z2;
    }
    ptcal_mat3_mul(x, y, out);
}

/* Index of the column of m with the largest norm; its squared norm. */
static int best_column(const ptcal_real m[9], ptcal_real *n2)
{
    int best = 0;
    ptcal_real bn = -1;
    for (int c = 0; c < 3; c++) {
        ptcal_real v = m[c] * m[c] + m[3 + c] * m[3 + c] + m[6 + c] * m[6 + c];
        if (v > bn) {
            bn = v;
            best = c;
        }
    }
    *n2 = bn;
    return best;
}

/* Real eigenvalue r of unit-norm b with the other two eigenvalues z2, z3
 * (a conjugate pair a +- ib, or two reals): the columns of
 * (b - z2 I)(b - z3 I) all lie along r's eigenvector (Cayley-Hamilton), and
 * the largest one is the best conditioned.  PTCAL_ERR_DEGENERATE when the
 * product has no column clear of rounding (a repeated eigenvalue). */
static ptcal_status real_vector(const ptcal_real b[9], ptcal_real a, ptcal_real im, ptcal_real re2, int pair,
                                ptcal_complex v[3])
{
    ptcal_real m[9];
    if (pair) {
        /* (b - aI)^2 + im^2 I */
        shifted_product(b, a, a, m);
        for (int i = 0; i < 3; i++)
            m[4 * i] += im * im;
    } else {
        shifted_product(b, a, re2, m);
    }
    ptcal_real n2;
    int c = best_column(m, &n2);
    if (!(n2 > R_(1e6) * PTCAL_REAL_EPSILON * PTCAL_REAL_EPSILON))
        return PTCAL_ERR_DEGENERATE;
    ptcal_real f = R_(1.0) / RSQRT(n2);
    ptcal_real sg = 1;
    int big = 0;
    for (int i = 1; i < 3; i++)
        if (RFABS(m[3 * i + c]) > RFABS(m[3 * big + c]))
            big = i;
    if (m[3 * big + c] < 0)
        sg = -1;
    for (int i = 0; i < 3; i++)
        v[i] = cplx(sg * f * m[3 * i + c], 0);
    return PTCAL_OK;
}

static ptcal_real newton_cubic(ptcal_real x, ptcal_real p, ptcal_real q)
{
    for (int it = 0; it < 3; it++) {
        ptcal_real f = (x * x + p) * x + q;
        ptcal_real df = R_(3.0) * x * x + p;
        if (df == 0)
            break;
        ptcal_real nx = x - f / df;
        if (!ptcal_isfinite_r(nx))
            break;
        x = nx;
    }
    return x;
}

/* The vector for mu = a - i im (a = -r / 2) of unit-norm b with real
 * eigenvalue r: the columns of (b - conj(mu) I)(b - r I) lie in mu's
 * eigenspace (the factor b - r I removes the real eigenvector, b - conj(mu) I
 * the conjugate one); column j is that of m1 - i im m2 below. */
static ptcal_status pair_vector(const ptcal_real b[9], ptcal_real r, ptcal_real im, ptcal_complex v[3])
{
    ptcal_real m1[9], m2[9];
    const ptcal_real ar = -r / R_(2.0);
    shifted_product(b, ar, r, m1); /* (b - a I)(b - r I) */
    for (int i = 0; i < 9; i++)
        m2[i] = b[i];
    for (int i = 0; i < 3; i++)
        m2[4 * i] -= r; /* b - r I */
    int best = 0;
    ptcal_real bn = -1;
    for (int c = 0; c < 3; c++) {
        ptcal_real w = 0;
        for (int i = 0; i < 3; i++)
            w += m1[3 * i + c] * m1[3 * i + c] + im * im * m2[3 * i + c] * m2[3 * i + c];
        if (w > bn) {
            bn = w;
            best = c;
        }
    }
    if (!(bn > R_(1e6) * PTCAL_REAL_EPSILON * PTCAL_REAL_EPSILON))
        return PTCAL_ERR_DEGENERATE;
    for (int i = 0; i < 3; i++)
        v[i] = cplx(m1[3 * i + best], -im * m2[3 * i + best]);
    normalise_phase(v);
    return PTCAL_OK;
}

/* One real root and a complex pair of l^3 + p l + q (disc = h^2 + t^3 > 0,
 * h = q / 2, t = p / 3): Cardano's formula without cancellation. */
static ptcal_status eig_pair(const ptcal_real b[9], ptcal_real p, ptcal_real q, ptcal_real h, ptcal_real t,
                             ptcal_real disc, int pair_vectors, ptcal_eigen3 *e)
{
    ptcal_real sq = RSQRT(disc);
    ptcal_real w = (h > 0) ? -h - sq : -h + sq; /* |w| = |h| + sq: no cancellation */
    ptcal_real u = ptcal__cbrt(w);
    ptcal_real r = (u != 0) ? u - t / u : 0;
    r = newton_cubic(r, p, q);
    ptcal_real c = p + r * r;
    ptcal_real im2 = c - r * r / R_(4.0);
    ptcal_real im = im2 > 0 ? RSQRT(im2) : 0;
    e->n_real = 1;
    e->value[0] = cplx(r, 0);
    e->value[1] = cplx(-r / R_(2.0), -im);
    e->value[2] = cplx(-r / R_(2.0), im);
    if (!(im > 0) || real_vector(b, -r / R_(2.0), im, 0, 1, e->vector[0]) != PTCAL_OK)
        return PTCAL_ERR_DEGENERATE;
    if (pair_vectors) {
        if (pair_vector(b, r, im, e->vector[1]) != PTCAL_OK)
            return PTCAL_ERR_DEGENERATE;
    } else {
        for (int i = 0; i < 3; i++)
            e->vector[1][i] = cplx(0, 0);
    }
    for (int i = 0; i < 3; i++)
        e->vector[2][i] = ptcal_c_conj(e->vector[1][i]);
    return PTCAL_OK;
}

/* Three real roots of l^3 + p l + q (disc <= 0): the trigonometric form,
 * sorted descending. */
static ptcal_status eig_real3(const ptcal_real b[9], ptcal_real p, ptcal_real q, ptcal_real h, ptcal_real t,
                              ptcal_eigen3 *e)
{
    ptcal_real r[3];
    if (t >= 0) {
        r[0] = r[1] = r[2] = 0; /* p = q = 0: triple root (nilpotent b) */
    } else {
        ptcal_real m = R_(2.0) * RSQRT(-t);
        ptcal_real arg = -h / (-t * RSQRT(-t));
        if (arg > 1)
            arg = 1;
        if (arg < -1)
            arg = -1;
        ptcal_real phi = RACOS(arg) / R_(3.0);
        for (int k = 0; k < 3; k++)
            r[k] = newton_cubic(m * RCOS(phi - R_(2.0) * RPI * (ptcal_real)k / R_(3.0)), p, q);
    }
    for (int i = 0; i < 2; i++)
        for (int j = i + 1; j < 3; j++)
            if (r[j] > r[i]) {
                ptcal_real tmp = r[i];
                r[i] = r[j];
                r[j] = tmp;
            }
    e->n_real = 3;
    for (int k = 0; k < 3; k++) {
        e->value[k] = cplx(r[k], 0);
        if (real_vector(b, r[(k + 1) % 3], 0, r[(k + 2) % 3], 0, e->vector[k]) != PTCAL_OK)
            return PTCAL_ERR_DEGENERATE;
    }
    return PTCAL_OK;
}

ptcal_status ptcal_eig3(const ptcal_real a[9], ptcal_eigen3 *out) { return ptcal__eig3(a, out, 1); }

ptcal_status ptcal__eig3(const ptcal_real a[9], ptcal_eigen3 *out, int pair_vectors)
{
    if (!a || !out)
        return PTCAL_ERR_ARG;
    if (!ptcal__finite9(a))
        return PTCAL_ERR_NONFINITE;
    ptcal_real mu = ptcal_mat3_trace(a) / R_(3.0);
    ptcal_real b[9];
    for (int i = 0; i < 9; i++)
        b[i] = a[i];
    b[0] -= mu;
    b[4] -= mu;
    b[8] -= mu;
    ptcal_real sb2 = 0;
    for (int i = 0; i < 9; i++)
        sb2 += b[i] * b[i];
    const ptcal_real sa2 = sb2 + R_(3.0) * mu * mu; /* ||a||^2 = ||b||^2 + 3 mu^2 */
    if (!(sb2 > R_(64.0) * PTCAL_REAL_EPSILON * PTCAL_REAL_EPSILON * sa2) || !(sb2 > RTINY))
        return PTCAL_ERR_DEGENERATE; /* a multiple of the identity */
    const ptcal_real sb = RSQRT(sb2), isb = R_(1.0) / sb;
    for (int i = 0; i < 9; i++)
        b[i] *= isb;
    /* det(l I - b) = l^3 + p l + q  (tr b = 0) */
    ptcal_real p = (b[0] * b[4] - b[1] * b[3]) + (b[0] * b[8] - b[2] * b[6]) + (b[4] * b[8] - b[5] * b[7]);
    ptcal_real q = -ptcal_mat3_det(b);
    ptcal_real h = q / R_(2.0), t = p / R_(3.0);
    ptcal_real disc = h * h + t * t * t;
    ptcal_eigen3 e;
    const ptcal_status st = disc > 0 ? eig_pair(b, p, q, h, t, disc, pair_vectors, &e) : eig_real3(b, p, q, h, t, &e);
    if (st != PTCAL_OK)
        return st;
    for (int k = 0; k < 3; k++) {
        e.value[k].re = mu + sb * e.value[k].re;
        e.value[k].im = sb * e.value[k].im;
    }
    *out = e;
    return PTCAL_OK;
}
