/* SPDX-License-Identifier: MIT */
/* libFuzzer: ptcal_align on fuzzed small frames, options and guesses.
 * Invariants: the workspace macro covers the size query; H and the quality
 * untouched on error; OK only with a finite H and quality. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ptcal/ptcal.h"

#define MAXW 64
#define MAXH 48
static unsigned char work[PTCAL_ALIGN_WORKSPACE_SIZE(MAXW, MAXH, 2000)] __attribute__((aligned(8)));
static unsigned char ia[MAXW * MAXH], ib[MAXW * MAXH];

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    if (n < 8)
        return 0;
    const int w = 16 + d[0] % (MAXW - 15), h = 16 + d[1] % (MAXH - 15), pts = 1 + (d[2] | (d[3] << 8)) % 2000;
    const size_t need = ptcal_align_workspace_size(w, h, pts);
    if (need == 0 || need > PTCAL_ALIGN_WORKSPACE_SIZE(w, h, pts) || need > sizeof work)
        __builtin_trap(); /* the macro must bound the query */
    const unsigned char *src = d + 8;
    const size_t m = n - 8;
    for (int i = 0; i < w * h; i++) {
        /* smooth-ish texture from the bytes, so that some inputs align */
        ia[i] = m ? src[(size_t)i % m] : 0;
        ib[i] = m ? src[(size_t)(i + d[4]) % m] : 0;
    }
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    o.max_points = pts;
    o.levels = d[5] % 4;
    o.search = (d[6] & 1) ? PTCAL_ALIGN_SEARCH_AUTO : d[6] % 8;
    o.fallback = (d[7] >> 1) & 1;
    o.photometric = (d[7] >> 2) & 1;
    o.cross_check = (d[7] >> 3) & 1;
    ptcal_real g[9] = {1, 0, (ptcal_real)(d[4] % 9) - 4, 0, 1, 0, 0, 0, 1};
    if (d[7] & 16)
        o.initial = g;
    ptcal_image a = {w, h, w, ia}, b = {w, h, w, ib};
    ptcal_real H[9], keep[9];
    ptcal_align_quality q, kq;
    memset(H, 0x5a, sizeof H);
    memcpy(keep, H, sizeof H);
    memset(&q, 0x5a, sizeof q);
    kq = q;
    const ptcal_status st = ptcal_align(&a, &b, &o, work, need, H, &q);
    if (st != PTCAL_OK) {
        if (memcmp(H, keep, sizeof H) || memcmp(&q, &kq, sizeof q))
            __builtin_trap();
        return 0;
    }
    for (int i = 0; i < 9; i++)
        if (!isfinite((double)H[i]))
            __builtin_trap();
    if (!isfinite((double)q.rms) || !isfinite((double)q.ncc) || !(q.ncc >= PTCAL_ALIGN_MIN_NCC))
        __builtin_trap();
    /* one byte less is a workspace error, never a write past it */
    if (ptcal_align(&a, &b, &o, work, need - 1, H, &q) != PTCAL_ERR_WORKSPACE)
        __builtin_trap();
    return 0;
}
