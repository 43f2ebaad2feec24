/* SPDX-License-Identifier: MIT */
/*
 * Shared preparation of homographies: normalisation, det = 1 scaling, and
 * the eigen-structure (rotation angle, fixed axis, complex eigenvector).
 */
#include "calib/calib_int.h"

ptcal_status ptcal__prepare(const ptcal_real h[9], const ptcal_norm *nm, const ptcal_options *opt, ptcal_prep *out)
{
    return ptcal__prepare_ex(h, nm, opt, PTCAL_NEED_F, out);
}

/* Normalise nb homographies (lanes) and scale them to det 1: g = N h N^{-1},
 * N = [[1/s,0,-cx/s],[0,1/s,-cy/s],[0,0,1]] (rows 0, 1 of N h are
 * (h_r - c_r h_2) / s; then columns 0, 1 scale by s and column 2 becomes
 * cx col0 + cy col1 + col2, before scaling); st[l] is lane l's status.
 * Every lane is computed in full (non-finite values only propagate) and
 * judged at the end. */
PTCAL_SHAPED_FN void scale_n(const ptcal_real *const *h, int nb, const ptcal_norm *nm, ptcal_prep *out,
                             ptcal_status *st)
{
    const ptcal_real s = nm->s, cx = nm->cx, cy = nm->cy, is = R_(1.0) / s;
    ptcal_real g[PTCAL_LANES][9], det[PTCAL_LANES];
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        const ptcal_real *hl = h[l];
        ptcal_real t[9], *gl = g[l];
        PTCAL_UNROLL
        for (int c = 0; c < 3; c++) {
            t[c] = (hl[c] - cx * hl[6 + c]) * is;
            t[3 + c] = (hl[3 + c] - cy * hl[6 + c]) * is;
            t[6 + c] = hl[6 + c];
        }
        PTCAL_UNROLL
        for (int r = 0; r < 3; r++) {
            gl[3 * r] = s * t[3 * r];
            gl[3 * r + 1] = s * t[3 * r + 1];
            gl[3 * r + 2] = cx * t[3 * r] + cy * t[3 * r + 1] + t[3 * r + 2];
        }
        det[l] = ptcal_mat3_det(gl);
    }
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        const ptcal_real ad = RFABS(det[l]);
        st[l] = !ptcal__finite9(h[l])                                                             ? PTCAL_ERR_NONFINITE
                : (!(ad > RTINY) || !(ad > R_(1e3) * PTCAL_REAL_EPSILON * ptcal__hadamard(g[l]))) ? PTCAL_ERR_SINGULAR
                                                                                                  : PTCAL_OK;
        const ptcal_real ik = det[l] < 0 ? -ptcal__rcbrt(-det[l]) : ptcal__rcbrt(ad);
        out[l].ik = ik;
        PTCAL_UNROLL
        for (int i = 0; i < 9; i++)
            out[l].p[i] = g[l][i] * ik;
    }
}

#if PTCAL_SPEED
/* clear_rotation_n()'s second step: the fixed axis of each lane from
 * B = p - I (b), its real root xr and minor sum mm; ok[l] drops to 0 when
 * the axis is not well defined. */
PTCAL__STEP void clear_axis_n(ptcal_prep *out, int nb, const ptcal_real (*b)[9], const ptcal_real *xr,
                              const ptcal_real *mm, int *ok)
{
    ptcal_real q[PTCAL_LANES][9];
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        /* B^2 + beta B + gamma I = adj(B - x I) (Cayley-Hamilton): its
         * columns, cross products of the rows of B - x I, lie along the
         * fixed axis */
        ptcal_real a[9], *ql = q[l];
        PTCAL_UNROLL
        for (int i = 0; i < 9; i++)
            a[i] = b[l][i];
        a[0] -= xr[l];
        a[4] -= xr[l];
        a[8] -= xr[l];
        PTCAL_UNROLL
        for (int j = 0; j < 3; j++) {
            const ptcal_real *u = &a[3 * ((j + 1) % 3)], *v = &a[3 * ((j + 2) % 3)];
            ql[j] = u[1] * v[2] - u[2] * v[1];
            ql[3 + j] = u[2] * v[0] - u[0] * v[2];
            ql[6 + j] = u[0] * v[1] - u[1] * v[0];
        }
    }
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        const ptcal_real *ql = q[l];
        int c = 0;
        ptcal_real n2 = -1;
        PTCAL_UNROLL
        for (int j = 0; j < 3; j++) {
            const ptcal_real v = ql[j] * ql[j] + ql[3 + j] * ql[3 + j] + ql[6 + j] * ql[6 + j];
            if (v > n2) {
                n2 = v;
                c = j;
            }
        }
        ok[l] = ok[l] && n2 > R_(1e-6) * mm[l] * mm[l];
        int big = 0;
        PTCAL_UNROLL
        for (int i = 1; i < 3; i++)
            if (RFABS(ql[3 * i + c]) > RFABS(ql[3 * big + c]))
                big = i;
        const ptcal_real f = (ql[3 * big + c] < 0 ? R_(-1.0) : R_(1.0)) / RSQRT(n2);
        PTCAL_UNROLL
        for (int i = 0; i < 3; i++) {
            out[l].t3[i] = f * ql[3 * i + c];
            out[l].f[i].re = out[l].f[i].im = 0;
        }
    }
}

/* The common case of a linear method's preparation without ptcal__eig3 (a
 * speed build's shortcut; size builds always take the full route).  With
 * B = p - I the eigenvalues of p are 1 + those of B, roots of
 * x^3 - t x^2 + m x - d (t, m, d: trace, principal minors, det of B; for a
 * rotation d = 0 and the pair is e^{+-i theta} - 1).  The real root near 0
 * comes from Newton steps started at 0, the pair from the deflated
 * quadratic, the fixed axis from a column of B^2 + beta B + gamma I (zero on
 * the pair's eigenspace; computed as adj(B - x I)).  B is O(theta), so small
 * angles keep their relative accuracy as in eig3.  ok[l] = 1 only when lane l is clearly a
 * rotation (well within rotation_tol, a clearly complex pair, an angle
 * clearly above min_angle, a well-defined axis), with co, si, t3 set; 0
 * leaves every other case, borderline ones included, to the full
 * decomposition, so both routes classify alike.  Lanes as in scale_n. */
PTCAL_SHAPED_FN void clear_rotation_n(ptcal_prep *out, int nb, const ptcal_options *opt, int *ok)
{
    const ptcal_real tol = R_(0.5) * opt->rotation_tol, amin = R_(1.05) * opt->min_angle;
    ptcal_real b[PTCAL_LANES][9], beta[PTCAL_LANES], gamma[PTCAL_LANES], mm[PTCAL_LANES], xr[PTCAL_LANES];
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        ptcal_real *bl = b[l];
        PTCAL_UNROLL
        for (int i = 0; i < 9; i++)
            bl[i] = out[l].p[i];
        bl[0] -= 1;
        bl[4] -= 1;
        bl[8] -= 1;
        const ptcal_real t = bl[0] + bl[4] + bl[8];
        const ptcal_real m =
            (bl[0] * bl[4] - bl[1] * bl[3]) + (bl[0] * bl[8] - bl[2] * bl[6]) + (bl[4] * bl[8] - bl[5] * bl[7]);
        const ptcal_real d = ptcal_mat3_det(bl);
        mm[l] = m;
        /* Newton from 0 (x = d / m), then one more step with the slope
         * kept at m (the slope is m + O(x)); the rest of the error is
         * O(dx^2 / m), far below what the thresholds resolve.  Few
         * divisions and roots: they share one unit with the solve's. */
        const ptcal_real im = R_(1.0) / m;
        ptcal_real x = d * im;
        const ptcal_real f = ((x - t) * x + m) * x - d, df = (R_(3.0) * x - R_(2.0) * t) * x + m;
        const ptcal_real dx = f * im;
        x -= dx;
        xr[l] = x;
        beta[l] = x - t;
        gamma[l] = m + x * beta[l];
        const ptcal_real im2 = gamma[l] - R_(0.25) * beta[l] * beta[l], mod2 = R_(1.0) - beta[l] + gamma[l];
        const ptcal_real rmag = R_(1.0) / RSQRT(mod2); /* 1 / |pair| */
        const ptcal_real co = (R_(1.0) - R_(0.5) * beta[l]) * rmag, si = RSQRT(im2) * rmag;
        out[l].co = co;
        out[l].si = si;
        /* |pair| - 1 within tol, on the square */
        ok[l] = m > 0 && df > 0 && RFABS(dx) <= R_(1e-3) * m && im2 > R_(1e-3) * gamma[l] && RFABS(x) < tol &&
                mod2 > (R_(1.0) - tol) * (R_(1.0) - tol) && mod2 < (R_(1.0) + tol) * (R_(1.0) + tol) &&
                (co <= 0 || si > amin); /* sin(min_angle) <= min_angle */
    }
    clear_axis_n(out, nb, (const ptcal_real(*)[9])b, xr, mm, ok);
}

int ptcal__get_pair(ptcal_src *src, int i, ptcal_prep out[2], int *clear)
{
    if (src->need_f != PTCAL_NEED_CLASS)
        return 0;
    const ptcal_real *h[2] = {src->h + 9 * i, src->h + 9 * (i + 1)};
    ptcal_status st[2];
    int ok[2];
    scale_n(h, 2, &src->nm, out, st);
    if (st[0] != PTCAL_OK || st[1] != PTCAL_OK)
        return 0;
    clear_rotation_n(out, 2, src->opt, ok);
    /* recorded whatever ok says: the caller tests *clear only once its
     * solve is under way (a branch on this long chain would hold up
     * everything behind it), and starts over on the full route if not */
    *clear = ok[0] & ok[1];
    for (int l = 0; l < 2; l++) {
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++)
                src->scatter[3 * r + c] += out[l].t3[r] * out[l].t3[c];
        src->ik[i + l] = out[l].ik;
    }
    if (i + 2 > src->seen)
        src->seen = i + 2;
    return 1;
}
#endif

ptcal_status ptcal__prepare_ex(const ptcal_real h[9], const ptcal_norm *nm, const ptcal_options *opt, int need_f,
                               ptcal_prep *out)
{
    ptcal_status st;
    scale_n(&h, 1, nm, out, &st);
    if (st != PTCAL_OK)
        return st;
#if PTCAL_SPEED
    int ok;
    if (need_f == PTCAL_NEED_CLASS) {
        clear_rotation_n(out, 1, opt, &ok);
        if (ok)
            return PTCAL_OK;
    }
#endif
    ptcal_eigen3 e;
    st = ptcal__eig3(out->p, &e, need_f == PTCAL_NEED_F);
    if (st == PTCAL_ERR_DEGENERATE)
        return PTCAL_ERR_STATIONARY; /* p = I: no motion at all */
    if (st != PTCAL_OK)
        return st;
    if (e.n_real == 3) {
        /* Real spectrum: near-identity (noise split the pair) or not a
         * rotation at all. */
        for (int i = 0; i < 3; i++)
            if (RFABS(e.value[i].re - R_(1.0)) > opt->rotation_tol)
                return PTCAL_ERR_NOT_ROTATION;
        return PTCAL_ERR_STATIONARY;
    }
    ptcal_real dev1 = RFABS(e.value[0].re - R_(1.0));
    ptcal_real dev2 = RFABS(ptcal_c_abs(e.value[1]) - R_(1.0));
    if (dev1 > opt->rotation_tol || dev2 > opt->rotation_tol)
        return PTCAL_ERR_NOT_ROTATION;
    /* angle = atan2(|Im|, Re) of the pair; below min_angle (< pi/2) is
     * stationary: compared through the sine, no atan2 on this path */
    const ptcal_real mag = ptcal_c_abs(e.value[1]);
    out->co = e.value[1].re / mag;
    out->si = RFABS(e.value[1].im) / mag;
    if (out->co > 0 && out->si < RSIN(opt->min_angle))
        return PTCAL_ERR_STATIONARY;
    for (int i = 0; i < 3; i++) {
        out->t3[i] = e.vector[0][i].re;
        out->f[i] = e.vector[1][i];
    }
    return PTCAL_OK;
}

ptcal_status ptcal__get(ptcal_src *src, int i, ptcal_prep *out)
{
    const ptcal_status st = ptcal__prepare_ex(src->h + 9 * i, &src->nm, src->opt, src->need_f, out);
    if (st == PTCAL_OK) {
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++)
                src->scatter[3 * r + c] += out->t3[r] * out->t3[c];
        if (i + 1 > src->seen)
            src->seen = i + 1;
        if (PTCAL_SPEED && src->ik)
            src->ik[i] = out->ik;
    }
    return st;
}


void ptcal__scale_guess(const ptcal_real *h, int n, ptcal_norm *nm)
{
    /* |h13|, |h23| ~ f theta and |h31|, |h32| ~ theta / f for a rotation */
    ptcal_real num = 0, den = 0;
    for (int i = 0; i < n; i++) {
        const ptcal_real *hi = h + 9 * i;
        ptcal_real d = ptcal__cbrt(ptcal_mat3_det(hi));
        if (!(RFABS(d) > 0) || !ptcal_isfinite_r(d))
            continue;
        num += ptcal_sq(hi[2] / d) + ptcal_sq(hi[5] / d);
        den += ptcal_sq(hi[6] / d) + ptcal_sq(hi[7] / d);
    }
    nm->cx = nm->cy = 0;
    if (den > 0 && num > 0)
        nm->s = RSQRT(RSQRT(num / den));
    else /* a roll: no perspective row; the translation sets the scale */
        nm->s = num > 1 ? RSQRT(num) : R_(1.0);
    if (!(nm->s > 0) || !ptcal_isfinite_r(nm->s))
        nm->s = 1;
}

ptcal_axis ptcal__nearest_axis(const ptcal_real t3[3])
{
    ptcal_real ax = RFABS(t3[0]), ay = RFABS(t3[1]), az = RFABS(t3[2]);
    if (ax >= ay && ax >= az)
        return PTCAL_AXIS_X;
    return ay >= az ? PTCAL_AXIS_Y : PTCAL_AXIS_Z;
}
