/* SPDX-License-Identifier: MIT */
/*
 * Hartley's linear method (seed section 2) in normalised coordinates.
 * For each det-1 homography P the DIAC satisfies P C P^T = C (equivalently
 * the IAC: P^T w P = w).  Every P contributes the six independent entries of
 * P S P^T - S (off-diagonal ones weighted sqrt 2: the Frobenius norm) as
 * homogeneous rows in the six entries of S; they are accumulated into a
 * fixed 6 x 6 normal matrix, which the constraints' basis (S = sum x_j B_j,
 * each B_j a sum of unit entries) reduces to m x m at the end.  x is the
 * smallest eigenvector of the reduced matrix.
 */
#include "calib/calib_int.h"

/* Upper-triangle index 0..5 -> (row, column): 00 01 02 11 12 22 (as
 * arithmetic where the loops unroll, so it folds to constants). */
#if PTCAL_SPEED
#define UT_R(u) ((u) < 3 ? 0 : ((u) < 5 ? 1 : 2))
#define UT_C(u) ((u) < 3 ? (u) : ((u) < 5 ? (u)-2 : 2))
#else
#define UT_R(u) ptcal__ut_r[u]
#define UT_C(u) ptcal__ut_c[u]
#endif

/* The six rows of P E_u P^T - E_u over the unit symmetric matrices E_u,
 * upper-triangle order (00, 01, 02, 11, 12, 22), the off-diagonal
 * equations scaled by sqrt 2 (the Frobenius norm). */
PTCAL_SHAPED_FN void rows(const ptcal_real g[9], ptcal_real (*row)[6])
{
    PTCAL_UNROLL
    for (int e = 0; e < 6; e++) {
        const int r = UT_R(e), c = UT_C(e);
        const ptcal_real w = (r == c) ? R_(1.0) : R_(1.4142135623730951);
        PTCAL_UNROLL
        for (int u = 0; u < 6; u++) {
            const int a = UT_R(u), b = UT_C(u);
            ptcal_real v = g[3 * r + a] * g[3 * c + b];
            if (a != b)
                v += g[3 * r + b] * g[3 * c + a];
            row[e][u] = w * (v - (u == e));
        }
    }
}

/* n6 += R^T R for the nr rows R (both triangles): each entry one sum over
 * the rows, then stores (no read-modify-write chains through memory). */
PTCAL_SHAPED_FN void accumulate(const ptcal_real (*row)[6], int nr, ptcal_real n6[36])
{
    PTCAL_UNROLL
    for (int a = 0; a < 6; a++) {
        PTCAL_UNROLL
        for (int b = a; b < 6; b++) {
            ptcal_real v = 0;
            PTCAL_UNROLL
            for (int e = 0; e < nr; e++)
                v += row[e][a] * row[e][b];
            n6[6 * a + b] += v;
            if (b != a)
                n6[6 * b + a] += v;
        }
    }
}

/* The normal matrix of all the homographies in the full basis (both
 * triangles) into n6.  pairs = 1 (speed builds) prepares two at a time and
 * leaves *clear = 0 if one of them was not a clear rotation (the caller then
 * starts over with pairs = 0). */
static ptcal_status normal_matrix(ptcal_src *src, const ptcal_symbasis *sb, int pairs, ptcal_real n6[36], int *clear)
{
#if !PTCAL_SPEED
    (void)pairs; /* one at a time only */
#endif
    for (int i = 0; i < 36; i++)
        n6[i] = 0;
    *clear = 1;
    for (int i = 0; i < src->n;) {
        ptcal_prep pp[PTCAL_LANES];
        int nb = 1;
#if PTCAL_SPEED
        int cl = 1;
        if (pairs && i + 1 < src->n && ptcal__get_pair(src, i, pp, &cl)) {
            nb = 2;
            *clear &= cl;
        } else
#endif
        {
            const ptcal_status st = ptcal__get(src, i, &pp[0]);
            if (st != PTCAL_OK)
                return st;
        }
        ptcal_real rw[6 * PTCAL_LANES][6];
        for (int l = 0; l < nb; l++) {
            if (sb->use_omega) {
                ptcal_real g[9];
                ptcal_mat3_transpose(pp[l].p, g);
                rows(g, &rw[6 * l]);
            } else {
                rows(pp[l].p, &rw[6 * l]);
            }
        }
#if PTCAL_SPEED
        if (nb == 2)
            accumulate((const ptcal_real(*)[6])rw, 12, n6); /* constant row counts: unrolled copies */
        else
#endif
            accumulate((const ptcal_real(*)[6])rw, 6, n6);
        i += nb;
    }
    return PTCAL_OK;
}

static ptcal_status solve_reduced(const ptcal_symbasis *sb, const ptcal_real n6[36], unsigned constraints,
                                  ptcal_real k[9])
{
    /* reduce: N_m[a][b] = sum over the unit terms of B_a and B_b (the full
     * basis is the identity) */
    const int m = sb->m;
    if (m == 6)
        return ptcal__solve_sym(sb, n6, constraints, k);
    ptcal_real nrm[36];
    for (int a = 0; a < m; a++)
        for (int b = 0; b < m; b++) {
            ptcal_real v = 0;
            for (int ta = 0; ta < 2; ta++) {
                const unsigned char u = ta ? sb->term2[a] : sb->term1[a];
                for (int tb = 0; tb < 2 && u <= 5; tb++) {
                    const unsigned char w = tb ? sb->term2[b] : sb->term1[b];
                    if (w <= 5)
                        v += n6[6 * u + w];
                }
            }
            nrm[a * m + b] = v;
        }
    return ptcal__solve_sym(sb, nrm, constraints, k);
}

ptcal_status ptcal__hartley(ptcal_src *src, unsigned constraints, ptcal_real k[9])
{
    ptcal_symbasis sb;
    ptcal__symbasis(constraints, &sb);
    ptcal_real n6[36];
    int clear;
    ptcal_status st = normal_matrix(src, &sb, PTCAL_SPEED, n6, &clear);
    if (st != PTCAL_OK)
        return st;
    st = solve_reduced(&sb, n6, constraints, k);
#if PTCAL_SPEED
    if (!clear) {
        /* a pair was not clearly made of rotations: start over one by
         * one, through the full decomposition's classification */
        ptcal__src_reset(src);
        st = normal_matrix(src, &sb, 0, n6, &clear);
        if (st == PTCAL_OK)
            st = solve_reduced(&sb, n6, constraints, k);
    }
#endif
    return st;
}
