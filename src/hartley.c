/*
 * Hartley's linear method (seed section 2) in normalised coordinates.
 * For each det-1 homography P the DIAC satisfies P C P^T = C (equivalently
 * the IAC: P^T w P = w).  With C (or w) = sum_j x_j B_j over the basis the
 * constraints select, every P contributes the six independent entries of
 * P S P^T - S (off-diagonal ones weighted sqrt 2, i.e. the Frobenius norm)
 * as homogeneous rows; x is the smallest right singular vector.
 */
#include "internal.h"

/* Rows of the upper triangle of a symmetric residual, Frobenius-weighted. */
static const int ut_r[6] = {0, 0, 0, 1, 1, 2}, ut_c[6] = {0, 1, 2, 1, 2, 2};

int ptcal__hartley(const ptcal_src *src, unsigned constraints, ptcal_real k[9])
{
    ptcal_symbasis sb;
    ptcal__symbasis(constraints, &sb);
    ptcal_lsq ls;
    ptcal_lsq_init(&ls, sb.m);
    for (int i = 0; i < src->n; i++) {
        ptcal_real g[9], gt[9], col[6][9];
        ptcal_prep pp;
        int st = ptcal__get(src, i, &pp);
        if (st != PTCAL_OK)
            return st;
        if (sb.use_omega) {
            ptcal_mat3_transpose(pp.p, g);
        } else {
            for (int q = 0; q < 9; q++)
                g[q] = pp.p[q];
        }
        ptcal_mat3_transpose(g, gt);
        for (int j = 0; j < sb.m; j++) {
            ptcal_real t[9];
            ptcal_mat3_mul(g, sb.b[j], t);
            ptcal_mat3_mul(t, gt, col[j]);
            for (int q = 0; q < 9; q++)
                col[j][q] -= sb.b[j][q];
        }
        for (int e = 0; e < 6; e++) {
            ptcal_real row[6];
            int idx = 3 * ut_r[e] + ut_c[e];
            for (int j = 0; j < sb.m; j++)
                row[j] = col[j][idx];
            st = ptcal_lsq_add(&ls, row, 0, ut_r[e] == ut_c[e] ? R_(1.0) : R_(1.41421356237));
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
