/* SPDX-License-Identifier: MIT */
/* The focal length from single homographies (ptcal_focal_from_homography,
 * ptcal_focal_median) against homographies built from a known K: pans,
 * tilts, one-axis motion, rolls (no information), noise and outliers. */
#include <string.h>
#include "testutil.h"

/* square pixels, zero skew, principal point off the centre of 640 x 480 */
static const tcam CAM = {812.5, 812.5, 0, 331.0, 236.0};
#define SCALE ((ptcal_real)560.0)

static double focal_of(tcam c, double ax, double ay, double az, double deg)
{
    ptcal_real h[9], f = -1;
    t_homog_axis(c, ax, ay, az, deg, h);
    int st = ptcal_focal_from_homography(h, (ptcal_real)c.cx, (ptcal_real)c.cy, SCALE, &f);
    if (st != PTCAL_OK)
        fail_msg("axis (%g %g %g) %g deg: status %d", ax, ay, az, deg, st);
    return (double)f;
}

static void test_single_rotations(void **state)
{
    (void)state;
    const double tol = IS_FLOAT ? 2e-3 : 1e-9;
    /* a pure pan and a pure tilt: one axis alone fixes f */
    assert_true(t_relerr(focal_of(CAM, 0, 1, 0, 15), CAM.fx, CAM.fx) < tol);
    assert_true(t_relerr(focal_of(CAM, 1, 0, 0, -9), CAM.fx, CAM.fx) < tol);
    /* a general rotation, small and large angles, with some roll */
    assert_true(t_relerr(focal_of(CAM, 0.3, 1, 0.1, 4), CAM.fx, CAM.fx) < (IS_FLOAT ? 1e-2 : 1e-9));
    assert_true(t_relerr(focal_of(CAM, 0.7, -0.4, 0.2, 35), CAM.fx, CAM.fx) < tol);
    /* a wide lens and a long one */
    tcam wide = {210, 210, 0, 320, 240}, tele = {6400, 6400, 0, 318, 242};
    assert_true(t_relerr(focal_of(wide, 0.1, 1, 0, 50), wide.fx, wide.fx) < tol);
    assert_true(t_relerr(focal_of(tele, 0.2, 1, 0.05, 2), tele.fx, tele.fx) < (IS_FLOAT ? 1e-2 : 1e-8));
    /* the homography's scale and sign do not matter */
    ptcal_real h[9], f1 = 0, f2 = 0;
    t_homog_axis(CAM, 0.2, 1, 0, 12, h);
    assert_int_equal(ptcal_focal_from_homography(h, CAM.cx, CAM.cy, SCALE, &f1), PTCAL_OK);
    for (int i = 0; i < 9; i++)
        h[i] *= (ptcal_real)-3.5;
    assert_int_equal(ptcal_focal_from_homography(h, CAM.cx, CAM.cy, SCALE, &f2), PTCAL_OK);
    assert_true(t_relerr(f1, f2, f1) < (IS_FLOAT ? 1e-5 : 1e-12));
}

static void test_no_information(void **state)
{
    (void)state;
    ptcal_real h[9], f = 7;
    /* a roll about the optical axis through the principal point, and no motion */
    t_homog_axis(CAM, 0, 0, 1, 20, h);
    assert_int_equal(ptcal_focal_from_homography(h, CAM.cx, CAM.cy, SCALE, &f), PTCAL_ERR_DEGENERATE);
    t_homog_axis(CAM, 0, 1, 0, 0, h);
    assert_int_equal(ptcal_focal_from_homography(h, CAM.cx, CAM.cy, SCALE, &f), PTCAL_ERR_DEGENERATE);
    assert_true(f == 7);
    /* bad input: the documented statuses, f untouched */
    t_homog_axis(CAM, 0, 1, 0, 10, h);
    assert_int_equal(ptcal_focal_from_homography(NULL, 0, 0, SCALE, &f), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_focal_from_homography(h, 0, 0, 0, &f), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_focal_from_homography(h, 0, 0, SCALE, NULL), PTCAL_ERR_ARG);
    ptcal_real zero[9] = {0};
    assert_int_equal(ptcal_focal_from_homography(zero, 0, 0, SCALE, &f), PTCAL_ERR_SINGULAR);
    h[4] = (ptcal_real)NAN;
    assert_int_equal(ptcal_focal_from_homography(h, 0, 0, SCALE, &f), PTCAL_ERR_NONFINITE);
    assert_true(f == 7);
}

/* A 360 degree pan of 18 frames, the pairs' homographies with noise on
 * their corners, 4 of them replaced by wrong ones: the median is within
 * the noise of the truth, where the mean of the estimates is not. */
static void test_median_of_a_pan(void **state)
{
    (void)state;
    enum { N = 18, BAD = 4 };
    ptcal_real h[9 * N], scratch[N], f = 0;
    unsigned s = 12345u;
    for (int i = 0; i < N; i++) {
        double r[9];
        t_rot(0.02, 1, 0.01, 20.0 * DEG + 0.01 * i, r);
        t_homog(CAM, r, 1.0 + 0.1 * i, h + 9 * i);
        for (int j = 0; j < 8; j++) {
            s = s * 1103515245u + 12345u;
            h[9 * i + j] *= (ptcal_real)(1.0 + 2e-4 * (((double)(s >> 8) / 16777216.0) - 0.5));
        }
    }
    for (int i = 0; i < BAD; i++) { /* wrong links: a shear, a zoom, a roll, garbage */
        ptcal_real *b = h + 9 * (3 * i + 1);
        const ptcal_real bad[4][9] = {{1, 0.3, 5, 0, 1, 2, 0, 0, 1},
                                      {1.4, 0, -40, 0, 1.4, 30, 0, 0, 1},
                                      {0.9, -0.4, 80, 0.4, 0.9, -60, 0, 0, 1},
                                      {1, 2, 3, 4, 5, 6, 7e-3, 8e-3, 9}};
        memcpy(b, bad[i], sizeof bad[i]);
    }
    int used = 0;
    assert_int_equal(ptcal_focal_median(h, N, CAM.cx, CAM.cy, SCALE, scratch, &f, &used), PTCAL_OK);
    assert_true(used >= N - BAD && used <= N);
    assert_true(t_relerr(f, CAM.fx, CAM.fx) < 0.01);
    /* none with information: DEGENERATE, outputs untouched */
    ptcal_real rolls[9 * 3];
    for (int i = 0; i < 3; i++)
        t_homog_axis(CAM, 0, 0, 1, 5.0 + i, rolls + 9 * i);
    f = 3;
    used = 5;
    assert_int_equal(ptcal_focal_median(rolls, 3, CAM.cx, CAM.cy, SCALE, scratch, &f, &used), PTCAL_ERR_DEGENERATE);
    assert_true(f == 3 && used == 5);
    assert_int_equal(ptcal_focal_median(h, 0, CAM.cx, CAM.cy, SCALE, scratch, &f, &used), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_focal_median(h, N, CAM.cx, CAM.cy, SCALE, NULL, &f, &used), PTCAL_ERR_ARG);
    h[9 * 5 + 2] = (ptcal_real)INFINITY;
    assert_int_equal(ptcal_focal_median(h, N, CAM.cx, CAM.cy, SCALE, scratch, &f, &used), PTCAL_ERR_NONFINITE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_single_rotations),
        cmocka_unit_test(test_no_information),
        cmocka_unit_test(test_median_of_a_pan),
    };
    return cmocka_run_group_tests_name(IS_FLOAT ? "focal (float)" : "focal (double)", tests, NULL, NULL);
}
