/* SPDX-License-Identifier: MIT */
/* The refinement against a known camera: matches built here from a K, a
 * radial distortion and rotations; the start is the biased K a linear
 * method gives under distortion. */
#define _DEFAULT_SOURCE
#include <stdlib.h>
#include <string.h>

#include "testutil.h"

#define W 640
#define HH 480
#define NMAX 2000
#define NF 5

typedef struct truth {
    double k[5]; /* fx fy skew cx cy */
    double k1, k2;
    double r[NF][9];
} truth;

static ptcal_match mt[NMAX];
static unsigned char flags[NMAX];
static unsigned char work[PTCAL_REFINE_WORKSPACE_SIZE(NF, NMAX)] __attribute__((aligned(8)));

static unsigned rng = 1;
static double urand(void)
{
    rng = rng * 1103515245u + 12345u;
    return ((rng >> 8) & 0xffffff) / 16777216.0;
}
static double grand(void)
{
    double u = urand() + 1e-12, v = urand();
    return sqrt(-2 * log(u)) * cos(2 * M_PI * v);
}

/* pixel of ray d in frame f (0 when not in the image) */
static int project(const truth *t, int f, const double d[3], double *x, double *y)
{
    double X[3];
    for (int i = 0; i < 3; i++)
        X[i] = t->r[f][3 * i] * d[0] + t->r[f][3 * i + 1] * d[1] + t->r[f][3 * i + 2] * d[2];
    if (X[2] <= 0.1)
        return 0;
    const double px = X[0] / X[2], py = X[1] / X[2], r2 = px * px + py * py;
    const double g = 1 + t->k1 * r2 + t->k2 * r2 * r2, xd = px * g, yd = py * g;
    *x = t->k[0] * xd + t->k[2] * yd + t->k[3];
    *y = t->k[1] * yd + t->k[4];
    return *x >= 0 && *y >= 0 && *x <= W - 1 && *y <= HH - 1;
}

static void default_truth(truth *t)
{
    const double k[5] = {520, 515, 0.4, 322, 236};
    memcpy(t->k, k, sizeof k);
    t->k1 = -0.25;
    t->k2 = 0.08;
    const double ax[NF][3] = {{0, 1, 0}, {0.03, 1, -0.02}, {1, 0.02, 0.035}, {0.03, 1, -0.02}, {1, 0.02, 0.035}};
    const double deg[NF] = {0, 9, 7, -9, -7};
    for (int f = 0; f < NF; f++)
        m3_rot(ax[f], deg[f] * M_PI / 180, t->r[f]);
}

/* n matches: frame pairs (0, i) mostly, some (i, j); noise sigma px. */
static int make_matches(const truth *t, int nf, int per_frame, double sigma, int links)
{
    int n = 0;
    for (int b = 1; b < nf; b++)
        for (int a = 0; a < b; a++) {
            if (a > 0 && !links)
                continue;
            const int want = a == 0 ? per_frame : per_frame / 4;
            for (int k = 0, tries = 0; k < want && tries < 100000 && n < NMAX; tries++) {
                /* a ray in the reference's view, spread over the whole image */
                double x0 = urand() * (W - 1), y0 = urand() * (HH - 1);
                double d[3] = {(x0 - t->k[3]) / t->k[0], (y0 - t->k[4]) / t->k[1], 1};
                double xa, ya, xb, yb;
                if (!project(t, a, d, &xa, &ya) || !project(t, b, d, &xb, &yb))
                    continue;
                mt[n] = (ptcal_match){a,
                                      b,
                                      (ptcal_real)(xa + sigma * grand()),
                                      (ptcal_real)(ya + sigma * grand()),
                                      (ptcal_real)(xb + sigma * grand()),
                                      (ptcal_real)(yb + sigma * grand())};
                n++;
                k++;
            }
        }
    return n;
}

/* The start: homographies of the true rotations under the true K (what
 * alignment gives, roughly) and a K0 as biased as distortion makes the
 * linear methods (+15 % focal, 8 px principal point). */
static void start(const truth *t, int nf, ptcal_real k0[9], ptcal_real h0[][9])
{
    const double kb[5] = {t->k[0] * 1.15, t->k[1] * 1.15, 0, t->k[3] + 8, t->k[4] - 6};
    double km[9];
    m3_kmat(kb, km);
    for (int i = 0; i < 9; i++)
        k0[i] = (ptcal_real)km[i];
    for (int f = 1; f < nf; f++) {
        double h[9];
        m3_conj(t->k, t->r[f], h);
        for (int i = 0; i < 9; i++)
            h0[f - 1][i] = (ptcal_real)h[i];
    }
}

static ptcal_refine_options options(ptcal_distortion d, unsigned cons)
{
    ptcal_refine_options o;
    ptcal_refine_options_default(&o);
    o.width = W;
    o.height = HH;
    o.distortion = d;
    o.constraints = cons;
    return o;
}

static double rot_err(const ptcal_real *r, const double *t)
{
    double e = 0;
    for (int i = 0; i < 9; i++)
        e = fmax(e, fabs((double)r[i] - t[i]));
    return e;
}

static void check_exact(truth *t, const ptcal_refine_options *o, int links, double tol)
{
    rng = 7;
    const int n = make_matches(t, NF, 60, 0, links);
    ptcal_real k0[9], h0[NF - 1][9];
    start(t, NF, k0, h0);
    ptcal_refine_result r;
    ptcal_status st = ptcal_refine(mt, n, NF, k0, h0[0], o, work, sizeof work, flags, &r);
    if (st != PTCAL_OK)
        fail_msg("status %d (%s)", st, ptcal_strerror(st));
    print_message("exact (model %d, constraints %u, links %d): fx %.9g fy %.9g skew %.3g cx %.9g cy %.9g k1 %.9g k2 "
                  "%.9g rms %.2g px, %d iterations\n",
                  o->distortion, o->constraints, links, (double)r.fx, (double)r.fy, (double)r.skew, (double)r.cx,
                  (double)r.cy, (double)r.k1, (double)r.k2, (double)r.rms_px, r.iterations);
    const double f = t->k[0];
    assert_true(fabs(r.fx - t->k[0]) < tol * f && fabs(r.fy - t->k[1]) < tol * f);
    assert_true(fabs(r.skew - t->k[2]) < tol * f);
    assert_true(fabs(r.cx - t->k[3]) < tol * f && fabs(r.cy - t->k[4]) < tol * f);
    assert_true(fabs(r.k1 - t->k1) < tol * 10 && fabs(r.k2 - t->k2) < tol * 30);
    for (int fr = 1; fr < NF; fr++)
        assert_true(rot_err(r.R[fr], t->r[fr]) < tol * 10);
    assert_int_equal(r.inliers, n);
    assert_true(r.rms_px < tol * 100);
    assert_int_equal(r.frames, NF);
}

static void test_exact(void **state)
{
    (void)state;
    const double tol = IS_FLOAT ? 2e-4 : 1e-8;
    truth t;
    default_truth(&t);
    ptcal_refine_options o = options(PTCAL_DISTORTION_K1K2, 0);
    check_exact(&t, &o, 0, tol);
    check_exact(&t, &o, 1, tol); /* links between frames too */
}

static void test_constraints_and_models(void **state)
{
    (void)state;
    const double tol = IS_FLOAT ? 2e-4 : 1e-8;
    truth t;
    default_truth(&t);
    t.k[2] = 0;
    ptcal_refine_options o = options(PTCAL_DISTORTION_K1K2, PTCAL_ZERO_SKEW);
    check_exact(&t, &o, 0, tol);
    t.k[1] = t.k[0];
    o.constraints = PTCAL_SQUARE_PIXEL;
    check_exact(&t, &o, 0, tol);
    o.constraints = PTCAL_KNOWN_PP;
    o.cx = (ptcal_real)t.k[3];
    o.cy = (ptcal_real)t.k[4];
    check_exact(&t, &o, 0, tol);
    t.k2 = 0;
    o = options(PTCAL_DISTORTION_K1, PTCAL_ZERO_SKEW);
    check_exact(&t, &o, 0, tol);
    t.k1 = 0;
    o = options(PTCAL_DISTORTION_NONE, 0);
    check_exact(&t, &o, 0, tol);
    /* a single rotation is enough with square pixels */
    default_truth(&t);
    t.k[2] = 0;
    t.k[1] = t.k[0];
    rng = 3;
    const int n = make_matches(&t, 2, 80, 0, 0);
    ptcal_real k0[9], h0[NF - 1][9];
    start(&t, 2, k0, h0);
    o = options(PTCAL_DISTORTION_K1K2, PTCAL_SQUARE_PIXEL);
    ptcal_refine_result r;
    assert_int_equal(ptcal_refine(mt, n, 2, k0, h0[0], &o, work, sizeof work, NULL, &r), PTCAL_OK);
    assert_true(fabs(r.fx - t.k[0]) < tol * 10 * t.k[0] && fabs(r.k1 - t.k1) < tol * 100);
}

static void test_outliers(void **state)
{
    (void)state;
    truth t;
    default_truth(&t);
    rng = 11;
    const int n = make_matches(&t, NF, 80, 0.5, 0);
    /* every tenth match is a mismatch 15 to 60 px off */
    int bad = 0;
    for (int i = 0; i < n; i += 10, bad++) {
        const double a = urand() * 2 * M_PI, l = 15 + 45 * urand();
        mt[i].xb += (ptcal_real)(l * cos(a));
        mt[i].yb += (ptcal_real)(l * sin(a));
    }
    ptcal_real k0[9], h0[NF - 1][9];
    start(&t, NF, k0, h0);
    ptcal_refine_options o = options(PTCAL_DISTORTION_K1K2, 0);
    ptcal_refine_result r;
    assert_int_equal(ptcal_refine(mt, n, NF, k0, h0[0], &o, work, sizeof work, flags, &r), PTCAL_OK);
    int missed = 0, wrong = 0;
    for (int i = 0; i < n; i++) {
        missed += (i % 10 == 0) && flags[i];
        wrong += (i % 10 != 0) && !flags[i];
    }
    print_message("outliers: %d planted, %d kept, %d inliers dropped; fx %.3f (sigma %.3f) k1 %.4f rms %.3f px\n", bad,
                  missed, wrong, (double)r.fx, (double)r.sigma[PTCAL_P_FX], (double)r.k1, (double)r.rms_px);
    assert_int_equal(missed, 0);
    assert_true(wrong <= n / 100);
    assert_true(fabs(r.fx - t.k[0]) < 5 * r.sigma[PTCAL_P_FX] + 0.5);
    assert_true(fabs(r.k1 - t.k1) < 0.01);
    assert_true(r.rms_px > 0.3 && r.rms_px < 0.8);
}

static int untouched(const ptcal_refine_result *r)
{
    const unsigned char *p = (const unsigned char *)r;
    for (size_t i = 0; i < sizeof *r; i++)
        if (p[i] != 0x5A)
            return 0;
    return 1;
}

static void expect(int n, int nf, const ptcal_real *k0, const ptcal_real *h0, const ptcal_refine_options *o,
                   size_t wsize, ptcal_status want)
{
    ptcal_refine_result r;
    memset(&r, 0x5A, sizeof r);
    memset(flags, 0x5A, sizeof flags);
    ptcal_status st = ptcal_refine(mt, n, nf, k0, h0, o, work, wsize, flags, &r);
    if (st != want)
        fail_msg("expected %d (%s), got %d (%s)", want, ptcal_strerror(want), st, ptcal_strerror(st));
    assert_true(untouched(&r));
    assert_int_equal(flags[0], 0x5A);
}

/* The cancel poll: a callback that says stop at its k-th call, in a
 * probe (k = 1, 3) or in the full fit (k = 40): PTCAL_ERR_CANCELLED, the
 * result and the flags untouched; one that never says stop sees every
 * iteration and changes nothing. */
static int polls, stop_at;
static int stop_cb(void *user)
{
    (void)user;
    return ++polls == stop_at;
}

static void test_cancel(void **state)
{
    (void)state;
    truth t;
    default_truth(&t);
    rng = 5;
    const int n = make_matches(&t, NF, 40, 0.3, 0);
    ptcal_real k0[9], h0[NF - 1][9];
    start(&t, NF, k0, h0);
    ptcal_refine_options o = options(PTCAL_DISTORTION_K1K2, 0);
    assert_null(o.cancel);
    ptcal_refine_result plain, r;
    assert_int_equal(ptcal_refine(mt, n, NF, k0, h0[0], &o, work, sizeof work, NULL, &plain), PTCAL_OK);
    o.cancel = stop_cb;
    polls = 0;
    stop_at = -1;
    assert_int_equal(ptcal_refine(mt, n, NF, k0, h0[0], &o, work, sizeof work, NULL, &r), PTCAL_OK);
    const int all = polls;
    print_message("cancel: %d polls in a refinement of %d iterations\n", all, r.iterations);
    assert_true(all > r.iterations && r.fx == plain.fx && r.k1 == plain.k1);
    const int at[3] = {1, 3, all - 2};
    for (int i = 0; i < 3; i++) {
        polls = 0;
        stop_at = at[i];
        memset(&r, 0x5A, sizeof r);
        memset(flags, 0x5A, (size_t)n);
        assert_int_equal(ptcal_refine(mt, n, NF, k0, h0[0], &o, work, sizeof work, flags, &r), PTCAL_ERR_CANCELLED);
        assert_int_equal(polls, at[i]);
        const unsigned char *b = (const unsigned char *)&r;
        for (size_t k = 0; k < sizeof r; k++)
            assert_int_equal(b[k], 0x5A);
        for (int k = 0; k < n; k++)
            assert_int_equal(flags[k], 0x5A);
    }
}

static void test_degenerate(void **state)
{
    (void)state;
    truth t;
    default_truth(&t);
    rng = 5;
    int n = make_matches(&t, NF, 40, 0.3, 0);
    ptcal_real k0[9], h0[NF - 1][9];
    start(&t, NF, k0, h0);
    ptcal_refine_options o = options(PTCAL_DISTORTION_K1K2, 0);
    /* workspace one byte short, then the exact size */
    const size_t need = ptcal_refine_workspace_size(NF, n);
    assert_true(need > 0 && need <= sizeof work);
    expect(n, NF, k0, h0[0], &o, need - 1, PTCAL_ERR_WORKSPACE);
    ptcal_refine_result r;
    assert_int_equal(ptcal_refine(mt, n, NF, k0, h0[0], &o, work, need, NULL, &r), PTCAL_OK);
    /* one frame */
    int n1 = 0;
    for (int i = 0; i < n; i++)
        if (mt[i].b == 1)
            mt[n1++] = mt[i];
    expect(n1, 2, k0, h0[0], &o, sizeof work, PTCAL_ERR_FRAMES);
    /* all rotations about one axis: frames 1 and 3 (the same pan axis) */
    default_truth(&t);
    memcpy(t.r[2], t.r[3], sizeof t.r[2]);
    m3_rot((double[3]){0.03, 1, -0.02}, 4 * M_PI / 180, t.r[2]);
    n = make_matches(&t, 3, 40, 0.3, 0);
    start(&t, 3, k0, h0);
    expect(n, 3, k0, h0[0], &o, sizeof work, PTCAL_ERR_ONE_AXIS);
    /* too few points: three on frame 2 */
    default_truth(&t);
    n = make_matches(&t, NF, 40, 0.3, 0);
    start(&t, NF, k0, h0);
    int k = 0, on2 = 0;
    for (int i = 0; i < n; i++)
        if (mt[i].b != 2 || on2++ < 3)
            mt[k++] = mt[i];
    expect(k, NF, k0, h0[0], &o, sizeof work, PTCAL_ERR_TOO_FEW_POINTS);
    /* points all near the centre: distortion cannot be observed (and
     * without distortion it is fine) */
    n = make_matches(&t, NF, 200, 0.3, 0);
    k = 0;
    for (int i = 0; i < n; i++)
        if (hypot(mt[i].xa - 319.5, mt[i].ya - 239.5) < 80 && hypot(mt[i].xb - 319.5, mt[i].yb - 239.5) < 80)
            mt[k++] = mt[i];
    expect(k, NF, k0, h0[0], &o, sizeof work, PTCAL_ERR_DISTORTION);
    ptcal_refine_options none = options(PTCAL_DISTORTION_NONE, 0);
    assert_int_equal(ptcal_refine(mt, k, NF, k0, h0[0], &none, work, sizeof work, NULL, &r), PTCAL_OK);
    /* arguments */
    n = make_matches(&t, NF, 40, 0.3, 0);
    expect(n, NF, k0, h0[0], NULL, sizeof work, PTCAL_ERR_ARG);
    expect(n, PTCAL_REFINE_MAX_FRAMES + 1, k0, h0[0], &o, sizeof work, PTCAL_ERR_CAPACITY);
    ptcal_refine_options bad = o;
    bad.width = 0;
    expect(n, NF, k0, h0[0], &bad, sizeof work, PTCAL_ERR_ARG);
    mt[3].b = NF; /* a frame out of range */
    expect(n, NF, k0, h0[0], &o, sizeof work, PTCAL_ERR_ARG);
    mt[3].b = 1;
    mt[3].xa = (ptcal_real)NAN;
    expect(n, NF, k0, h0[0], &o, sizeof work, PTCAL_ERR_NONFINITE);
    mt[3].xa = 100;
    ptcal_real ks[9] = {0};
    expect(n, NF, ks, h0[0], &o, sizeof work, PTCAL_ERR_SINGULAR);
}

/* The static-size macro is an upper bound of the query over every frame
 * count and matches from one to the most; the query holds at least what
 * refine.h documents (39 reals a match and the reduced system of
 * 3 (frames - 1) + 7 unknowns), and is 0 out of range. */
static void test_workspace_macro(void **state)
{
    (void)state;
    for (int f = 2; f <= PTCAL_REFINE_MAX_FRAMES; f++) {
        for (int m = 1;; m = m < 64 ? m + 1 : m * 3 + 1) {
            if (m > PTCAL_REFINE_MAX_MATCHES)
                m = PTCAL_REFINE_MAX_MATCHES;
            const size_t q = ptcal_refine_workspace_size(f, m);
            const size_t nt = 3 * (size_t)(f - 1) + PTCAL_P_COUNT;
            assert_true(q >= ((size_t)m * 39 + nt * nt) * sizeof(ptcal_real));
            assert_true(q <= PTCAL_REFINE_WORKSPACE_SIZE(f, m));
            if (m == PTCAL_REFINE_MAX_MATCHES)
                break;
        }
        assert_int_equal(ptcal_refine_workspace_size(f, 0), 0);
        assert_int_equal(ptcal_refine_workspace_size(f, PTCAL_REFINE_MAX_MATCHES + 1), 0);
    }
    assert_int_equal(ptcal_refine_workspace_size(1, 10), 0);
    assert_int_equal(ptcal_refine_workspace_size(PTCAL_REFINE_MAX_FRAMES + 1, 10), 0);
}

/* Honest sigma: over noisy trials the errors divided by the reported sigma
 * have an RMS near 1. */
static void test_honest_sigma(void **state)
{
    (void)state;
    truth t;
    default_truth(&t);
    const int trials = IS_FLOAT ? 20 : 40;
    double acc[PTCAL_P_COUNT] = {0};
    for (int tr = 0; tr < trials; tr++) {
        rng = 1000 + 17 * tr;
        const int n = make_matches(&t, NF, 40, 1.0, 0);
        ptcal_real k0[9], h0[NF - 1][9];
        start(&t, NF, k0, h0);
        ptcal_refine_options o = options(PTCAL_DISTORTION_K1K2, 0);
        ptcal_refine_result r;
        assert_int_equal(ptcal_refine(mt, n, NF, k0, h0[0], &o, work, sizeof work, NULL, &r), PTCAL_OK);
        const double want[PTCAL_P_COUNT] = {t.k[0], t.k[1], t.k[2], t.k[3], t.k[4], t.k1, t.k2};
        const double got[PTCAL_P_COUNT] = {r.fx, r.fy, r.skew, r.cx, r.cy, r.k1, r.k2};
        for (int p = 0; p < PTCAL_P_COUNT; p++)
            acc[p] += pow((got[p] - want[p]) / (double)r.sigma[p], 2);
    }
    for (int p = 0; p < PTCAL_P_COUNT; p++) {
        const double z = sqrt(acc[p] / trials);
        print_message("parameter %d: RMS error / sigma %.2f\n", p, z);
        assert_true(z > 0.6 && z < 1.6);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_exact),           cmocka_unit_test(test_constraints_and_models),
        cmocka_unit_test(test_outliers),        cmocka_unit_test(test_degenerate),
        cmocka_unit_test(test_honest_sigma),    cmocka_unit_test(test_cancel),
        cmocka_unit_test(test_workspace_macro),
    };
    return cmocka_run_group_tests_name("refine", tests, NULL, NULL);
}
