/* SPDX-License-Identifier: MIT */
/* Correspondences from frames and the refinement, for ptcal frames. */
#include "refine_host.h"
#include "report.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int parse_distortion(const char *s, ptcal_distortion *d)
{
    static const char *const names[] = {"none", "k1", "k1k2"};
    for (int i = 0; i < 3; i++)
        if (!strcmp(s, names[i])) {
            *d = (ptcal_distortion)i;
            return 0;
        }
    return -1;
}

const char *distortion_name(ptcal_distortion d)
{
    return d == PTCAL_DISTORTION_NONE ? "none" : d == PTCAL_DISTORTION_K1 ? "k1" : "k1k2";
}

/* Track a -> b under h, appending matches (fa, fb). */
static ptcal_status track_pair(const frame_view *a, const frame_view *b, const ptcal_real h[9], int fa, int fb,
                               void *work, size_t wsize, ptcal_real *pts, ptcal_match *m, int *nm)
{
    int n = 0;
    ptcal_track_options to;
    ptcal_track_options_default(&to);
    to.max_points = TRACK_PER_PAIR;
    ptcal_status st = ptcal_track(a, b, h, &to, work, wsize, pts, TRACK_PER_PAIR, &n);
    if (st != PTCAL_OK || n < TRACK_FEW) {
        /* a small overlap or a change of exposure between real photographs:
         * patches that correlate less, farther from H's prediction (the
         * refinement's robust weights and outlier test judge them) */
        int n2 = 0;
        to.min_ncc = TRACK_RELAXED_NCC;
        to.max_shift = 2 * to.max_shift;
        const ptcal_status st2 = ptcal_track(a, b, h, &to, work, wsize, pts, TRACK_PER_PAIR, &n2);
        if (st2 == PTCAL_OK && (st != PTCAL_OK || n2 > n)) {
            st = st2;
            n = n2;
        } else if (st == PTCAL_OK) {
            to.min_ncc = 0; /* the first result again */
            ptcal_track_options_default(&to);
            to.max_points = TRACK_PER_PAIR;
            st = ptcal_track(a, b, h, &to, work, wsize, pts, TRACK_PER_PAIR, &n);
        }
    }
    if (st != PTCAL_OK)
        return st;
    for (int k = 0; k < n; k++)
        m[(*nm)++] = (ptcal_match){fa, fb, pts[4 * k], pts[4 * k + 1], pts[4 * k + 2], pts[4 * k + 3]};
    return PTCAL_OK;
}

ptcal_status track_edges(const frame_view *f, const track_edge *e, int ne, ptcal_match **m, int *nm,
                         ptcal_status *edge_st)
{
    const size_t tsize = ptcal_track_workspace_size(f[0].width, f[0].height, 0);
    void *twork = tsize ? malloc(tsize) : NULL;
    ptcal_real *pts = malloc(sizeof *pts * 4 * TRACK_PER_PAIR);
    *m = malloc(sizeof **m * (size_t)(ne > 0 ? ne : 1) * TRACK_PER_PAIR);
    *nm = 0;
    ptcal_status st = PTCAL_OK;
    if (!twork || !pts || !*m) {
        fprintf(stderr, "ptcal: tracking: cannot allocate for %dx%d frames\n", f[0].width, f[0].height);
        st = PTCAL_ERR_ARG;
    }
    for (int k = 0; k < ne && st == PTCAL_OK; k++) {
        const ptcal_status sk = track_pair(&f[e[k].a], &f[e[k].b], e[k].h, e[k].a, e[k].b, twork, tsize, pts, *m, nm);
        if (edge_st)
            edge_st[k] = sk;
    }
    free(pts);
    free(twork);
    return st;
}

ptcal_status refine_matches(const frame_view *f, int n, const ptcal_match *m, int nm, const ptcal_real *hs,
                            const ptcal_real k0[9], const ptcal_refine_options *ro, ptcal_refine_result *rr,
                            const char *title, const char *report)
{
    const size_t rsize = ptcal_refine_workspace_size(n, nm);
    void *rwork = rsize ? malloc(rsize) : NULL;
    if (!rwork)
        return nm == 0 ? PTCAL_ERR_TOO_FEW_POINTS : n > PTCAL_REFINE_MAX_FRAMES ? PTCAL_ERR_CAPACITY : PTCAL_ERR_ARG;
    ptcal_status st = ptcal_refine(m, nm, n, k0, hs, ro, rwork, rsize, NULL, rr);
    free(rwork);
    if (st == PTCAL_OK && report) {
        char err[PATH_MAX + 256];
        if (report_svg(report, title, &f[0], rr, m, nm, err, sizeof err) != 0) {
            fprintf(stderr, "ptcal: %s\n", err);
            st = PTCAL_ERR_DEVICE;
        }
    }
    return st;
}
