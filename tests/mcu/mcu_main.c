/* The float core on an emulated Cortex-M4F: exact recovery of a known K by
 * every method, and the error paths, from homographies built here. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "ptcal/ptcal.h"
#include "../../ports/sim/texture.h"
#include "../../host/util/m3.h"

static int failures, checks;

static void rot(double ax, double ay, double az, double deg, double r[9])
{
    const double axis[3] = {ax, ay, az};
    m3_rot(axis, deg * M_PI / 180.0, r);
}

/* h = K R K^{-1} for K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] */
static void homog(const double k[5], const double r[9], ptcal_real h[9])
{
    double o[9];
    m3_conj(k, r, o);
    for (int i = 0; i < 9; i++)
        h[i] = (ptcal_real)o[i];
}

static void expect(int ok, const char *what)
{
    checks++;
    if (!ok) {
        failures++;
        printf("[FAIL] mcu %s\n", what);
    }
}

int main(void)
{
    const double cam[5] = {931.954, 987.688, -0.98802, 520.5, 180.6};
    double r[9];
    ptcal_real h[2][9];
    rot(0.04, 1.0, -0.03, 18.0, r);
    homog(cam, r, h[0]);
    rot(1.0, 0.05, 0.02, -12.0, r);
    homog(cam, r, h[1]);
    const ptcal_method methods[3] = {PTCAL_METHOD_AUTO, PTCAL_METHOD_HARTLEY, PTCAL_METHOD_ALG2};
    for (int m = 0; m < 3; m++) {
        ptcal_options o;
        ptcal_options_default(&o);
        o.method = methods[m];
        o.width = 752;
        o.height = 582;
        ptcal_result res;
        int st = ptcal_calibrate(h[0], 2, &o, &res);
        expect(st == PTCAL_OK, "calibrate status");
        if (st == PTCAL_OK) {
            double e = fabs(res.fx - cam[0]) + fabs(res.fy - cam[1]) + fabs(res.skew - cam[2]) +
                       fabs(res.cx - cam[3]) + fabs(res.cy - cam[4]);
            printf("mcu %-8s fx %.3f fy %.3f skew %.3f cx %.3f cy %.3f (sum |err| %.4f px)\n",
                   ptcal_method_name(res.method), (double)res.fx, (double)res.fy, (double)res.skew,
                   (double)res.cx, (double)res.cy, e);
            expect(e < 2e-3 * cam[0], "K within 2e-3 of the truth");
        }
    }
    /* seed experiment 1 with the known-axis methods */
    ptcal_real g[2][9];
    rot(1, 0, 0, 15.0, r);
    homog(cam, r, g[0]);
    rot(0, 1, 0, 20.0, r);
    homog(cam, r, g[1]);
    for (int m = 0; m < 2; m++) {
        ptcal_options o;
        ptcal_options_default(&o);
        o.method = m ? PTCAL_METHOD_ALG1 : PTCAL_METHOD_FORMULA;
        o.width = 752;
        o.height = 582;
        ptcal_result res;
        int st = ptcal_calibrate(g[0], 2, &o, &res);
        expect(st == PTCAL_OK && fabs(res.fx - cam[0]) < 2.0 && fabs(res.cx - cam[3]) < 2.0, "known-axis method");
    }
    /* error paths */
    ptcal_real bad[2][9];
    for (int i = 0; i < 9; i++) {
        bad[0][i] = h[0][i];
        bad[1][i] = (i % 4 == 0) ? 1 : 0;
    }
    ptcal_result res;
    expect(ptcal_calibrate(bad[0], 2, NULL, &res) == PTCAL_ERR_STATIONARY, "stationary");
    bad[1][4] = NAN;
    expect(ptcal_calibrate(bad[0], 2, NULL, &res) == PTCAL_ERR_NONFINITE, "non-finite");
    /* the aligner at 160 x 120 with a static workspace (Cortex-M7-sized) */
    {
        static unsigned char a8[160 * 120], b8[160 * 120];
        static unsigned char w8[PTCAL_ALIGN_WORKSPACE_SIZE(160, 120, 1000)] __attribute__((aligned(8)));
        const double k[5] = {150, 150, 0, 79.5, 59.5};
        double rr[9], rt[9];
        rot(0.02, 1, 0.03, 4.0, rr);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                rt[3 * i + j] = rr[3 * j + i];
        ptcal_real hf[9], hi[9];
        homog(k, rr, hf); /* x_b ~ K R K^-1 x_a */
        homog(k, rt, hi);
        double s2[9] = {2, 0, 0, 0, 2, 0, 0, 0, 1}, hs[9], hinv[9];
        for (int i = 0; i < 9; i++)
            hinv[i] = hi[i];
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++)
                hs[3 * r + c] = s2[3 * r] * hinv[c] + s2[3 * r + 1] * hinv[3 + c] + s2[3 * r + 2] * hinv[6 + c];
        ti_render(a8, 160, 120, 160, s2, 1, 0, 0.5, 3, 7);
        ti_render(b8, 160, 120, 160, hs, 1, 0, 0.5, 4, 7);
        ptcal_image ia = {160, 120, 160, a8}, ib = {160, 120, 160, b8};
        ptcal_align_options o;
        ptcal_align_options_default(&o);
        o.max_points = 1000;
        ptcal_real he[9];
        ptcal_align_quality q;
        int st = ptcal_align(&ia, &ib, &o, w8, sizeof w8, he, &q);
        double ht[9];
        for (int i = 0; i < 9; i++)
            ht[i] = hf[i];
        double e = st == PTCAL_OK ? ti_corner_error(ht, he, 160, 120) : 1e9;
        printf("mcu align 160x120: status %d, corner error %.4f px, %d iterations, workspace %u bytes\n", st, e,
               q.iterations, (unsigned)sizeof w8);
        expect(st == PTCAL_OK && e < 0.05, "align 160x120");
    }
    printf("mcu: %d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
