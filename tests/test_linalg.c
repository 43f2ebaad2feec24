/* SPDX-License-Identifier: MIT */
/* Unit tests of the fixed-size linear algebra against independent truth. */
#include "testutil.h"
#include "linalg/linalg_int.h" /* ptcal__nearest_rotation */

static const tcam CAM = {812.0, 790.0, 3.5, 410.0, 255.0};

/* Eigen-decomposition of P = K R K^{-1}: eigenvalues {1, e^{-+i theta}},
 * real eigenvector K n, complex one K (a + i b) for e^{-i theta}. */
static void check_eig_at(double deg)
{
    const double ax[3] = {0.1, 0.97, 0.2};
    double r[9], k[9];
    t_rot(ax[0], ax[1], ax[2], deg * DEG, r);
    ptcal_real h[9];
    t_homog(CAM, r, 1.0, h);
    ptcal_eigen3 e;
    assert_int_equal(ptcal_eig3(h, &e), PTCAL_OK);
    assert_int_equal(e.n_real, 1);
    double th = deg * DEG;
    double tol = IS_FLOAT ? 2e-5 : 1e-12;
    assert_true(fabs(e.value[0].re - 1.0) < tol);
    assert_true(fabs(e.value[0].im) == 0.0);
    assert_true(fabs(e.value[1].re - cos(th)) < tol);
    assert_true(fabs(e.value[1].im + sin(th)) < tol);
    assert_true(fabs(e.value[2].im - sin(th)) < tol);
    /* real eigenvector ~ K n */
    t_kmat(CAM, k);
    double n = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
    double kn[3];
    for (int i = 0; i < 3; i++)
        kn[i] = (k[3 * i] * ax[0] + k[3 * i + 1] * ax[1] + k[3 * i + 2] * ax[2]) / n;
    double knn = sqrt(kn[0] * kn[0] + kn[1] * kn[1] + kn[2] * kn[2]);
    double dot = 0;
    for (int i = 0; i < 3; i++)
        dot += kn[i] / knn * e.vector[0][i].re;
    double vtol = IS_FLOAT ? 2e-4 : 1e-9;
    assert_true(fabs(fabs(dot) - 1.0) < vtol);
    /* complex eigenvector ~ K (a + i b), (a, b, n) right-handed */
    double nn[3] = {ax[0] / n, ax[1] / n, ax[2] / n};
    double a[3] = {nn[1], -nn[0], 0};
    double an = sqrt(a[0] * a[0] + a[1] * a[1]);
    for (int i = 0; i < 3; i++)
        a[i] /= an;
    double b[3] = {nn[1] * a[2] - nn[2] * a[1], nn[2] * a[0] - nn[0] * a[2], nn[0] * a[1] - nn[1] * a[0]};
    double vr[3], vi[3], vn = 0;
    for (int i = 0; i < 3; i++) {
        vr[i] = k[3 * i] * a[0] + k[3 * i + 1] * a[1] + k[3 * i + 2] * a[2];
        vi[i] = k[3 * i] * b[0] + k[3 * i + 1] * b[1] + k[3 * i + 2] * b[2];
        vn += vr[i] * vr[i] + vi[i] * vi[i];
    }
    vn = sqrt(vn);
    /* |<v_true, v>| = 1 for unit vectors spanning the same complex line */
    double re = 0, im = 0, gn = 0;
    for (int i = 0; i < 3; i++) {
        double gr = e.vector[1][i].re, gi = e.vector[1][i].im;
        re += (vr[i] * gr + vi[i] * gi) / vn;
        im += (vr[i] * gi - vi[i] * gr) / vn;
        gn += gr * gr + gi * gi;
    }
    assert_true(fabs(gn - 1.0) < vtol);
    if (!(fabs(sqrt(re * re + im * im) - 1.0) < vtol))
        fail_msg("complex eigenvector off at %g deg: |<v,w>| = %.12g", deg, sqrt(re * re + im * im));
    /* conjugate pair */
    for (int i = 0; i < 3; i++) {
        assert_true(e.vector[2][i].re == e.vector[1][i].re);
        assert_true(e.vector[2][i].im == -e.vector[1][i].im);
    }
}

static void test_eig_angles(void **state)
{
    (void)state;
    const double angles[] = {0.5, 2, 10, 45, 90, 170};
    for (size_t i = 0; i < sizeof angles / sizeof angles[0]; i++)
        check_eig_at(angles[i]);
}

static void test_eig_real_spectrum(void **state)
{
    (void)state;
    /* similar to diag(3, 2, -1) */
    double s[9] = {1, 2, 0, 0, 1, 1, 1, 0, 1}, d[9] = {3, 0, 0, 0, 2, 0, 0, 0, -1}, t[9], a[9];
    double si[9]; /* inverse of s by cofactors */
    double det =
        s[0] * (s[4] * s[8] - s[5] * s[7]) - s[1] * (s[3] * s[8] - s[5] * s[6]) + s[2] * (s[3] * s[7] - s[4] * s[6]);
    si[0] = (s[4] * s[8] - s[5] * s[7]) / det;
    si[1] = (s[2] * s[7] - s[1] * s[8]) / det;
    si[2] = (s[1] * s[5] - s[2] * s[4]) / det;
    si[3] = (s[5] * s[6] - s[3] * s[8]) / det;
    si[4] = (s[0] * s[8] - s[2] * s[6]) / det;
    si[5] = (s[2] * s[3] - s[0] * s[5]) / det;
    si[6] = (s[3] * s[7] - s[4] * s[6]) / det;
    si[7] = (s[1] * s[6] - s[0] * s[7]) / det;
    si[8] = (s[0] * s[4] - s[1] * s[3]) / det;
    t_mul(s, d, t);
    t_mul(t, si, a);
    ptcal_real ar[9];
    for (int i = 0; i < 9; i++)
        ar[i] = (ptcal_real)a[i];
    ptcal_eigen3 e;
    assert_int_equal(ptcal_eig3(ar, &e), PTCAL_OK);
    assert_int_equal(e.n_real, 3);
    double tol = IS_FLOAT ? 1e-4 : 1e-11;
    assert_true(fabs(e.value[0].re - 3) < tol);
    assert_true(fabs(e.value[1].re - 2) < tol);
    assert_true(fabs(e.value[2].re + 1) < tol);
    /* eigenvectors are the columns of s */
    for (int k = 0; k < 3; k++) {
        double c[3] = {s[k], s[3 + k], s[6 + k]}, cn = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        double dot = 0;
        for (int i = 0; i < 3; i++)
            dot += c[i] / cn * e.vector[k][i].re;
        assert_true(fabs(fabs(dot) - 1) < tol * 10);
    }
}

static void test_eig_bad_input(void **state)
{
    (void)state;
    ptcal_real id[9] = {2, 0, 0, 0, 2, 0, 0, 0, 2}, nan9[9] = {1, 0, 0, 0, 1, 0, 0, 0, NAN};
    ptcal_eigen3 e;
    assert_int_equal(ptcal_eig3(id, &e), PTCAL_ERR_DEGENERATE);
    assert_int_equal(ptcal_eig3(nan9, &e), PTCAL_ERR_NONFINITE);
    assert_int_equal(ptcal_eig3(NULL, &e), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_eig3(id, NULL), PTCAL_ERR_ARG);
}

static void test_rq_and_chol(void **state)
{
    (void)state;
    double k[9], r[9], v[9];
    t_kmat(CAM, k);
    t_rot(0.3, -0.5, 0.8, 0.7, r);
    t_mul(k, r, v);
    ptcal_real vr[9], kr[9], qr[9];
    for (int i = 0; i < 9; i++)
        vr[i] = (ptcal_real)v[i];
    assert_int_equal(ptcal_rq3(vr, kr, qr), PTCAL_OK);
    double tol = IS_FLOAT ? 1e-5 : 1e-12;
    for (int i = 0; i < 9; i++) {
        assert_true(fabs(kr[i] - k[i]) <= tol * CAM.fx);
        assert_true(fabs(qr[i] - r[i]) <= tol * 10);
    }
    /* reverse Cholesky of C = K K^T gives K itself (the plain Cholesky
     * factor's transpose would not be upper triangular with this C) */
    double kt[9] = {k[0], k[3], k[6], k[1], k[4], k[7], k[2], k[5], k[8]}, c[9];
    t_mul(k, kt, c);
    ptcal_real cr[9], kk[9];
    for (int i = 0; i < 9; i++)
        cr[i] = (ptcal_real)c[i];
    assert_int_equal(ptcal_chol_upper3(cr, kk), PTCAL_OK);
    for (int i = 0; i < 9; i++)
        assert_true(fabs(kk[i] - k[i]) <= (IS_FLOAT ? 1e-3 : 1e-9) * CAM.fx);
    ptcal_real notpd[9] = {1, 2, 0, 2, 1, 0, 0, 0, 1};
    assert_int_equal(ptcal_chol_upper3(notpd, kk), PTCAL_ERR_NOT_POSDEF);
    ptcal_real sing[9] = {1, 2, 3, 2, 4, 6, 0, 0, 1};
    assert_int_equal(ptcal_rq3(sing, kr, qr), PTCAL_ERR_SINGULAR);
    ptcal_real inv[9];
    assert_int_equal(ptcal_mat3_inverse(sing, inv), PTCAL_ERR_SINGULAR);
}

static void test_lsq(void **state)
{
    (void)state;
    /* y = 2 + 3 t - t^2 sampled exactly: the unconstrained fit is exact */
    ptcal_lsq ls;
    assert_int_equal(ptcal_lsq_init(&ls, 3), PTCAL_OK);
    for (int i = 0; i < 20; i++) {
        double t = -1 + 0.1 * i;
        ptcal_real a[3] = {1, (ptcal_real)t, (ptcal_real)(t * t)};
        assert_int_equal(ptcal_lsq_add(&ls, a, (ptcal_real)(2 + 3 * t - t * t), 1), PTCAL_OK);
    }
    ptcal_real x[3], res;
    unsigned act = 99;
    assert_int_equal(ptcal_lsq_solve(&ls, 0, NULL, 0, x, &res, &act), PTCAL_OK);
    double tol = IS_FLOAT ? 1e-4 : 1e-12;
    assert_true(fabs(x[0] - 2) < tol && fabs(x[1] - 3) < tol && fabs(x[2] + 1) < tol);
    assert_true(res < tol);
    assert_int_equal(act, 0);
    /* bound x2 >= 0: the optimum moves to the bound, found exactly; compare
     * with the independent 2-parameter fit of 2 + 3t - t^2 by (1, t) */
    ptcal_real lower[3] = {0, 0, 0};
    assert_int_equal(ptcal_lsq_solve(&ls, 4u, lower, 0, x, &res, &act), PTCAL_OK);
    assert_int_equal(act, 4u);
    assert_true(x[2] == 0);
    {
        double s0 = 0, s1 = 0, s2 = 0, b0 = 0, b1 = 0;
        for (int i = 0; i < 20; i++) {
            double t = -1 + 0.1 * i, y = 2 + 3 * t - t * t;
            s0 += 1;
            s1 += t;
            s2 += t * t;
            b0 += y;
            b1 += t * y;
        }
        double det = s0 * s2 - s1 * s1;
        double c0 = (s2 * b0 - s1 * b1) / det, c1 = (s0 * b1 - s1 * b0) / det;
        assert_true(fabs(x[0] - c0) < tol * 10 && fabs(x[1] - c1) < tol * 10);
    }
    /* rank deficiency */
    ptcal_lsq ld;
    ptcal_lsq_init(&ld, 2);
    for (int i = 0; i < 5; i++) {
        ptcal_real a[2] = {(ptcal_real)i, (ptcal_real)(2 * i)};
        ptcal_lsq_add(&ld, a, 1, 1);
    }
    assert_int_equal(ptcal_lsq_solve(&ld, 0, NULL, 0, x, NULL, NULL), PTCAL_ERR_DEGENERATE);
    /* homogeneous: the normal matrix of rows orthogonal to (1, 2, 2)/3 */
    {
        const double rows[3][3] = {{2, -1, 0}, {0, 1, -1}, {2, 0, -1}};
        ptcal_real m[9] = {0};
        for (int r = 0; r < 3; r++)
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    m[3 * i + j] += (ptcal_real)(rows[r][i] * rows[r][j]);
        ptcal_real gap;
        assert_int_equal(ptcal_psd_null(m, 3, x, &gap), PTCAL_OK);
        double d = fabs(x[0] * 1 + x[1] * 2 + x[2] * 2) / 3;
        assert_true(fabs(d - 1) < tol);
        assert_true(gap > 0.01);
        /* a two-dimensional null space has no gap */
        ptcal_real m2[9] = {1, 0, 0, 0, 0, 0, 0, 0, 0};
        assert_int_equal(ptcal_psd_null(m2, 3, x, &gap), PTCAL_OK);
        assert_true(gap < 1e-4);
        assert_true(fabs(x[0]) < 1e-3);
        ptcal_real z[9] = {0};
        assert_int_equal(ptcal_psd_null(z, 3, x, &gap), PTCAL_ERR_DEGENERATE);
        m[4] = (ptcal_real)NAN;
        assert_int_equal(ptcal_psd_null(m, 3, x, &gap), PTCAL_ERR_NONFINITE);
        assert_int_equal(ptcal_psd_null(m, 10, x, &gap), PTCAL_ERR_ARG);
    }
    /* 6 x 6 with known spectrum in a rotated basis (a Householder
     * reflection of a fixed direction): the null vector, and the gap
     * estimate bracketed by the true second eigenvalue over the trace */
    {
        const double lam[6] = {0, 2e-3, 0.4, 1, 2, 3.5};
        double u[6] = {0.3, -0.5, 0.2, 0.6, -0.1, 0.5}, uu = 0, q[36];
        for (int i = 0; i < 6; i++)
            uu += u[i] * u[i];
        for (int i = 0; i < 6; i++)
            for (int j = 0; j < 6; j++)
                q[6 * i + j] = (i == j) - 2 * u[i] * u[j] / uu; /* columns: eigenvectors */
        for (int pass = 0; pass < 2; pass++) {
            double l2 = pass ? 0 : lam[1], tr = 0; /* pass 1: a 2-D null space */
            ptcal_real m[36];
            for (int i = 0; i < 6; i++)
                for (int j = 0; j < 6; j++) {
                    double v = 0;
                    for (int k = 0; k < 6; k++)
                        v += q[6 * i + k] * (k == 1 ? l2 : lam[k]) * q[6 * j + k];
                    m[6 * i + j] = (ptcal_real)v;
                }
            for (int k = 0; k < 6; k++)
                tr += k == 1 ? l2 : lam[k];
            ptcal_real x6[6], gap;
            assert_int_equal(ptcal_psd_null(m, 6, x6, &gap), PTCAL_OK);
            if (pass == 0) {
                double d = 0;
                for (int i = 0; i < 6; i++)
                    d += x6[i] * q[6 * i];
                if (!(fabs(fabs(d) - 1) < (IS_FLOAT ? 1e-4 : 1e-12)))
                    fail_msg("6x6 null vector off: |x . v1| = %.15g", fabs(d));
                const double want = l2 / tr;
                if (!(gap >= want * (1 - (IS_FLOAT ? 1e-2 : 1e-6)) && gap <= 1.5 * want))
                    fail_msg("6x6 gap %.6g, second eigenvalue / trace %.6g", (double)gap, want);
            } else if (!(gap < (IS_FLOAT ? 1e-4 : 1e-10))) {
                fail_msg("6x6 with a 2-D null space: gap %.3g", (double)gap);
            }
        }
    }
    /* bad arguments */
    assert_int_equal(ptcal_lsq_init(&ls, 0), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_lsq_init(&ls, PTCAL_LSQ_MAX + 1), PTCAL_ERR_ARG);
    ptcal_lsq_init(&ls, 2);
    ptcal_real bad[2] = {1, NAN};
    assert_int_equal(ptcal_lsq_add(&ls, bad, 0, 1), PTCAL_ERR_NONFINITE);
}

/* ---- internal fast paths (speed builds): checked against libm and the
 * model, and against the full decomposition's classification.  The size
 * shape has no fast path (these helpers are libm's there, and both
 * preparation routes are eig3), so those tests skip. ---- */
#include "calib/calib_int.h"

#define SPEED_ONLY()                                                                                                   \
    do {                                                                                                               \
        if (!PTCAL_SPEED) {                                                                                            \
            print_message("size shape: no fast path to test\n");                                                       \
            skip();                                                                                                    \
        }                                                                                                              \
    } while (0)

static void test_cbrt(void **state)
{
    (void)state;
    SPEED_ONLY();
    const double lo = IS_FLOAT ? -37 : -307, hi = IS_FLOAT ? 38 : 308;
    const double tol = 4 * (double)PTCAL_REAL_EPSILON;
    double worst = 0;
    for (double e = lo; e < hi; e += 0.0137) {
        const ptcal_real x = (ptcal_real)pow(10, e);
        const double want = cbrt((double)x);
        const double c = (double)ptcal__cbrt(x), r = (double)ptcal__rcbrt(x);
        const double ec = fabs(c - want) / want, er = fabs(r * want - 1);
        worst = fmax(worst, fmax(ec, er));
        if (!(ec <= tol && er <= tol))
            fail_msg("cbrt(%g): %.17g / 1/%.17g, want %.17g", (double)x, c, 1 / r, want);
        assert_true((double)ptcal__cbrt(-x) == -c);
    }
    /* zero, subnormal and non-finite values take libm's route */
    assert_true(ptcal__cbrt(0) == 0);
    const ptcal_real sub = IS_FLOAT ? (ptcal_real)1e-40 : (ptcal_real)1e-310;
    assert_true(fabs((double)ptcal__cbrt(sub) / cbrt((double)sub) - 1) <= tol);
    assert_true(isinf((double)ptcal__cbrt((ptcal_real)INFINITY)));
    assert_true(isnan((double)ptcal__cbrt((ptcal_real)NAN)));
    print_message("cbrt: worst relative error %.3g (%.2f eps)\n", worst, worst / (double)PTCAL_REAL_EPSILON);
}

static void test_atan2(void **state)
{
    (void)state;
    SPEED_ONLY();
    /* every octant of the upper half plane, magnitudes far apart, zeros */
    double worst = 0;
    for (int i = 0; i <= 20000; i++) {
        const double t = M_PI * i / 20000.0;
        for (int s = 0; s < 3; s++) {
            const double r = s == 0 ? 1 : (s == 1 ? 3e-5 : 7e4);
            const ptcal_real y = (ptcal_real)(r * sin(t)), x = (ptcal_real)(r * cos(t));
            if (y < 0)
                continue;
            const double want = atan2((double)y, (double)x), got = (double)ptcal__atan2_pos(y, x);
            const double e = fabs(got - want) / fmax(fabs(want), 1e-300);
            worst = fmax(worst, fabs(got - want) / (double)PTCAL_REAL_EPSILON / fmax(fabs(want), 1));
            if (!(e <= 4 * (double)PTCAL_REAL_EPSILON || fabs(got - want) <= 2 * (double)PTCAL_REAL_EPSILON))
                fail_msg("atan2(%.17g, %.17g) = %.17g, want %.17g", (double)y, (double)x, got, want);
        }
    }
    assert_true(ptcal__atan2_pos(0, 1) == 0);
    assert_true(fabs((double)ptcal__atan2_pos(0, -1) - M_PI) < 1e-6);
    assert_true(ptcal__atan2_pos(0, 0) == 0);
    assert_true(isnan((double)ptcal__atan2_pos((ptcal_real)NAN, 1)));
    assert_true(isnan((double)ptcal__atan2_pos(1, (ptcal_real)NAN)));
    assert_true(fabs((double)ptcal__atan2_pos((ptcal_real)INFINITY, 1) - M_PI / 2) < 1e-6);
    print_message("atan2: worst error %.2f eps (of max(|angle|, 1))\n", worst);
}

/* The linear methods' preparation (need_f = 0, the speed build's shortcut
 * around eig3) against the model: angle, and the fixed axis N K n. */
static void test_prepare_against_model(void **state)
{
    (void)state;
    const tcam cam = {820, 790, 3, 410, 260};
    const ptcal_norm nm = {375.5, 290.5, 667};
    ptcal_options o;
    ptcal_options_default(&o);
    const double angles[] = {0.5, 2, 10, 45, 90, 150, 170, 179};
    const double axes[][3] = {{0.02, 1, 0.03}, {1, 0.05, -0.02}, {0.3, 0.4, 0.87}, {0.01, 0.02, 1}};
    for (size_t a = 0; a < sizeof angles / sizeof angles[0]; a++)
        for (size_t x = 0; x < sizeof axes / sizeof axes[0]; x++) {
            ptcal_real h[9];
            t_homog_axis(cam, axes[x][0], axes[x][1], axes[x][2], angles[a], h);
            ptcal_prep p0, p1;
            assert_int_equal(ptcal__prepare_ex(h, &nm, &o, 0, &p0), PTCAL_OK);
            assert_int_equal(ptcal__prepare_ex(h, &nm, &o, 1, &p1), PTCAL_OK);
            /* truth: t3 ~ N K n */
            double k[9], n[3], kn[3], t[3];
            t_kmat(cam, k);
            double nn = sqrt(axes[x][0] * axes[x][0] + axes[x][1] * axes[x][1] + axes[x][2] * axes[x][2]);
            for (int i = 0; i < 3; i++)
                n[i] = axes[x][i] / nn;
            for (int i = 0; i < 3; i++)
                kn[i] = k[3 * i] * n[0] + k[3 * i + 1] * n[1] + k[3 * i + 2] * n[2];
            t[0] = (kn[0] - nm.cx * kn[2]) / nm.s;
            t[1] = (kn[1] - nm.cy * kn[2]) / nm.s;
            t[2] = kn[2];
            double tn = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
            const double th = angles[a] * DEG;
            /* rounding in H is amplified ~1/theta^2 near 0 and 1/(pi - theta) near pi */
            const double cond = 1 / (th * th) + 1 / (M_PI - th);
            const double atol = (IS_FLOAT ? 20 : 200) * (double)PTCAL_REAL_EPSILON * cond;
            const ptcal_prep *pp[2] = {&p0, &p1};
            for (int v = 0; v < 2; v++) {
                double ang = atan2((double)pp[v]->si, (double)pp[v]->co);
                double d = fabs(t[0] * pp[v]->t3[0] + t[1] * pp[v]->t3[1] + t[2] * pp[v]->t3[2]) / tn;
                if (!(fabs(ang - th) <= atol * th + 1e-12) || !(1 - d <= atol))
                    fail_msg("%s at %g deg axis %zu: angle %.12g (want %.12g), |t3 . truth| = %.15g",
                             v ? "eig3" : "prepare", angles[a], x, ang, th, d);
            }
        }
}

/* Both routes give one status on inputs around the tolerances. */
static void test_prepare_classification(void **state)
{
    (void)state;
    SPEED_ONLY();
    const tcam cam = {700, 720, 0, 380, 300};
    const ptcal_norm nm = {375.5, 290.5, 667};
    ptcal_options o;
    ptcal_options_default(&o);
    unsigned seed = 12345;
    int counts[3] = {0, 0, 0};
    for (int trial = 0; trial < 4000; trial++) {
        seed = seed * 1103515245u + 12345u;
        double u1 = (seed >> 8) / 16777216.0;
        seed = seed * 1103515245u + 12345u;
        double u2 = (seed >> 8) / 16777216.0;
        seed = seed * 1103515245u + 12345u;
        double u3 = (seed >> 8) / 16777216.0;
        /* angles from 0 to 180 deg, denser near the min_angle threshold;
         * an anisotropic stretch up to 3 x rotation_tol */
        double deg = trial % 3 == 0 ? 0.3 * u1 : 180 * u1;
        double r[9], st[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, m[9];
        t_rot(u2 - 0.5, 1, u3 - 0.5, deg * DEG, r);
        double eps = (trial % 2) ? 3 * (double)o.rotation_tol * (u2 - 0.5) : 0;
        st[0] = 1 + eps;
        st[8] = 1 - eps * u3;
        t_mul(r, st, m);
        ptcal_real h[9];
        t_homog(cam, m, 2.5, h);
        ptcal_prep p0, p1;
        int s0 = ptcal__prepare_ex(h, &nm, &o, 0, &p0), s1 = ptcal__prepare_ex(h, &nm, &o, 1, &p1);
        if (s0 != s1)
            fail_msg("trial %d (%g deg, stretch %g): prepare %d, eig3 %d", trial, deg, eps, s0, s1);
        counts[s0 == PTCAL_OK ? 0 : s0 == PTCAL_ERR_STATIONARY ? 1 : 2]++;
    }
    /* the sample really crosses both thresholds */
    assert_true(counts[0] > 100 && counts[1] > 100 && counts[2] > 100);
}

static void test_strerror(void **state)
{
    (void)state;
    for (int s = 0; s >= PTCAL_STATUS_LAST; s--) {
        const char *m = ptcal_strerror(s);
        assert_non_null(m);
        assert_string_not_equal(m, "unknown status");
    }
    assert_string_equal(ptcal_strerror(-999), "unknown status");
    assert_int_equal(ptcal_real_size(), sizeof(ptcal_real));
    /* the library's build record agrees with what this program was built as */
    const ptcal_build *b = ptcal_build_info();
    assert_non_null(b);
    assert_int_equal(b->real_size, sizeof(ptcal_real));
    assert_string_equal(b->real_type, IS_FLOAT ? "float" : "double");
    assert_string_equal(b->shape, PTCAL_SPEED ? "speed" : "size");
    assert_int_equal(b->max_homographies, PTCAL_MAX_HOMOGRAPHIES);
    assert_int_equal(b->max_poses, PTCAL_RIG_MAX_POSES);
    assert_string_equal(b->version, ptcal_version());
}

/* r is a rotation: r^T r = I, det 1 */
static void check_rotation(const ptcal_real r[9], double tol)
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double d = 0;
            for (int k = 0; k < 3; k++)
                d += (double)r[3 * k + i] * (double)r[3 * k + j];
            assert_true(fabs(d - (i == j)) < tol);
        }
    const double det = (double)r[0] * ((double)r[4] * r[8] - (double)r[5] * r[7]) -
                       (double)r[1] * ((double)r[3] * r[8] - (double)r[5] * r[6]) +
                       (double)r[2] * ((double)r[3] * r[7] - (double)r[4] * r[6]);
    assert_true(fabs(det - 1) < tol);
}

/* The nearest rotation is the orthogonal polar factor, from any
 * nonsingular matrix with det > 0, including those far from orthogonal
 * where Bjorck's iteration alone diverges. */
static void test_nearest_rotation(void **state)
{
    (void)state;
    const double tol = IS_FLOAT ? 2e-5 : 1e-12;
    /* M = R S, S symmetric positive definite by hand: S = Q D Q^T with Q
     * a rotation and D = diag(d); the polar factor is R, exactly */
    static const double ds[3][3] = {{4, 1, 0.25}, {9, 0.5, 0.05}, {1.3, 1, 0.8}};
    for (int c = 0; c < 3; c++) {
        double r[9], q[9], qd[9], sm[9], m[9];
        t_rot(0.3, -0.8, 0.5, (35 + 40 * c) * DEG, r);
        t_rot(1, 0.4, -0.2, 50 * DEG, q);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                qd[3 * i + j] = q[3 * i + j] * ds[c][j];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                sm[3 * i + j] = 0;
                for (int k = 0; k < 3; k++)
                    sm[3 * i + j] += qd[3 * i + k] * q[3 * j + k];
            }
        t_mul(r, sm, m);
        ptcal_real a[9], re[9];
        for (int i = 0; i < 9; i++)
            a[i] = (ptcal_real)(m[i] * 2.5); /* any positive scale */
        assert_int_equal(ptcal__nearest_rotation(a, re), PTCAL_OK);
        check_rotation(re, tol);
        for (int i = 0; i < 9; i++)
            assert_true(fabs((double)re[i] - r[i]) < (IS_FLOAT ? 1e-4 : 1e-11));
    }
    /* the refinement's case: K0^-1 K R K^-1 K0 for 80 degrees with K0's
     * centre displaced and its focal length 30 % long (Bjorck alone still
     * converges: the singular values stay below sqrt 3) or half the truth
     * (it does not: it ends on a reflection); the polar factor p makes
     * p^T M symmetric positive definite */
    double r[9];
    t_rot(0.2, 1, 0.15, 80 * DEG, r);
    ptcal_real a[9], re[9];
    for (int c = 0; c < 2; c++) {
        const double fs = c ? 0.5 : 1.3;
        const tcam k0c = {CAM.fx * fs, CAM.fy * fs, 0, CAM.cx + 40, CAM.cy - 30};
        double k[9], ki[9], k0[9], k0i[9], t[9], t2[9], m[9];
        t_kmat(CAM, k);
        t_kinv(CAM, ki);
        t_kmat(k0c, k0);
        t_kinv(k0c, k0i);
        t_mul(k0i, k, t);
        t_mul(t, r, t2);
        t_mul(t2, ki, t);
        t_mul(t, k0, m);
        for (int i = 0; i < 9; i++)
            a[i] = (ptcal_real)m[i];
        assert_int_equal(ptcal__nearest_rotation(a, re), PTCAL_OK);
        check_rotation(re, tol);
        double pm[9];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                pm[3 * i + j] = 0;
                for (int kk = 0; kk < 3; kk++)
                    pm[3 * i + j] += (double)re[3 * kk + i] * m[3 * kk + j];
            }
        const double sc = fabs(pm[0]) + fabs(pm[4]) + fabs(pm[8]);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < i; j++)
                assert_true(fabs(pm[3 * i + j] - pm[3 * j + i]) < (IS_FLOAT ? 1e-4 : 1e-11) * sc);
        assert_true(pm[0] > 0 && pm[0] * pm[4] - pm[1] * pm[3] > 0 &&
                    pm[0] * (pm[4] * pm[8] - pm[5] * pm[7]) - pm[1] * (pm[3] * pm[8] - pm[5] * pm[6]) +
                            pm[2] * (pm[3] * pm[7] - pm[4] * pm[6]) >
                        0);
    }
    /* near orthogonal (Bjorck's own case): the rotation itself */
    for (int i = 0; i < 9; i++)
        a[i] = (ptcal_real)(r[i] * 0.7);
    assert_int_equal(ptcal__nearest_rotation(a, re), PTCAL_OK);
    for (int i = 0; i < 9; i++)
        assert_true(fabs((double)re[i] - r[i]) < tol);
    /* no rotation: a reflection (det < 0), a singular matrix; r untouched */
    ptcal_real keep[9];
    for (int i = 0; i < 9; i++)
        keep[i] = re[i];
    for (int i = 0; i < 9; i++)
        a[i] = (ptcal_real)(i < 3 ? -r[i] : r[i]);
    assert_int_equal(ptcal__nearest_rotation(a, re), PTCAL_ERR_SINGULAR);
    for (int i = 0; i < 9; i++)
        a[i] = (ptcal_real)(i >= 6 ? r[i - 3] : r[i]);
    assert_int_equal(ptcal__nearest_rotation(a, re), PTCAL_ERR_SINGULAR);
    for (int i = 0; i < 9; i++)
        assert_true(re[i] == keep[i]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_eig_angles),
        cmocka_unit_test(test_eig_real_spectrum),
        cmocka_unit_test(test_eig_bad_input),
        cmocka_unit_test(test_rq_and_chol),
        cmocka_unit_test(test_lsq),
        cmocka_unit_test(test_strerror),
        cmocka_unit_test(test_cbrt),
        cmocka_unit_test(test_atan2),
        cmocka_unit_test(test_prepare_against_model),
        cmocka_unit_test(test_prepare_classification),
        cmocka_unit_test(test_nearest_rotation),
    };
    return cmocka_run_group_tests_name(IS_FLOAT ? "linalg (float)" : "linalg (double)", tests, NULL, NULL);
}
