/* SPDX-License-Identifier: MIT */
/* Calibration tests: every method recovers a known K from homographies
 * built from it; bad input gets its documented status and leaves the
 * result untouched. */
#include <string.h>
#include "testutil.h"

/* skew != 0 and a principal point far from the image centre (752 x 582) */
static const tcam CAM = {931.954, 987.688, -0.98802, 520.5, 180.6};
/* the seed's section 5.2 camera, principal point moved into pixel coords */
static const tcam SEED = {931.954, 987.688, -0.98802, 375.5 + 10.505, 290.5 - 18.638};

static ptcal_options opts(ptcal_method m, unsigned cons)
{
    ptcal_options o;
    ptcal_options_default(&o);
    o.method = m;
    o.constraints = cons;
    return o;
}

static void solve_ok(const ptcal_real *h, int n, const ptcal_options *o, tcam cam, double tol)
{
    ptcal_result r;
    int st = ptcal_calibrate(h, n, o, &r);
    if (st != PTCAL_OK)
        fail_msg("method %s: status %d (%s)", ptcal_method_name(o->method), st, ptcal_strerror(st));
    ASSERT_K(r, cam, tol);
    assert_true(r.K[8] == 1 && r.K[3] == 0 && r.K[6] == 0 && r.K[7] == 0);
}

/* pan about ~Y and tilt about ~X, axes a few degrees off the camera axes */
static void pan_tilt(tcam cam, ptcal_real h[2][9])
{
    t_homog_axis(cam, 0.04, 1.0, -0.03, 18.0, h[0]);
    t_homog_axis(cam, 1.0, 0.05, 0.02, -12.0, h[1]);
}

static void test_linear_methods_exact(void **state)
{
    (void)state;
    ptcal_real h[2][9];
    pan_tilt(CAM, h);
    const ptcal_method ms[] = {PTCAL_METHOD_HARTLEY, PTCAL_METHOD_ALG2, PTCAL_METHOD_AUTO};
    for (size_t i = 0; i < 3; i++) {
        ptcal_options o = opts(ms[i], 0);
        solve_ok(h[0], 2, &o, CAM, TOL_K); /* size unknown: bootstrap */
        o.width = 752;
        o.height = 582;
        solve_ok(h[0], 2, &o, CAM, TOL_K);
    }
    ptcal_result r;
    ptcal_options o = opts(PTCAL_METHOD_AUTO, 0);
    assert_int_equal(ptcal_calibrate(h[0], 2, &o, &r), PTCAL_OK);
    assert_int_equal(r.method, PTCAL_METHOD_HARTLEY);
}

static void test_many_homographies(void **state)
{
    (void)state;
    ptcal_real h[10][9];
    for (int i = 0; i < 10; i++) {
        double a = i * 0.6;
        t_homog_axis(CAM, cos(a), sin(a), 0.1 * (i % 3), 5.0 + 3.0 * i, h[i]);
    }
    const ptcal_method ms[] = {PTCAL_METHOD_HARTLEY, PTCAL_METHOD_ALG2};
    for (size_t i = 0; i < 2; i++) {
        ptcal_options o = opts(ms[i], 0);
        o.width = 752;
        o.height = 582;
        solve_ok(h[0], 10, &o, CAM, TOL_K * 10);
    }
}

/* Homographies that are rotations but not clearly so for a speed build's
 * shortcut (a rotation of nearly 180 degrees, one just above min_angle, a
 * third that is a good rotation): the default solve still recovers K, by
 * the full route, in pairs and alone; and one that is not a rotation in a
 * pair gets its status. */
static void test_borderline_rotations(void **state)
{
    (void)state;
    ptcal_options o = opts(PTCAL_METHOD_HARTLEY, 0);
    o.width = 752;
    o.height = 582;
    ptcal_real h[4][9];
    t_homog_axis(CAM, 0.04, 1.0, -0.03, 179.5, h[0]);
    t_homog_axis(CAM, 1.0, 0.05, 0.02, -12.0, h[1]);
    const double min_deg = (double)o.min_angle * 180 / M_PI;
    t_homog_axis(CAM, 0.02, 1.0, 0.01, 1.02 * min_deg, h[2]);
    t_homog_axis(CAM, 0.9, 0.3, 0.05, 8.0, h[3]);
    solve_ok(h[0], 2, &o, CAM, TOL_K * 10);
    solve_ok(h[1], 2, &o, CAM, IS_FLOAT ? 0.2 : TOL_K * 1e4); /* 0.2 deg: weak */
    solve_ok(h[0], 4, &o, CAM, TOL_K * 10);
    solve_ok(h[0], 3, &o, CAM, TOL_K * 10);
    /* a stretch of 1.5 across the axis is not a rotation (eigenvalues
     * 0.87 and 1.06 after det = 1 scaling): in a pair, its status, and the
     * result untouched */
    ptcal_real g[2][9];
    double r[9], st[9] = {1.5, 0, 0, 0, 1, 0, 0, 0, 1}, m[9];
    t_rot(0.04, 1.0, -0.03, 18.0 * DEG, r);
    t_mul(r, st, m);
    t_homog(CAM, m, 1.0, g[0]);
    memcpy(g[1], h[1], sizeof g[1]);
    ptcal_result res;
    memset(&res, 0x5a, sizeof res);
    assert_int_equal(ptcal_calibrate(g[0], 2, &o, &res), PTCAL_ERR_NOT_ROTATION);
    const unsigned char *b = (const unsigned char *)&res;
    for (size_t i = 0; i < sizeof res; i++)
        assert_int_equal(b[i], 0x5a);
}

/* Seed section 5.1, experiment 1: theoretical P1 (about X) and P2 (about
 * Y) give K exactly by the formula method, Algorithm I and Algorithm II. */
static void test_seed_experiment1(void **state)
{
    (void)state;
    ptcal_real h[2][9];
    t_homog_axis(SEED, 1, 0, 0, 15.0, h[0]);
    t_homog_axis(SEED, 0, 1, 0, 20.0, h[1]);
    const ptcal_method ms[] = {PTCAL_METHOD_FORMULA, PTCAL_METHOD_ALG1, PTCAL_METHOD_ALG2, PTCAL_METHOD_HARTLEY};
    for (size_t i = 0; i < 4; i++) {
        ptcal_options o = opts(ms[i], 0);
        o.width = 752;
        o.height = 582;
        solve_ok(h[0], 2, &o, SEED, TOL_K);
    }
}

/* Known-axis methods on every pair of axes, with explicit and AUTO axes,
 * and three homographies (the stacked combination). */
static void test_known_axis_pairs(void **state)
{
    (void)state;
    const double axv[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const ptcal_axis axe[3] = {PTCAL_AXIS_X, PTCAL_AXIS_Y, PTCAL_AXIS_Z};
    const double deg[3] = {-14.0, 22.0, 30.0};
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) {
            if (a == b)
                continue;
            ptcal_real h[2][9];
            t_homog_axis(CAM, axv[a][0], axv[a][1], axv[a][2], deg[a], h[0]);
            t_homog_axis(CAM, axv[b][0], axv[b][1], axv[b][2], deg[b], h[1]);
            ptcal_axis axes[2] = {axe[a], axe[b]};
            for (int m = 0; m < 2; m++) {
                ptcal_options o = opts(m ? PTCAL_METHOD_ALG1 : PTCAL_METHOD_FORMULA, 0);
                o.width = 752;
                o.height = 582;
                o.axes = axes;
                solve_ok(h[0], 2, &o, CAM, TOL_K);
                o.axes = NULL; /* AUTO */
                solve_ok(h[0], 2, &o, CAM, TOL_K);
            }
        }
    ptcal_real h3[3][9];
    for (int a = 0; a < 3; a++)
        t_homog_axis(CAM, axv[a][0], axv[a][1], axv[a][2], deg[a], h3[a]);
    for (int m = 0; m < 2; m++) {
        ptcal_options o = opts(m ? PTCAL_METHOD_ALG1 : PTCAL_METHOD_FORMULA, 0);
        o.width = 752;
        o.height = 582;
        solve_ok(h3[0], 3, &o, CAM, TOL_K);
    }
}

/* The corrected closed forms of Props 1-3, on raw pixel homographies. */
static void test_corrected_formulas(void **state)
{
    (void)state;
    const double tol = IS_FLOAT ? 1e-3 : 1e-8;
    ptcal_real h[9], k1[9], th;
    /* Prop 1 (Z): K1 = [[1, s/fx, cx], [0, fy/fx, cy]] */
    t_homog_axis(CAM, 0, 0, 1, 25.0, h);
    assert_int_equal(ptcal_formula_family(h, PTCAL_AXIS_Z, NULL, k1, &th), PTCAL_OK);
    assert_true(fabs(th - 25.0 * DEG) < tol);
    assert_true(fabs(k1[0] - 1) < tol);
    assert_true(fabs(k1[1] - CAM.s / CAM.fx) < tol);
    assert_true(fabs(k1[4] - CAM.fy / CAM.fx) < tol);
    assert_true(fabs(k1[2] - CAM.cx) < tol * CAM.fx);
    assert_true(fabs(k1[5] - CAM.cy) < tol * CAM.fx);
    /* Prop 2 (Y, usual Ry): K1 = [[fx, s/fy, cx], [0, 1, cy]], ku = -si/p31 */
    t_homog_axis(CAM, 0, 1, 0, -17.0, h);
    assert_int_equal(ptcal_formula_family(h, PTCAL_AXIS_Y, NULL, k1, &th), PTCAL_OK);
    assert_true(fabs(th + 17.0 * DEG) < tol);
    assert_true(fabs(k1[0] - CAM.fx) < tol * CAM.fx);
    assert_true(fabs(k1[1] - CAM.s / CAM.fy) < tol);
    assert_true(fabs(k1[4] - 1) < tol);
    assert_true(fabs(k1[2] - CAM.cx) < tol * CAM.fx);
    assert_true(fabs(k1[5] - CAM.cy) < tol * CAM.fx);
    /* Prop 3 (X): K1 = [[1, s, cx], [0, fy, cy]] -- s and pu corrected */
    t_homog_axis(CAM, 1, 0, 0, 11.0, h);
    assert_int_equal(ptcal_formula_family(h, PTCAL_AXIS_X, NULL, k1, &th), PTCAL_OK);
    assert_true(fabs(k1[0] - 1) < tol);
    assert_true(fabs(k1[1] - CAM.s) < tol * CAM.fx);
    assert_true(fabs(k1[4] - CAM.fy) < tol * CAM.fx);
    assert_true(fabs(k1[2] - CAM.cx) < tol * CAM.fx);
    assert_true(fabs(k1[5] - CAM.cy) < tol * CAM.fx);
    /* the seed's printed Prop 1 pu (p13, p23 swapped) is indeed wrong here */
    {
        t_homog_axis(CAM, 0, 0, 1, 25.0, h);
        double d = cbrt((double)ptcal_mat3_det(h)), p[9];
        for (int i = 0; i < 9; i++)
            p[i] = h[i] / d;
        double co = cos(25.0 * DEG);
        double printed = (p[1] * p[2] - p[5] * (p[4] - 1)) / (2 * (1 - co));
        assert_true(fabs(printed - CAM.cx) > 1.0);
    }
    /* a pan is not a tilt */
    t_homog_axis(CAM, 0, 1, 0, 20.0, h);
    assert_int_equal(ptcal_formula_family(h, PTCAL_AXIS_X, NULL, k1, &th), PTCAL_ERR_AXIS);
    assert_int_equal(ptcal_formula_family(h, (ptcal_axis)9, NULL, k1, &th), PTCAL_ERR_ARG);
    /* extreme magnitudes (1e-300 next to 1e99, as a fuzzer found): never OK
     * with an inf or a NaN in K1, and K1 untouched on error */
    unsigned seed = 99;
    int oks = 0;
    for (int trial = 0; trial < 20000; trial++) {
        for (int i = 0; i < 9; i++) {
            seed = seed * 1664525u + 1013904223u;
            const double mag = pow(10.0, (double)((seed >> 8) % 601) - 300.0);
            seed = seed * 1664525u + 1013904223u;
            h[i] = (ptcal_real)((seed >> 31) ? -mag : mag);
        }
        /* half the time a real rotation seen through an absurd camera,
         * S H S^-1 with S = diag(10^e, 10^e, 1): entries near 1e99 beside
         * entries near 1e-300 that are still exactly a rotation's */
        if (trial & 1) {
            const int ax = trial % 3;
            t_homog_axis(CAM, ax == 0, ax == 1, ax == 2, 10.0 + trial % 50, h);
            const double e = pow(10.0, (double)((trial / 2) % 61) * 10.0 - 300.0);
            h[2] *= (ptcal_real)e;
            h[5] *= (ptcal_real)e;
            h[6] /= (ptcal_real)e;
            h[7] /= (ptcal_real)e;
        }
        for (int ax = PTCAL_AXIS_X; ax <= PTCAL_AXIS_Z; ax++) {
            ptcal_real kk[9] = {7, 7, 7, 7, 7, 7, 7, 7, 7}, tt = 7;
            const ptcal_status st = ptcal_formula_family(h, (ptcal_axis)ax, NULL, kk, &tt);
            if (st == PTCAL_OK) {
                oks++;
                for (int i = 0; i < 9; i++)
                    assert_true(isfinite((double)kk[i]));
                assert_true(isfinite((double)tt));
            } else {
                for (int i = 0; i < 9; i++)
                    assert_true(kk[i] == 7);
                assert_true(tt == 7);
            }
        }
    }
    print_message("formula family, 60000 extreme inputs: %d OK, all finite\n", oks);
}

/* Props 4-5: every member of K(a) realises P, and the true K is a member. */
static void test_family(void **state)
{
    (void)state;
    ptcal_real h[9], k[9];
    t_homog_axis(CAM, 0.2, 1, 0.1, 20.0, h);
    const double as[] = {0.3, 1.0, 7.0};
    for (int i = 0; i < 3; i++) {
        assert_int_equal(ptcal_family_k(h, (ptcal_real)as[i], k), PTCAL_OK);
        /* Q = K^-1 H K must be a rotation up to scale */
        double kd[9], ki[9], hd[9], t[9], q[9];
        for (int j = 0; j < 9; j++) {
            kd[j] = k[j];
            hd[j] = h[j];
        }
        tcam c = {kd[0], kd[4], kd[1], kd[2], kd[5]};
        t_kinv(c, ki);
        t_mul(ki, hd, t);
        t_mul(t, kd, q);
        double det = cbrt(q[0] * (q[4] * q[8] - q[5] * q[7]) - q[1] * (q[3] * q[8] - q[5] * q[6]) +
                          q[2] * (q[3] * q[7] - q[4] * q[6]));
        for (int j = 0; j < 9; j++)
            q[j] /= det;
        for (int r = 0; r < 3; r++)
            for (int cc = 0; cc < 3; cc++) {
                double d = q[r] * q[cc] + q[3 + r] * q[3 + cc] + q[6 + r] * q[6 + cc];
                assert_true(fabs(d - (r == cc)) < (IS_FLOAT ? 1e-3 : 1e-9));
            }
    }
    /* golden-section search on log a for the member nearest the true K */
    double lo = log(1e-4), hi = log(1e4);
    double best = 1e300;
    for (int it = 0; it < 200; it++) {
        double m1 = lo + (hi - lo) * 0.382, m2 = lo + (hi - lo) * 0.618, e[2];
        double ms[2] = {m1, m2};
        for (int j = 0; j < 2; j++) {
            if (ptcal_family_k(h, (ptcal_real)exp(ms[j]), k) != PTCAL_OK) {
                e[j] = 1e300;
                continue;
            }
            e[j] = fabs(k[0] - CAM.fx) + fabs(k[4] - CAM.fy) + fabs(k[1] - CAM.s) + fabs(k[2] - CAM.cx) +
                   fabs(k[5] - CAM.cy);
        }
        if (e[0] < e[1])
            hi = m2;
        else
            lo = m1;
        if (e[0] < best)
            best = e[0];
        if (e[1] < best)
            best = e[1];
    }
    assert_true(best / CAM.fx < (IS_FLOAT ? 2e-3 : 1e-6));
    assert_int_equal(ptcal_family_k(h, 0, k), PTCAL_ERR_ARG);
}

static void test_constraints(void **state)
{
    (void)state;
    const tcam zs = {700.0, 650.0, 0.0, 300.0, 260.0};
    const tcam sq = {700.0, 700.0, 0.0, 330.0, 230.0};
    ptcal_real h[2][9];
    pan_tilt(zs, h);
    const ptcal_method ms[] = {PTCAL_METHOD_HARTLEY, PTCAL_METHOD_ALG2};
    for (int i = 0; i < 2; i++) {
        ptcal_options o = opts(ms[i], PTCAL_ZERO_SKEW);
        solve_ok(h[0], 2, &o, zs, TOL_K);
        o.constraints = PTCAL_ZERO_SKEW | PTCAL_KNOWN_PP;
        o.cx = (ptcal_real)zs.cx;
        o.cy = (ptcal_real)zs.cy;
        solve_ok(h[0], 2, &o, zs, TOL_K);
        o.constraints = PTCAL_KNOWN_PP;
        solve_ok(h[0], 2, &o, zs, TOL_K);
    }
    /* square pixels make a single pan enough (fy is otherwise free) */
    ptcal_real pan[1][9];
    t_homog_axis(sq, 0.03, 1, 0.02, 15.0, pan[0]);
    for (int i = 0; i < 2; i++) {
        ptcal_options o = opts(ms[i], 0);
        ptcal_result r;
        assert_int_equal(ptcal_calibrate(pan[0], 1, &o, &r), PTCAL_ERR_ONE_AXIS);
        o.constraints = PTCAL_SQUARE_PIXEL;
        o.width = 640;
        o.height = 480;
        solve_ok(pan[0], 1, &o, sq, TOL_K * 10);
    }
    /* and for the known-axis methods through the stacked combination */
    ptcal_real pan_exact[1][9];
    t_homog_axis(sq, 0, 1, 0, 15.0, pan_exact[0]);
    for (int m = 0; m < 2; m++) {
        ptcal_options o = opts(m ? PTCAL_METHOD_ALG1 : PTCAL_METHOD_FORMULA, PTCAL_SQUARE_PIXEL);
        o.width = 640;
        o.height = 480;
        solve_ok(pan_exact[0], 1, &o, sq, TOL_K * 10);
    }
    /* a roll leaves the focal scale free whatever the constraints */
    ptcal_real roll[1][9];
    t_homog_axis(sq, 0, 0, 1, 20.0, roll[0]);
    ptcal_options o = opts(PTCAL_METHOD_HARTLEY, PTCAL_SQUARE_PIXEL);
    o.width = 640;
    o.height = 480;
    ptcal_result r;
    assert_int_equal(ptcal_calibrate(roll[0], 1, &o, &r), PTCAL_ERR_DEGENERATE);
}

static void test_diagnostics_and_scale(void **state)
{
    (void)state;
    ptcal_real h[2][9];
    pan_tilt(CAM, h);
    for (int i = 0; i < 9; i++)
        h[1][i] *= -3.5; /* any scale and sign */
    ptcal_options o = opts(PTCAL_METHOD_AUTO, 0);
    o.width = 752;
    o.height = 582;
    ptcal_result r;
    assert_int_equal(ptcal_calibrate(h[0], 2, &o, &r), PTCAL_OK);
    ASSERT_K(r, CAM, TOL_K);
    assert_int_equal(r.n, 2);
    const double tol = IS_FLOAT ? 1e-3 : 1e-9;
    assert_true(fabs(r.motion[0].angle - 18.0 * DEG) < tol);
    assert_true(fabs(r.motion[1].angle - 12.0 * DEG) < tol);
    double a0[3] = {0.04, 1.0, -0.03}, n0 = sqrt(0.04 * 0.04 + 1 + 0.03 * 0.03);
    for (int i = 0; i < 3; i++)
        assert_true(fabs(r.motion[0].axis[i] - a0[i] / n0) < tol);
    /* tilt was by -12 deg about (1, .05, .02): the reported axis flips */
    double a1[3] = {1.0, 0.05, 0.02}, n1 = sqrt(1 + 0.05 * 0.05 + 0.02 * 0.02);
    for (int i = 0; i < 3; i++)
        assert_true(fabs(r.motion[1].axis[i] + a1[i] / n1) < tol);
    assert_int_equal(r.motion[0].camera_axis, PTCAL_AXIS_Y);
    assert_int_equal(r.motion[1].camera_axis, PTCAL_AXIS_X);
    assert_true(r.motion[0].rotation_error < tol && r.rms_rotation_error < tol);
}

static int untouched(const ptcal_result *r)
{
    const unsigned char *p = (const unsigned char *)r;
    for (size_t i = 0; i < sizeof *r; i++)
        if (p[i] != 0xA5)
            return 0;
    return 1;
}

static void expect(const ptcal_real *h, int n, const ptcal_options *o, int want)
{
    ptcal_result r;
    memset(&r, 0xA5, sizeof r);
    int st = ptcal_calibrate(h, n, o, &r);
    if (st != want)
        fail_msg("expected status %d (%s), got %d (%s)", want, ptcal_strerror(want), st, ptcal_strerror(st));
    assert_true(untouched(&r));
}

/* The robust solve: ten rotations of one camera, one homography that is no
 * rotation and one that is a rotation of another camera; K from the eight,
 * the two named. */
static void test_robust(void **state)
{
    (void)state;
    ptcal_real h[10][9];
    const double ax[10][3] = {{0.03, 1, 0.02}, {1, 0.02, -0.03}, {0.1, 1, 0},    {1, -0.1, 0.02}, {0.2, 1, 0.1},
                              {1, 0.2, 0.1},   {0.05, 1, 0.3},   {1, 0.05, 0.3}, {0, 1, 0},       {1, 0, 0}};
    for (int i = 0; i < 10; i++)
        t_homog_axis(CAM, ax[i][0], ax[i][1], ax[i][2], 6 + i, h[i]);
    for (int j = 0; j < 9; j++) /* 3: stretched off the unit circle */
        h[3][j] *= j == 0 ? (ptcal_real)1.3 : 1;
    const tcam other = {CAM.fx * 1.5, CAM.fy * 1.4, 0, CAM.cx + 80, CAM.cy - 60};
    t_homog_axis(other, 0.1, 1, 0.1, 15, h[7]);
    ptcal_options o = opts(PTCAL_METHOD_AUTO, 0);
    o.width = 752;
    o.height = 582;
    ptcal_result r;
    assert_int_not_equal(ptcal_calibrate(h[0], 10, &o, &r), PTCAL_OK); /* strict: the set fails */
    memset(&r, 0, sizeof r);
    assert_int_equal(ptcal_calibrate_robust(h[0], 10, &o, &r), PTCAL_OK);
    print_message("robust: excluded %#lx, fx %.3f (truth %.3f), statuses %d %d\n", r.excluded, (double)r.fx, CAM.fx,
                  r.motion[3].status, r.motion[7].status);
    assert_int_equal(r.excluded, (1ul << 3) | (1ul << 7));
    assert_int_equal(r.motion[3].status, PTCAL_ERR_NOT_ROTATION);
    assert_int_equal(r.motion[7].status, PTCAL_ERR_INCONSISTENT);
    assert_int_equal(r.motion[0].status, PTCAL_OK);
    assert_int_equal(r.n, 10);
    ASSERT_K(r, CAM, IS_FLOAT ? 1e-3 : 1e-8);
    /* all good: nothing excluded, the same K as the strict solve */
    for (int i = 0; i < 10; i++)
        t_homog_axis(CAM, ax[i][0], ax[i][1], ax[i][2], 6 + i, h[i]);
    ptcal_result rs;
    assert_int_equal(ptcal_calibrate(h[0], 10, &o, &rs), PTCAL_OK);
    assert_int_equal(ptcal_calibrate_robust(h[0], 10, &o, &r), PTCAL_OK);
    assert_int_equal(r.excluded, 0);
    assert_true(fabs(r.fx - rs.fx) < 1e-9 * rs.fx);
}

static void test_bad_input(void **state)
{
    (void)state;
    ptcal_real h[2][9];
    pan_tilt(CAM, h);
    ptcal_options o = opts(PTCAL_METHOD_AUTO, 0);
    ptcal_result r;
    assert_int_equal(ptcal_calibrate(NULL, 2, &o, &r), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_calibrate(h[0], 2, &o, NULL), PTCAL_ERR_ARG);
    expect(h[0], 0, &o, PTCAL_ERR_ARG);
    expect(h[0], PTCAL_MAX_HOMOGRAPHIES + 1, &o, PTCAL_ERR_CAPACITY);
    ptcal_options bad = o;
    bad.method = (ptcal_method)42;
    expect(h[0], 2, &bad, PTCAL_ERR_ARG);
    bad = o;
    bad.constraints = 64;
    expect(h[0], 2, &bad, PTCAL_ERR_ARG);
    bad = o;
    bad.width = 640; /* height missing */
    expect(h[0], 2, &bad, PTCAL_ERR_ARG);
    bad = o;
    bad.constraints = PTCAL_KNOWN_PP;
    bad.cx = (ptcal_real)NAN;
    expect(h[0], 2, &bad, PTCAL_ERR_ARG);

    ptcal_real g[2][9];
    memcpy(g, h, sizeof g);
    g[1][4] = (ptcal_real)NAN;
    expect(g[0], 2, &o, PTCAL_ERR_NONFINITE);
    g[1][4] = (ptcal_real)INFINITY;
    expect(g[0], 2, &o, PTCAL_ERR_NONFINITE);
    memcpy(g, h, sizeof g);
    for (int i = 0; i < 3; i++)
        g[1][6 + i] = g[1][3 + i]; /* rank 2 */
    expect(g[0], 2, &o, PTCAL_ERR_SINGULAR);
    memcpy(g, h, sizeof g);
    ptcal_mat3_identity(g[1]);
    expect(g[0], 2, &o, PTCAL_ERR_STATIONARY);
    t_homog_axis(CAM, 1, 0, 0, 0.05, g[1]); /* 0.05 deg < min_angle */
    expect(g[0], 2, &o, PTCAL_ERR_STATIONARY);
    /* an affine stretch: real eigenvalues 1.3, 1, 0.77 */
    ptcal_real st[9] = {1.3f, 0.1f, 5, 0, 1, 2, 0, 0, (ptcal_real)(1 / 1.3)};
    memcpy(g[1], st, sizeof st);
    expect(g[0], 2, &o, PTCAL_ERR_NOT_ROTATION);
    /* a rotation-like homography with a zoom: |e^{i theta}| != 1 */
    double rr[9];
    t_rot(0, 1, 0, 20 * DEG, rr);
    tcam c2 = CAM;
    double k[9], ki[9], t[9], m[9];
    t_kmat(CAM, k);
    c2.fx *= 1.3;
    c2.fy *= 1.3;
    t_kinv(c2, ki);
    t_mul(k, rr, t);
    t_mul(t, ki, m);
    for (int i = 0; i < 9; i++)
        g[1][i] = (ptcal_real)m[i];
    expect(g[0], 2, &o, PTCAL_ERR_NOT_ROTATION);
    /* both rotations about one axis */
    t_homog_axis(CAM, 0.04, 1.0, -0.03, 18.0, g[0]);
    t_homog_axis(CAM, 0.04, 1.0, -0.03, -25.0, g[1]);
    expect(g[0], 2, &o, PTCAL_ERR_ONE_AXIS);
    ptcal_options f = opts(PTCAL_METHOD_FORMULA, 0);
    t_homog_axis(CAM, 0, 1, 0, 18.0, g[0]);
    t_homog_axis(CAM, 0, 1, 0, -25.0, g[1]);
    expect(g[0], 2, &f, PTCAL_ERR_ONE_AXIS);
    /* known-axis method told the wrong axis */
    t_homog_axis(CAM, 1, 0, 0, 18.0, g[1]);
    ptcal_axis wrong[2] = {PTCAL_AXIS_X, PTCAL_AXIS_Y};
    f.axes = wrong;
    expect(g[0], 2, &f, PTCAL_ERR_AXIS);
    /* a stated principal point the homographies contradict (1.7 kpx off):
     * the constrained DIAC is not positive definite, not a camera */
    const tcam c1 = {800, 800, 0, 400, 300};
    t_homog_axis(c1, 0.02, 1, 0.01, 12, g[0]);
    t_homog_axis(c1, 1, 0.03, 0.02, 9, g[1]);
    ptcal_options pp = opts(PTCAL_METHOD_AUTO, PTCAL_KNOWN_PP);
    pp.width = 800;
    pp.height = 600;
    pp.cx = 2117;
    pp.cy = 2054;
    expect(g[0], 2, &pp, PTCAL_ERR_NOT_POSDEF);
    pp.cx = 400; /* the true one: a camera */
    pp.cy = 300;
    ptcal_result rp;
    assert_int_equal(ptcal_calibrate(g[0], 2, &pp, &rp), PTCAL_OK);
    assert_true(fabs(rp.fx - 800) < 0.01 * 800);
}

/* Garbage in never comes out as a NaN success. */
static void test_random_input_never_nan(void **state)
{
    (void)state;
    unsigned s = 12345;
    int ok = 0;
    for (int trial = 0; trial < 3000; trial++) {
        ptcal_real h[2][9];
        pan_tilt(CAM, h);
        double amp = (trial % 3 == 0) ? 1.0 : (trial % 3 == 1 ? 1e-3 : 1e-5);
        for (int j = 0; j < 2; j++)
            for (int i = 0; i < 9; i++) {
                s = s * 1103515245u + 12345u;
                double u = ((s >> 8) & 0xffff) / 65535.0 - 0.5;
                h[j][i] = (ptcal_real)(h[j][i] * (1 + amp * u) + amp * u);
            }
        ptcal_options o = opts((ptcal_method)(trial % 5), 0);
        ptcal_result r;
        int st = ptcal_calibrate(h[0], 2, &o, &r);
        if (st == PTCAL_OK) {
            ok++;
            for (int i = 0; i < 9; i++)
                assert_true(isfinite(r.K[i]));
            assert_true(r.fx > 0 && r.fy > 0);
            for (int i = 0; i < r.n; i++)
                assert_true(isfinite(r.motion[i].rotation_error));
        } else {
            assert_true(st < 0 && st >= PTCAL_ERR_CAPACITY); /* calibration's own codes */
        }
    }
    assert_true(ok > 0);
}

static void test_names(void **state)
{
    (void)state;
    for (int m = PTCAL_METHOD_AUTO; m <= PTCAL_METHOD_ALG2; m++)
        assert_int_equal(ptcal_method_from_name(ptcal_method_name((ptcal_method)m)), m);
    assert_int_equal(ptcal_method_from_name("opencv"), -1);
    assert_int_equal(ptcal_method_from_name(NULL), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_linear_methods_exact),
        cmocka_unit_test(test_many_homographies),
        cmocka_unit_test(test_seed_experiment1),
        cmocka_unit_test(test_known_axis_pairs),
        cmocka_unit_test(test_corrected_formulas),
        cmocka_unit_test(test_family),
        cmocka_unit_test(test_constraints),
        cmocka_unit_test(test_diagnostics_and_scale),
        cmocka_unit_test(test_robust),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_random_input_never_nan),
        cmocka_unit_test(test_names),
        cmocka_unit_test(test_borderline_rotations),
    };
    return cmocka_run_group_tests_name(IS_FLOAT ? "calib (float)" : "calib (double)", tests, NULL, NULL);
}
