/*
 * Props 4-5 and Algorithm II (seed section 4), generalised to N homographies.
 *
 * Prop 4: with T = (Re f, Im f, t3) from the eigenvectors of P for e^{-i theta}
 * and 1, every positive definite solution of P C P^T = C is
 * C(a) = a (t1 t1^T + t2 t2^T) + t3 t3^T, a > 0 (up to scale): a 2-D linear
 * family span{M, N}.  In the IAC the family is span{u1 u1^T + u2 u2^T,
 * u3 u3^T} with U = T^{-T}.
 *
 * Algorithm II intersects two such families; for N of them we find the unit
 * symmetric S (in the basis the constraints select) minimising
 * sum_k w_k dist(S, span_k)^2, the Frobenius distance to each family, with
 * weight w_k = sin(theta_k) (eigenvectors of P degrade like 1/sin theta).
 * For N = 2 and no constraints this is the seed's min ||C1(a1) - C2(a2,a3)||
 * in the symmetric form the errata recommends.  K is the reverse Cholesky
 * factor of C, the same K as the RQ step of the seed's step 5.
 */
#include "internal.h"

/* Frobenius-isometric coordinates of a symmetric matrix. */
static void sym_vec(const ptcal_real s[9], ptcal_real v[6])
{
    const ptcal_real r2 = R_(1.41421356237309505);
    v[0] = s[0];
    v[1] = r2 * s[1];
    v[2] = r2 * s[2];
    v[3] = s[4];
    v[4] = r2 * s[5];
    v[5] = s[8];
}

static void outer_add(ptcal_real m[9], const ptcal_real a[3], ptcal_real w)
{
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            m[3 * r + c] += w * a[r] * a[c];
}

/* The family's two generators in C (use_omega = 0) or omega. */
static int family_generators(const ptcal_prep *p, int use_omega, ptcal_real gm[9], ptcal_real gn[9])
{
    ptcal_real t[9];
    for (int i = 0; i < 3; i++) {
        t[3 * i + 0] = p->f[i].re;
        t[3 * i + 1] = p->f[i].im;
        t[3 * i + 2] = p->t3[i];
    }
    ptcal_real cols[9];
    if (use_omega) {
        ptcal_real ti[9];
        int st = ptcal_mat3_inverse(t, ti);
        if (st != PTCAL_OK)
            return PTCAL_ERR_DEGENERATE;
        ptcal_mat3_transpose(ti, cols); /* U = T^{-T} */
    } else {
        for (int i = 0; i < 9; i++)
            cols[i] = t[i];
    }
    for (int i = 0; i < 9; i++)
        gm[i] = gn[i] = 0;
    ptcal_real u1[3] = {cols[0], cols[3], cols[6]}, u2[3] = {cols[1], cols[4], cols[7]},
               u3[3] = {cols[2], cols[5], cols[8]};
    outer_add(gm, u1, 1);
    outer_add(gm, u2, 1);
    outer_add(gn, u3, 1);
    return PTCAL_OK;
}

int ptcal__alg2(const ptcal_src *src, unsigned constraints, ptcal_real k[9])
{
    ptcal_symbasis sb;
    ptcal__symbasis(constraints, &sb);
    ptcal_real bv[6][6]; /* basis matrices in isometric coordinates */
    for (int j = 0; j < sb.m; j++) {
        ptcal_real b[9];
        for (int q = 0; q < 9; q++)
            b[q] = ptcal__basis_at(&sb, j, q / 3, q % 3);
        sym_vec(b, bv[j]);
    }
    ptcal_lsq ls;
    ptcal_lsq_init(&ls, sb.m);
    for (int i = 0; i < src->n; i++) {
        ptcal_real gm[9], gn[9], q1[6], q2[6];
        ptcal_prep pp;
        int st = ptcal__get(src, i, &pp);
        if (st != PTCAL_OK)
            return st;
        st = family_generators(&pp, sb.use_omega, gm, gn);
        if (st != PTCAL_OK)
            return st;
        sym_vec(gm, q1);
        sym_vec(gn, q2);
        /* orthonormalise (Gram-Schmidt, twice for safety) */
        ptcal_real n1 = 0;
        for (int e = 0; e < 6; e++)
            n1 += q1[e] * q1[e];
        n1 = RSQRT(n1);
        if (!(n1 > 0))
            return PTCAL_ERR_DEGENERATE;
        for (int e = 0; e < 6; e++)
            q1[e] /= n1;
        for (int pass = 0; pass < 2; pass++) {
            ptcal_real d = 0;
            for (int e = 0; e < 6; e++)
                d += q1[e] * q2[e];
            for (int e = 0; e < 6; e++)
                q2[e] -= d * q1[e];
        }
        ptcal_real n2 = 0;
        for (int e = 0; e < 6; e++)
            n2 += q2[e] * q2[e];
        n2 = RSQRT(n2);
        if (!(n2 > 0))
            return PTCAL_ERR_DEGENERATE;
        for (int e = 0; e < 6; e++)
            q2[e] /= n2;
        /* rows of (I - q1 q1^T - q2 q2^T) B */
        ptcal_real w = RSIN(pp.angle);
        for (int e = 0; e < 6; e++) {
            ptcal_real row[6];
            for (int j = 0; j < sb.m; j++) {
                ptcal_real d1 = 0, d2 = 0;
                for (int f = 0; f < 6; f++) {
                    d1 += q1[f] * bv[j][f];
                    d2 += q2[f] * bv[j][f];
                }
                row[j] = bv[j][e] - d1 * q1[e] - d2 * q2[e];
            }
            st = ptcal_lsq_add(&ls, row, 0, w);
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

int ptcal_family_k(const ptcal_real h[9], ptcal_real a, ptcal_real k[9])
{
    if (!h || !k || !(a > 0) || !ptcal_isfinite_r(a))
        return PTCAL_ERR_ARG;
    ptcal_options opt;
    ptcal_options_default(&opt);
    ptcal_norm nm;
    ptcal__scale_guess((const ptcal_real(*)[9])h, 1, &nm);
    ptcal_prep pp;
    int st = ptcal__prepare(h, &nm, &opt, &pp);
    if (st != PTCAL_OK)
        return st;
    ptcal_real gm[9], gn[9], c[9], kk[9];
    family_generators(&pp, 0, gm, gn);
    for (int i = 0; i < 9; i++)
        c[i] = a * gm[i] + gn[i];
    st = ptcal_chol_upper3(c, kk);
    if (st != PTCAL_OK)
        return st;
    /* K = N^{-1} K' with N^{-1} = diag(s, s, 1) */
    for (int i = 0; i < 6; i++)
        kk[i] *= nm.s;
    for (int i = 0; i < 9; i++)
        k[i] = kk[i] / kk[8];
    return PTCAL_OK;
}
