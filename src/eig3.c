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
 * Newton's method, and each eigenvector is the largest cross product of two
 * rows of (B - lambda I), then refined by one step of inverse iteration.
 */
#include "internal.h"

static ptcal_complex cplx(ptcal_real re, ptcal_real im)
{
    ptcal_complex c = {re, im};
    return c;
}

/* Null vector of the complex 3x3 matrix m (row-major) from the best pair of
 * rows; returns the squared norm of the chosen cross product. */
static ptcal_real null_vector(const ptcal_complex m[9], ptcal_complex v[3])
{
    static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    ptcal_real best = -1;
    for (int k = 0; k < 3; k++) {
        ptcal_complex c[3];
        ptcal_cvec3_cross(&m[3 * pairs[k][0]], &m[3 * pairs[k][1]], c);
        ptcal_real n = ptcal_cvec3_norm(c);
        if (n > best) {
            best = n;
            v[0] = c[0];
            v[1] = c[1];
            v[2] = c[2];
        }
    }
    return best;
}

/* Solve the complex 3x3 system m x = b by Gaussian elimination with partial
 * pivoting; returns 0 when a pivot vanishes. */
static int csolve3(ptcal_complex m[9], ptcal_complex b[3], ptcal_complex x[3])
{
    int perm[3] = {0, 1, 2};
    for (int c = 0; c < 3; c++) {
        int p = c;
        ptcal_real best = ptcal_c_abs(m[3 * perm[c] + c]);
        for (int r = c + 1; r < 3; r++) {
            ptcal_real a = ptcal_c_abs(m[3 * perm[r] + c]);
            if (a > best) {
                best = a;
                p = r;
            }
        }
        if (!(best > 0))
            return 0;
        int t = perm[c];
        perm[c] = perm[p];
        perm[p] = t;
        ptcal_complex piv = m[3 * perm[c] + c];
        for (int r = c + 1; r < 3; r++) {
            ptcal_complex f = ptcal_c_div(m[3 * perm[r] + c], piv);
            for (int k = c; k < 3; k++)
                m[3 * perm[r] + k] = ptcal_c_sub(m[3 * perm[r] + k], ptcal_c_mul(f, m[3 * perm[c] + k]));
            b[perm[r]] = ptcal_c_sub(b[perm[r]], ptcal_c_mul(f, b[perm[c]]));
        }
    }
    for (int c = 2; c >= 0; c--) {
        ptcal_complex s = b[perm[c]];
        for (int k = c + 1; k < 3; k++)
            s = ptcal_c_sub(s, ptcal_c_mul(m[3 * perm[c] + k], x[k]));
        x[c] = ptcal_c_div(s, m[3 * perm[c] + c]);
    }
    return 1;
}

static void normalise_phase(ptcal_complex v[3])
{
    int big = 0;
    ptcal_real bm = -1;
    for (int i = 0; i < 3; i++) {
        ptcal_real a = ptcal_c_abs(v[i]);
        if (a > bm) {
            bm = a;
            big = i;
        }
    }
    /* multiply by conj(v[big]) / |v[big]|, then scale to unit norm */
    ptcal_complex ph = cplx(v[big].re / bm, -v[big].im / bm);
    ptcal_real n = 0;
    for (int i = 0; i < 3; i++) {
        v[i] = ptcal_c_mul(v[i], ph);
        n += v[i].re * v[i].re + v[i].im * v[i].im;
    }
    n = RSQRT(n);
    for (int i = 0; i < 3; i++) {
        v[i].re /= n;
        v[i].im /= n;
    }
    v[big].im = 0;
}

/* Eigenvector of the (shifted, scaled) real matrix b for eigenvalue z. */
static int eigvec(const ptcal_real b[9], ptcal_complex z, ptcal_complex v[3])
{
    ptcal_complex m[9];
    for (int i = 0; i < 9; i++)
        m[i] = cplx(b[i], 0);
    for (int i = 0; i < 3; i++)
        m[4 * i] = ptcal_c_sub(m[4 * i], z);
    ptcal_real n = null_vector(m, v);
    /* b has unit norm, so rows of m are O(1): a cross product this small
     * means m has rank < 2 (a repeated eigenvalue with a 2-D eigenspace). */
    if (!(n > R_(1e3) * PTCAL_REAL_EPSILON))
        return 0;
    normalise_phase(v);
    /* One step of inverse iteration with a shift just off z. */
    ptcal_real d = R_(16.0) * PTCAL_REAL_EPSILON * (R_(1.0) + ptcal_c_abs(z));
    ptcal_complex zs = cplx(z.re + d, z.im);
    for (int i = 0; i < 9; i++)
        m[i] = cplx(b[i], 0);
    for (int i = 0; i < 3; i++)
        m[4 * i] = ptcal_c_sub(m[4 * i], zs);
    ptcal_complex rhs[3] = {v[0], v[1], v[2]}, x[3];
    if (csolve3(m, rhs, x)) {
        ptcal_real xn = ptcal_cvec3_norm(x);
        if (xn > 0 && ptcal_isfinite_r(xn)) {
            v[0] = x[0];
            v[1] = x[1];
            v[2] = x[2];
            normalise_phase(v);
        }
    }
    return 1;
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

int ptcal_eig3(const ptcal_real a[9], ptcal_eigen3 *out)
{
    if (!a || !out)
        return PTCAL_ERR_ARG;
    if (!ptcal_mat3_isfinite(a))
        return PTCAL_ERR_NONFINITE;
    ptcal_real mu = ptcal_mat3_trace(a) / R_(3.0);
    ptcal_real b[9];
    for (int i = 0; i < 9; i++)
        b[i] = a[i];
    b[0] -= mu;
    b[4] -= mu;
    b[8] -= mu;
    ptcal_real sb = ptcal_mat3_norm(b), sa = ptcal_mat3_norm(a);
    if (!(sb > R_(8.0) * PTCAL_REAL_EPSILON * sa) || !(sb > RTINY))
        return PTCAL_ERR_DEGENERATE; /* a multiple of the identity */
    for (int i = 0; i < 9; i++)
        b[i] /= sb;
    /* det(l I - b) = l^3 + p l + q  (tr b = 0) */
    ptcal_real p = (b[0] * b[4] - b[1] * b[3]) + (b[0] * b[8] - b[2] * b[6]) +
                   (b[4] * b[8] - b[5] * b[7]);
    ptcal_real q = -ptcal_mat3_det(b);
    ptcal_real h = q / R_(2.0), t = p / R_(3.0);
    ptcal_real disc = h * h + t * t * t;
    ptcal_eigen3 e;
    if (disc > 0) {
        ptcal_real sq = RSQRT(disc);
        ptcal_real w = (h > 0) ? -h - sq : -h + sq; /* |w| = |h| + sq: no cancellation */
        ptcal_real u = RCBRT(w);
        ptcal_real r = (u != 0) ? u - t / u : 0;
        r = newton_cubic(r, p, q);
        ptcal_real c = p + r * r;
        ptcal_real im2 = c - r * r / R_(4.0);
        ptcal_real im = im2 > 0 ? RSQRT(im2) : 0;
        e.n_real = 1;
        e.value[0] = cplx(r, 0);
        e.value[1] = cplx(-r / R_(2.0), -im);
        e.value[2] = cplx(-r / R_(2.0), im);
        if (!eigvec(b, e.value[0], e.vector[0]))
            return PTCAL_ERR_DEGENERATE;
        for (int i = 0; i < 3; i++)
            e.vector[0][i].im = 0; /* real eigenvalue, real vector */
        if (!eigvec(b, e.value[1], e.vector[1]))
            return PTCAL_ERR_DEGENERATE;
        for (int i = 0; i < 3; i++)
            e.vector[2][i] = ptcal_c_conj(e.vector[1][i]);
    } else {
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
        /* sort descending */
        for (int i = 0; i < 2; i++)
            for (int j = i + 1; j < 3; j++)
                if (r[j] > r[i]) {
                    ptcal_real tmp = r[i];
                    r[i] = r[j];
                    r[j] = tmp;
                }
        e.n_real = 3;
        for (int k = 0; k < 3; k++) {
            e.value[k] = cplx(r[k], 0);
            if (!eigvec(b, e.value[k], e.vector[k]))
                return PTCAL_ERR_DEGENERATE;
            for (int i = 0; i < 3; i++)
                e.vector[k][i].im = 0;
        }
    }
    for (int k = 0; k < 3; k++) {
        e.value[k].re = mu + sb * e.value[k].re;
        e.value[k].im = sb * e.value[k].im;
    }
    *out = e;
    return PTCAL_OK;
}
