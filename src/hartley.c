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
#include "internal.h"

/* Rows of P E_u P^T - E_u over the unit symmetric matrices E_u, upper-
 * triangle order (00, 01, 02, 11, 12, 22), accumulated into n6 (upper). */
PTCAL_INLINE void accumulate(const ptcal_real g[9], ptcal_real n6[36])
{
    PTCAL_UNROLL
    for (int e = 0; e < 6; e++) {
        const int r = e < 3 ? 0 : (e < 5 ? 1 : 2);
        const int c = e < 3 ? e : (e < 5 ? e - 2 : 2);
        const ptcal_real *gr = &g[3 * r], *gc = &g[3 * c];
        ptcal_real row[6] = {gr[0] * gc[0],
                             gr[0] * gc[1] + gr[1] * gc[0],
                             gr[0] * gc[2] + gr[2] * gc[0],
                             gr[1] * gc[1],
                             gr[1] * gc[2] + gr[2] * gc[1],
                             gr[2] * gc[2]};
        row[e] -= 1;
        const ptcal_real w2 = (r == c) ? R_(1.0) : R_(2.0);
        PTCAL_UNROLL
        for (int a = 0; a < 6; a++) {
            const ptcal_real wa = w2 * row[a];
            ptcal_real *na = &n6[6 * a];
            PTCAL_UNROLL
            for (int b = a; b < 6; b++)
                na[b] += wa * row[b];
        }
    }
}

int ptcal__hartley(ptcal_src *src, unsigned constraints, ptcal_real k[9])
{
    ptcal_symbasis sb;
    ptcal__symbasis(constraints, &sb);
    ptcal_real n6[36] = {0};
    for (int i = 0; i < src->n;) {
        ptcal_prep pp[PTCAL_LANES];
        int nb = 1;
#if PTCAL_SPEED
        if (i + 1 < src->n && ptcal__get_pair(src, i, pp))
            nb = 2;
        else
#endif
        {
            int st = ptcal__get(src, i, &pp[0]);
            if (st != PTCAL_OK)
                return st;
        }
        for (int l = 0; l < nb; l++) {
            if (sb.use_omega) {
                ptcal_real g[9];
                ptcal_mat3_transpose(pp[l].p, g);
                accumulate(g, n6);
            } else {
                accumulate(pp[l].p, n6);
            }
        }
        i += nb;
    }
    /* reduce: N_m[a][b] = sum over the unit terms of B_a and B_b (for
     * the full basis, just the symmetric copy) */
    const int m = sb.m;
    ptcal_real nrm[36];
#if PTCAL_SPEED
    if (m == 6) {
        for (int a = 0; a < 6; a++)
            for (int b = a; b < 6; b++)
                nrm[a * 6 + b] = nrm[b * 6 + a] = n6[6 * a + b];
        return ptcal__solve_sym(&sb, nrm, constraints, k);
    }
#endif
    for (int a = 0; a < m; a++)
        for (int b = a; b < m; b++) {
            ptcal_real v = 0;
            for (int ta = 0; ta < 2; ta++) {
                unsigned char u = ta ? sb.term2[a] : sb.term1[a];
                if (u > 5)
                    continue;
                for (int tb = 0; tb < 2; tb++) {
                    unsigned char w = tb ? sb.term2[b] : sb.term1[b];
                    if (w > 5)
                        continue;
                    v += u <= w ? n6[6 * u + w] : n6[6 * w + u];
                }
            }
            nrm[a * m + b] = nrm[b * m + a] = v;
        }
    return ptcal__solve_sym(&sb, nrm, constraints, k);
}
