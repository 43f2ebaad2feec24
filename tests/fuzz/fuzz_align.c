/* SPDX-License-Identifier: MIT */
/* libFuzzer: ptcal_align on fuzzed small frames, options and guesses, then
 * ptcal_track under its result with fuzzed options (the field pass on or
 * off).  Invariants: the workspace macro covers the size query; H and the
 * quality untouched on error; OK only with a finite H and quality; the
 * tracker's points finite, inside A and B, at most cap of them, n
 * untouched on error, one byte short a workspace error. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ptcal/ptcal.h"

#define MAXW 64
#define MAXH 48
static unsigned char work[PTCAL_ALIGN_WORKSPACE_SIZE(MAXW, MAXH, 2000)] __attribute__((aligned(8)));
static unsigned char ia[MAXW * MAXH], ib[MAXW * MAXH];
static unsigned char twork[1 << 16] __attribute__((aligned(8)));
static ptcal_real tp[4 * 400];

static void track(const ptcal_image *a, const ptcal_image *b, const ptcal_real h[9], const unsigned char *d)
{
    ptcal_track_options to;
    ptcal_track_options_default(&to);
    to.radius = 2 + d[5] % 6;
    to.max_points = 1 + d[2] % 200;
    to.max_iterations = 1 + d[3] % 40;
    to.field_pass = (d[6] >> 1) & 1;
    const size_t need = ptcal_track_workspace_size(a->width, a->height, to.radius);
    if (need == 0 || need > sizeof twork)
        __builtin_trap();
    const int cap = d[3] % 400;
    int n = -7;
    if (ptcal_track(a, b, h, &to, twork, need - 1, tp, cap, &n) != PTCAL_ERR_WORKSPACE || n != -7)
        __builtin_trap();
    const ptcal_status st = ptcal_track(a, b, h, &to, twork, need, tp, cap, &n);
    if (st != PTCAL_OK) {
        if (n != -7)
            __builtin_trap();
        return;
    }
    if (n < 0 || n > cap)
        __builtin_trap();
    for (int i = 0; i < n; i++) {
        const ptcal_real *q = tp + 4 * i;
        if (!(q[0] >= 0 && q[0] < a->width && q[1] >= 0 && q[1] < a->height && q[2] >= 0 && q[2] < b->width &&
              q[3] >= 0 && q[3] < b->height))
            __builtin_trap();
    }
}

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
    track(&a, &b, H, d);
    return 0;
}
