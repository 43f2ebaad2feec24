/* SPDX-License-Identifier: MIT */
/* Patch tracking through a distorting lens: frames rendered here ray by ray
 * (K, k1 k2, a rotation), aligned, tracked, and the tracked points compared
 * with the true correspondences. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "testutil.h"
#include "texture.h"

#define W 640
#define HH 480

static unsigned char img_a[W * HH], img_b[W * HH];
static unsigned char awork[PTCAL_ALIGN_WORKSPACE_SIZE(W, HH, PTCAL_ALIGN_DEFAULT_POINTS)] __attribute__((aligned(8)));
static unsigned char twork[1 << 20] __attribute__((aligned(8)));
static ptcal_real pts[4 * 2000];

typedef struct lens {
    double k[5], k1, k2;
} lens;

static void undistort(const lens *l, double xd, double yd, double *x, double *y)
{
    double px = xd, py = yd;
    for (int i = 0; i < 20; i++) {
        const double r2 = px * px + py * py, g = 1 + l->k1 * r2 + l->k2 * r2 * r2;
        px = xd / g;
        py = yd / g;
    }
    *x = px;
    *y = py;
}

/* ray (reference camera) of pixel (u, v) of a camera rotated by r */
static void ray(const lens *l, const double r[9], double u, double v, double d[3])
{
    const double yd = (v - l->k[4]) / l->k[1], xd = (u - l->k[3] - l->k[2] * yd) / l->k[0];
    double x, y;
    undistort(l, xd, yd, &x, &y);
    const double c[3] = {x, y, 1};
    for (int i = 0; i < 3; i++) /* R^T c */
        d[i] = r[i] * c[0] + r[3 + i] * c[1] + r[6 + i] * c[2];
}

static int pixel(const lens *l, const double r[9], const double d[3], double *u, double *v)
{
    double X[3];
    for (int i = 0; i < 3; i++)
        X[i] = r[3 * i] * d[0] + r[3 * i + 1] * d[1] + r[3 * i + 2] * d[2];
    if (X[2] <= 0)
        return 0;
    const double px = X[0] / X[2], py = X[1] / X[2], r2 = px * px + py * py, g = 1 + l->k1 * r2 + l->k2 * r2 * r2;
    *u = l->k[0] * px * g + l->k[2] * py * g + l->k[3];
    *v = l->k[1] * py * g + l->k[4];
    return 1;
}

/* What a ray d (reference camera) sees: s is the scene's placement (or
 * NULL). */
typedef double (*scene_fn)(const lens *l, const double *s, const double d[3]);

/* a w x h frame of the camera rotated by r: each pixel 2 x 2 rays, then
 * noise */
static void render_scene(const lens *l, const double r[9], int w, int h, scene_fn scene, const double *s, double noise,
                         unsigned char *img, unsigned seed)
{
    unsigned g = seed;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double acc = 0;
            for (int k = 0; k < 4; k++) {
                double d[3];
                ray(l, r, x - 0.25 + 0.5 * (k & 1), y - 0.25 + 0.5 * (k >> 1), d);
                acc += scene(l, s, d);
            }
            const double val = acc / 4 + noise * ti_gauss(&g);
            img[(size_t)y * w + x] = (unsigned char)(val < 0 ? 0 : val > 255 ? 255 : val + 0.5);
        }
}

/* the texture lies on the reference's undistorted image plane, 2x dense */
static double procedural(const lens *l, const double *s, const double d[3])
{
    (void)s;
    return ti_texture(2 * (l->k[0] * d[0] / d[2] + l->k[3]), 2 * (l->k[1] * d[1] / d[2] + l->k[4]), 5);
}

static void render(const lens *l, const double r[9], unsigned char *img, unsigned seed)
{
    render_scene(l, r, W, HH, procedural, NULL, 0.7, img, seed);
}

static void test_distorted_pair(void **state)
{
    (void)state;
    const lens l = {{520, 515, 0, 322, 236}, -0.25, 0.08};
    const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double r[9];
    m3_rot((double[3]){0.03, 1, -0.02}, 8 * M_PI / 180, r);
    render(&l, id, img_a, 1);
    render(&l, r, img_b, 2);
    const ptcal_image a = {W, HH, W, img_a}, b = {W, HH, W, img_b};
    /* the aligner's H: the best single homography for a distorted pair */
    double h0[9];
    m3_conj(l.k, r, h0);
    ptcal_real init[9], h[9];
    for (int i = 0; i < 9; i++)
        init[i] = (ptcal_real)h0[i];
    ptcal_align_options ao;
    ptcal_align_options_default(&ao);
    ao.initial = init;
    assert_int_equal(ptcal_align(&a, &b, &ao, awork, sizeof awork, h, NULL), PTCAL_OK);
    const size_t need = ptcal_track_workspace_size(W, HH, 0);
    assert_true(need > 0 && need <= sizeof twork);
    int n = -1;
    assert_int_equal(ptcal_track(&a, &b, h, NULL, twork, need - 1, pts, 2000, &n), PTCAL_ERR_WORKSPACE);
    assert_int_equal(n, -1);
    assert_int_equal(ptcal_track(&a, &b, h, NULL, twork, need, pts, 2000, &n), PTCAL_OK);
    /* the true correspondences, and how far H alone is from them */
    double errs[2000], herr = 0, worst = 0;
    for (int i = 0; i < n; i++) {
        double d[3], u = 0, v = 0;
        ray(&l, id, pts[4 * i], pts[4 * i + 1], d);
        assert_true(pixel(&l, r, d, &u, &v));
        errs[i] = hypot(pts[4 * i + 2] - u, pts[4 * i + 3] - v);
        worst = fmax(worst, errs[i]);
        const double x = pts[4 * i], y = pts[4 * i + 1], z = h[6] * x + h[7] * y + h[8];
        herr = fmax(herr, hypot((h[0] * x + h[1] * y + h[2]) / z - u, (h[3] * x + h[4] * y + h[5]) / z - v));
    }
    for (int i = 1; i < n; i++) /* insertion sort for the median */
        for (int j = i; j > 0 && errs[j] < errs[j - 1]; j--) {
            const double t = errs[j];
            errs[j] = errs[j - 1];
            errs[j - 1] = t;
        }
    print_message("tracked %d patches: median error %.4f px, worst %.3f px; H alone up to %.2f px off\n", n,
                  errs[n / 2], worst, herr);
    assert_true(n >= 150);
    assert_true(errs[n / 2] < 0.05);
    assert_true(errs[(int)(0.95 * n)] < 0.2);
    assert_true(herr > 1.0); /* the lens really bends: one H is not enough */
    /* bad arguments, and a blank frame has nothing to track */
    assert_int_equal(ptcal_track(&a, &b, h, NULL, twork, need, NULL, 2000, &n), PTCAL_ERR_ARG);
    const ptcal_image small = {W / 2, HH, W, img_b};
    assert_int_equal(ptcal_track(&a, &small, h, NULL, twork, need, pts, 2000, &n), PTCAL_ERR_SIZE);
    ptcal_real bad[9] = {1, 0, 0, 0, 1, 0, 0, 0, (ptcal_real)NAN};
    assert_int_equal(ptcal_track(&a, &b, bad, NULL, twork, need, pts, 2000, &n), PTCAL_ERR_ARG);
    memset(img_a, 100, sizeof img_a);
    assert_int_equal(ptcal_track(&a, &b, h, NULL, twork, need, pts, 2000, &n), PTCAL_OK);
    assert_int_equal(n, 0);
}

/* A homography from correspondences, 20 % of them mismatched. */
static void test_fit_homography(void **state)
{
    (void)state;
    double r[9], ht[9];
    const double k[5] = {600, 600, 0, 320, 240};
    m3_rot((double[3]){0.1, 1, 0.05}, 12 * M_PI / 180, r);
    m3_conj(k, r, ht);
    unsigned s = 3;
    const int n = 300;
    for (int i = 0; i < n; i++) {
        s = s * 1664525u + 1013904223u;
        const double x = (s >> 8) % 640;
        s = s * 1664525u + 1013904223u;
        const double y = (s >> 8) % 480, z = ht[6] * x + ht[7] * y + ht[8];
        double u = (ht[0] * x + ht[1] * y + ht[2]) / z, v = (ht[3] * x + ht[4] * y + ht[5]) / z;
        if (i % 5 == 0) {
            u += 30 + i % 17;
            v -= 25;
        }
        pts[4 * i] = (ptcal_real)x;
        pts[4 * i + 1] = (ptcal_real)y;
        pts[4 * i + 2] = (ptcal_real)u;
        pts[4 * i + 3] = (ptcal_real)v;
    }
    ptcal_real h[9];
    unsigned char in[300];
    int ni = 0;
    const size_t need = ptcal_fit_homography_workspace_size(n);
    assert_int_equal(ptcal_fit_homography(pts, n, 2, twork, need - 1, h, in, &ni), PTCAL_ERR_WORKSPACE);
    assert_int_equal(ptcal_fit_homography(pts, n, 2, twork, need, h, in, &ni), PTCAL_OK);
    assert_int_equal(ni, n - n / 5);
    for (int i = 0; i < n; i++)
        assert_int_equal(in[i], i % 5 != 0);
    assert_true(ti_corner_error(ht, h, 640, 480) < (IS_FLOAT ? 0.05 : 1e-4));
    assert_int_equal(ptcal_fit_homography(pts, 8, 2, twork, need, h, in, &ni), PTCAL_ERR_TOO_FEW_POINTS);
    pts[5] = (ptcal_real)INFINITY;
    assert_int_equal(ptcal_fit_homography(pts, n, 2, twork, need, h, in, &ni), PTCAL_ERR_NONFINITE);
}

/* ---- the second pass: a photograph's texture through a lens ----
 *
 * The bundled photograph (large smooth areas, texture at edges) on a plane
 * in front of a 320x240 camera with k1 = -0.12, k2 = 0.02, seen from the
 * reference and four poses (pan +-8, tilt +-6 degrees), aligned, tracked
 * and refined; the focal length against the truth, over six placements of
 * the scene.  Under H's local map alone, patches fitted under a
 * magnification that is a few per cent off shift with their texture's
 * offset from their centre, and the refinement reads the shift as a
 * longer focal length; the second pass, under the map the points measure,
 * takes most of that away. */
#define PW 320
#define PH 240
#define TEXW 512

static unsigned char photo[TEXW * TEXW];
static unsigned char frames[5][PW * PH];
static ptcal_match matches[5 * 100];
static unsigned char rwork[1 << 20] __attribute__((aligned(8)));

static int load_photo(void)
{
    FILE *f = fopen("host/data/textures/astronaut.pgm", "rb");
    if (!f)
        return 0;
    int w = 0, h = 0, mx = 0;
    const int ok = fscanf(f, "P5 %d %d %d", &w, &h, &mx) == 3 && w == TEXW && h == TEXW && mx == 255 &&
                   fgetc(f) != EOF && fread(photo, 1, sizeof photo, f) == sizeof photo;
    fclose(f);
    return ok;
}

/* the photograph on the plane z = 1 of the scene (turned by s from the
 * reference camera), tan 40 degrees each way, bilinear */
static double photo_at(const lens *l, const double *s, const double d[3])
{
    (void)l;
    const double X = s[0] * d[0] + s[1] * d[1] + s[2] * d[2], Y = s[3] * d[0] + s[4] * d[1] + s[5] * d[2],
                 Z = s[6] * d[0] + s[7] * d[1] + s[8] * d[2];
    if (Z < 0.1)
        return 128;
    const double sc = 0.5 * TEXW / 0.839, tx = X / Z * sc + 0.5 * TEXW, ty = Y / Z * sc + 0.5 * TEXW;
    if (!(tx >= 0 && ty >= 0 && tx < TEXW - 1 && ty < TEXW - 1))
        return 128;
    const int ix = (int)tx, iy = (int)ty;
    const double ax = tx - ix, ay = ty - iy;
    const unsigned char *p = photo + iy * TEXW + ix;
    const double t0 = p[0] + ax * (p[1] - p[0]), t1 = p[TEXW] + ax * (p[TEXW + 1] - p[TEXW]);
    return t0 + ay * (t1 - t0);
}

/* The refined fx and fy's relative errors for one scene placement, the
 * tracker's second pass on or off. */
static void photo_scene(int scene, int field_pass, double *efx, double *efy)
{
    const lens l = {{278.4, 281.7, 0, 161.3, 119.2}, -0.12, 0.02};
    const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double s[9], rz[9], ry[9];
    m3_rot((double[3]){0, 0, 1}, ((scene * 7) % 11 - 5) * 2 * M_PI / 180, rz);
    m3_rot((double[3]){scene % 2, 1 - scene % 2, 0}, ((scene * 5) % 7 - 3) * 0.5 * M_PI / 180, ry);
    m3_mul(ry, rz, s);
    const double poses[4][2] = {{8, 0}, {0, 6}, {-8, 0}, {0, -6}};
    double r[5][9];
    memcpy(r[0], id, sizeof id);
    render_scene(&l, id, PW, PH, photo_at, s, 1.0, frames[0], 11u + (unsigned)scene);
    ptcal_real hs[4 * 9];
    int nm = 0;
    const ptcal_image a = {PW, PH, PW, frames[0]};
    for (int i = 0; i < 4; i++) {
        if (poses[i][0] != 0)
            m3_rot((double[3]){0.02, 1, -0.015}, poses[i][0] * M_PI / 180, r[i + 1]);
        else
            m3_rot((double[3]){1, 0.015, 0.02}, poses[i][1] * M_PI / 180, r[i + 1]);
        render_scene(&l, r[i + 1], PW, PH, photo_at, s, 1.0, frames[i + 1], 101u * (unsigned)(i + 1) + (unsigned)scene);
        const ptcal_image b = {PW, PH, PW, frames[i + 1]};
        double h0[9];
        m3_conj(l.k, r[i + 1], h0);
        ptcal_real init[9];
        for (int k = 0; k < 9; k++)
            init[k] = (ptcal_real)h0[k];
        ptcal_align_options ao;
        ptcal_align_options_default(&ao);
        ao.initial = init;
        assert_int_equal(ptcal_align(&a, &b, &ao, awork, sizeof awork, hs + 9 * i, NULL), PTCAL_OK);
        ptcal_track_options to;
        ptcal_track_options_default(&to);
        to.max_points = 100;
        to.field_pass = field_pass;
        int n = 0;
        assert_int_equal(ptcal_track(&a, &b, hs + 9 * i, &to, twork, sizeof twork, pts, 100, &n), PTCAL_OK);
        assert_true(n >= 40);
        for (int k = 0; k < n; k++)
            matches[nm++] = (ptcal_match){0, i + 1, pts[4 * k], pts[4 * k + 1], pts[4 * k + 2], pts[4 * k + 3]};
    }
    ptcal_refine_options ro;
    ptcal_refine_options_default(&ro);
    ro.constraints = PTCAL_ZERO_SKEW;
    ro.width = PW;
    ro.height = PH;
    /* started 5 % long, as from a linear K */
    const ptcal_real k0[9] = {(ptcal_real)(1.05 * l.k[0]),
                              0,
                              (ptcal_real)l.k[3],
                              0,
                              (ptcal_real)(1.05 * l.k[1]),
                              (ptcal_real)l.k[4],
                              0,
                              0,
                              1};
    assert_true(ptcal_refine_workspace_size(5, nm) <= sizeof rwork);
    ptcal_refine_result rr;
    assert_int_equal(ptcal_refine(matches, nm, 5, k0, hs, &ro, rwork, sizeof rwork, NULL, &rr), PTCAL_OK);
    *efx = rr.fx / l.k[0] - 1;
    *efy = rr.fy / l.k[1] - 1;
}

static void test_field_pass(void **state)
{
    (void)state;
    if (!load_photo())
        fail_msg("host/data/textures/astronaut.pgm: cannot read it (run from the source tree)");
    double mean[2][2] = {{0, 0}, {0, 0}}, worst[2] = {0, 0};
    const int scenes = 6;
    for (int fp = 0; fp < 2; fp++)
        for (int sc = 0; sc < scenes; sc++) {
            double ex, ey;
            photo_scene(sc, fp, &ex, &ey);
            mean[fp][0] += ex / scenes;
            mean[fp][1] += ey / scenes;
            worst[fp] = fmax(worst[fp], fmax(fabs(ex), fabs(ey)));
        }
    print_message("photograph, k1 -0.12, 320x240, 6 scenes: mean focal error fx %+.3f %% fy %+.3f %%, worst %.3f %% "
                  "(second pass); fx %+.3f %% fy %+.3f %%, worst %.3f %% (H's map alone)\n",
                  100 * mean[1][0], 100 * mean[1][1], 100 * worst[1], 100 * mean[0][0], 100 * mean[0][1],
                  100 * worst[0]);
    /* the bias H's map leaves, which the pass must take away */
    assert_true(mean[0][0] > 0.0025);
    assert_true(fabs(mean[1][0]) < 0.002 && fabs(mean[1][1]) < 0.002);
    assert_true(worst[1] < 0.0035 && worst[1] < worst[0]);
    /* the option is checked */
    ptcal_track_options to;
    ptcal_track_options_default(&to);
    to.field_pass = 2;
    int n = 0;
    const ptcal_image a = {PW, PH, PW, frames[0]};
    const ptcal_real h[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    assert_int_equal(ptcal_track(&a, &a, h, &to, twork, sizeof twork, pts, 100, &n), PTCAL_ERR_ARG);
}

/* The tracker's and the homography fit's workspace queries over sizes: at
 * least what they hold (the tracker: A's and B's half-size level and a
 * patch's template, two gradients and its grid with a rim, as floats; the
 * fit: the correspondences as 4 floats and a flag each), 0 outside their
 * ranges; the exact size works and one byte less does not (the first
 * pair's tests). */
static void test_workspace_sizes(void **state)
{
    (void)state;
    static const int sides[] = {16, 17, 33, 160, 161, 320, 641, 1920, 32768};
    const int ns = (int)(sizeof sides / sizeof sides[0]);
    for (int i = 0; i < ns; i++)
        for (int j = 0; j < ns; j++)
            for (int r = 2; r <= 15; r++) {
                const int w = sides[i], h = sides[j];
                const size_t side = 2u * (size_t)r + 1u;
                const size_t hold = 2u * (size_t)(w / 2) * (size_t)(h / 2) +
                                    sizeof(float) * (3u * side * side + (side + 2u) * (side + 2u));
                assert_true(ptcal_track_workspace_size(w, h, r) >= hold);
                if (r == 7)
                    assert_int_equal(ptcal_track_workspace_size(w, h, 0), ptcal_track_workspace_size(w, h, 7));
            }
    assert_int_equal(ptcal_track_workspace_size(15, 100, 0), 0);
    assert_int_equal(ptcal_track_workspace_size(32769, 100, 0), 0);
    assert_int_equal(ptcal_track_workspace_size(100, 100, 1), 0);
    assert_int_equal(ptcal_track_workspace_size(100, 100, 16), 0);
    for (int n = 1; n <= PTCAL_FIT_MAX_POINTS; n = n * 3 + 1)
        assert_true(ptcal_fit_homography_workspace_size(n) >= (size_t)n * (4u * sizeof(float) + 1u));
    assert_true(ptcal_fit_homography_workspace_size(PTCAL_FIT_MAX_POINTS) > 0);
    assert_int_equal(ptcal_fit_homography_workspace_size(0), 0);
    assert_int_equal(ptcal_fit_homography_workspace_size(PTCAL_FIT_MAX_POINTS + 1), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_distorted_pair), cmocka_unit_test(test_fit_homography),
                                       cmocka_unit_test(test_field_pass), cmocka_unit_test(test_workspace_sizes)};
    return cmocka_run_group_tests_name("track", tests, NULL, NULL);
}
