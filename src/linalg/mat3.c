/* SPDX-License-Identifier: MIT */
/* 3x3 real matrices and 3-vectors, complex scalars and 3-vectors. */
#include "linalg/linalg_int.h"

void ptcal_mat3_identity(ptcal_real out[9])
{
    for (int i = 0; i < 9; i++)
        out[i] = (i % 4 == 0) ? R_(1.0) : R_(0.0);
}

void ptcal_mat3_mul(const ptcal_real a[9], const ptcal_real b[9], ptcal_real out[9])
{
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            out[3 * r + c] = a[3 * r] * b[c] + a[3 * r + 1] * b[3 + c] + a[3 * r + 2] * b[6 + c];
}

void ptcal_mat3_transpose(const ptcal_real a[9], ptcal_real out[9])
{
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            out[3 * c + r] = a[3 * r + c];
}

ptcal_real ptcal_mat3_det(const ptcal_real a[9])
{
    return a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6]) + a[2] * (a[3] * a[7] - a[4] * a[6]);
}

ptcal_real ptcal_mat3_trace(const ptcal_real a[9]) { return a[0] + a[4] + a[8]; }

ptcal_real ptcal_mat3_norm(const ptcal_real a[9])
{
    ptcal_real s = 0;
    for (int i = 0; i < 9; i++)
        s += a[i] * a[i];
    return RSQRT(s);
}

ptcal_real ptcal__hadamard(const ptcal_real a[9])
{
    ptcal_real p = 1;
    for (int r = 0; r < 3; r++)
        p *= ptcal_vec3_norm(&a[3 * r]);
    return p;
}

int ptcal_mat3_isfinite(const ptcal_real a[9]) { return ptcal__finite9(a); }

ptcal_status ptcal_mat3_inverse(const ptcal_real a[9], ptcal_real out[9])
{
    if (!a || !out)
        return PTCAL_ERR_ARG;
    if (!ptcal_mat3_isfinite(a))
        return PTCAL_ERR_NONFINITE;
    /* column j of the adjugate: the cofactors of row j, the cross product
     * of the other two rows */
    ptcal_real adj[9];
    for (int j = 0; j < 3; j++) {
        const ptcal_real *u = &a[3 * ((j + 1) % 3)], *v = &a[3 * ((j + 2) % 3)];
        adj[j] = u[1] * v[2] - u[2] * v[1];
        adj[3 + j] = u[2] * v[0] - u[0] * v[2];
        adj[6 + j] = u[0] * v[1] - u[1] * v[0];
    }
    ptcal_real det = a[0] * adj[0] + a[1] * adj[3] + a[2] * adj[6];
    if (!(RFABS(det) > RTINY) || !(RFABS(det) > R_(16.0) * PTCAL_REAL_EPSILON * ptcal__hadamard(a)))
        return PTCAL_ERR_SINGULAR;
    for (int i = 0; i < 9; i++)
        out[i] = adj[i] / det;
    return PTCAL_OK;
}

ptcal_real ptcal_vec3_dot(const ptcal_real a[3], const ptcal_real b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

ptcal_real ptcal_vec3_norm(const ptcal_real a[3]) { return RSQRT(ptcal_vec3_dot(a, a)); }

ptcal_complex ptcal_c_mul(ptcal_complex a, ptcal_complex b)
{
    ptcal_complex r = {a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re};
    return r;
}

ptcal_complex ptcal_c_conj(ptcal_complex a)
{
    ptcal_complex r = {a.re, -a.im};
    return r;
}

ptcal_real ptcal_c_abs(ptcal_complex a) { return RHYPOT(a.re, a.im); }

ptcal_real ptcal_cvec3_norm(const ptcal_complex a[3])
{
    ptcal_real s = 0;
    for (int i = 0; i < 3; i++)
        s += a[i].re * a[i].re + a[i].im * a[i].im;
    return RSQRT(s);
}

ptcal_status ptcal__nearest_rotation(const ptcal_real a[9], ptcal_real r[9])
{
    const ptcal_real det = ptcal_mat3_det(a);
    if (!(det > RTINY) || !ptcal__finite9(a))
        return PTCAL_ERR_SINGULAR;
    const ptcal_real sc = R_(1.0) / RCBRT(det);
    for (int pass = 0; pass < 2; pass++) {
        ptcal_real x[9];
        for (int i = 0; i < 9; i++)
            x[i] = a[i] * sc;
        /* Far from orthogonal Bjorck diverges: the second pass first takes
         * scaled Newton steps X <- (z X + X^-T / z) / 2, z = (|X^-1|_F /
         * |X|_F)^(1/2), which reach the polar factor from any nonsingular
         * X, until a step changes X by under 1/4 (singular values then
         * within about 0.05 of 1, where Bjorck converges quadratically) */
        for (int it = 0; pass && it < 60; it++) {
            ptcal_real xi[9], change = 0;
            if (ptcal_mat3_inverse(x, xi) != PTCAL_OK)
                return PTCAL_ERR_SINGULAR;
            const ptcal_real z = RSQRT(ptcal_mat3_norm(xi) / ptcal_mat3_norm(x));
            for (int i = 0; i < 9; i++) {
                const ptcal_real y = R_(0.5) * (z * x[i] + xi[3 * (i % 3) + i / 3] / z);
                change += RFABS(y - x[i]);
                x[i] = y;
            }
            if (change < R_(0.25))
                break;
        }
        /* Bjorck's iteration X <- X (3 I - X^T X) / 2 converges to the polar
         * factor while X is near orthogonal, as rotations up to tens of
         * degrees seen through a K off by tens of percent are; alone on the
         * first pass, so that what it reached before it still gives, bit
         * for bit */
        for (int it = 0; it < 40; it++) {
            ptcal_real xt[9], xtx[9], y[9], change = 0;
            ptcal_mat3_transpose(x, xt);
            ptcal_mat3_mul(xt, x, xtx);
            for (int i = 0; i < 9; i++)
                xtx[i] = R_(0.5) * ((i % 4 == 0 ? R_(3.0) : 0) - xtx[i]);
            ptcal_mat3_mul(x, xtx, y);
            for (int i = 0; i < 9; i++) {
                change += RFABS(y[i] - x[i]);
                x[i] = y[i];
            }
            if (!(change < R_(10.0)))
                break; /* diverging: too far from a rotation */
            if (change < R_(16.0) * PTCAL_REAL_EPSILON) {
                if (!(ptcal_mat3_det(x) > 0))
                    break; /* a singular value went past sqrt 3: a reflection */
                for (int i = 0; i < 9; i++)
                    r[i] = x[i];
                return PTCAL_OK;
            }
        }
    }
    return PTCAL_ERR_SINGULAR; /* numerically singular: Newton did not settle */
}
