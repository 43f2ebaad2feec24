/* SPDX-License-Identifier: MIT */
/* RQ decomposition and the reverse (upper) Cholesky factor of 3x3 matrices. */
#include "linalg/linalg_int.h"

ptcal_status ptcal_rq3(const ptcal_real a[9], ptcal_real r[9], ptcal_real q[9])
{
    if (!a)
        return PTCAL_ERR_ARG;
    if (!ptcal_mat3_isfinite(a))
        return PTCAL_ERR_NONFINITE;
    /* A = R Q  <=>  (J A)^T = Q' R'  with  R = J R'^T J,  Q = J Q'^T. */
    ptcal_real m[9]; /* m = (J A)^T : column c of m = row (2-c) of A */
    for (int i = 0; i < 3; i++)
        for (int c = 0; c < 3; c++)
            m[3 * i + c] = a[3 * (2 - c) + i];
    ptcal_real qq[9], rr[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    ptcal_real scale = ptcal_mat3_norm(a);
    if (!(scale > 0))
        return PTCAL_ERR_SINGULAR;
    /* modified Gram-Schmidt with one re-orthogonalisation pass */
    for (int c = 0; c < 3; c++) {
        ptcal_real v[3] = {m[c], m[3 + c], m[6 + c]};
        for (int pass = 0; pass < 2; pass++)
            for (int k = 0; k < c; k++) {
                ptcal_real d = qq[k] * v[0] + qq[3 + k] * v[1] + qq[6 + k] * v[2];
                rr[3 * k + c] += d;
                v[0] -= d * qq[k];
                v[1] -= d * qq[3 + k];
                v[2] -= d * qq[6 + k];
            }
        ptcal_real n = ptcal_vec3_norm(v);
        if (!(n > R_(16.0) * PTCAL_REAL_EPSILON * scale))
            return PTCAL_ERR_SINGULAR;
        rr[4 * c] = n;
        qq[c] = v[0] / n;
        qq[3 + c] = v[1] / n;
        qq[6 + c] = v[2] / n;
    }
    /* R = J rr^T J ; Q = J qq^T */
    ptcal_real R[9], Q[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            R[3 * i + j] = rr[3 * (2 - j) + (2 - i)];
            Q[3 * i + j] = qq[3 * j + (2 - i)];
        }
    /* rr has a positive diagonal, so R does too. */
    if (r)
        for (int i = 0; i < 9; i++)
            r[i] = (i == 3 || i == 6 || i == 7) ? R_(0.0) : R[i];
    if (q)
        for (int i = 0; i < 9; i++)
            q[i] = Q[i];
    return PTCAL_OK;
}

ptcal_status ptcal_chol_upper3(const ptcal_real c[9], ptcal_real k[9])
{
    if (!c || !k)
        return PTCAL_ERR_ARG;
    if (!ptcal_mat3_isfinite(c))
        return PTCAL_ERR_NONFINITE;
    /* each pivot must stay clear of the rounding of its own diagonal entry */
    const ptcal_real tol = R_(16.0) * PTCAL_REAL_EPSILON;
    if (!(c[8] > 0))
        return PTCAL_ERR_NOT_POSDEF;
    ptcal_real k33 = RSQRT(c[8]);
    ptcal_real k23 = c[5] / k33;
    ptcal_real k13 = c[2] / k33;
    ptcal_real d22 = c[4] - k23 * k23;
    if (!(d22 > tol * RFABS(c[4])))
        return PTCAL_ERR_NOT_POSDEF;
    ptcal_real k22 = RSQRT(d22);
    ptcal_real k12 = (c[1] - k13 * k23) / k22;
    ptcal_real d11 = c[0] - k12 * k12 - k13 * k13;
    if (!(d11 > tol * RFABS(c[0])))
        return PTCAL_ERR_NOT_POSDEF;
    k[0] = RSQRT(d11);
    k[1] = k12;
    k[2] = k13;
    k[3] = 0;
    k[4] = k22;
    k[5] = k23;
    k[6] = 0;
    k[7] = 0;
    k[8] = k33;
    return PTCAL_OK;
}
