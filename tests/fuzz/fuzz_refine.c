/* SPDX-License-Identifier: MIT */
/* libFuzzer: ptcal_refine on fuzzed correspondences, start K and
 * homographies, models and constraints.  Invariants: the workspace macro
 * covers the size query; the result untouched on error; OK only with a
 * finite K of positive focal lengths, finite distortion and sigmas. */
#include <math.h>
#include <string.h>

#include "ptcal/ptcal.h"

#define MAXM 96
#define MAXF 4
static unsigned char work[PTCAL_REFINE_WORKSPACE_SIZE(MAXF, MAXM)] __attribute__((aligned(8)));

static ptcal_real num(const unsigned char **p, size_t *n, double lo, double hi)
{
    if (*n < 2)
        return (ptcal_real)lo;
    const double u = (double)((*p)[0] | ((*p)[1] << 8)) / 65535.0;
    *p += 2;
    *n -= 2;
    return (ptcal_real)(lo + u * (hi - lo));
}

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    if (n < 6)
        return 0;
    const int frames = 2 + d[0] % (MAXF - 1), nm = d[1] % (MAXM + 1);
    ptcal_refine_options o;
    ptcal_refine_options_default(&o);
    o.distortion = (ptcal_distortion)(d[2] % 3);
    o.constraints = d[3] & 7u;
    o.width = 640;
    o.height = 480;
    o.cx = 320;
    o.cy = 240;
    const unsigned char *p = d + 6;
    size_t left = n - 6;
    static ptcal_match m[MAXM];
    for (int i = 0; i < nm; i++) {
        m[i].a = (int)(num(&p, &left, 0, frames - 0.01));
        m[i].b = (int)(num(&p, &left, 0, frames - 0.01));
        m[i].xa = num(&p, &left, -50, 700);
        m[i].ya = num(&p, &left, -50, 530);
        m[i].xb = num(&p, &left, -50, 700);
        m[i].yb = num(&p, &left, -50, 530);
    }
    const ptcal_real f = num(&p, &left, 50, 3000);
    const ptcal_real k0[9] = {f, 0, 320, 0, f, 240, 0, 0, 1};
    ptcal_real hs[(MAXF - 1) * 9];
    for (int i = 0; i < frames - 1; i++)
        for (int j = 0; j < 9; j++)
            hs[9 * i + j] = (j % 4 == 0 ? 1 : 0) + num(&p, &left, -0.2, 0.2) * (j == 2 || j == 5 ? 500 : 1);
    const size_t need = ptcal_refine_workspace_size(frames, nm > 0 ? nm : 1);
    if (nm > 0 && (need == 0 || need > PTCAL_REFINE_WORKSPACE_SIZE(frames, nm)))
        __builtin_trap();
    static ptcal_refine_result r, keep;
    memset(&r, 0x5a, sizeof r);
    keep = r;
    const ptcal_status st = ptcal_refine(m, nm, frames, k0, hs, &o, work, need, NULL, &r);
    if (st != PTCAL_OK) {
        if (memcmp(&r, &keep, sizeof r) != 0)
            __builtin_trap();
        return 0;
    }
    for (int i = 0; i < 9; i++)
        if (!isfinite((double)r.K[i]))
            __builtin_trap();
    if (!(r.fx > 0) || !(r.fy > 0) || !isfinite((double)r.k1) || !isfinite((double)r.k2) ||
        !isfinite((double)r.rms_px))
        __builtin_trap();
    for (int i = 0; i < PTCAL_P_COUNT; i++)
        if (!isfinite((double)r.sigma[i]) || r.sigma[i] < 0)
            __builtin_trap();
    return 0;
}
