/* SPDX-License-Identifier: MIT */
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
 * For N = 2 and no constraints the seed's min ||C1(a1) - C2(a2,a3)|| in
 * the symmetric form the errata recommends is solved in closed form (the
 * principal angles between the two families; equal weights).  K is the reverse Cholesky
 * factor of C, the same K as the RQ step of the seed's step 5.
 */
#include "calib/calib_int.h"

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

/* The family's two generators M = t1 t1^T + t2 t2^T and N = t3 t3^T (in
 * omega: the columns of T^{-T} instead), in isometric coordinates. */
static ptcal_status family_generators(const ptcal_prep *p, int use_omega, ptcal_real gm[6], ptcal_real gn[6])
{
    ptcal_real t[9];
    for (int i = 0; i < 3; i++) {
        t[3 * i + 0] = p->f[i].re;
        t[3 * i + 1] = p->f[i].im;
        t[3 * i + 2] = p->t3[i];
    }
    ptcal_real u[9];
    if (use_omega) {
        ptcal_real ti[9];
        if (ptcal_mat3_inverse(t, ti) != PTCAL_OK)
            return PTCAL_ERR_DEGENERATE;
        ptcal_mat3_transpose(ti, u); /* U = T^{-T} */
    } else {
        for (int i = 0; i < 9; i++)
            u[i] = t[i];
    }
    const ptcal_real r2 = R_(1.41421356237309505);
    for (int e = 0; e < 6; e++) {
        const int r = ptcal__ut_r[e], c = ptcal__ut_c[e];
        const ptcal_real w = r == c ? R_(1.0) : r2;
        gm[e] = w * (u[3 * r] * u[3 * c] + u[3 * r + 1] * u[3 * c + 1]);
        gn[e] = w * u[3 * r + 2] * u[3 * c + 2];
    }
    return PTCAL_OK;
}

/* Orthonormal basis (q1, q2) of homography i's family span, isometric
 * coordinates, in C or omega. */
static ptcal_status family_basis(ptcal_src *src, int i, int use_omega, ptcal_real q1[6], ptcal_real q2[6],
                                 ptcal_real *si)
{
    ptcal_prep pp;
    ptcal_status st = ptcal__get(src, i, &pp);
    if (st != PTCAL_OK)
        return st;
    st = family_generators(&pp, use_omega, q1, q2);
    if (st != PTCAL_OK)
        return st;
    /* Gram-Schmidt, the projection twice for safety */
    ptcal_real n1 = 0;
    for (int e = 0; e < 6; e++)
        n1 += q1[e] * q1[e];
    if (!(n1 > 0))
        return PTCAL_ERR_DEGENERATE;
    n1 = R_(1.0) / RSQRT(n1);
    for (int e = 0; e < 6; e++)
        q1[e] *= n1;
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
    if (!(n2 > 0))
        return PTCAL_ERR_DEGENERATE;
    n2 = R_(1.0) / RSQRT(n2);
    for (int e = 0; e < 6; e++)
        q2[e] *= n2;
    *si = pp.si;
    return PTCAL_OK;
}

/* Two families, no constraints: the seed's Algorithm II in the errata's
 * symmetric form, min || Q1 a - Q2 b || over unit (a, b), in closed form.
 * The minimiser pairs the top singular vectors (u, v) of the 2 x 2 matrix
 * Q1^T Q2, whose singular values are the cosines of the principal angles
 * between the two spans; C is the bisector Q1 u + Q2 v.  The second
 * principal angle measures uniqueness (0 when both spans coincide). */
static PTCAL_NOINLINE ptcal_status alg2_pair(ptcal_src *src, ptcal_real k[9])
{
    ptcal_real a1[6], a2[6], b1[6], b2[6], sa, sbv;
    ptcal_status st = family_basis(src, 0, 0, a1, a2, &sa);
    if (st != PTCAL_OK)
        return st;
    st = family_basis(src, 1, 0, b1, b2, &sbv);
    if (st != PTCAL_OK)
        return st;
    ptcal_real s00 = 0, s01 = 0, s10 = 0, s11 = 0;
    for (int e = 0; e < 6; e++) {
        s00 += a1[e] * b1[e];
        s01 += a1[e] * b2[e];
        s10 += a2[e] * b1[e];
        s11 += a2[e] * b2[e];
    }
    /* top eigenvector of S^T S = [[p, q], [q, r]] */
    const ptcal_real p = s00 * s00 + s10 * s10, q = s00 * s01 + s10 * s11, r = s01 * s01 + s11 * s11;
    const ptcal_real hm = R_(0.5) * (p - r);
    const ptcal_real l1 = R_(0.5) * (p + r) + RSQRT(hm * hm + q * q), l2 = p + r - l1;
    ptcal_real v0 = q, v1 = l1 - p, w0 = l1 - r, w1 = q;
    if (v0 * v0 + v1 * v1 < w0 * w0 + w1 * w1) {
        v0 = w0;
        v1 = w1;
    }
    ptcal_real vn = v0 * v0 + v1 * v1;
    if (!(vn > 0) || !(l1 > 0))
        return PTCAL_ERR_DEGENERATE;
    vn = R_(1.0) / RSQRT(vn);
    v0 *= vn;
    v1 *= vn;
    /* 1 - cos^2 of the second principal angle, scaled like the general
     * path's normal-matrix ratio (trace 8 for two families) */
    if (!((R_(1.0) - l2) / R_(16.0) > ptcal__gap_tol()))
        return PTCAL_ERR_DEGENERATE;
    const ptcal_real sg = R_(1.0) / RSQRT(l1);
    const ptcal_real u0 = (s00 * v0 + s01 * v1) * sg, u1 = (s10 * v0 + s11 * v1) * sg;
    ptcal_real c6[6];
    for (int e = 0; e < 6; e++)
        c6[e] = u0 * a1[e] + u1 * a2[e] + v0 * b1[e] + v1 * b2[e];
    ptcal_symbasis sb;
    ptcal__symbasis(0, &sb);
    const ptcal_real ir2 = R_(0.70710678118654752);
    ptcal_real x[6] = {c6[0], c6[1] * ir2, c6[2] * ir2, c6[3], c6[4] * ir2, c6[5]};
    return ptcal__k_from_sym(&sb, x, 0, k);
}

/* N families and/or constraints: the projector normal matrix. */
static PTCAL_NOINLINE ptcal_status alg2_many(ptcal_src *src, unsigned constraints, ptcal_real k[9])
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
    /* normal matrix: sum_k w_k^2 B^T (I - q1 q1^T - q2 q2^T) B  (projector) */
    const int m = sb.m;
    ptcal_real btb[36], nrm[36] = {0};
    for (int a = 0; a < m; a++)
        for (int b = 0; b < m; b++) {
            ptcal_real d = 0;
            for (int e = 0; e < 6; e++)
                d += bv[a][e] * bv[b][e];
            btb[a * m + b] = d;
        }
    for (int i = 0; i < src->n; i++) {
        ptcal_real q1[6], q2[6], si;
        const ptcal_status st = family_basis(src, i, sb.use_omega, q1, q2, &si);
        if (st != PTCAL_OK)
            return st;
        ptcal_real u1[6], u2[6];
        for (int j = 0; j < m; j++) {
            ptcal_real d1 = 0, d2 = 0;
            for (int e = 0; e < 6; e++) {
                d1 += q1[e] * bv[j][e];
                d2 += q2[e] * bv[j][e];
            }
            u1[j] = d1;
            u2[j] = d2;
        }
        ptcal_real w2 = si * si; /* weight sin(theta) */
        for (int a = 0; a < m; a++)
            for (int b = a; b < m; b++)
                nrm[a * m + b] += w2 * (btb[a * m + b] - u1[a] * u1[b] - u2[a] * u2[b]);
    }
    for (int a = 0; a < m; a++)
        for (int b = 0; b < a; b++)
            nrm[a * m + b] = nrm[b * m + a];
    return ptcal__solve_sym(&sb, nrm, constraints, k);
}

ptcal_status ptcal__alg2(ptcal_src *src, unsigned constraints, ptcal_real k[9])
{
    if (constraints == 0 && src->n == 2)
        return alg2_pair(src, k);
    return alg2_many(src, constraints, k);
}

ptcal_status ptcal_family_k(const ptcal_real h[9], ptcal_real a, ptcal_real k[9])
{
    if (!h || !k || !(a > 0) || !ptcal_isfinite_r(a))
        return PTCAL_ERR_ARG;
    ptcal_options opt;
    ptcal_options_default(&opt);
    ptcal_norm nm;
    ptcal__scale_guess(h, 1, &nm);
    ptcal_prep pp;
    ptcal_status st = ptcal__prepare(h, &nm, &opt, &pp);
    if (st != PTCAL_OK)
        return st;
    ptcal_real gm[6], gn[6], c[9], kk[9];
    family_generators(&pp, 0, gm, gn);
    const ptcal_real ir2 = R_(0.70710678118654752);
    for (int e = 0; e < 6; e++) {
        const int r = ptcal__ut_r[e], cc = ptcal__ut_c[e];
        const ptcal_real v = (a * gm[e] + gn[e]) * (r == cc ? R_(1.0) : ir2);
        c[3 * r + cc] = c[3 * cc + r] = v;
    }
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
