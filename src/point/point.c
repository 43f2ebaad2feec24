/* SPDX-License-Identifier: MIT */
/* Aiming: the calibrated rig model's kinematics (include/ptcal/point.h).
 * The two stages are handled as outer (the base, whose rotation comes
 * first in R) and inner, whichever of pan and tilt each is. */
#include "base/real.h"
#include "lens/lens_int.h"

#define DEG (RPI / 180)
/* rounding slack of the closed-form solve (cosines, ray lengths) */
#define TOL (64 * PTCAL_REAL_EPSILON)

/* One stage: unit axis, gain, zero, limits, in the solve's order. */
typedef struct stage {
    ptcal_real e[3];
    ptcal_real gain, zero, lo, hi;
} stage;

static ptcal_real dot3(const ptcal_real a[3], const ptcal_real b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void cross3(const ptcal_real a[3], const ptcal_real b[3], ptcal_real c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* out = Rot(e, ang) v (Rodrigues, e a unit vector); out may be v. */
static PTCAL_NOINLINE void rot(const ptcal_real e[3], ptcal_real ang, const ptcal_real v[3], ptcal_real out[3])
{
    const ptcal_real c = RCOS(ang), s = RSIN(ang), ev = dot3(e, v) * (1 - c);
    ptcal_real x[3];
    cross3(e, v, x);
    for (int k = 0; k < 3; k++)
        out[k] = v[k] * c + x[k] * s + e[k] * ev;
}

/* a + 2 pi k nearest ref (no floor in the core's libm set: atan2 wraps) */
static ptcal_real wrap(ptcal_real a, ptcal_real ref) { return ref + RATAN2(RSIN(a - ref), RCOS(a - ref)); }

ptcal_status ptcal_rig_model_check(const ptcal_rig_model *m)
{
    if (!m)
        return PTCAL_ERR_ARG;
    /* the reals of the struct, field by field (no layout assumption) */
    const ptcal_real r[] = {m->k1,          m->k2,           m->pan_axis[0],  m->pan_axis[1],
                            m->pan_axis[2], m->tilt_axis[0], m->tilt_axis[1], m->tilt_axis[2],
                            m->pan_gain,    m->tilt_gain,    m->pan_zero,     m->tilt_zero,
                            m->pan_min,     m->pan_max,      m->tilt_min,     m->tilt_max};
    if (!ptcal__finite9(m->K) || !ptcal__finite_n(r, (int)(sizeof r / sizeof r[0])))
        return PTCAL_ERR_NONFINITE;
    if (!(m->K[0] > 0 && m->K[4] > 0) || m->K[3] != 0 || m->K[6] != 0 || m->K[7] != 0 || m->K[8] != 1)
        return PTCAL_ERR_ARG;
    ptcal_real c[3];
    cross3(m->pan_axis, m->tilt_axis, c);
    const ptcal_real lp = dot3(m->pan_axis, m->pan_axis), lt = dot3(m->tilt_axis, m->tilt_axis);
    /* parallel: sin of the angle between the axes under 1e-3 */
    if (!(lp > 0 && lt > 0) || !(dot3(c, c) > R_(1e-6) * lp * lt))
        return PTCAL_ERR_ARG;
    if (!(RFABS(m->pan_gain) > R_(1e-6) && RFABS(m->tilt_gain) > R_(1e-6)))
        return PTCAL_ERR_ARG;
    if (m->stacking != PTCAL_TILT_ON_PAN && m->stacking != PTCAL_PAN_ON_TILT)
        return PTCAL_ERR_ARG;
    if (!ptcal__is_lens_monotonic(m->k1, m->k2, R_(0.01)))
        return PTCAL_ERR_ARG;
    return PTCAL_OK;
}

void ptcal_rig_model_init(ptcal_rig_model *m, ptcal_real fx, ptcal_real fy, ptcal_real cx, ptcal_real cy, int width,
                          int height)
{
    if (!m)
        return;
    const ptcal_rig_model z = {{fx, 0, cx, 0, fy, cy, 0, 0, 1},
                               0,
                               0,
                               width,
                               height,
                               {0, 1, 0},
                               {1, 0, 0},
                               1,
                               1,
                               0,
                               0,
                               PTCAL_TILT_ON_PAN,
                               0,
                               0,
                               0,
                               0};
    *m = z;
}

ptcal_status ptcal_rig_model_from_result(ptcal_rig_model *m, const ptcal_rig_result *r)
{
    if (!m || !r || r->n <= 0)
        return PTCAL_ERR_ARG;
    ptcal_rig_model t;
    ptcal_rig_model_init(&t, r->fx, r->fy, r->cx, r->cy, r->width, r->height);
    t.K[1] = r->skew;
    t.k1 = r->k1;
    t.k2 = r->k2;
    for (int k = 0; k < 3; k++) {
        t.pan_axis[k] = r->pan_axis[k];
        t.tilt_axis[k] = r->tilt_axis[k];
    }
    t.pan_gain = r->pan_gain;
    t.tilt_gain = r->tilt_gain;
    const ptcal_status st = ptcal_rig_model_check(&t);
    if (st == PTCAL_OK)
        *m = t;
    return st;
}

/* The model's stages in the solve's order: s[0] the outer one. */
static ptcal_status setup(const ptcal_rig_model *m, stage s[2])
{
    const ptcal_status st = ptcal_rig_model_check(m);
    if (st != PTCAL_OK)
        return st;
    const int pan = m->stacking == PTCAL_TILT_ON_PAN ? 0 : 1;
    stage *p = &s[pan], *t = &s[1 - pan];
    const ptcal_real lp = RSQRT(dot3(m->pan_axis, m->pan_axis)), lt = RSQRT(dot3(m->tilt_axis, m->tilt_axis));
    for (int k = 0; k < 3; k++) {
        p->e[k] = m->pan_axis[k] / lp;
        t->e[k] = m->tilt_axis[k] / lt;
    }
    p->gain = m->pan_gain * DEG;
    t->gain = m->tilt_gain * DEG;
    p->zero = m->pan_zero;
    t->zero = m->tilt_zero;
    p->lo = m->pan_min;
    p->hi = m->pan_max;
    t->lo = m->tilt_min;
    t->hi = m->tilt_max;
    return PTCAL_OK;
}

/* The unit ray of pixel (x, y) in its camera's frame, through the lens. */
static ptcal_status ray(const ptcal_rig_model *m, ptcal_real x, ptcal_real y, ptcal_real d[3])
{
    const ptcal_real yd = (y - m->K[5]) / m->K[4];
    const ptcal_real pd[2] = {(x - m->K[2] - m->K[1] * yd) / m->K[0], yd};
    ptcal_real p[2];
    if (ptcal_undistort(m->k1, m->k2, pd, p) != PTCAL_OK)
        return PTCAL_ERR_UNREACHABLE; /* past the fold: no ray */
    const ptcal_real l = RSQRT(p[0] * p[0] + p[1] * p[1] + 1);
    d[0] = p[0] / l;
    d[1] = p[1] / l;
    d[2] = 1 / l;
    return PTCAL_OK;
}

/* Everything ptcal_point and ptcal_project share: the stages, the commands
 * of the current pose in stage order, their real angles (radians), and the
 * home-frame ray of pixel (x, y) seen there. */
typedef struct pose {
    stage s[2];
    ptcal_real cmd[2], ang[2];
    ptcal_real d[3];
} pose;

static ptcal_status at_pose(const ptcal_rig_model *m, ptcal_real pan_now, ptcal_real tilt_now, ptcal_real x,
                            ptcal_real y, pose *q)
{
    ptcal_status st = setup(m, q->s);
    if (st != PTCAL_OK)
        return st;
    const int pan = m->stacking == PTCAL_TILT_ON_PAN ? 0 : 1;
    q->cmd[pan] = pan_now;
    q->cmd[1 - pan] = tilt_now;
    for (int i = 0; i < 2; i++)
        q->ang[i] = q->s[i].gain * (q->cmd[i] - q->s[i].zero);
    if ((st = ray(m, x, y, q->d)) != PTCAL_OK)
        return st;
    /* home frame: R = Rot(e0, a0) Rot(e1, a1) */
    rot(q->s[1].e, q->ang[1], q->d, q->d);
    rot(q->s[0].e, q->ang[0], q->d, q->d);
    return PTCAL_OK;
}

static int in_limits(const stage *s, ptcal_real cmd) { return !(s->lo < s->hi) || (cmd >= s->lo && cmd <= s->hi); }

ptcal_status ptcal_point(const ptcal_rig_model *m, ptcal_real pan_now, ptcal_real tilt_now, ptcal_real x, ptcal_real y,
                         ptcal_real u, ptcal_real v, ptcal_real *dpan, ptcal_real *dtilt)
{
    if (!m || !dpan || !dtilt)
        return PTCAL_ERR_ARG;
    const ptcal_real in[6] = {pan_now, tilt_now, x, y, u, v};
    if (!ptcal__finite_n(in, 6))
        return PTCAL_ERR_NONFINITE;
    pose q;
    ptcal_real n[3], c[3];
    ptcal_status st = at_pose(m, pan_now, tilt_now, x, y, &q);
    if (st == PTCAL_OK)
        st = ray(m, u, v, n);
    if (st != PTCAL_OK)
        return st;
    /* Rot(e0, a0) Rot(e1, a1) n = d.  The outer rotation keeps the
     * component along e0, so e0 . Rot(e1, a1) n = e0 . d, by Rodrigues
     * A cos a1 + B sin a1 + C = e0 . d: the inner angle, two of them. */
    const ptcal_real *e0 = q.s[0].e, *e1 = q.s[1].e;
    const ptcal_real ab = dot3(e0, e1), bn = dot3(e1, n);
    cross3(e1, n, c);
    const ptcal_real A = dot3(e0, n) - ab * bn, B = dot3(e0, c), rhs = dot3(e0, q.d) - ab * bn;
    const ptcal_real rho = RHYPOT(A, B);
    ptcal_real a1[2];
    int na = 1;
    if (rho <= TOL) { /* n along e1 (the inner stage cannot move it): reached or not at all */
        if (RFABS(rhs) > TOL)
            return PTCAL_ERR_UNREACHABLE;
        a1[0] = q.ang[1];
    } else {
        ptcal_real cs = rhs / rho;
        if (RFABS(cs) > 1 + TOL)
            return PTCAL_ERR_UNREACHABLE;
        cs = cs > 1 ? 1 : cs < -1 ? -1 : cs;
        const ptcal_real phi = RATAN2(B, A), w = RACOS(cs);
        a1[0] = wrap(phi + w, q.ang[1]);
        a1[1] = wrap(phi - w, q.ang[1]);
        na = 2;
        if (RFABS(a1[1] - q.ang[1]) < RFABS(a1[0] - q.ang[1])) { /* the nearer first */
            const ptcal_real t = a1[0];
            a1[0] = a1[1];
            a1[1] = t;
        }
    }
    for (int i = 0; i < na; i++) {
        /* then the outer angle: it turns w = Rot(e1, a1) n into d about e0
         * (the angle between their parts across e0) */
        ptcal_real w[3], cmd[2];
        rot(e1, a1[i], n, w);
        cross3(w, q.d, c);
        const ptcal_real sn = dot3(e0, c), cn = dot3(w, q.d) - dot3(e0, w) * dot3(e0, q.d);
        const ptcal_real a0 = RHYPOT(sn, cn) <= TOL ? q.ang[0] : wrap(RATAN2(sn, cn), q.ang[0]);
        cmd[0] = a0 / q.s[0].gain + q.s[0].zero;
        cmd[1] = a1[i] / q.s[1].gain + q.s[1].zero;
        if (in_limits(&q.s[0], cmd[0]) && in_limits(&q.s[1], cmd[1])) {
            const int pan = m->stacking == PTCAL_TILT_ON_PAN ? 0 : 1;
            *dpan = cmd[pan] - pan_now;
            *dtilt = cmd[1 - pan] - tilt_now;
            return PTCAL_OK;
        }
    }
    return PTCAL_ERR_UNREACHABLE;
}

ptcal_status ptcal_project(const ptcal_rig_model *m, ptcal_real pan_now, ptcal_real tilt_now, ptcal_real dpan,
                           ptcal_real dtilt, ptcal_real x, ptcal_real y, ptcal_real *u, ptcal_real *v)
{
    if (!m || !u || !v)
        return PTCAL_ERR_ARG;
    const ptcal_real in[6] = {pan_now, tilt_now, dpan, dtilt, x, y};
    if (!ptcal__finite_n(in, 6))
        return PTCAL_ERR_NONFINITE;
    pose q;
    const ptcal_status st = at_pose(m, pan_now, tilt_now, x, y, &q);
    if (st != PTCAL_OK)
        return st;
    const int pan = m->stacking == PTCAL_TILT_ON_PAN ? 0 : 1;
    const ptcal_real dc[2] = {pan ? dtilt : dpan, pan ? dpan : dtilt};
    /* R^T d = Rot(e1, -a1) Rot(e0, -a0) d at the new command */
    ptcal_real n[3] = {q.d[0], q.d[1], q.d[2]};
    rot(q.s[0].e, -q.s[0].gain * (q.cmd[0] + dc[0] - q.s[0].zero), n, n);
    rot(q.s[1].e, -q.s[1].gain * (q.cmd[1] + dc[1] - q.s[1].zero), n, n);
    if (!(n[2] > R_(1e-6)))
        return PTCAL_ERR_UNREACHABLE; /* behind the camera (or on its image plane) */
    const ptcal_real p[2] = {n[0] / n[2], n[1] / n[2]};
    if (!ptcal__is_lens_monotonic(m->k1, m->k2, p[0] * p[0] + p[1] * p[1]))
        return PTCAL_ERR_UNREACHABLE; /* past the fold: the lens never shows it */
    ptcal_real pd[2];
    ptcal_distort(m->k1, m->k2, p, pd);
    const ptcal_real uu = m->K[0] * pd[0] + m->K[1] * pd[1] + m->K[2], vv = m->K[4] * pd[1] + m->K[5];
    if (!ptcal_isfinite_r(uu) || !ptcal_isfinite_r(vv))
        return PTCAL_ERR_UNREACHABLE;
    *u = uu;
    *v = vv;
    return PTCAL_OK;
}

/* The angle between the rays of two pixels, degrees. */
static ptcal_status between(const ptcal_rig_model *m, ptcal_real x0, ptcal_real y0, ptcal_real x1, ptcal_real y1,
                            ptcal_real *deg)
{
    ptcal_real a[3], b[3], c[3];
    ptcal_status st = ray(m, x0, y0, a);
    if (st == PTCAL_OK)
        st = ray(m, x1, y1, b);
    if (st != PTCAL_OK)
        return st;
    cross3(a, b, c);
    *deg = RATAN2(RSQRT(dot3(c, c)), dot3(a, b)) / DEG;
    return PTCAL_OK;
}

ptcal_status ptcal_fov(const ptcal_rig_model *m, ptcal_real *h_deg, ptcal_real *v_deg, ptcal_real *d_deg)
{
    ptcal_status st = ptcal_rig_model_check(m);
    if (st != PTCAL_OK)
        return st;
    if (m->width <= 0 || m->height <= 0)
        return PTCAL_ERR_ARG;
    const ptcal_real w = (ptcal_real)m->width, h = (ptcal_real)m->height;
    ptcal_real f[3];
    if ((st = between(m, 0, m->K[5], w, m->K[5], &f[0])) != PTCAL_OK ||
        (st = between(m, m->K[2], 0, m->K[2], h, &f[1])) != PTCAL_OK ||
        (st = between(m, 0, 0, w, h, &f[2])) != PTCAL_OK)
        return st;
    if (h_deg)
        *h_deg = f[0];
    if (v_deg)
        *v_deg = f[1];
    if (d_deg)
        *d_deg = f[2];
    return PTCAL_OK;
}
