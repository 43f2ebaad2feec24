/* SPDX-License-Identifier: MIT */
/* Aiming (ptcal/point.h) against truth built here: closed-form aims of a
 * hand-made rig, the forward kinematics of skewed axes formed with the
 * test's own Rodrigues and lens, the field of view by bisection, every
 * status; then the closed loop: the routine calibrates the simulated rig
 * (axes 2 degrees off, gains 1.04 and 0.96, k1 = -0.2, 640 x 480),
 * ptcal_point aims at pixels spread to the corners, and the simulator's
 * own projection says where each one landed, and so do its rendered
 * frames, where the test finds each point again. */
#include "testutil.h"
#include "simrig.h"

static unsigned char work[8u << 20] __attribute__((aligned(8)));

#define TOL_DEG (IS_FLOAT ? 2e-3 : 1e-9)
#define TOL_PX (IS_FLOAT ? 2e-2 : 1e-7)

/* ---- the test's own model: Rodrigues (m3_rot), OpenCV's lens ---- */

typedef struct truth {
    double k[5]; /* fx fy skew cx cy */
    double k1, k2;
    double pa[3], ta[3];
    double gp, gt;
    int pan_on_tilt;
} truth;

static void t_R(const truth *t, double p, double q, double r[9])
{
    double rp[9], rt[9];
    m3_rot(t->pa, t->gp * p * DEG, rp);
    m3_rot(t->ta, t->gt * q * DEG, rt);
    if (t->pan_on_tilt)
        m3_mul(rt, rp, r);
    else
        m3_mul(rp, rt, r);
}

/* ray (any length, z > 0) of the camera -> its pixel */
static void t_pix(const truth *t, const double n[3], double *u, double *v)
{
    const double x = n[0] / n[2], y = n[1] / n[2], r2 = x * x + y * y, g = 1 + t->k1 * r2 + t->k2 * r2 * r2;
    *u = t->k[0] * x * g + t->k[2] * y * g + t->k[3];
    *v = t->k[1] * y * g + t->k[4];
}

/* pixel -> ray (z = 1), the lens inverted by fixed-point iteration */
static void t_ray(const truth *t, double u, double v, double n[3])
{
    const double yd = (v - t->k[4]) / t->k[1], xd = (u - t->k[3] - t->k[2] * yd) / t->k[0];
    double x = xd, y = yd;
    for (int it = 0; it < 200; it++) {
        const double r2 = x * x + y * y, g = 1 + t->k1 * r2 + t->k2 * r2 * r2;
        x = xd / g;
        y = yd / g;
    }
    n[0] = x;
    n[1] = y;
    n[2] = 1;
}

static void mv(const double r[9], const double a[3], double o[3])
{
    for (int i = 0; i < 3; i++)
        o[i] = r[3 * i] * a[0] + r[3 * i + 1] * a[1] + r[3 * i + 2] * a[2];
}

static void mtv(const double r[9], const double a[3], double o[3])
{
    for (int i = 0; i < 3; i++)
        o[i] = r[i] * a[0] + r[3 + i] * a[1] + r[6 + i] * a[2];
}

/* where what (x, y) shows at command (p0, q0) appears at (p1, q1) */
static void t_land(const truth *t, double p0, double q0, double x, double y, double p1, double q1, double *u, double *v)
{
    double r0[9], r1[9], m[3], d[3], n[3];
    t_R(t, p0, q0, r0);
    t_R(t, p1, q1, r1);
    t_ray(t, x, y, m);
    mv(r0, m, d);
    mtv(r1, d, n);
    t_pix(t, n, u, v);
}

static void model_of(const truth *t, int w, int h, ptcal_rig_model *m)
{
    ptcal_rig_model_init(m, (ptcal_real)t->k[0], (ptcal_real)t->k[1], (ptcal_real)t->k[3], (ptcal_real)t->k[4], w, h);
    m->K[1] = (ptcal_real)t->k[2];
    m->k1 = (ptcal_real)t->k1;
    m->k2 = (ptcal_real)t->k2;
    for (int k = 0; k < 3; k++) {
        m->pan_axis[k] = (ptcal_real)t->pa[k];
        m->tilt_axis[k] = (ptcal_real)t->ta[k];
    }
    m->pan_gain = (ptcal_real)t->gp;
    m->tilt_gain = (ptcal_real)t->gt;
    m->stacking = t->pan_on_tilt ? PTCAL_PAN_ON_TILT : PTCAL_TILT_ON_PAN;
}

static double urand(unsigned *s)
{
    *s = *s * 1664525u + 1013904223u;
    return (*s >> 8) / 16777216.0;
}

/* A pinhole rig with exact axes y and x and gains 1.04, 0.96: the command
 * that centres a pixel seen at home has a closed form.  Tilt on pan,
 * R = Ry(a) Rx(b): R z = (cos b sin a, -sin b, cos b cos a), so a =
 * atan2(dx, dz), b = -atan2(dy, hypot(dx, dz)); pan on tilt, R = Rx(b)
 * Ry(a): R z = (sin a, -sin b cos a, cos b cos a), so b = atan2(-dy, dz),
 * a = atan2(dx, hypot(dy, dz)). */
static void test_closed_form(void **state)
{
    (void)state;
    for (int stack = 0; stack < 2; stack++) {
        ptcal_rig_model m;
        ptcal_rig_model_init(&m, 500, 500, 320, 240, 640, 480);
        m.pan_gain = (ptcal_real)1.04;
        m.tilt_gain = (ptcal_real)0.96;
        m.stacking = stack ? PTCAL_PAN_ON_TILT : PTCAL_TILT_ON_PAN;
        const double px[][2] = {{0, 0}, {639, 0}, {0, 479}, {639, 479}, {320, 240}, {100, 300}, {600, 100}};
        for (size_t i = 0; i < sizeof px / sizeof px[0]; i++) {
            const double dx = (px[i][0] - 320) / 500, dy = (px[i][1] - 240) / 500, dz = 1;
            double a, b;
            if (!stack) {
                a = atan2(dx, dz);
                b = -atan2(dy, hypot(dx, dz));
            } else {
                b = atan2(-dy, dz);
                a = atan2(dx, hypot(dy, dz));
            }
            ptcal_real p, t;
            assert_int_equal(ptcal_point(&m, 0, 0, (ptcal_real)px[i][0], (ptcal_real)px[i][1], 320, 240, &p, &t),
                             PTCAL_OK);
            const double ep = a / DEG / 1.04, et = b / DEG / 0.96;
            if (fabs(p - ep) > TOL_DEG || fabs(t - et) > TOL_DEG)
                fail_msg("stack %d pixel %g %g: %g %g, want %g %g", stack, px[i][0], px[i][1], (double)p, (double)t, ep,
                         et);
            /* the signs the header states: right of centre pans right (+), below tilts down (-) */
            if (px[i][0] > 320)
                assert_true(p > 0);
            if (px[i][1] > 240)
                assert_true(t < 0);
        }
    }
    /* zero offsets: home is the command (pan_zero, tilt_zero); relative
     * commands do not see them, the limits (absolute) do */
    ptcal_rig_model m;
    ptcal_rig_model_init(&m, 500, 500, 320, 240, 640, 480);
    m.pan_zero = 90;
    m.tilt_zero = -10;
    ptcal_real p, t;
    assert_int_equal(ptcal_point(&m, 90, -10, 820, 240, 320, 240, &p, &t), PTCAL_OK);
    assert_true(fabs(p - 45) < TOL_DEG && fabs(t) < TOL_DEG);
    m.pan_min = 0;
    m.pan_max = 120;
    assert_int_equal(ptcal_point(&m, 90, -10, 820, 240, 320, 240, &p, &t), PTCAL_ERR_UNREACHABLE);
    m.pan_max = 140;
    assert_int_equal(ptcal_point(&m, 90, -10, 820, 240, 320, 240, &p, &t), PTCAL_OK);
    assert_true(fabs(p - 45) < TOL_DEG);
}

/* Skewed, non-orthogonal axes, gains, a lens and skew, from poses away
 * from home, both stackings: the command the test's own forward model
 * used is what ptcal_point finds, and ptcal_project lands where that
 * model says. */
static void test_against_forward(void **state)
{
    (void)state;
    unsigned seed = 5;
    for (int stack = 0; stack < 2; stack++) {
        const truth t = {{520, 525, 0.4, 322, 236}, -0.2, 0.03, {0.12, 1, -0.05}, {1, 0.08, 0.1}, 1.04, 0.96, stack};
        ptcal_rig_model m;
        model_of(&t, 640, 480, &m);
        double worst_deg = 0, worst_px = 0;
        int done = 0;
        for (int trial = 0; trial < 300; trial++) {
            const double p0 = 60 * urand(&seed) - 30, q0 = 40 * urand(&seed) - 20;
            const double p1 = p0 + 50 * urand(&seed) - 25, q1 = q0 + 36 * urand(&seed) - 18;
            /* a target pixel anywhere in the frame, and what it will show:
             * the pixel at the current pose that sees the same ray */
            const double u = 630 * urand(&seed) + 5, v = 470 * urand(&seed) + 5;
            double r0[9], r1[9], n[3], d[3], mm[3], x, y;
            t_R(&t, p0, q0, r0);
            t_R(&t, p1, q1, r1);
            t_ray(&t, u, v, n);
            mv(r1, n, d);
            mtv(r0, d, mm);
            if (mm[2] <= 0.3)
                continue;
            t_pix(&t, mm, &x, &y);
            if (x < 0 || x > 639 || y < 0 || y > 479)
                continue; /* not in the frame now */
            ptcal_real dp, dq, uu, vv;
            const ptcal_status st = ptcal_point(&m, (ptcal_real)p0, (ptcal_real)q0, (ptcal_real)x, (ptcal_real)y,
                                                (ptcal_real)u, (ptcal_real)v, &dp, &dq);
            if (st != PTCAL_OK)
                fail_msg("stack %d trial %d: status %d", stack, trial, st);
            const double e = fmax(fabs(dp - (p1 - p0)), fabs(dq - (q1 - q0)));
            worst_deg = fmax(worst_deg, e);
            if (e > TOL_DEG * 10)
                fail_msg("stack %d trial %d: (%g %g) want (%g %g)", stack, trial, (double)dp, (double)dq, p1 - p0,
                         q1 - q0);
            /* the inverse: after the true command, (x, y) is at (u, v) */
            assert_int_equal(ptcal_project(&m, (ptcal_real)p0, (ptcal_real)q0, (ptcal_real)(p1 - p0),
                                           (ptcal_real)(q1 - q0), (ptcal_real)x, (ptcal_real)y, &uu, &vv),
                             PTCAL_OK);
            const double ep = hypot(uu - u, vv - v);
            worst_px = fmax(worst_px, ep);
            if (ep > TOL_PX * 10)
                fail_msg("stack %d trial %d: projects to %g %g, want %g %g", stack, trial, (double)uu, (double)vv, u,
                         v);
            done++;
        }
        print_message("stack %d: %d aims, worst command error %.3g deg, projection %.3g px\n", stack, done, worst_deg,
                      worst_px);
        assert_true(done > 150);
    }
}

/* The reach of non-orthogonal axes: pan about y, tilt about (1, 1, 0) (45
 * degrees between them).  The inner stage turns the optical axis z, which
 * is perpendicular to (1, 1, 0), on a circle whose y component is at most
 * sin 45 = 0.707: a ray seen steeper than 45 degrees below the pan's
 * equator can never be centred. */
static void test_unreachable(void **state)
{
    (void)state;
    ptcal_rig_model m;
    ptcal_rig_model_init(&m, 200, 200, 320, 240, 640, 480);
    m.tilt_axis[0] = 1;
    m.tilt_axis[1] = 1;
    ptcal_real p, t, u, v;
    /* 239 / 200 below: 50 degrees, out of reach */
    assert_int_equal(ptcal_point(&m, 0, 0, 320, 479, 320, 240, &p, &t), PTCAL_ERR_UNREACHABLE);
    /* 160 / 200: 38.7 degrees, reached, and the command really centres it */
    assert_int_equal(ptcal_point(&m, 0, 0, 320, 400, 320, 240, &p, &t), PTCAL_OK);
    assert_int_equal(ptcal_project(&m, 0, 0, p, t, 320, 400, &u, &v), PTCAL_OK);
    assert_true(fabs(u - 320) < TOL_PX && fabs(v - 240) < TOL_PX);
    /* behind the camera after half a turn */
    ptcal_rig_model_init(&m, 500, 500, 320, 240, 640, 480);
    assert_int_equal(ptcal_project(&m, 0, 0, 180, 0, 320, 240, &u, &v), PTCAL_ERR_UNREACHABLE);
    /* a pixel past the lens's fold (k1 = -0.2: the distorted radius peaks
     * at 0.86) has no ray; a ray past it is out of view */
    m.k1 = (ptcal_real)-0.2;
    assert_int_equal(ptcal_point(&m, 0, 0, 320 + 500, 240, 320, 240, &p, &t), PTCAL_ERR_UNREACHABLE);
    assert_int_equal(ptcal_point(&m, 0, 0, 320, 240, 320 + 500, 240, &p, &t), PTCAL_ERR_UNREACHABLE);
    assert_int_equal(ptcal_project(&m, 0, 0, -60, 0, 320, 240, &u, &v), PTCAL_ERR_UNREACHABLE);
    assert_int_equal(ptcal_project(&m, 0, 0, -30, 0, 320, 240, &u, &v), PTCAL_OK);
    assert_true(u > 320 + 500 * tan(30 * DEG) * 0.9 && u < 320 + 500 * tan(30 * DEG));
    /* the limits: the nearer solution outside them, no other */
    ptcal_rig_model_init(&m, 500, 500, 320, 240, 640, 480);
    m.tilt_min = -5;
    m.tilt_max = 5;
    assert_int_equal(ptcal_point(&m, 0, 0, 320, 0, 320, 240, &p, &t), PTCAL_ERR_UNREACHABLE);
    assert_int_equal(ptcal_point(&m, 0, 0, 320, 250, 320, 240, &p, &t), PTCAL_OK);
    /* the fov of a lens whose edges are past the fold */
    ptcal_rig_model_init(&m, 150, 150, 320, 240, 640, 480);
    m.k1 = (ptcal_real)-0.2;
    assert_int_equal(ptcal_fov(&m, &u, &v, &p), PTCAL_ERR_UNREACHABLE);
}

/* The angle of view, from the edges' radii: rd = r (1 + k1 r^2 + k2 r^4)
 * inverted by bisection, each half angle atan(r). */
static double half_angle(double rd, double k1, double k2)
{
    double lo = 0, hi = rd * 2;
    for (int i = 0; i < 200; i++) {
        const double r = (lo + hi) / 2, f = r * (1 + k1 * r * r + k2 * r * r * r * r);
        *(f < rd ? &lo : &hi) = r;
    }
    return atan(lo) / DEG;
}

static void test_fov(void **state)
{
    (void)state;
    ptcal_rig_model m;
    ptcal_rig_model_init(&m, 457, 450, 300, 250, 640, 480);
    ptcal_real h, v, d;
    assert_int_equal(ptcal_fov(&m, &h, &v, &d), PTCAL_OK);
    assert_true(fabs(h - (atan(300.0 / 457) + atan(340.0 / 457)) / DEG) < TOL_DEG * 10);
    assert_true(fabs(v - (atan(250.0 / 450) + atan(230.0 / 450)) / DEG) < TOL_DEG * 10);
    /* the diagonal: the angle between the corner rays */
    const double a[3] = {-300.0 / 457, -250.0 / 450, 1}, b[3] = {340.0 / 457, 230.0 / 450, 1};
    const double cd =
        (a[0] * b[0] + a[1] * b[1] + 1) / sqrt((a[0] * a[0] + a[1] * a[1] + 1) * (b[0] * b[0] + b[1] * b[1] + 1));
    assert_true(fabs(d - acos(cd) / DEG) < TOL_DEG * 100);
    /* through the lens: a barrel lens sees wider than its pinhole */
    ptcal_rig_model_init(&m, 500, 500, 320, 240, 640, 480);
    m.k1 = (ptcal_real)-0.2;
    m.k2 = (ptcal_real)0.02;
    assert_int_equal(ptcal_fov(&m, &h, NULL, NULL), PTCAL_OK);
    const double want = 2 * half_angle(320.0 / 500, -0.2, 0.02);
    if (fabs(h - want) > TOL_DEG * 100)
        fail_msg("fov %g want %g", (double)h, want);
    assert_true(h > 2 * atan(320.0 / 500) / DEG + 3);
    assert_int_equal(ptcal_fov(&m, NULL, &v, NULL), PTCAL_OK);
    assert_true(fabs(v - 2 * half_angle(240.0 / 500, -0.2, 0.02)) < TOL_DEG * 100);
    m.width = 0;
    assert_int_equal(ptcal_fov(&m, &h, &v, &d), PTCAL_ERR_ARG);
}

static void test_bad_input(void **state)
{
    (void)state;
    ptcal_rig_model m, ok;
    ptcal_rig_model_init(&ok, 500, 500, 320, 240, 640, 480);
    ptcal_real p, t;
    const ptcal_real nan = (ptcal_real)NAN, inf = (ptcal_real)INFINITY;
    assert_int_equal(ptcal_rig_model_check(&ok), PTCAL_OK);
    assert_int_equal(ptcal_rig_model_check(NULL), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_point(NULL, 0, 0, 1, 1, 320, 240, &p, &t), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_point(&ok, 0, 0, 1, 1, 320, 240, NULL, &t), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_point(&ok, 0, 0, 1, 1, 320, 240, &p, NULL), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_project(NULL, 0, 0, 1, 1, 320, 240, &p, &t), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_project(&ok, 0, 0, 1, 1, 320, 240, NULL, &t), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_fov(NULL, &p, &t, NULL), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_point(&ok, nan, 0, 1, 1, 320, 240, &p, &t), PTCAL_ERR_NONFINITE);
    assert_int_equal(ptcal_point(&ok, 0, 0, 1, inf, 320, 240, &p, &t), PTCAL_ERR_NONFINITE);
    assert_int_equal(ptcal_point(&ok, 0, 0, 1, 1, 320, nan, &p, &t), PTCAL_ERR_NONFINITE);
    assert_int_equal(ptcal_project(&ok, 0, 0, inf, 1, 320, 240, &p, &t), PTCAL_ERR_NONFINITE);
    /* models the check refuses, each call the same */
    for (int k = 0; k < 11; k++) {
        m = ok;
        ptcal_status want = PTCAL_ERR_ARG;
        switch (k) {
        case 0: m.K[0] = 0; break;
        case 1: m.K[4] = -1; break;
        case 2: m.K[7] = 1; break;
        case 3: m.pan_axis[0] = m.pan_axis[1] = m.pan_axis[2] = 0; break;
        case 4: m.tilt_axis[0] = 0, m.tilt_axis[1] = 2; break; /* parallel to pan */
        case 5: m.pan_gain = 0; break;
        case 6: m.stacking = 7; break;
        case 7: m.k1 = -100; break; /* folds back at once */
        case 8: m.K[2] = nan, want = PTCAL_ERR_NONFINITE; break;
        case 9: m.tilt_gain = inf, want = PTCAL_ERR_NONFINITE; break;
        default: m.pan_max = nan, want = PTCAL_ERR_NONFINITE; break;
        }
        assert_int_equal(ptcal_rig_model_check(&m), want);
        assert_int_equal(ptcal_point(&m, 0, 0, 1, 1, 320, 240, &p, &t), want);
        assert_int_equal(ptcal_project(&m, 0, 0, 1, 1, 320, 240, &p, &t), want);
        assert_int_equal(ptcal_fov(&m, &p, &t, NULL), want);
    }
    /* from a result: none, no rotations, a zero axis, a NaN; m untouched */
    static ptcal_rig_result r;
    memset(&r, 0, sizeof r);
    m = ok;
    assert_int_equal(ptcal_rig_model_from_result(&m, NULL), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_rig_model_from_result(NULL, &r), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_rig_model_from_result(&m, &r), PTCAL_ERR_ARG);
    r.n = 4;
    r.fx = r.fy = 500;
    r.cx = 320;
    r.cy = 240;
    r.pan_gain = r.tilt_gain = 1;
    r.tilt_axis[0] = 1;
    assert_int_equal(ptcal_rig_model_from_result(&m, &r), PTCAL_ERR_ARG);
    r.pan_axis[1] = 1;
    r.k1 = nan;
    assert_int_equal(ptcal_rig_model_from_result(&m, &r), PTCAL_ERR_NONFINITE);
    assert_memory_equal(&m, &ok, sizeof m);
    r.k1 = (ptcal_real)-0.1;
    r.skew = (ptcal_real)0.5;
    r.width = 640;
    r.height = 480;
    assert_int_equal(ptcal_rig_model_from_result(&m, &r), PTCAL_OK);
    assert_true(m.K[0] == 500 && m.K[1] == (ptcal_real)0.5 && m.K[2] == 320 && m.K[5] == 240 && m.K[8] == 1 &&
                m.k1 == (ptcal_real)-0.1);
    assert_true(m.stacking == PTCAL_TILT_ON_PAN && m.pan_zero == 0 && !(m.pan_min < m.pan_max));
    assert_string_not_equal(ptcal_strerror(PTCAL_ERR_UNREACHABLE), "unknown status");
}

/* ---- finding a point again in a rendered frame: affine Lucas-Kanade ---- */

static double bil(const unsigned char *g, int w, int h, double x, double y)
{
    if (x < 0)
        x = 0;
    if (y < 0)
        y = 0;
    if (x > w - 1.001)
        x = w - 1.001;
    if (y > h - 1.001)
        y = h - 1.001;
    const int ix = (int)x, iy = (int)y;
    const double fx = x - ix, fy = y - iy;
    const unsigned char *q = g + (size_t)iy * w + ix;
    return (q[0] * (1 - fx) + q[1] * fx) * (1 - fy) + (q[w] * (1 - fx) + q[w + 1] * fx) * fy;
}

/* Where the patch of a around (x, y) is in b: the warp x' = t + M d (d the
 * offset in a's patch), from t0 and M0, by Gauss-Newton on the grey
 * levels; 0 when it did not converge. */
static int find_patch(const unsigned char *a, const unsigned char *b, int w, int h, double x, double y,
                      const double t0[2], const double m0[4], double t[2])
{
    enum { R = 15 };
    double p[6] = {t0[0], t0[1], m0[0], m0[1], m0[2], m0[3]};
    for (int it = 0; it < 50; it++) {
        double A[36] = {0}, g[6] = {0};
        for (int dy = -R; dy <= R; dy++)
            for (int dx = -R; dx <= R; dx++) {
                const double u = p[0] + p[2] * dx + p[3] * dy, v = p[1] + p[4] * dx + p[5] * dy;
                const double r = bil(b, w, h, u, v) - bil(a, w, h, x + dx, y + dy);
                const double gx = (bil(b, w, h, u + 0.5, v) - bil(b, w, h, u - 0.5, v));
                const double gy = (bil(b, w, h, u, v + 0.5) - bil(b, w, h, u, v - 0.5));
                const double J[6] = {gx, gy, gx * dx, gx * dy, gy * dx, gy * dy};
                for (int i = 0; i < 6; i++) {
                    g[i] += J[i] * r;
                    for (int j = 0; j < 6; j++)
                        A[i * 6 + j] += J[i] * J[j];
                }
            }
        /* solve A s = g (Gaussian elimination, A is SPD) */
        for (int c = 0; c < 6; c++) {
            for (int r = c + 1; r < 6; r++) {
                const double f = A[r * 6 + c] / A[c * 6 + c];
                for (int k = c; k < 6; k++)
                    A[r * 6 + k] -= f * A[c * 6 + k];
                g[r] -= f * g[c];
            }
        }
        double st[6];
        for (int c = 5; c >= 0; c--) {
            double v = g[c];
            for (int k = c + 1; k < 6; k++)
                v -= A[c * 6 + k] * st[k];
            st[c] = v / A[c * 6 + c];
        }
        for (int i = 0; i < 6; i++)
            p[i] -= st[i];
        if (fabs(st[0]) + fabs(st[1]) < 1e-4) {
            t[0] = p[0];
            t[1] = p[1];
            return 1;
        }
    }
    return 0;
}

/* The simulated rig's frame at (p, q) into out (w h bytes). */
static void render_at(simrig *s, double p, double q, unsigned char *out)
{
    int w, h;
    ptcal_image f;
    s->pan_cmd = p;
    s->tilt_cmd = q;
    assert_int_equal(sim_start(s, &w, &h), PTCAL_OK);
    assert_int_equal(sim_grab(s, &f, 0), PTCAL_OK);
    memcpy(out, f.data, (size_t)w * h);
    sim_stop(s);
}

static double median_of(double *a, int n)
{
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && a[j] < a[j - 1]; j--) {
            const double t = a[j];
            a[j] = a[j - 1];
            a[j - 1] = t;
        }
    return n % 2 ? a[n / 2] : (a[n / 2 - 1] + a[n / 2]) / 2;
}

/* The closed loop. */
static void test_closed_loop(void **state)
{
    (void)state;
    simrig s;
    simrig_default(&s);
    s.w = 640;
    s.h = 480;
    const double k[5] = {520, 524, 0, 323, 237};
    memcpy(s.k, k, sizeof k);
    s.k1 = -0.2;
    s.k2 = 0;
    const double pa[3] = {sin(2 * DEG), cos(2 * DEG), 0}, ta[3] = {cos(2 * DEG), 0, sin(2 * DEG)};
    memcpy(s.pan_axis, pa, sizeof pa);
    memcpy(s.tilt_axis, ta, sizeof ta);
    s.pan_gain = 1.04;
    s.tilt_gain = 0.96;
    ptcal_rig rig;
    simrig_rig(&s, &rig);
    static ptcal_rig_result r;
    const ptcal_status st = ptcal_rig_calibrate(&rig, NULL, NULL, NULL, work, sizeof work, &r);
    if (st != PTCAL_OK)
        fail_msg("calibration: %d (%s)", st, ptcal_strerror(st));
    print_message("calibrated: K %.2f %.2f %.2f %.2f k1 %.4f k2 %.4f gains %.4f %.4f pass %d\n", (double)r.fx,
                  (double)r.fy, (double)r.cx, (double)r.cy, (double)r.k1, (double)r.k2, (double)r.pan_gain,
                  (double)r.tilt_gain, r.pass);
    assert_true(r.pass);
    ptcal_rig_model m;
    assert_int_equal(ptcal_rig_model_from_result(&m, &r), PTCAL_OK);
    /* the simulator's truth (sim_grab: R = Rot(pan_axis, g_p p) Rot(tilt_axis, g_t t), tilt on pan) */
    truth t = {{k[0], k[1], k[2], k[3], k[4]}, s.k1, s.k2, {pa[0], pa[1], pa[2]}, {ta[0], ta[1], ta[2]}, 1.04, 0.96, 0};
    /* the naive aims: degrees per pixel from the calibrated fov, and the
     * pinhole that ignores the lens (the calibrated K, gains 1, exact axes) */
    ptcal_real hfov, vfov;
    assert_int_equal(ptcal_fov(&m, &hfov, &vfov, NULL), PTCAL_OK);
    ptcal_rig_model pin;
    ptcal_rig_model_init(&pin, m.K[0], m.K[4], m.K[2], m.K[5], 640, 480);
    double err[50], naive[50], pinhole[50];
    int n = 0;
    for (int iy = 0; iy < 5; iy++)
        for (int ix = 0; ix < 10; ix++) {
            /* the pixels: a 10 x 5 grid reaching the corners; the target the
             * centre from home, or the mirrored pixel from a pose off home */
            const double x = 8 + ix * 624.0 / 9, y = 8 + iy * 464.0 / 4;
            const int far = (ix + iy) & 1;
            const double p0 = far ? 6 : 0, q0 = far ? -4 : 0;
            const double u = far ? 640 - x : 320, v = far ? 480 - y : 240;
            ptcal_real dp, dq;
            assert_int_equal(ptcal_point(&m, (ptcal_real)p0, (ptcal_real)q0, (ptcal_real)x, (ptcal_real)y,
                                         (ptcal_real)u, (ptcal_real)v, &dp, &dq),
                             PTCAL_OK);
            double lu, lv;
            t_land(&t, p0, q0, x, y, p0 + dp, q0 + dq, &lu, &lv);
            err[n] = hypot(lu - u, lv - v);
            t_land(&t, p0, q0, x, y, p0 + (x - u) * hfov / 640, q0 - (y - v) * vfov / 480, &lu, &lv);
            naive[n] = hypot(lu - u, lv - v);
            assert_int_equal(ptcal_point(&pin, (ptcal_real)p0, (ptcal_real)q0, (ptcal_real)x, (ptcal_real)y,
                                         (ptcal_real)u, (ptcal_real)v, &dp, &dq),
                             PTCAL_OK);
            t_land(&t, p0, q0, x, y, p0 + dp, q0 + dq, &lu, &lv);
            pinhole[n] = hypot(lu - u, lv - v);
            n++;
        }
    double *sets[3] = {err, naive, pinhole}, med[3], worst[3];
    for (int k2 = 0; k2 < 3; k2++) {
        med[k2] = median_of(sets[k2], n);
        worst[k2] = sets[k2][n - 1];
    }
    print_message("closed loop, %d pixels at 640x480: ptcal_point median %.3f px, worst %.3f px; "
                  "naive deg/px median %.2f worst %.2f; pinhole median %.2f worst %.2f\n",
                  n, med[0], worst[0], med[1], worst[1], med[2], worst[2]);
    assert_true(med[0] <= 0.5 && worst[0] <= 1.5);
    /* the comparison has teeth: both naive aims miss by far more */
    assert_true(worst[1] > 5 && worst[2] > 5);

    /* And in the images: render the frame before and after each command,
     * find the patch again (affine Lucas-Kanade from the target, its shape
     * from the model's local Jacobian) and measure where it landed.  Twelve
     * pixels (rendering through the lens is the slow part), near all four
     * corners; the patch must fit in the frame. */
    static unsigned char fa[640 * 480], fb[640 * 480];
    double img_err[12];
    int ni = 0;
    for (int i = 0; i < 12; i++) {
        const double x = 20 + (i % 4) * 600.0 / 3, y = 20 + (i / 4) * 440.0 / 2;
        const int far = i & 1;
        const double p0 = far ? 6 : 0, q0 = far ? -4 : 0;
        const double u = far ? 320 + (320 - x) * 0.5 : 320, v = far ? 240 + (240 - y) * 0.5 : 240;
        ptcal_real dp, dq, ux, vx, uy, vy;
        assert_int_equal(ptcal_point(&m, (ptcal_real)p0, (ptcal_real)q0, (ptcal_real)x, (ptcal_real)y, (ptcal_real)u,
                                     (ptcal_real)v, &dp, &dq),
                         PTCAL_OK);
        /* the patch's expected shape: the model's mapping around (x, y) */
        assert_int_equal(
            ptcal_project(&m, (ptcal_real)p0, (ptcal_real)q0, dp, dq, (ptcal_real)(x + 1), (ptcal_real)y, &ux, &vx),
            PTCAL_OK);
        assert_int_equal(
            ptcal_project(&m, (ptcal_real)p0, (ptcal_real)q0, dp, dq, (ptcal_real)x, (ptcal_real)(y + 1), &uy, &vy),
            PTCAL_OK);
        const double m0[4] = {ux - u, uy - u, vx - v, vy - v}, t0[2] = {u, v};
        render_at(&s, p0, q0, fa);
        render_at(&s, p0 + dp, q0 + dq, fb);
        double got[2] = {0, 0};
        if (!find_patch(fa, fb, 640, 480, x, y, t0, m0, got))
            fail_msg("pixel %g %g: the patch was not found again", x, y);
        img_err[ni++] = hypot(got[0] - u, got[1] - v);
    }
    const double img_med = median_of(img_err, ni);
    print_message("closed loop in the rendered frames, %d pixels: landed %.3f px median, %.3f px worst from the "
                  "target\n",
                  ni, img_med, img_err[ni - 1]);
    assert_true(img_med <= 0.5 && img_err[ni - 1] <= 1.5);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_closed_form), cmocka_unit_test(test_against_forward), cmocka_unit_test(test_unreachable),
        cmocka_unit_test(test_fov),         cmocka_unit_test(test_bad_input),       cmocka_unit_test(test_closed_loop),
    };
    return cmocka_run_group_tests_name(IS_FLOAT ? "point (float)" : "point (double)", tests, NULL, NULL);
}
