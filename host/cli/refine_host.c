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
    const ptcal_status st = ptcal_track(a, b, h, &to, work, wsize, pts, TRACK_PER_PAIR, &n);
    if (st != PTCAL_OK)
        return st;
    for (int k = 0; k < n; k++)
        m[(*nm)++] = (ptcal_match){fa, fb, pts[4 * k], pts[4 * k + 1], pts[4 * k + 2], pts[4 * k + 3]};
    return PTCAL_OK;
}

ptcal_status track_and_refine(const frame_view *f, int n, const ptcal_real *hs, const ptcal_real k0[9],
                              const ptcal_refine_options *ro, ptcal_refine_result *rr, int *nmatch,
                              const char (*names)[256], const char *report)
{
    const size_t tsize = ptcal_track_workspace_size(f[0].width, f[0].height, 0);
    const int cap = 2 * (n - 1) * TRACK_PER_PAIR;
    void *twork = tsize ? malloc(tsize) : NULL, *rwork = NULL;
    ptcal_real *pts = malloc(sizeof *pts * 4 * TRACK_PER_PAIR);
    ptcal_match *m = malloc(sizeof *m * (size_t)cap);
    unsigned char *in = NULL;
    ptcal_status st = PTCAL_ERR_ARG;
    int nm = 0;
    if (!twork || !pts || !m) {
        fprintf(stderr, "ptcal: tracking: cannot allocate for %dx%d frames\n", f[0].width, f[0].height);
        goto out;
    }
    for (int i = 1; i < n; i++)
        if ((st = track_pair(&f[0], &f[i], hs + 9 * (i - 1), 0, i, twork, tsize, pts, m, &nm)) != PTCAL_OK) {
            fprintf(stderr, "ptcal: frame %s: tracking from %s: %s\n", names[i], names[0], ptcal_strerror(st));
            goto out;
        }
    for (int i = 1; i + 1 < n; i++) {
        /* frame i -> i + 1: H_{i+1} H_i^-1 */
        ptcal_real hi[9], hij[9];
        if (ptcal_mat3_inverse(hs + 9 * (i - 1), hi) != PTCAL_OK)
            continue;
        ptcal_mat3_mul(hs + 9 * i, hi, hij);
        if ((st = track_pair(&f[i], &f[i + 1], hij, i, i + 1, twork, tsize, pts, m, &nm)) != PTCAL_OK) {
            fprintf(stderr, "ptcal: frame %s: tracking from %s: %s\n", names[i + 1], names[i], ptcal_strerror(st));
            goto out;
        }
    }
    *nmatch = nm;
    const size_t rsize = ptcal_refine_workspace_size(n, nm);
    rwork = rsize ? malloc(rsize) : NULL;
    if (!rwork) {
        st = nm == 0 ? PTCAL_ERR_TOO_FEW_POINTS : PTCAL_ERR_ARG;
        fprintf(stderr, "ptcal: refining from %d correspondences: %s\n", nm,
                nm == 0 ? ptcal_strerror(st) : "cannot allocate the workspace");
        goto out;
    }
    st = ptcal_refine(m, nm, n, k0, hs, ro, rwork, rsize, NULL, rr);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: refining from %d correspondences in %d frames: %s\n", nm, n, ptcal_strerror(st));
        goto out;
    }
    if (report) {
        char title[400];
        snprintf(title, sizeof title, "ptcal frames: %d frames from %s", n, names[0]);
        char err[PATH_MAX + 256];
        if (report_svg(report, title, &f[0], rr, m, nm, err, sizeof err) != 0) {
            fprintf(stderr, "ptcal: %s\n", err);
            st = PTCAL_ERR_DEVICE;
        }
    }
out:
    free(in);
    free(rwork);
    free(m);
    free(pts);
    free(twork);
    return st;
}
