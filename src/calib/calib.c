/* SPDX-License-Identifier: MIT */
/*
 * ptcal_calibrate: validation, normalisation, method dispatch, and the
 * per-homography diagnostics.  Options and names are in options.c.
 */
#include "calib/calib_int.h"

/* Do the fixed axes spread less than min_axis_angle?  From their scatter
 * S = sum t3 t3^T (signs do not matter): with c2 the sum of S's principal
 * 2x2 minors, asin(2 sqrt(c2) / tr S) is exactly the angle between the
 * axes for two homographies (up to 90 deg), 0 when all share one axis. */
int ptcal__is_one_axis(const ptcal_real s[9], ptcal_real min_axis_angle)
{
    const ptcal_real tr = s[0] + s[4] + s[8];
    const ptcal_real c2 = (s[0] * s[4] - s[1] * s[3]) + (s[0] * s[8] - s[2] * s[6]) + (s[4] * s[8] - s[5] * s[7]);
    /* sin(a) <= a: the sine is needed only when the angle itself does not
     * already clear the test */
    if (R_(4.0) * c2 > tr * tr * min_axis_angle * min_axis_angle)
        return 0;
    const ptcal_real sm = min_axis_angle < R_(1.5707963) ? RSIN(min_axis_angle) : R_(1.0);
    return !(R_(4.0) * c2 > tr * tr * sm * sm);
}

static ptcal_status run_method(ptcal_method m, ptcal_src *src, unsigned constraints, ptcal_real kn[9])
{
    switch (m) {
    case PTCAL_METHOD_HARTLEY: return ptcal__hartley(src, constraints, kn);
    case PTCAL_METHOD_FORMULA: return ptcal__known_axis(src, 0, constraints, kn);
    case PTCAL_METHOD_ALG1: return ptcal__known_axis(src, 1, constraints, kn);
    case PTCAL_METHOD_ALG2: return ptcal__alg2(src, constraints, kn);
    default: return PTCAL_ERR_ARG;
    }
}

/* K in pixels from K' in normalised coordinates: K = N^{-1} K', with
 * N^{-1} = [[s,0,cx],[0,s,cy],[0,0,1]]; every method returns an upper
 * triangular K' (K'33 = 1, or the scale is divided out here).  Speed builds
 * write the product out; size builds share the 3 x 3 product. */
static PTCAL_NOINLINE void denormalise(const ptcal_norm *nm, const ptcal_real kn[9], ptcal_real k[9])
{
#if PTCAL_SPEED
    const ptcal_real s = kn[8] == 1 ? nm->s : nm->s / kn[8]; /* K'33 = 1 from every method */
    k[0] = s * kn[0];
    k[1] = s * kn[1];
    k[2] = s * kn[2] + nm->cx;
    k[4] = s * kn[4];
    k[5] = s * kn[5] + nm->cy;
    k[8] = 1;
#else
    ptcal_real ni[9] = {nm->s, 0, nm->cx, 0, nm->s, nm->cy, 0, 0, 1};
    ptcal_mat3_mul(ni, kn, k);
    for (int i = 0; i < 9; i++)
        k[i] /= k[8];
#endif
    k[3] = k[6] = k[7] = 0;
}

/* Bounds under which the diagnostics cannot overflow: max|K| max|K^-1|,
 * and (max|H| / |det H|^(1/3))^3. */
#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
#define DIAG_K_BOUND R_(1e4)
#define DIAG_H_BOUND R_(1e9)
#else
#define DIAG_K_BOUND R_(1e9)
/* "very large": Q's entries then stay below 1e9 * 1e10, their squares far
 * inside double's range */
#define DIAG_H_BOUND PTCAL__BIG
#endif

/* diagnose()'s last step: each lane's unit axis, from Q's skew part ax
 * (2 sin(angle) n, of norm vn) or, near pi (cos cs <= -1/2), from its
 * symmetric part. */
PTCAL__STEP void diagnose_axes(const ptcal_real (*q)[9], int nb, ptcal_real (*ax)[3], const ptcal_real *vn,
                               const ptcal_real *cs, ptcal_motion *mo)
{
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        const ptcal_real *ql = q[l];
        ptcal_real *al = ax[l], an = vn[l];
        if (!(cs[l] > R_(-0.5) && an > 0)) {
            /* Q + Q^T = 2 cos I + 2 (1 - cos) n n^T: the largest column of n n^T */
            const ptcal_real vee[3] = {al[0], al[1], al[2]};
            int j = 0;
            for (int i = 1; i < 3; i++)
                if (ql[4 * i] > ql[4 * j])
                    j = i;
            for (int i = 0; i < 3; i++)
                al[i] = R_(0.5) * (ql[3 * i + j] + ql[3 * j + i]) - (i == j ? cs[l] : 0);
            if (ptcal_vec3_dot(al, vee) < 0)
                for (int i = 0; i < 3; i++)
                    al[i] = -al[i];
            an = ptcal_vec3_norm(al);
        }
        const ptcal_real ia = R_(1.0) / an;
        for (int i = 0; i < 3; i++)
            mo[l].axis[i] = al[i] * ia;
        mo[l].camera_axis = ptcal__nearest_axis(mo[l].axis);
        mo[l].status = PTCAL_OK;
    }
}

/* Diagnostics of nb <= PTCAL_LANES homographies under K: Q = K^{-1} H K
 * scaled to det 1; angle and axis of Q (axis from the skew part, or near pi
 * from the symmetric part), and || Q^T Q - I ||.  det Q = det H, so the
 * scale comes from H alone, off the dependency chain through K.  Each step
 * runs over the lanes before the next, so in a speed build (two lanes) the
 * two homographies' latency chains overlap. */
PTCAL_SHAPED_FN void diagnose(const ptcal_real *h, int nb, const ptcal_real *scale, const ptcal_real k[9],
                              const ptcal_real ki[9], ptcal_motion *mo)
{
    ptcal_real d[PTCAL_LANES], q[PTCAL_LANES][9], ax[PTCAL_LANES][3], vn[PTCAL_LANES], cs[PTCAL_LANES];
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        if (scale && scale[l] != 0) {
            d[l] = scale[l]; /* 1 / cbrt(det H), kept from the preparation */
        } else {
            const ptcal_real dh = ptcal_mat3_det(h + 9 * l);
            d[l] = dh < 0 ? -ptcal__rcbrt(-dh) : ptcal__rcbrt(dh);
        }
    }
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        /* Q = (d K^{-1}) (H K) with both K factors upper triangular; H K
         * first, so K^{-1} (a division) is ready by the time it is used */
        const ptcal_real *g = h + 9 * l, dl = d[l];
        ptcal_real t[9];
        PTCAL_UNROLL
        for (int r = 0; r < 3; r++) {
            const ptcal_real *gr = &g[3 * r];
            t[3 * r] = gr[0] * k[0];
            t[3 * r + 1] = gr[0] * k[1] + gr[1] * k[4];
            t[3 * r + 2] = gr[0] * k[2] + gr[1] * k[5] + gr[2];
        }
        const ptcal_real k0 = dl * ki[0], k1 = dl * ki[1], k2 = dl * ki[2], k4 = dl * ki[4], k5 = dl * ki[5];
        ptcal_real *ql = q[l];
        PTCAL_UNROLL
        for (int c = 0; c < 3; c++) {
            ql[c] = k0 * t[c] + k1 * t[3 + c] + k2 * t[6 + c];
            ql[3 + c] = k4 * t[3 + c] + k5 * t[6 + c];
            ql[6 + c] = dl * t[6 + c];
        }
    }
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++) {
        const ptcal_real *ql = q[l];
        /* || Q^T Q - I ||_F over the symmetric product */
        ptcal_real err = 0;
        PTCAL_UNROLL
        for (int a = 0; a < 3; a++) {
            PTCAL_UNROLL
            for (int b = a; b < 3; b++) {
                ptcal_real v = ql[a] * ql[b] + ql[3 + a] * ql[3 + b] + ql[6 + a] * ql[6 + b] - (a == b);
                err += (a == b ? R_(1.0) : R_(2.0)) * v * v;
            }
        }
        mo[l].rotation_error = RSQRT(err);
        ax[l][0] = ql[7] - ql[5]; /* 2 sin(angle) n */
        ax[l][1] = ql[2] - ql[6];
        ax[l][2] = ql[3] - ql[1];
        vn[l] = RSQRT(ax[l][0] * ax[l][0] + ax[l][1] * ax[l][1] + ax[l][2] * ax[l][2]);
        cs[l] = R_(0.5) * (ql[0] + ql[4] + ql[8] - 1);
    }
    PTCAL_UNROLL
    for (int l = 0; l < nb; l++)
        mo[l].angle = ptcal__atan2_pos(R_(0.5) * vn[l], cs[l]);
    diagnose_axes((const ptcal_real(*)[9])q, nb, ax, vn, cs, mo);
}

/* Step 1: arguments and options; o receives the options in force. */
static ptcal_status calib_validate(const ptcal_real *h, int n, const ptcal_options *opt, ptcal_result *res,
                                   ptcal_options *o)
{
    if (!h || !res || n < 1)
        return PTCAL_ERR_ARG;
    if (n > PTCAL_MAX_HOMOGRAPHIES)
        return PTCAL_ERR_CAPACITY;
    if (opt)
        *o = *opt;
    else
        ptcal_options_default(o);
    if (!ptcal__are_options_valid(o))
        return PTCAL_ERR_ARG;
    if (o->constraints & PTCAL_SQUARE_PIXEL)
        o->constraints |= PTCAL_ZERO_SKEW;
    return PTCAL_OK;
}

/* The normalisation: from the image size, or bootstrapped (a scale from the
 * homographies, then centre and scale from a first solve). */
static ptcal_status calib_normalise(ptcal_src *src, const ptcal_options *o)
{
    ptcal_norm *nm = &src->nm;
    const ptcal_real *h = src->h;
    const int n = src->n;
    const unsigned cons = o->constraints;
    nm->cx = nm->cy = 0;
    nm->s = 1;
    if (o->width > 0) {
        nm->cx = R_(0.5) * (o->width - 1);
        nm->cy = R_(0.5) * (o->height - 1);
        nm->s = R_(0.5) * (o->width + o->height);
    } else {
        for (int i = 0; i < n; i++) {
            if (!ptcal__finite9(h + 9 * i))
                return PTCAL_ERR_NONFINITE;
            if (!(RFABS(ptcal_mat3_det(h + 9 * i)) > 0))
                return PTCAL_ERR_SINGULAR;
        }
        ptcal__scale_guess(h, n, nm);
        ptcal__src_reset(src);
        ptcal_real k0[9];
        if (ptcal__hartley(src, cons & ~PTCAL_KNOWN_PP, k0) == PTCAL_OK ||
            ptcal__alg2(src, cons & ~PTCAL_KNOWN_PP, k0) == PTCAL_OK) {
            ptcal_real kp[9];
            denormalise(nm, k0, kp);
            nm->cx = kp[2];
            nm->cy = kp[5];
            nm->s = R_(0.5) * (kp[0] + kp[4]);
        }
    }
    if (cons & PTCAL_KNOWN_PP) {
        nm->cx = o->cx;
        nm->cy = o->cy;
    }
    return PTCAL_OK;
}

/* Step 2: the method, in pixels.  When it fails, or stops before it has
 * seen every homography, every homography is checked so that the status
 * names the real cause (a bad homography, or one axis). */
static ptcal_status calib_run(ptcal_src *src, const ptcal_options *o, ptcal_method method, ptcal_real k[9])
{
    const unsigned cons = o->constraints;
    ptcal_status st = calib_normalise(src, o);
    if (st != PTCAL_OK)
        return st;
    ptcal_real kn[9];
    ptcal__src_reset(src);
    src->need_f = method == PTCAL_METHOD_ALG2                                     ? PTCAL_NEED_F
                  : method == PTCAL_METHOD_FORMULA || method == PTCAL_METHOD_ALG1 ? PTCAL_NEED_ANGLE
                                                                                  : PTCAL_NEED_CLASS;
    const ptcal_status mst = run_method(method, src, cons, kn);
    src->need_f = PTCAL_NEED_F;
    if (mst != PTCAL_OK || src->seen < src->n) {
        ptcal__src_reset(src);
        for (int i = 0; i < src->n; i++) {
            ptcal_prep p;
            st = ptcal__get(src, i, &p);
            if (st != PTCAL_OK)
                return st;
        }
    }
    if (ptcal__is_one_axis(src->scatter, o->min_axis_angle) && !(cons & PTCAL_SQUARE_PIXEL))
        return PTCAL_ERR_ONE_AXIS;
    if (mst != PTCAL_OK)
        return mst;
    denormalise(&src->nm, kn, k);
    if (cons & PTCAL_KNOWN_PP) {
        k[2] = o->cx;
        k[5] = o->cy;
    }
    if (!ptcal_mat3_isfinite(k) || !(k[0] > 0) || !(k[4] > 0))
        return PTCAL_ERR_NOT_POSDEF;
    return PTCAL_OK;
}

/* Step 3: the per-homography diagnostics under K, and the result.  Every
 * division in diagnose() has a non-zero divisor once the homographies
 * passed ptcal__prepare (det H != 0; Q has a complex pair, so its skew part
 * is non-zero; the symmetric-branch column has a diagonal >= (1 - cos)/3 >
 * 0), so they can only fail to be finite by overflow.  When the magnitudes
 * rule that out they are written in one pass; otherwise a first pass checks
 * them all before anything is written to *res. */
static ptcal_status calib_report(const ptcal_src *src, const ptcal_real k[9], ptcal_method method, ptcal_result *res)
{
    const ptcal_real *h = src->h;
    const int n = src->n;
    /* K^{-1} of the upper-triangular K (k[0], k[4] > 0 and finite; an
     * overflow here makes the bound below fail, so pass 0 catches it) */
#if PTCAL_SPEED
    const ptcal_real ia = R_(1.0) / k[0], ib = R_(1.0) / k[4];
    const ptcal_real ki[9] = {ia, -k[1] * ia * ib, (k[1] * k[5] * ib - k[2]) * ia, 0, ib, -k[5] * ib, 0, 0, 1};
#else
    ptcal_real ki[9];
    if (ptcal_mat3_inverse(k, ki) != PTCAL_OK)
        return PTCAL_ERR_NOT_POSDEF;
#endif
    ptcal_real km = 0, kim = 0;
    for (int i = 0; i < 9; i++) {
        km = RFABS(k[i]) > km ? RFABS(k[i]) : km;
        kim = RFABS(ki[i]) > kim ? RFABS(ki[i]) : kim;
    }
    int safe = km * kim < DIAG_K_BOUND;
    for (int i = 0; i < n && safe; i++) {
        ptcal_real hm = 0;
        for (int j = 0; j < 9; j++)
            hm = RFABS(h[9 * i + j]) > hm ? RFABS(h[9 * i + j]) : hm;
        if (PTCAL_SPEED && src->ik && src->ik[i] != 0) { /* |ik| = |det H|^(-1/3), kept from the preparation */
            const ptcal_real hs = hm * RFABS(src->ik[i]);
            safe = hs * hs * hs < DIAG_H_BOUND;
            continue;
        }
        safe = hm * hm * hm < DIAG_H_BOUND * RFABS(ptcal_mat3_det(h + 9 * i));
    }
    for (int pass = safe ? 1 : 0; pass < 2; pass++) {
        ptcal_real acc = 0;
        for (int i = 0; i < n; i += PTCAL_LANES) {
            const int nb = n - i < PTCAL_LANES ? n - i : PTCAL_LANES;
            ptcal_motion mo[PTCAL_LANES];
            const ptcal_real *sc = PTCAL_SPEED && src->ik ? &src->ik[i] : 0;
            if (PTCAL_LANES > 1 && nb == PTCAL_LANES) /* constant lane counts: unrolled copies */
                diagnose(h + 9 * i, PTCAL_LANES, sc, k, ki, mo);
            else
                diagnose(h + 9 * i, 1, sc, k, ki, mo);
            for (int l = 0; l < nb; l++) {
                if (!ptcal_isfinite_r(mo[l].rotation_error) || !ptcal_isfinite_r(mo[l].angle) ||
                    !ptcal_isfinite_r(mo[l].axis[0]) || !ptcal_isfinite_r(mo[l].axis[1]) ||
                    !ptcal_isfinite_r(mo[l].axis[2]))
                    return PTCAL_ERR_NOT_POSDEF; /* pass 0 (pass 1 only runs when the bounds hold) */
                acc += ptcal_sq(mo[l].rotation_error);
                if (pass == 1)
                    res->motion[i + l] = mo[l];
            }
        }
        if (pass == 1)
            res->rms_rotation_error = RSQRT(acc / (ptcal_real)n);
    }
    for (int i = 0; i < 9; i++)
        res->K[i] = k[i];
    res->fx = k[0];
    res->fy = k[4];
    res->skew = k[1];
    res->cx = k[2];
    res->cy = k[5];
    res->method = method;
    res->n = n;
    res->excluded = 0;
    return PTCAL_OK;
}

ptcal_status ptcal_calibrate(const ptcal_real *h, int n, const ptcal_options *opt, ptcal_result *res)
{
    ptcal_options o;
    ptcal_status st = calib_validate(h, n, opt, res, &o);
    if (st != PTCAL_OK)
        return st;
    const ptcal_method method = o.method == PTCAL_METHOD_AUTO ? PTCAL_METHOD_HARTLEY : o.method;
    ptcal_src src; /* field by field: no zero fill of the scale array */
#if PTCAL_SPEED
    ptcal_real ik[PTCAL_MAX_HOMOGRAPHIES];
    src.ik = ik;
#else
    src.ik = 0;
#endif
    src.h = h;
    src.n = n;
    src.opt = &o;
    src.need_f = PTCAL_NEED_F;
    ptcal_real k[9];
    st = calib_run(&src, &o, method, k);
    if (st != PTCAL_OK)
        return st;
    return calib_report(&src, k, method, res);
}

/* ptcal_motion.status was an int and keeps its layout (NEWS). */
PTCAL__STATIC_ASSERT(sizeof(((ptcal_motion *)0)->status) == sizeof(int), motion_status_is_int_sized);
