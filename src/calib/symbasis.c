/* SPDX-License-Identifier: MIT */
/* The symmetric unknowns the linear methods solve for (DIAC C = K K^T, or
 * the IAC under zero skew), their bases under the constraints, and K from
 * a solved coefficient vector. */
#include "calib/calib_int.h"

const unsigned char ptcal__ut_r[6] = {0, 0, 0, 1, 1, 2}, ptcal__ut_c[6] = {0, 1, 2, 1, 2, 2};

enum { U00, U01, U02, U11, U12, U22, UNONE = 255 };

static void add_basis(ptcal_symbasis *sb, unsigned char t1, unsigned char t2)
{
    sb->term1[sb->m] = t1;
    sb->term2[sb->m] = t2;
    sb->m++;
}

void ptcal__symbasis(unsigned constraints, ptcal_symbasis *sb)
{
    const int pp = (constraints & PTCAL_KNOWN_PP) != 0;
    const int sq = (constraints & PTCAL_SQUARE_PIXEL) != 0;
    const int zs = sq || (constraints & PTCAL_ZERO_SKEW) != 0;
    sb->m = 0;
    if (!zs) {
        /* DIAC C = K K^T; with the principal point at the origin C13 = C23 = 0 */
        sb->use_omega = 0;
        add_basis(sb, U00, UNONE);
        add_basis(sb, U01, UNONE);
        if (!pp)
            add_basis(sb, U02, UNONE);
        add_basis(sb, U11, UNONE);
        if (!pp)
            add_basis(sb, U12, UNONE);
        add_basis(sb, U22, UNONE);
    } else {
        /* IAC omega = K^-T K^-1: zero skew <=> w12 = 0; square: w11 = w22;
         * principal point at the origin (zero skew): w13 = w23 = 0 */
        sb->use_omega = 1;
        if (sq) {
            add_basis(sb, U00, U11);
        } else {
            add_basis(sb, U00, UNONE);
            add_basis(sb, U11, UNONE);
        }
        if (!pp) {
            add_basis(sb, U02, UNONE);
            add_basis(sb, U12, UNONE);
        }
        add_basis(sb, U22, UNONE);
    }
}

ptcal_status ptcal__solve_sym(const ptcal_symbasis *sb, const ptcal_real *nrm, unsigned constraints, ptcal_real k[9])
{
    ptcal_real x[6], gap;
    const ptcal_status st = ptcal__psd_null_ata(nrm, sb->m, x, &gap);
    if (st != PTCAL_OK)
        return st;
    if (sb->m >= 2 && !(gap > ptcal__gap_tol()))
        return PTCAL_ERR_DEGENERATE;
    return ptcal__k_from_sym(sb, x, constraints, k);
}

/* C = K K^T (up to scale) from the solved basis coefficients x, with
 * C33 > 0; PTCAL_ERR_NOT_POSDEF when the IAC cannot be inverted. */
static ptcal_status diac_from_sym(const ptcal_symbasis *sb, const ptcal_real *x, ptcal_real c[9])
{
#if PTCAL_SPEED
    if (sb->m == 6) { /* the full DIAC basis: C is x's symmetric matrix */
        const ptcal_real sg = x[5] < 0 ? R_(-1.0) : R_(1.0);
        c[0] = sg * x[0];
        c[1] = c[3] = sg * x[1];
        c[2] = c[6] = sg * x[2];
        c[4] = sg * x[3];
        c[5] = c[7] = sg * x[4];
        c[8] = sg * x[5];
        return PTCAL_OK;
    }
#endif
    ptcal_real s[9] = {0};
    for (int j = 0; j < sb->m; j++)
        for (int t = 0; t < 2; t++) {
            unsigned char u = t ? sb->term2[j] : sb->term1[j];
            if (u > 5)
                continue;
            int a = ptcal__ut_r[u], b = ptcal__ut_c[u];
            s[3 * a + b] += x[j];
            if (a != b)
                s[3 * b + a] += x[j];
        }
    if (sb->use_omega) {
        if (ptcal_mat3_inverse(s, c) != PTCAL_OK)
            return PTCAL_ERR_NOT_POSDEF;
    } else {
        for (int i = 0; i < 9; i++)
            c[i] = s[i];
    }
    if (c[8] < 0)
        for (int i = 0; i < 9; i++)
            c[i] = -c[i];
    return PTCAL_OK;
}

ptcal_status ptcal__k_from_sym(const ptcal_symbasis *sb, const ptcal_real *x, unsigned constraints, ptcal_real k[9])
{
    ptcal_real c[9];
    if (diac_from_sym(sb, x, c) != PTCAL_OK)
        return PTCAL_ERR_NOT_POSDEF;
    ptcal_real kk[9];
#if PTCAL_SPEED
    /* ptcal_chol_upper3 of c / c33 written out: the factor comes with
     * K33 = 1, one division and two square roots on the chain (same tests) */
    if (!ptcal__finite9(c) || !(c[8] > 0))
        return ptcal__finite9(c) ? PTCAL_ERR_NOT_POSDEF : PTCAL_ERR_NONFINITE;
    const ptcal_real r = R_(1.0) / c[8], tol = R_(16.0) * PTCAL_REAL_EPSILON;
    const ptcal_real k23 = c[5] * r, k13 = c[2] * r, c4 = c[4] * r, c0 = c[0] * r;
    const ptcal_real d22 = c4 - k23 * k23;
    if (!(d22 > tol * RFABS(c4)))
        return PTCAL_ERR_NOT_POSDEF;
    const ptcal_real k22 = RSQRT(d22), k12 = (c[1] * r - k13 * k23) / k22;
    const ptcal_real d11 = c0 - k12 * k12 - k13 * k13;
    if (!(d11 > tol * RFABS(c0)))
        return PTCAL_ERR_NOT_POSDEF;
    kk[0] = RSQRT(d11);
    kk[1] = k12;
    kk[2] = k13;
    kk[3] = kk[6] = kk[7] = 0;
    kk[4] = k22;
    kk[5] = k23;
    kk[8] = 1;
#else
    const ptcal_status st = ptcal_chol_upper3(c, kk);
    if (st != PTCAL_OK)
        return st;
    for (int i = 0; i < 9; i++)
        kk[i] /= kk[8];
#endif
    /* The parametrisation already imposes the constraints; clear the
     * rounding residue so they hold exactly. */
    if (constraints & (PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL))
        kk[1] = 0;
    if (constraints & PTCAL_SQUARE_PIXEL)
        kk[0] = kk[4] = R_(0.5) * (kk[0] + kk[4]);
    if (constraints & PTCAL_KNOWN_PP)
        kk[2] = kk[5] = 0;
    if (!ptcal_mat3_isfinite(kk) || !(kk[0] > 0) || !(kk[4] > 0))
        return PTCAL_ERR_NOT_POSDEF;
    for (int i = 0; i < 9; i++)
        k[i] = kk[i];
    return PTCAL_OK;
}
