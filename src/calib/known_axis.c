/* SPDX-License-Identifier: MIT */
/*
 * Rotations about known camera axes: the closed forms of Props 1-3 (as
 * corrected in the errata), Algorithm I's constrained least squares
 * (section 3.5), and the combination of the per-axis families into K.
 *
 * Families (K1 is the family's representative):
 *   Z (roll): K = K1 diag(a, a, 1), K1 with ku = 1;
 *   Y (pan):  K = K1 diag(1, a, 1), K1 with kv = 1;
 *   X (tilt): K = K1 diag(a, 1, 1), K1 with ku = 1.
 * The sign of theta is the one that makes the family's focal positive:
 * sign(p21) for Z, -sign(p31) for Y, sign(p32) for X.
 */
#include "calib/calib_int.h"

static void axis_rotation(ptcal_axis axis, ptcal_real co, ptcal_real si, ptcal_real r[9])
{
    ptcal_mat3_identity(r);
    switch (axis) {
    case PTCAL_AXIS_Z:
        r[0] = co;
        r[1] = -si;
        r[3] = si;
        r[4] = co;
        break;
    case PTCAL_AXIS_Y:
        r[0] = co;
        r[2] = si;
        r[6] = -si;
        r[8] = co;
        break;
    default: /* X */
        r[4] = co;
        r[5] = -si;
        r[7] = si;
        r[8] = co;
        break;
    }
}

/* K1 of the family from the 4 free numbers x = (focal, s, pu, pv). */
static void k1_from_x(ptcal_axis axis, const ptcal_real x[4], ptcal_real k[9])
{
    ptcal_mat3_identity(k);
    if (axis == PTCAL_AXIS_Y)
        k[0] = x[0]; /* ku; kv = 1 */
    else
        k[4] = x[0]; /* kv; ku = 1 */
    k[1] = x[1];
    k[2] = x[2];
    k[5] = x[3];
}

/* Algorithm I for one homography: min ||P K1 - K1 R|| over the family's 4
 * free numbers x with the focal x[0] > 0.  The residual is affine in x:
 * K1(x) = K1(0) + sum_j x_j E_j with unit matrices E_j at (a_j, b_j), so
 * column j of the system is P E_j - E_j R, entry (r, c) =
 * P[r][a] [c = b] - [r = a] R[b][c], and the constant is P K1(0) - K1(0) R. */
static PTCAL_NOINLINE ptcal_status alg1_family(const ptcal_real p[9], ptcal_axis axis, ptcal_real co, ptcal_real si,
                                               ptcal_real x[4])
{
    ptcal_real r[9], k0[9], a[9], b[9], zero[4] = {0, 0, 0, 0};
    axis_rotation(axis, co, si, r);
    k1_from_x(axis, zero, k0);
    ptcal_mat3_mul(p, k0, a);
    ptcal_mat3_mul(k0, r, b);
    /* positions of the free numbers (focal, s, pu, pv) in K1 */
    const int pa[4] = {axis == PTCAL_AXIS_Y ? 0 : 1, 0, 0, 1};
    const int pb[4] = {axis == PTCAL_AXIS_Y ? 0 : 1, 1, 2, 2};
    ptcal_lsq ls;
    ptcal_lsq_init(&ls, 4);
    for (int q = 0; q < 9; q++) {
        const int rr = q / 3, cc = q % 3;
        ptcal_real row[4];
        for (int j = 0; j < 4; j++)
            row[j] = (cc == pb[j] ? p[3 * rr + pa[j]] : 0) - (rr == pa[j] ? r[3 * pb[j] + cc] : 0);
        const ptcal_status st = ptcal_lsq_add(&ls, row, b[q] - a[q], 1);
        if (st != PTCAL_OK)
            return st;
    }
    const ptcal_real lower[4] = {R_(1e-6), 0, 0, 0};
    unsigned act = 0;
    const ptcal_status st = ptcal_lsq_solve(&ls, 1u, lower, 0, x, 0, &act);
    if (st != PTCAL_OK)
        return st;
    return act ? PTCAL_ERR_NOT_POSDEF : PTCAL_OK;
}

ptcal_status ptcal__axis_family(const ptcal_real p[9], ptcal_real co, ptcal_real sa, ptcal_axis axis, int use_alg1,
                                ptcal_real k1[9], ptcal_real *theta)
{
    ptcal_real sgn;
    switch (axis) {
    case PTCAL_AXIS_Z: sgn = p[3] >= 0 ? 1 : -1; break;
    case PTCAL_AXIS_Y: sgn = p[6] <= 0 ? 1 : -1; break;
    case PTCAL_AXIS_X: sgn = p[7] >= 0 ? 1 : -1; break;
    default: return PTCAL_ERR_ARG;
    }
    const ptcal_real si = sgn * sa;
    /* d = 2 (1 - cos) without cancellation at small angles */
    const ptcal_real d = co > 0 ? R_(2.0) * sa * sa / (R_(1.0) + co) : R_(2.0) * (R_(1.0) - co);
    ptcal_real x[4];
    if (!use_alg1) {
        /* closed forms, p scaled to det 1 */
        switch (axis) {
        case PTCAL_AXIS_Z:
            x[0] = p[3] / si;
            x[1] = (p[0] - co) / si;
            x[2] = (p[2] * (R_(1.0) - p[4]) + p[1] * p[5]) / d;
            x[3] = (p[3] * p[2] + (R_(1.0) - p[0]) * p[5]) / d;
            break;
        case PTCAL_AXIS_Y:
            x[0] = -si / p[6];
            x[1] = -p[7] / p[6];
            x[2] = (p[0] - co) / p[6];
            x[3] = p[3] / p[6];
            break;
        default:
            x[0] = si / p[7];
            x[3] = (co - p[8]) / p[7];
            x[1] = -(R_(1.0) + co) * ((R_(1.0) - p[8]) * p[1] + p[2] * p[7]) / (R_(2.0) * si * p[7]);
            x[2] = ((R_(1.0) + p[8]) * p[1] - p[2] * p[7]) / (R_(2.0) * p[7]);
            break;
        }
    } else {
        const ptcal_status st = alg1_family(p, axis, co, si, x);
        if (st != PTCAL_OK)
            return st;
    }
    for (int j = 0; j < 4; j++)
        if (!ptcal_isfinite_r(x[j]))
            return PTCAL_ERR_AXIS;
    if (!(x[0] > 0))
        return PTCAL_ERR_NOT_POSDEF;
    k1_from_x(axis, x, k1);
    if (theta)
        *theta = sgn * RATAN2(sa, co);
    return PTCAL_OK;
}

/* Does the homography's structure fit rotation about this camera axis?
 * X: t3 ~ (1,0,0); Y: t3 ~ (s, fy, 0); Z: p31 = p32 = 0. */
static int is_about_axis(const ptcal_prep *p, ptcal_axis axis, ptcal_real tol)
{
    switch (axis) {
    case PTCAL_AXIS_X: return RFABS(p->t3[1]) <= tol && RFABS(p->t3[2]) <= tol;
    case PTCAL_AXIS_Y: return RFABS(p->t3[2]) <= tol;
    default: {
        ptcal_real s = p->si;
        return RFABS(p->p[6]) <= tol * s && RFABS(p->p[7]) <= tol * s;
    }
    }
}

/* Columns of K that the family's free parameter scales (bit c = column c). */
static unsigned family_cols(ptcal_axis axis) { return axis == PTCAL_AXIS_Z ? 3u : axis == PTCAL_AXIS_Y ? 2u : 1u; }

/* Algorithm I step 3 for two families a, b:
 *   min over lambda, alpha, beta > 0 of || Ka D_a(alpha) - lambda Kb D_b(beta) ||_F,
 * linear in (alpha, lambda, mu = lambda beta).  Step 4: the two members are
 * averaged and scaled to K33 = 1. */
static PTCAL_NOINLINE ptcal_status combine_two(const ptcal_real ka[9], ptcal_axis aa, const ptcal_real kb[9],
                                               ptcal_axis ab, ptcal_real k[9])
{
    const unsigned fa = family_cols(aa), fb = family_cols(ab);
    ptcal_lsq ls;
    ptcal_lsq_init(&ls, 3);
    for (int r = 0; r < 3; r++)
        for (int c = r; c < 3; c++) {
            ptcal_real va = ka[3 * r + c], vb = kb[3 * r + c];
            ptcal_real row[3] = {0, 0, 0}, rhs = 0;
            if (fa & (1u << c))
                row[0] = va;
            else
                rhs = -va;
            if (fb & (1u << c))
                row[2] = -vb;
            else
                row[1] = -vb;
            const ptcal_status st = ptcal_lsq_add(&ls, row, rhs, 1);
            if (st != PTCAL_OK)
                return st;
        }
    ptcal_real x[3], lower[3] = {R_(1e-6), R_(1e-6), R_(1e-6)};
    unsigned act = 0;
    const ptcal_status st = ptcal_lsq_solve(&ls, 7u, lower, 0, x, 0, &act);
    if (st != PTCAL_OK)
        return st;
    if (act)
        return PTCAL_ERR_NOT_POSDEF;
    const ptcal_real alpha = x[0], lambda = x[1], beta = x[2] / x[1];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
            ptcal_real a = ka[3 * r + c] * ((fa & (1u << c)) ? alpha : 1);
            ptcal_real b = lambda * kb[3 * r + c] * ((fb & (1u << c)) ? beta : 1);
            k[3 * r + c] = R_(0.5) * (a + b);
        }
    for (int i = 0; i < 9; i++)
        k[i] /= k[8];
    k[3] = k[6] = k[7] = 0;
    return PTCAL_OK;
}

/* Prepare homography i, choose its axis, check it fits, and compute its
 * family representative K1. */
static PTCAL_NOINLINE ptcal_status get_family(ptcal_src *src, int i, int use_alg1, ptcal_axis *axis, ptcal_real k1[9])
{
    ptcal_prep p;
    const ptcal_status st = ptcal__get(src, i, &p);
    if (st != PTCAL_OK)
        return st;
    const ptcal_axis *axes = src->opt->axes;
    ptcal_axis ax = (axes && axes[i] != PTCAL_AXIS_AUTO) ? axes[i] : ptcal__nearest_axis(p.t3);
    if (ax != PTCAL_AXIS_X && ax != PTCAL_AXIS_Y && ax != PTCAL_AXIS_Z)
        return PTCAL_ERR_ARG;
    if (!is_about_axis(&p, ax, src->opt->axis_tol))
        return PTCAL_ERR_AXIS;
    *axis = ax;
    return ptcal__axis_family(p.p, p.co, p.si, ax, use_alg1, k1, 0);
}

/* Equation e (0..3) of a family's four, a . (fx, fy, s, cx, cy) = *b, from
 * its representative q (a zeroed by the caller). */
PTCAL__STEP void family_equation(ptcal_axis ax, int e, const ptcal_real q[9], ptcal_real a[5], ptcal_real *b)
{
    *b = 0;
    if (e == 0) { /* cx = pu */
        a[3] = 1;
        *b = q[2];
    } else if (e == 1) { /* cy = pv */
        a[4] = 1;
        *b = q[5];
    } else if (ax == PTCAL_AXIS_Z) {
        if (e == 2) { /* s = (s/fx) fx */
            a[2] = 1;
            a[0] = -q[1];
        } else { /* fy = (fy/fx) fx */
            a[1] = 1;
            a[0] = -q[4];
        }
    } else if (ax == PTCAL_AXIS_Y) {
        if (e == 2) { /* fx */
            a[0] = 1;
            *b = q[0];
        } else { /* s = (s/fy) fy */
            a[2] = 1;
            a[1] = -q[1];
        }
    } else {
        if (e == 2) { /* fy */
            a[1] = 1;
            *b = q[4];
        } else { /* s */
            a[2] = 1;
            *b = q[1];
        }
    }
}

/* N families (or constraints): each family fixes 4 linear equations on
 * k = (fx, fy, s, cx, cy); the constraints substitute unknowns away. */
static PTCAL_NOINLINE ptcal_status combine_many(ptcal_src *src, int use_alg1, unsigned constraints, ptcal_real k[9])
{
    /* unknowns y: fx, then fy unless square, then s unless zero skew, then
     * cx, cy unless known (index -1: not an unknown; fy -> fx when square) */
    const int pp = (constraints & PTCAL_KNOWN_PP) != 0;
    const int sq = (constraints & PTCAL_SQUARE_PIXEL) != 0;
    const int zs = sq || (constraints & PTCAL_ZERO_SKEW) != 0;
    signed char col[5];
    int m = 0;
    col[0] = (signed char)m++;
    col[1] = sq ? col[0] : (signed char)m++;
    col[2] = zs ? (signed char)-1 : (signed char)m++;
    col[3] = pp ? (signed char)-1 : (signed char)m++;
    col[4] = pp ? (signed char)-1 : (signed char)m++;
    ptcal_lsq ls;
    ptcal_lsq_init(&ls, m);
    for (int i = 0; i < src->n; i++) {
        ptcal_real q[9];
        ptcal_axis ax;
        ptcal_status st = get_family(src, i, use_alg1, &ax, q);
        if (st != PTCAL_OK)
            return st;
        /* four equations  a . (fx, fy, s, cx, cy) = b  per family */
        for (int e = 0; e < 4; e++) {
            ptcal_real a[5] = {0, 0, 0, 0, 0}, b, row[5] = {0, 0, 0, 0, 0};
            family_equation(ax, e, q, a, &b);
            for (int c = 0; c < 5; c++)
                if (col[c] >= 0)
                    row[(int)col[c]] += a[c];
            st = ptcal_lsq_add(&ls, row, b, 1);
            if (st != PTCAL_OK)
                return st;
        }
    }
    ptcal_real y[5], lower[5] = {0, 0, 0, 0, 0};
    lower[(int)col[0]] = R_(1e-6);
    lower[(int)col[1]] = R_(1e-6);
    unsigned act = 0;
    const ptcal_status st = ptcal_lsq_solve(&ls, (1u << col[0]) | (1u << col[1]), lower, 0, y, 0, &act);
    if (st != PTCAL_OK)
        return st;
    if (act)
        return PTCAL_ERR_NOT_POSDEF;
    ptcal_real kf[5];
    for (int c = 0; c < 5; c++)
        kf[c] = col[c] >= 0 ? y[(int)col[c]] : 0;
    ptcal_real out[9] = {kf[0], kf[2], kf[3], 0, kf[1], kf[4], 0, 0, 1};
    for (int i = 0; i < 9; i++)
        k[i] = out[i];
    return PTCAL_OK;
}

ptcal_status ptcal__known_axis(ptcal_src *src, int use_alg1, unsigned constraints, ptcal_real k[9])
{
    ptcal_real k1[2][9];
    ptcal_axis ax[2] = {PTCAL_AXIS_AUTO, PTCAL_AXIS_AUTO};
    unsigned seen = 0;
    for (int i = 0; i < src->n; i++) {
        ptcal_real q[9];
        ptcal_axis a;
        const ptcal_status st = get_family(src, i, use_alg1, &a, q);
        if (st != PTCAL_OK)
            return st;
        if (i < 2) {
            ax[i] = a;
            for (int j = 0; j < 9; j++)
                k1[i][j] = q[j];
        }
        seen |= 1u << a;
    }
    const int one_axis = (seen & (seen - 1u)) == 0;
    if (src->n == 2 && constraints == 0 && !one_axis)
        return combine_two(k1[0], ax[0], k1[1], ax[1], k);
    if (one_axis && !(constraints & PTCAL_SQUARE_PIXEL))
        return PTCAL_ERR_ONE_AXIS;
    return combine_many(src, use_alg1, constraints, k);
}

ptcal_status ptcal_formula_family(const ptcal_real h[9], ptcal_axis axis, const ptcal_options *opt, ptcal_real k1[9],
                                  ptcal_real *theta)
{
    if (!h || !k1 || (axis != PTCAL_AXIS_X && axis != PTCAL_AXIS_Y && axis != PTCAL_AXIS_Z))
        return PTCAL_ERR_ARG;
    ptcal_options def;
    if (!opt) {
        ptcal_options_default(&def);
        opt = &def;
    }
    ptcal_norm nm;
    ptcal_prep p;
    ptcal_status st = ptcal__prepare_single(h, opt, &nm, &p);
    if (st != PTCAL_OK)
        return st;
    if (!is_about_axis(&p, axis, opt->axis_tol))
        return PTCAL_ERR_AXIS;
    ptcal_real kn[9], th = 0;
    st = ptcal__axis_family(p.p, p.co, p.si, axis, 0, kn, &th);
    if (st != PTCAL_OK)
        return st;
    /* back to pixels, K = diag(s, s, 1) K', then the family's gauge again */
    for (int i = 0; i < 6; i++)
        kn[i] *= nm.s;
    const unsigned cols = family_cols(axis);
    const ptcal_real g = (axis == PTCAL_AXIS_Y) ? kn[4] : kn[0];
    ptcal_real out[9];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            out[3 * r + c] = (cols & (1u << c)) ? kn[3 * r + c] / g : kn[3 * r + c];
    /* extreme entries (1e99 next to 1e-300) overflow on the way back:
     * never an inf or a NaN as a result */
    if (!ptcal__finite9(out) || !ptcal_isfinite_r(th))
        return PTCAL_ERR_NONFINITE;
    for (int i = 0; i < 9; i++)
        k1[i] = out[i];
    if (theta)
        *theta = th;
    return PTCAL_OK;
}
