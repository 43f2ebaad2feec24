/*
 * Hartley's linear method (seed section 2) in normalised coordinates.
 * For each det-1 homography P the DIAC satisfies P C P^T = C (equivalently
 * the IAC: P^T w P = w).  With C (or w) = sum_j x_j B_j over the basis the
 * constraints select, every P contributes the six independent entries of
 * P S P^T - S (off-diagonal ones weighted sqrt 2, i.e. the Frobenius norm)
 * as homogeneous rows; x is the smallest right singular vector.
 */
#include "internal.h"

int ptcal__hartley(const ptcal_src *src, unsigned constraints, ptcal_real k[9])
{
    ptcal_symbasis sb;
    ptcal__symbasis(constraints, &sb);
    ptcal_lsq ls;
    ptcal_lsq_init(&ls, sb.m);
    for (int i = 0; i < src->n; i++) {
        ptcal_real g[9];
        ptcal_prep pp;
        int st = ptcal__get(src, i, &pp);
        if (st != PTCAL_OK)
            return st;
        if (sb.use_omega)
            ptcal_mat3_transpose(pp.p, g);
        else
            for (int q = 0; q < 9; q++)
                g[q] = pp.p[q];
        /* the six entries of G S G^T - S, Frobenius-weighted */
        for (int e = 0; e < 6; e++) {
            const int r = ptcal__ut_r[e], c = ptcal__ut_c[e];
            ptcal_real row[6];
            for (int j = 0; j < sb.m; j++)
                row[j] = ptcal__basis_congruent(&sb, j, g, r, c) - ptcal__basis_at(&sb, j, r, c);
            st = ptcal_lsq_add(&ls, row, 0, r == c ? R_(1.0) : R_(1.41421356237309505));
            if (st != PTCAL_OK)
                return st;
        }
    }
    ptcal_real x[6], sv[6];
    int st = ptcal_lsq_null(&ls, x, sv);
    if (st != PTCAL_OK)
        return st;
    if (sb.m >= 2 && !(sv[sb.m - 2] > ptcal__gap_tol() * sv[0]))
        return PTCAL_ERR_DEGENERATE;
    return ptcal__k_from_sym(&sb, x, constraints, k);
}
