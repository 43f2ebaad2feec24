/* SPDX-License-Identifier: MIT */
/* Alignment tests on rendered pairs against the true homography. */
#include <stdlib.h>
#include <string.h>
#include "testutil.h"
#include "texture.h"

#define W 640
#define HH 480

static unsigned char img_a[W * HH], img_b[W * HH];
static unsigned char work[PTCAL_ALIGN_WORKSPACE_SIZE(W, HH, PTCAL_ALIGN_DEFAULT_POINTS)] __attribute__((aligned(8)));

/* H = K R K^-1 (A -> B) of rotation r through cam, and its inverse */
static void conj_h(const tcam cam, const double r[9], double h[9], double hinv[9])
{
    double rt[9], k[9], ki[9], t[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            rt[3 * i + j] = r[3 * j + i];
    t_kmat(cam, k);
    t_kinv(cam, ki);
    t_mul(k, r, t);
    t_mul(t, ki, h);
    t_mul(k, rt, t);
    t_mul(t, ki, hinv);
}

/* true H (A -> B) of a rotation about axis by deg for a VGA camera */
static void rotation_h(double ax, double ay, double az, double deg, double h[9], double hinv[9])
{
    const tcam cam = {600, 600, 0, 319.5, 239.5};
    double r[9];
    t_rot(ax, ay, az, deg * DEG, r);
    conj_h(cam, r, h, hinv);
}

static const double ID[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};

static double align_pair(double deg, double gain, double bias, double sigma, int occlude, int *status,
                         ptcal_align_quality *q, const ptcal_real *init)
{
    double h[9], hinv[9];
    rotation_h(0.03, 1, 0.02, deg, h, hinv);
    ti_render(img_a, W, HH, W, ID, 1, 0, sigma, 11, 5);
    ti_render(img_b, W, HH, W, hinv, gain, bias, sigma, 23, 5);
    if (occlude) {
        /* a person-sized occluder: a different texture over ~15 % of B */
        for (int y = 100; y < 460; y++)
            for (int x = 250; x < 380; x++)
                img_b[y * W + x] = (unsigned char)ti_texture(x * 3.1, y * 2.7, 99);
    }
    ptcal_image a = {W, HH, W, img_a}, b = {W, HH, W, img_b};
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    o.initial = init;
    ptcal_real he[9];
    *status = ptcal_align(&a, &b, &o, work, sizeof work, he, q);
    return *status == PTCAL_OK ? ti_corner_error(h, he, W, HH) : 1e9;
}

static void test_pans(void **state)
{
    (void)state;
    const double degs[] = {2, 5, 10};
    for (int i = 0; i < 3; i++) {
        int st;
        ptcal_align_quality q;
        double e = align_pair(degs[i], 1, 0, 1.0, 0, &st, &q, NULL);
        print_message("pan %4.1f deg: corner error %.4f px, rms %.2f, overlap %.2f, %d iterations, sigma %.4f px\n",
                      degs[i], e, (double)q.rms, (double)q.overlap, q.iterations, (double)q.corner_sigma);
        if (st != PTCAL_OK)
            fail_msg("status %d (%s)", st, ptcal_strerror(st));
        assert_true(e < (IS_FLOAT ? 0.08 : 0.05));
        assert_true(q.overlap > 0.5 && q.points > 1000 && q.corner_sigma > 0 && q.corner_sigma < 0.05);
        assert_true(fabs(q.gain - 1) < 0.02);
    }
}

static void test_gain_change(void **state)
{
    (void)state;
    int st;
    ptcal_align_quality q;
    double e = align_pair(5, 1.15, -12, 1.0, 0, &st, &q, NULL);
    print_message("gain 1.15 bias -12: corner error %.4f px, gain %.3f bias %.2f\n", e, (double)q.gain, (double)q.bias);
    assert_int_equal(st, PTCAL_OK);
    assert_true(e < 0.08);
    assert_true(fabs(q.gain - 1.15) < 0.03 && fabs(q.bias + 12) < 3);
}

static void test_occluder(void **state)
{
    (void)state;
    int st;
    ptcal_align_quality q;
    double e = align_pair(5, 1, 0, 1.0, 1, &st, &q, NULL);
    print_message("occluder: corner error %.4f px, inliers %d of %d\n", e, q.inliers, q.points);
    assert_int_equal(st, PTCAL_OK);
    assert_true(e < 0.1);
    assert_true(q.inliers < q.points);
}

static void test_initial_guess_large_motion(void **state)
{
    (void)state;
    /* 20 deg pan, started from a commanded rotation with a 5 % focal error */
    const tcam k0 = {630, 630, 0, 319.5, 239.5};
    double r[9], k[9], ki[9], t[9], g[9];
    t_rot(0, 1, 0, 20 * DEG, r);
    t_kmat(k0, k);
    t_kinv(k0, ki);
    t_mul(k, r, t);
    t_mul(t, ki, g);
    ptcal_real init[9];
    for (int i = 0; i < 9; i++)
        init[i] = (ptcal_real)g[i];
    int st;
    ptcal_align_quality q;
    double e = align_pair(20, 1, 0, 1.0, 0, &st, &q, init);
    print_message("pan 20 deg from a commanded guess: corner error %.4f px\n", e);
    assert_int_equal(st, PTCAL_OK);
    assert_true(e < 0.1);
}

/* 20 deg without a guess: beyond the coarse search, recovered by the
 * feature path; and the feature cross-check of a direct result. */
static void test_feature_fallback(void **state)
{
    (void)state;
    int st;
    ptcal_align_quality q;
    double e = align_pair(20, 1, 0, 1.0, 0, &st, &q, NULL);
    print_message("pan 20 deg, no guess: corner error %.4f px, path %d, %d matches, %d inliers\n", e, q.path,
                  q.feature_matches, q.feature_inliers);
    assert_int_equal(st, PTCAL_OK);
    assert_int_equal(q.path, 1);
    assert_true(q.feature_inliers >= 12 && q.feature_inliers <= q.feature_matches);
    assert_true(e < 0.05);
    /* without the fallback the same pair is a reported failure, not a wrong H */
    double h[9], hinv[9];
    rotation_h(0.03, 1, 0.02, 20, h, hinv);
    ptcal_image a = {W, HH, W, img_a}, b = {W, HH, W, img_b};
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    o.fallback = 0;
    ptcal_real he[9];
    assert_true(ptcal_align(&a, &b, &o, work, sizeof work, he, NULL) != PTCAL_OK);
    /* cross-check on a 5 deg pair: the feature H agrees to within a pixel */
    e = align_pair(5, 1, 0, 1.0, 0, &st, &q, NULL);
    assert_int_equal(st, PTCAL_OK);
    assert_true(q.feature_agreement == -1);
    ptcal_align_options_default(&o);
    o.cross_check = 1;
    assert_int_equal(ptcal_align(&a, &b, &o, work, sizeof work, he, &q), PTCAL_OK);
    print_message("cross-check at 5 deg: feature H within %.3f px of the direct one\n", (double)q.feature_agreement);
    assert_int_equal(q.path, 0);
    assert_true(q.feature_agreement >= 0 && q.feature_agreement < 1.0);
}

/* Median error (px) over a 24 x 18 grid of A's points that the true H
 * sends inside B: the error at the true correspondences of the overlap. */
static double overlap_error(const double ht[9], const ptcal_real he[9])
{
    double e[24 * 18];
    int n = 0;
    for (int gy = 0; gy < 18; gy++)
        for (int gx = 0; gx < 24; gx++) {
            const double x = gx * (W - 1) / 23.0, y = gy * (HH - 1) / 17.0;
            const double zt = ht[6] * x + ht[7] * y + ht[8];
            const double ut = (ht[0] * x + ht[1] * y + ht[2]) / zt, vt = (ht[3] * x + ht[4] * y + ht[5]) / zt;
            if (!(zt > 0) || ut < 0 || vt < 0 || ut > W - 1 || vt > HH - 1)
                continue;
            const double ze = (double)he[6] * x + (double)he[7] * y + (double)he[8];
            const double ue = ((double)he[0] * x + (double)he[1] * y + (double)he[2]) / ze;
            const double ve = ((double)he[3] * x + (double)he[4] * y + (double)he[5]) / ze;
            e[n++] = hypot(ue - ut, ve - vt);
        }
    for (int i = 1; i < n; i++) /* insertion sort: n <= 432 */
        for (int j = i; j > 0 && e[j - 1] > e[j]; j--) {
            const double t = e[j];
            e[j] = e[j - 1];
            e[j - 1] = t;
        }
    return n ? e[n / 2] : 1e9;
}

/* Align the rendered img_a, img_b with the defaults: the overlap error
 * against ht (1e9 on failure), the status and the quality (zeroed first). */
static double align_rendered(const double ht[9], ptcal_align_quality *q, ptcal_status *st)
{
    ptcal_image a = {W, HH, W, img_a}, b = {W, HH, W, img_b};
    ptcal_real he[9];
    memset(q, 0, sizeof *q);
    *st = ptcal_align(&a, &b, NULL, work, sizeof work, he, q);
    return *st == PTCAL_OK ? overlap_error(ht, he) : 1e9;
}

/* A tone curve as auto exposure and phone tone mapping apply: gamma, then
 * a blend towards an S-curve. */
static void tone(unsigned char *img, double gamma, double s)
{
    for (int i = 0; i < W * HH; i++) {
        double t = pow(img[i] / 255.0, gamma);
        t = (1 - s) * t + s * t * t * (3 - 2 * t);
        img[i] = (unsigned char)(255 * t + 0.5);
    }
}

/* Hand-held motion without a guess: rotations up to 40 degrees about
 * tilted axes with a roll up to 30 degrees, gains of 0.5 and 2 with a
 * gamma and an S-curve: the feature path (oriented, multi-scale) starts
 * the direct one, which must land at the true H. */
static void test_handheld_motion(void **state)
{
    (void)state;
    static const struct {
        double pan, tilt, roll, gain, bias, gamma, s;
    } c[] = {
        {25, 0, 30, 0.5, 10, 1.0, 0.0},  {-35, 8, -20, 1.0, 0, 0.6, 0.4}, {38, 0, 0, 1.3, -10, 1.2, 0.2},
        {30, 5, 10, 2.0, -40, 1.0, 0.0}, {10, -30, 25, 0.7, 5, 1.0, 0.0}, {10, -25, 25, 0.7, 5, 1.4, 0.5},
        {10, -30, 0, 1, 0, 1.0, 0.0},    {0, -30, 0, 1, 0, 1.0, 0.0},     {0, 0, 30, 1.0, 0, 1.0, 0.6},
    };
    const tcam cam = {600, 600, 0, 319.5, 239.5};
    for (size_t i = 0; i < sizeof c / sizeof c[0]; i++) {
        double rp[9], rt[9], rr[9], t1[9], r[9], h[9], hinv[9];
        t_rot(0.03, 1, 0.02, c[i].pan * DEG, rp);
        t_rot(1, 0.02, -0.03, c[i].tilt * DEG, rt);
        t_rot(0, 0, 1, c[i].roll * DEG, rr);
        t_mul(rp, rt, t1);
        t_mul(t1, rr, r);
        conj_h(cam, r, h, hinv);
        ti_render(img_a, W, HH, W, ID, 1, 0, 1.5, 31, 5);
        ti_render(img_b, W, HH, W, hinv, c[i].gain, c[i].bias, 1.5, 37 + (unsigned)i, 5);
        tone(img_b, c[i].gamma, c[i].s);
        ptcal_align_quality q;
        ptcal_status st;
        const double e = align_rendered(h, &q, &st);
        print_message("pan %.0f tilt %.0f roll %.0f, gain %.1f gamma %.1f S %.1f: status %d, overlap error %.3f px, "
                      "path %d, %d of %d matches, ncc %.2f\n",
                      c[i].pan, c[i].tilt, c[i].roll, c[i].gain, c[i].gamma, c[i].s, st, e, q.path, q.feature_inliers,
                      q.feature_matches, st == PTCAL_OK ? (double)q.ncc : 0.0);
        assert_int_equal(st, PTCAL_OK);
        assert_true(e < 0.3);
        assert_true(q.ncc >= PTCAL_ALIGN_MIN_NCC && q.ncc <= 1);
    }
}

/* Vignetting: each frame darkened towards its own corners (1 - V r^2, r = 1
 * at the corners), so a scene point near A's edge and B's centre changes
 * brightness by up to V across the overlap, which a global gain and tone
 * curve cannot follow.  The default model's spatial gain must; the locked
 * exposure's gain and bias (photometric 2) are shown for contrast. */
static void vignette(unsigned char *img, double v)
{
    const double cx = (W - 1) / 2.0, cy = (HH - 1) / 2.0, r2max = cx * cx + cy * cy;
    for (int y = 0; y < HH; y++)
        for (int x = 0; x < W; x++) {
            const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r2max;
            img[y * W + x] = (unsigned char)(img[y * W + x] * (1 - v * r2) + 0.5);
        }
}

static void test_vignetting(void **state)
{
    (void)state;
    const tcam cam = {600, 600, 0, 319.5, 239.5};
    static const double pan[] = {12, 25};
    for (size_t i = 0; i < sizeof pan / sizeof pan[0]; i++) {
        double r[9], h[9], hinv[9];
        t_rot(0.03, 1, 0.02, pan[i] * DEG, r);
        conj_h(cam, r, h, hinv);
        ti_render(img_a, W, HH, W, ID, 1, 0, 1, 71, 5);
        ti_render(img_b, W, HH, W, hinv, 1.1, -5, 1, 73 + (unsigned)i, 5);
        vignette(img_a, 0.35);
        vignette(img_b, 0.35);
        ptcal_image a = {W, HH, W, img_a}, b = {W, HH, W, img_b};
        double e[2];
        for (int k = 0; k < 2; k++) {
            ptcal_align_options o;
            ptcal_align_options_default(&o);
            o.photometric = k ? 2 : 1;
            ptcal_real he[9];
            const ptcal_status st = ptcal_align(&a, &b, &o, work, sizeof work, he, NULL);
            e[k] = st == PTCAL_OK ? overlap_error(h, he) : 1e9;
        }
        print_message("pan %.0f, vignetting 0.35 in both: overlap error %.4f px (gain and bias only: %.4f px)\n",
                      pan[i], e[0], e[1]);
        assert_true(e[0] < 0.05);
        assert_true(e[0] < e[1]);
    }
}

/* A scale change of 1.3 with an in-plane rotation of 20 degrees (what a
 * zoom or a rotation's edge stretch does locally), without a guess. */
static void test_scale_change(void **state)
{
    (void)state;
    const double sc = 1.3, an = 20 * DEG, cx = 319.5, cy = 239.5;
    const double h[9] = {sc * cos(an), -sc * sin(an), 0, sc * sin(an), sc * cos(an), 0, 0, 0, 1};
    const double hi[9] = {cos(an) / sc, sin(an) / sc, 0, -sin(an) / sc, cos(an) / sc, 0, 0, 0, 1};
    double hc[9], hinv[9], t[9];
    const double tc[9] = {1, 0, cx, 0, 1, cy, 0, 0, 1}, tci[9] = {1, 0, -cx, 0, 1, -cy, 0, 0, 1};
    t_mul(tc, h, t);
    t_mul(t, tci, hc);
    t_mul(tc, hi, t);
    t_mul(t, tci, hinv);
    ti_render(img_a, W, HH, W, ID, 1, 0, 1, 41, 5);
    ti_render(img_b, W, HH, W, hinv, 0.8, 12, 1, 43, 5);
    ptcal_align_quality q;
    ptcal_status st;
    const double e = align_rendered(hc, &q, &st);
    print_message("scale 1.3, rotation 20 deg: status %d, overlap error %.3f px, path %d\n", st, e, q.path);
    assert_int_equal(st, PTCAL_OK);
    assert_true(e < 0.3);
}

/* Verification: two different scenes never give an H; a scene against
 * itself shifted out of view neither. */
static void test_no_wrong_h(void **state)
{
    (void)state;
    ptcal_real h[9] = {7, 7, 7, 7, 7, 7, 7, 7, 7}, keep[9];
    memcpy(keep, h, sizeof h);
    for (int seed = 0; seed < 4; seed++) {
        ti_render(img_a, W, HH, W, ID, 1, 0, 1, 51 + (unsigned)seed, 5);
        ti_render(img_b, W, HH, W, ID, 1, 0, 1, 61 + (unsigned)seed, 6 + seed);
        ptcal_image a = {W, HH, W, img_a}, b = {W, HH, W, img_b};
        ptcal_align_quality q;
        const ptcal_status st = ptcal_align(&a, &b, NULL, work, sizeof work, h, &q);
        print_message("unrelated scenes %d: status %d\n", seed, st);
        assert_true(st != PTCAL_OK);
        assert_memory_equal(h, keep, sizeof h);
    }
}

static void test_errors(void **state)
{
    (void)state;
    ptcal_real h[9] = {7, 7, 7, 7, 7, 7, 7, 7, 7}, keep[9];
    memcpy(keep, h, sizeof h);
    ptcal_image a = {W, HH, W, img_a}, b = {W, HH, W, img_b};
    /* a blank wall */
    memset(img_a, 128, sizeof img_a);
    memset(img_b, 128, sizeof img_b);
    assert_int_equal(ptcal_align(&a, &b, NULL, work, sizeof work, h, NULL), PTCAL_ERR_NO_TEXTURE);
    assert_memory_equal(h, keep, sizeof h);
    /* a textured A against a blank B: no texture, not a collapsed gain */
    ti_render(img_a, W, HH, W, ID, 1, 0, 1, 1, 5);
    memset(img_b, 90, sizeof img_b);
    assert_int_equal(ptcal_align(&a, &b, NULL, work, sizeof work, h, NULL), PTCAL_ERR_NO_TEXTURE);
    assert_memory_equal(h, keep, sizeof h);
    /* no overlap: a guess that maps A entirely off B */
    ti_render(img_a, W, HH, W, ID, 1, 0, 1, 1, 5);
    ti_render(img_b, W, HH, W, ID, 1, 0, 1, 2, 5);
    ptcal_real far[9] = {1, 0, 2000, 0, 1, 0, 0, 0, 1};
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    o.initial = far;
    o.fallback = 0;
    assert_int_equal(ptcal_align(&a, &b, &o, work, sizeof work, h, NULL), PTCAL_ERR_NO_OVERLAP);
    /* ... which the feature fallback recovers from (the frames do overlap) */
    o.fallback = 1;
    ptcal_align_quality fq;
    assert_int_equal(ptcal_align(&a, &b, &o, work, sizeof work, h, &fq), PTCAL_OK);
    assert_int_equal(fq.path, 1);
    assert_true(ti_corner_error(ID, h, W, HH) < 0.05);
    o.fallback = 0;
    memcpy(h, keep, sizeof h);
    /* workspace one byte short, and the exact size */
    size_t need = ptcal_align_workspace_size(W, HH, 0);
    assert_true(need > 0 && need <= sizeof work);
    assert_int_equal(ptcal_align(&a, &b, NULL, work, need - 1, h, NULL), PTCAL_ERR_WORKSPACE);
    assert_memory_equal(h, keep, sizeof h);
    assert_int_equal(ptcal_align(&a, &b, NULL, work, need, h, NULL), PTCAL_OK);
    /* sizes and arguments */
    ptcal_image small = {W / 2, HH, W, img_b};
    assert_int_equal(ptcal_align(&a, &small, NULL, work, sizeof work, h, NULL), PTCAL_ERR_SIZE);
    ptcal_image tiny = {8, 8, 8, img_b};
    assert_int_equal(ptcal_align(&tiny, &tiny, NULL, work, sizeof work, h, NULL), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_align(&a, &b, NULL, NULL, sizeof work, h, NULL), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_align(&a, &b, NULL, work + 1, sizeof work - 1, h, NULL), PTCAL_ERR_ARG);
    ptcal_real nanh[9] = {1, 0, 0, 0, 1, 0, 0, 0, (ptcal_real)NAN};
    o.initial = nanh;
    assert_int_equal(ptcal_align(&a, &b, &o, work, sizeof work, h, NULL), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_align_workspace_size(8, 8, 0), 0);
}

/* The iteration's own failures: B is A's negative (the best fit is a gain of
 * -1, which no camera has: B does not show A), and texture in one direction
 * only (vertical stripes: the vertical motion is not observable, the normal
 * equations are singular).  h stays untouched. */
static void test_no_convergence_and_singular(void **state)
{
    (void)state;
    ptcal_real h[9] = {7, 7, 7, 7, 7, 7, 7, 7, 7}, keep[9];
    memcpy(keep, h, sizeof h);
    ptcal_image a = {W, HH, W, img_a}, b = {W, HH, W, img_b};
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    o.fallback = 0;
    ti_render(img_a, W, HH, W, ID, 1, 0, 1, 1, 5);
    for (int i = 0; i < W * HH; i++)
        img_b[i] = (unsigned char)(255 - img_a[i]);
    int st = ptcal_align(&a, &b, &o, work, sizeof work, h, NULL);
    assert_int_equal(st, PTCAL_ERR_NO_CONVERGENCE);
    assert_memory_equal(h, keep, sizeof h);
    /* B is A mirrored: no rotation makes that, whatever a fit settles on */
    ti_render(img_a, W, HH, W, ID, 1, 0, 1, 1, 5);
    for (int y = 0; y < HH; y++)
        for (int x = 0; x < W; x++)
            img_b[y * W + x] = img_a[y * W + (W - 1 - x)];
    o.fallback = 1;
    st = ptcal_align(&a, &b, &o, work, sizeof work, h, NULL);
    assert_int_not_equal(st, PTCAL_OK);
    assert_memory_equal(h, keep, sizeof h);
    o.fallback = 0;
    for (int y = 0; y < HH; y++)
        for (int x = 0; x < W; x++) {
            img_a[y * W + x] = (unsigned char)(128 + 100 * sin(x * 0.31) * cos(x * 0.07));
            img_b[y * W + x] = (unsigned char)(128 + 100 * sin((x - 1.5) * 0.31) * cos((x - 1.5) * 0.07));
        }
    st = ptcal_align(&a, &b, &o, work, sizeof work, h, NULL);
    assert_int_equal(st, PTCAL_ERR_SINGULAR);
    assert_memory_equal(h, keep, sizeof h);
}

/* A cancel callback that says stop at its (stop_after + 1)-th poll. */
static int polls, stop_after;
static int cancel_after(void *user)
{
    (void)user;
    return polls++ >= stop_after;
}

static void test_qqvga(void **state)
{
    (void)state;
    /* 160 x 120, the Cortex-M7 size */
    static unsigned char a8[160 * 120], b8[160 * 120];
    static unsigned char w8[PTCAL_ALIGN_WORKSPACE_SIZE(160, 120, 1000)] __attribute__((aligned(8)));
    const tcam cam = {150, 150, 0, 79.5, 59.5};
    double r[9], h[9], hinv[9];
    t_rot(0.02, 1, 0.03, 4 * DEG, r);
    conj_h(cam, r, h, hinv);
    double s4[9] = {2, 0, 0, 0, 2, 0, 0, 0, 1}; /* the texture at twice the density */
    double hs[9], tmp[9];
    t_mul(s4, ID, tmp);
    ti_render(a8, 160, 120, 160, s4, 1, 0, 0.5, 3, 7);
    t_mul(s4, hinv, hs);
    ti_render(b8, 160, 120, 160, hs, 1, 0, 0.5, 4, 7);
    ptcal_image a = {160, 120, 160, a8}, b = {160, 120, 160, b8};
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    o.max_points = 1000;
    ptcal_real he[9];
    ptcal_align_quality q;
    size_t need = ptcal_align_workspace_size(160, 120, 1000);
    int st = ptcal_align(&a, &b, &o, w8, need, he, &q);
    double e = st == PTCAL_OK ? ti_corner_error(h, he, 160, 120) : 1e9;
    print_message("160x120: workspace %zu bytes, corner error %.4f px, status %d\n", need, e, st);
    /* cancelled at the first poll, and after a few: PTCAL_ERR_CANCELLED,
     * outputs untouched; the tracker the same */
    for (int after = 0; after < 2; after++) { /* a poll a level: 2 levels here */
        polls = 0;
        stop_after = after;
        o.cancel = cancel_after;
        ptcal_real hc[9], keep[9];
        for (int k = 0; k < 9; k++)
            hc[k] = keep[k] = (ptcal_real)(k + 0.5);
        assert_int_equal(ptcal_align(&a, &b, &o, w8, need, hc, NULL), PTCAL_ERR_CANCELLED);
        assert_memory_equal(hc, keep, sizeof hc);
        assert_int_equal(polls, after + 1);
    }
    o.cancel = NULL;
    {
        static unsigned char tw[1 << 18] __attribute__((aligned(8)));
        ptcal_track_options to;
        ptcal_track_options_default(&to);
        polls = 0;
        stop_after = 1;
        to.cancel = cancel_after;
        ptcal_real pts[4 * 300];
        int n = -7;
        assert_int_equal(ptcal_track(&a, &b, he, &to, tw, sizeof tw, pts, 300, &n), PTCAL_ERR_CANCELLED);
        assert_int_equal(n, -7);
        assert_int_equal(polls, 2);
        to.cancel = NULL;
        assert_int_equal(ptcal_track(&a, &b, he, &to, tw, sizeof tw, pts, 300, &n), PTCAL_OK);
        assert_true(n > 10);
    }
    assert_int_equal(st, PTCAL_OK);
    assert_true(e < 0.05);
}

/* The workspace query over sizes: within the static macro (an upper bound
 * a static buffer may use), and at least what the documentation counts:
 * A's and B's levels 1.. (every halving down to PTCAL_ALIGN_MAX_LEVELS)
 * and 24 bytes a template point.  0 outside 16..32768 pixels a side. */
static void test_workspace_bounds(void **state)
{
    (void)state;
    static const int sides[] = {16, 17, 31, 64, 99, 120, 160, 161, 240, 320, 479, 480, 640, 1080, 1920, 4095, 32768};
    static const int points[] = {0, 1, 96, 500, 1000, 10000, 123457};
    const int ns = (int)(sizeof sides / sizeof sides[0]);
    for (int i = 0; i < ns; i++)
        for (int j = 0; j < ns; j++)
            for (int k = 0; k < (int)(sizeof points / sizeof points[0]); k++) {
                const int w = sides[i], h = sides[j], p = points[k], pp = p ? p : PTCAL_ALIGN_DEFAULT_POINTS;
                const size_t need = ptcal_align_workspace_size(w, h, p);
                size_t floor_bytes = (size_t)pp * 24u;
                for (int l = 1, lw = w / 2, lh = h / 2; l < PTCAL_ALIGN_MAX_LEVELS; l++, lw /= 2, lh /= 2)
                    floor_bytes += 2u * (size_t)lw * (size_t)lh;
                assert_true(need >= floor_bytes);
                assert_true(need <= PTCAL_ALIGN_WORKSPACE_SIZE(w, h, pp));
            }
    assert_int_equal(ptcal_align_workspace_size(15, 100, 0), 0);
    assert_int_equal(ptcal_align_workspace_size(100, 15, 0), 0);
    assert_int_equal(ptcal_align_workspace_size(32769, 100, 0), 0);
    assert_int_equal(ptcal_align_workspace_size(100, 100, -1), 0);
}

/* The carve stays inside the query: an alignment in a heap buffer of
 * exactly the queried size (ASan's builds see a byte beyond it), over
 * a few sizes with their pyramids of 1 to 4 levels; one byte less is
 * PTCAL_ERR_WORKSPACE. */
static void test_workspace_exact(void **state)
{
    (void)state;
    static const int sizes[][2] = {{48, 40}, {97, 61}, {160, 120}, {321, 243}};
    for (int i = 0; i < 4; i++) {
        const int w = sizes[i][0], hh = sizes[i][1];
        const double s4[9] = {2, 0, 0, 0, 2, 0, 0, 0, 1}, t[9] = {2, 0, 1.5, 0, 2, -1, 0, 0, 1};
        ti_render(img_a, w, hh, w, s4, 1, 0, 0.5, 3, 7);
        ti_render(img_b, w, hh, w, t, 1, 0, 0.5, 4, 7);
        const ptcal_image a = {w, hh, w, img_a}, b = {w, hh, w, img_b};
        ptcal_align_options o;
        ptcal_align_options_default(&o);
        o.max_points = 2000;
        const size_t need = ptcal_align_workspace_size(w, hh, o.max_points);
        unsigned char *buf = malloc(need);
        assert_non_null(buf);
        ptcal_real h[9];
        assert_int_equal(ptcal_align(&a, &b, &o, buf, need - 1, h, NULL), PTCAL_ERR_WORKSPACE);
        const int st = ptcal_align(&a, &b, &o, buf, need, h, NULL);
        /* B is A shifted by (-0.75, 0.5) px (the texture at twice the density) */
        const double truth[9] = {1, 0, -0.75, 0, 1, 0.5, 0, 0, 1};
        if (w >= 97) {
            assert_int_equal(st, PTCAL_OK);
            assert_true(ti_corner_error(truth, h, w, hh) < 0.1);
        }
        free(buf);
    }
}

/* The enums that replaced ints keep their values and the int's size (the
 * structs' layout: callers built against the int fields). */
static void test_enums_keep_the_abi(void **state)
{
    (void)state;
    assert_int_equal(sizeof(ptcal_photometric), sizeof(int));
    assert_int_equal(sizeof(ptcal_align_path), sizeof(int));
    assert_int_equal(PTCAL_PHOTOMETRIC_NONE, 0);
    assert_int_equal(PTCAL_PHOTOMETRIC_FULL, 1);
    assert_int_equal(PTCAL_PHOTOMETRIC_EXPOSURE, 2);
    assert_int_equal(PTCAL_ALIGN_PATH_DIRECT, 0);
    assert_int_equal(PTCAL_ALIGN_PATH_FEATURES, 1);
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    assert_int_equal(o.photometric, PTCAL_PHOTOMETRIC_FULL);
}

/* The plain normalised DLT (4..11 points, no RANSAC): exact matches of a
 * known K R K^-1 give that H to rounding; a set that does not determine H
 * gives a status, not an h. */
static void test_fit_homography_dlt(void **state)
{
    (void)state;
    const tcam cam = {812, 798, 1.5, 371, 296};
    double r[9], h[9], hinv[9];
    t_rot(0.2, 1, 0.1, 17 * DEG, r);
    conj_h(cam, r, h, hinv);
    /* spread points in A (no 3 on a line), their exact images in B */
    static const double xy[11][2] = {{40, 30},   {700, 55},  {690, 540}, {60, 520},  {380, 300}, {200, 140},
                                     {530, 410}, {120, 330}, {610, 230}, {300, 470}, {450, 90}};
    ptcal_real pts[4 * 11];
    for (int i = 0; i < 11; i++) {
        const double x = xy[i][0], y = xy[i][1], z = h[6] * x + h[7] * y + h[8];
        pts[4 * i] = (ptcal_real)x;
        pts[4 * i + 1] = (ptcal_real)y;
        pts[4 * i + 2] = (ptcal_real)((h[0] * x + h[1] * y + h[2]) / z);
        pts[4 * i + 3] = (ptcal_real)((h[3] * x + h[4] * y + h[5]) / z);
    }
    const double tol = IS_FLOAT ? 2e-3 : 1e-9;
    static const int ns[4] = {4, 5, 8, 11};
    for (int c = 0; c < 4; c++) {
        ptcal_real he[9];
        assert_int_equal(ptcal_fit_homography_dlt(pts, ns[c], he), PTCAL_OK);
        double err = 0;
        for (int i = 0; i < 9; i++) {
            const double e = fabs((double)he[i] / (double)he[8] - h[i] / h[8]) / (fabs(h[i] / h[8]) + 1e-3);
            err = e > err ? e : err;
        }
        assert_true(err < tol);
        /* ptcal_fit_homography still wants 12 for its RANSAC */
        unsigned char fwork[4096] __attribute__((aligned(8)));
        if (ns[c] < 12)
            assert_int_equal(ptcal_fit_homography(pts, ns[c], 2, fwork, sizeof fwork, he, NULL, NULL),
                             PTCAL_ERR_TOO_FEW_POINTS);
    }
    /* degenerate: 3 of 4 on a line in A; all 5 on a line; coincident */
    ptcal_real bad[4 * 5], keep[9] = {7, 7, 7, 7, 7, 7, 7, 7, 7}, he[9];
    static const double line[5][2] = {{100, 100}, {200, 150}, {300, 200}, {500, 60}, {400, 380}};
    for (int i = 0; i < 5; i++) {
        const double x = line[i][0], y = line[i][1], z = h[6] * x + h[7] * y + h[8];
        bad[4 * i] = (ptcal_real)x;
        bad[4 * i + 1] = (ptcal_real)y;
        bad[4 * i + 2] = (ptcal_real)((h[0] * x + h[1] * y + h[2]) / z);
        bad[4 * i + 3] = (ptcal_real)((h[3] * x + h[4] * y + h[5]) / z);
    }
    for (int i = 0; i < 9; i++)
        he[i] = keep[i];
    assert_int_equal(ptcal_fit_homography_dlt(bad, 4, he), PTCAL_ERR_DEGENERATE);
    for (int i = 0; i < 9; i++)
        assert_true(he[i] == keep[i]);
    /* no 3 of the 4 on a line: determined */
    ptcal_real ok4[16];
    memcpy(ok4, bad, 8 * sizeof(ptcal_real));
    memcpy(ok4 + 8, bad + 12, 8 * sizeof(ptcal_real));
    assert_int_equal(ptcal_fit_homography_dlt(ok4, 4, he), PTCAL_OK);
    ptcal_real col[4 * 5];
    memcpy(col, bad, sizeof col);
    memcpy(col + 12, bad + 4, 4 * sizeof(ptcal_real)); /* two points repeated: all on the line */
    memcpy(col + 16, bad + 8, 4 * sizeof(ptcal_real));
    assert_int_equal(ptcal_fit_homography_dlt(col, 5, he), PTCAL_ERR_DEGENERATE);
    ptcal_real same[16];
    for (int i = 0; i < 16; i++)
        same[i] = bad[i % 4];
    assert_int_equal(ptcal_fit_homography_dlt(same, 4, he), PTCAL_ERR_DEGENERATE);
    assert_int_equal(ptcal_fit_homography_dlt(pts, 3, he), PTCAL_ERR_TOO_FEW_POINTS);
    assert_int_equal(ptcal_fit_homography_dlt(NULL, 4, he), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_fit_homography_dlt(pts, 0, he), PTCAL_ERR_ARG);
    ptcal_real nanp[16];
    memcpy(nanp, pts, sizeof nanp);
    nanp[5] = (ptcal_real)NAN;
    assert_int_equal(ptcal_fit_homography_dlt(nanp, 4, he), PTCAL_ERR_NONFINITE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pans),
        cmocka_unit_test(test_gain_change),
        cmocka_unit_test(test_occluder),
        cmocka_unit_test(test_initial_guess_large_motion),
        cmocka_unit_test(test_feature_fallback),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_qqvga),
        cmocka_unit_test(test_no_convergence_and_singular),
        cmocka_unit_test(test_handheld_motion),
        cmocka_unit_test(test_vignetting),
        cmocka_unit_test(test_workspace_bounds),
        cmocka_unit_test(test_workspace_exact),
        cmocka_unit_test(test_enums_keep_the_abi),
        cmocka_unit_test(test_scale_change),
        cmocka_unit_test(test_no_wrong_h),
        cmocka_unit_test(test_fit_homography_dlt),
    };
    return cmocka_run_group_tests_name(IS_FLOAT ? "align (float)" : "align (double)", tests, NULL, NULL);
}
