/* SPDX-License-Identifier: MIT */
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
        for (int row = 0; row < 3; row++)
            for (int c = 0; c < 3; c++)
                hs[3 * row + c] = s2[3 * row] * hinv[c] + s2[3 * row + 1] * hinv[3 + c] + s2[3 * row + 2] * hinv[6 + c];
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
    /* the refinement: K, k1 k2 and the rotations from exact matches of a
     * webcam-like lens (4 frames, 40 matches each), started 15 % off */
    {
        static ptcal_match mm[160];
        static unsigned char rw[PTCAL_REFINE_WORKSPACE_SIZE(5, 160)] __attribute__((aligned(8)));
        const double k[5] = {260, 258, 0, 161, 118}, k1 = -0.25, k2 = 0.08;
        const double ax[4][3] = {{0.03, 1, -0.02}, {1, 0.02, 0.03}, {0.03, 1, -0.02}, {1, 0.02, 0.03}};
        const double deg[4] = {9, 7, -9, -7};
        double rs[4][9];
        ptcal_real h0[4][9];
        int n = 0;
        unsigned seed = 9;
        for (int f = 0; f < 4; f++) {
            rot(ax[f][0], ax[f][1], ax[f][2], deg[f], rs[f]);
            homog(k, rs[f], h0[f]);
            for (int tries = 0, got = 0; got < 40 && tries < 4000; tries++) {
                seed = seed * 1103515245u + 12345u;
                const double u = (seed >> 8) % 320;
                seed = seed * 1103515245u + 12345u;
                const double v = (seed >> 8) % 240;
                /* the ray of the undistorted reference pixel (u, v) */
                const double d[3] = {(u - k[3]) / k[0], (v - k[4]) / k[1], 1};
                double x[2][2];
                int ok = 1;
                for (int o2 = 0; o2 < 2 && ok; o2++) {
                    double X[3];
                    for (int i = 0; i < 3; i++)
                        X[i] = o2 ? rs[f][3 * i] * d[0] + rs[f][3 * i + 1] * d[1] + rs[f][3 * i + 2] * d[2] : d[i];
                    const double px = X[0] / X[2], py = X[1] / X[2], r2 = px * px + py * py;
                    const double gg = 1 + k1 * r2 + k2 * r2 * r2;
                    x[o2][0] = k[0] * px * gg + k[3];
                    x[o2][1] = k[1] * py * gg + k[4];
                    ok = x[o2][0] >= 0 && x[o2][0] < 320 && x[o2][1] >= 0 && x[o2][1] < 240;
                }
                if (!ok)
                    continue;
                mm[n++] = (ptcal_match){0, f + 1, (ptcal_real)x[0][0], (ptcal_real)x[0][1], (ptcal_real)x[1][0],
                                        (ptcal_real)x[1][1]};
                got++;
            }
        }
        const ptcal_real k0[9] = {(ptcal_real)(1.15 * k[0]), 0, (ptcal_real)k[3] + 4, 0, (ptcal_real)(1.15 * k[1]),
                                  (ptcal_real)k[4] - 3, 0, 0, 1};
        ptcal_refine_options ro;
        ptcal_refine_options_default(&ro);
        ro.width = 320;
        ro.height = 240;
        ro.constraints = PTCAL_ZERO_SKEW;
        static ptcal_refine_result rr;
        const int st = ptcal_refine(mm, n, 5, k0, h0[0], &ro, rw, sizeof rw, NULL, &rr);
        printf("mcu refine 320x240 (%d matches): status %d, fx %.3f fy %.3f cx %.3f cy %.3f k1 %.5f k2 %.5f, rms %.2g px, "
               "%d iterations, workspace %u bytes\n",
               n, st, (double)rr.fx, (double)rr.fy, (double)rr.cx, (double)rr.cy, (double)rr.k1, (double)rr.k2,
               (double)rr.rms_px, rr.iterations, (unsigned)sizeof rw);
        expect(st == PTCAL_OK && fabs(rr.fx - k[0]) < 0.05 && fabs(rr.fy - k[1]) < 0.05 && fabs(rr.cx - k[3]) < 0.05 &&
                   fabs(rr.k1 - k1) < 1e-3 && fabs(rr.k2 - k2) < 3e-3,
               "refine: K and distortion from exact matches");
    }
    /* size queries on a 32-bit size_t: a size past SIZE_MAX is 0, never a
     * wrapped number the routine would accept and then overrun; one that
     * fits is at least the frames it must hold (2 w h, plus the aligner's
     * pyramids, 2/3 w h) */
    {
        ptcal_rig_plan p4;
        ptcal_rig_plan_default(&p4);
        p4.frames_per_pose = 4; /* the 16-bit sums too: past 4 GiB at 32768 x 32768 */
        const size_t big = ptcal_rig_workspace_size(&p4, 32768, 32768);
        const size_t r1 = ptcal_rig_workspace_size(NULL, 30101, 30573), r2 = ptcal_rig_workspace_size(NULL, 32768, 28200);
        const size_t ok = ptcal_rig_workspace_size(NULL, 160, 120);
        printf("mcu sizes: rig 32768x32768 (4 frames a pose) -> %u, 30101x30573 -> %u, 32768x28200 -> %u, "
               "160x120 -> %u bytes\n",
               (unsigned)big, (unsigned)r1, (unsigned)r2, (unsigned)ok);
        expect(big == 0, "rig workspace size past SIZE_MAX is 0");
        expect((r1 == 0 || (double)r1 >= 2.66 * 30101.0 * 30573.0) && (r2 == 0 || (double)r2 >= 2.66 * 32768.0 * 28200.0) &&
                   ok > 0,
               "rig workspace sizes never wrapped");
    }
    printf("mcu: %d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
