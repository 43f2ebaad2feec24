/*
 * ptcal_calibrate: validation, normalisation, method dispatch, and the
 * per-homography diagnostics.
 */
#include "internal.h"

static const char *const method_names[] = {"auto", "hartley", "formula", "alg1", "alg2"};

const char *ptcal_method_name(ptcal_method m)
{
    if ((unsigned)m >= sizeof method_names / sizeof method_names[0])
        return "unknown";
    return method_names[m];
}

static int str_eq(const char *a, const char *b)
{
    while (*a && *a == *b) {
        a++;
        b++;
    }
    return *a == *b;
}

int ptcal_method_from_name(const char *name)
{
    if (!name)
        return -1;
    for (int i = 0; i < (int)(sizeof method_names / sizeof method_names[0]); i++)
        if (str_eq(name, method_names[i]))
            return i;
    return -1;
}

static int options_valid(const ptcal_options *o)
{
    if ((unsigned)o->method > (unsigned)PTCAL_METHOD_ALG2)
        return 0;
    if (o->constraints & ~(PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL | PTCAL_KNOWN_PP))
        return 0;
    if (!ptcal_isfinite_r(o->width) || !ptcal_isfinite_r(o->height) || o->width < 0 || o->height < 0)
        return 0;
    if ((o->width > 0) != (o->height > 0))
        return 0;
    if ((o->constraints & PTCAL_KNOWN_PP) && (!ptcal_isfinite_r(o->cx) || !ptcal_isfinite_r(o->cy)))
        return 0;
    if (!(o->min_angle >= 0) || !(o->rotation_tol > 0) || !(o->min_axis_angle >= 0) ||
        !(o->axis_tol > 0) || !ptcal_isfinite_r(o->min_angle) || !ptcal_isfinite_r(o->rotation_tol) ||
        !ptcal_isfinite_r(o->min_axis_angle) || !ptcal_isfinite_r(o->axis_tol))
        return 0;
    return 1;
}

/* Spread of the fixed axes: from the scatter S = sum t3 t3^T (signs do not
 * matter), 2 atan(sqrt(l2 / l1)) -- exactly the angle between the axes for
 * two homographies, 0 when all share one axis.  Also validates every
 * homography (returns its status, index in *bad). */
static PTCAL_NOINLINE int axis_spread(const ptcal_src *src, ptcal_real *spread, int *bad)
{
    ptcal_real s[9] = {0};
    for (int i = 0; i < src->n; i++) {
        ptcal_prep p;
        int st = ptcal__get(src, i, &p);
        if (st != PTCAL_OK) {
            *bad = i;
            return st;
        }
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++)
                s[3 * r + c] += p.t3[r] * p.t3[c];
    }
    /* eigenvalues of the symmetric S (trigonometric form, no vectors needed) */
    ptcal_real q = (s[0] + s[4] + s[8]) / R_(3.0);
    ptcal_real p1 = s[1] * s[1] + s[2] * s[2] + s[5] * s[5];
    ptcal_real p2 = ptcal_sq(s[0] - q) + ptcal_sq(s[4] - q) + ptcal_sq(s[8] - q) + R_(2.0) * p1;
    ptcal_real pp = RSQRT(p2 / R_(6.0));
    ptcal_real l1 = q, l2 = q;
    if (pp > 0) {
        ptcal_real b[9];
        for (int i = 0; i < 9; i++)
            b[i] = s[i] / pp;
        b[0] -= q / pp;
        b[4] -= q / pp;
        b[8] -= q / pp;
        ptcal_real r = ptcal_mat3_det(b) / R_(2.0);
        r = r < -1 ? -1 : (r > 1 ? 1 : r);
        ptcal_real phi = RACOS(r) / R_(3.0);
        l1 = q + R_(2.0) * pp * RCOS(phi);
        ptcal_real l3 = q + R_(2.0) * pp * RCOS(phi + R_(2.0) * RPI / R_(3.0));
        l2 = R_(3.0) * q - l1 - l3;
    }
    *spread = (l1 > 0 && l2 > 0) ? R_(2.0) * RATAN2(RSQRT(l2), RSQRT(l1)) : 0;
    return PTCAL_OK;
}

static int run_method(ptcal_method m, const ptcal_src *src, unsigned constraints, ptcal_real kn[9])
{
    switch (m) {
    case PTCAL_METHOD_HARTLEY: return ptcal__hartley(src, constraints, kn);
    case PTCAL_METHOD_FORMULA: return ptcal__known_axis(src, 0, constraints, kn);
    case PTCAL_METHOD_ALG1: return ptcal__known_axis(src, 1, constraints, kn);
    case PTCAL_METHOD_ALG2: return ptcal__alg2(src, constraints, kn);
    default: return PTCAL_ERR_ARG;
    }
}

/* K in pixels from K' in normalised coordinates: K = N^{-1} K'. */
static void denormalise(const ptcal_norm *nm, const ptcal_real kn[9], ptcal_real k[9])
{
    ptcal_real ni[9] = {nm->s, 0, nm->cx, 0, nm->s, nm->cy, 0, 0, 1};
    ptcal_mat3_mul(ni, kn, k);
    for (int i = 0; i < 9; i++)
        k[i] /= k[8];
    k[3] = k[6] = k[7] = 0;
}

static PTCAL_NOINLINE void diagnose(const ptcal_real h[9], const ptcal_prep *p, const ptcal_real k[9],
                     const ptcal_norm *nm, ptcal_motion *mo)
{
    ptcal_real ki[9], t[9], q[9], qt[9], e[9];
    ptcal_mat3_inverse(k, ki);
    ptcal_mat3_mul(ki, h, t);
    ptcal_mat3_mul(t, k, q);
    ptcal_real d = RCBRT(ptcal_mat3_det(q));
    for (int i = 0; i < 9; i++)
        q[i] /= d;
    ptcal_mat3_transpose(q, qt);
    ptcal_mat3_mul(qt, q, e);
    e[0] -= 1;
    e[4] -= 1;
    e[8] -= 1;
    mo->rotation_error = ptcal_mat3_norm(e);
    mo->angle = p->angle;
    /* axis = K^{-1} N^{-1} t3 */
    ptcal_real ni[9] = {nm->s, 0, nm->cx, 0, nm->s, nm->cy, 0, 0, 1}, tp[3], ax[3];
    ptcal_mat3_mulv(ni, p->t3, tp);
    ptcal_mat3_mulv(ki, tp, ax);
    ptcal_real an = ptcal_vec3_norm(ax);
    ptcal_real vee[3] = {q[7] - q[5], q[2] - q[6], q[3] - q[1]};
    if (ptcal_vec3_dot(vee, ax) < 0)
        an = -an;
    for (int i = 0; i < 3; i++)
        mo->axis[i] = ax[i] / an;
    mo->camera_axis = ptcal__nearest_axis(mo->axis);
    mo->status = PTCAL_OK;
}

int ptcal_calibrate(const ptcal_real (*h)[9], int n, const ptcal_options *opt, ptcal_result *res)
{
    if (!h || !res || n < 1)
        return PTCAL_ERR_ARG;
    if (n > PTCAL_MAX_HOMOGRAPHIES)
        return PTCAL_ERR_CAPACITY;
    ptcal_options o;
    if (opt)
        o = *opt;
    else
        ptcal_options_default(&o);
    if (!options_valid(&o))
        return PTCAL_ERR_ARG;
    for (int i = 0; i < n; i++)
        if (!ptcal_mat3_isfinite(h[i]))
            return PTCAL_ERR_NONFINITE;
    unsigned cons = o.constraints;
    if (cons & PTCAL_SQUARE_PIXEL)
        cons |= PTCAL_ZERO_SKEW;
    ptcal_method method = o.method == PTCAL_METHOD_AUTO ? PTCAL_METHOD_ALG2 : o.method;

    ptcal_src src = {h, n, {0, 0, 1}, &o};
    ptcal_norm *nm = &src.nm;
    int st, bad = 0;
    if (o.width > 0) {
        nm->cx = R_(0.5) * (o.width - 1);
        nm->cy = R_(0.5) * (o.height - 1);
        nm->s = R_(0.5) * (o.width + o.height);
    } else {
        /* Bootstrap: a scale from the homographies, then centre and scale
         * from a first solve. */
        for (int i = 0; i < n; i++)
            if (!(RFABS(ptcal_mat3_det(h[i])) > 0))
                return PTCAL_ERR_SINGULAR;
        ptcal__scale_guess(h, n, nm);
        ptcal_real k0[9];
        if (ptcal__hartley(&src, cons & ~PTCAL_KNOWN_PP, k0) == PTCAL_OK ||
            ptcal__alg2(&src, cons & ~PTCAL_KNOWN_PP, k0) == PTCAL_OK) {
            ptcal_real kp[9];
            denormalise(nm, k0, kp);
            nm->cx = kp[2];
            nm->cy = kp[5];
            nm->s = R_(0.5) * (kp[0] + kp[4]);
        }
    }
    if (cons & PTCAL_KNOWN_PP) {
        nm->cx = o.cx;
        nm->cy = o.cy;
    }
    ptcal_real spread;
    st = axis_spread(&src, &spread, &bad);
    if (st != PTCAL_OK)
        return st;
    if (spread < o.min_axis_angle && !(cons & PTCAL_SQUARE_PIXEL))
        return PTCAL_ERR_ONE_AXIS;
    ptcal_real kn[9], k[9];
    st = run_method(method, &src, cons, kn);
    if (st != PTCAL_OK)
        return st;
    denormalise(nm, kn, k);
    if (cons & PTCAL_KNOWN_PP) {
        k[2] = o.cx;
        k[5] = o.cy;
    }
    if (!ptcal_mat3_isfinite(k) || !(k[0] > 0) || !(k[4] > 0))
        return PTCAL_ERR_NOT_POSDEF;
    /* Diagnostics: checked in full before anything is written to *res. */
    for (int pass = 0; pass < 2; pass++) {
        ptcal_real acc = 0;
        for (int i = 0; i < n; i++) {
            ptcal_prep p;
            ptcal_motion mo;
            st = ptcal__get(&src, i, &p);
            if (st != PTCAL_OK)
                return st;
            diagnose(h[i], &p, k, nm, &mo);
            if (!ptcal_isfinite_r(mo.rotation_error) || !ptcal_isfinite_r(mo.axis[0]) ||
                !ptcal_isfinite_r(mo.axis[1]) || !ptcal_isfinite_r(mo.axis[2]))
                return PTCAL_ERR_NOT_POSDEF;
            acc += ptcal_sq(mo.rotation_error);
            if (pass == 1)
                res->motion[i] = mo;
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
    return PTCAL_OK;
}
