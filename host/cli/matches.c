/* SPDX-License-Identifier: MIT */
/*
 * ptcal solve --matches: K (and, on request, the lens distortion) from
 * point correspondences between the reference and rotated frames, one a
 * line: "i x0 y0 xi yi" (frame i >= 1; (x0, y0) in the reference and (xi,
 * yi) the same point in frame i, OpenCV pixel coordinates; '#' comments).
 * Each frame's homography (RANSAC) starts the linear method, whose K starts
 * the refinement.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cmds.h"
#include "json.h"
#include "lines.h"
#include "refine_host.h"

/* all matches, and so each frame's, fit the homography fit's capacity */
#define MAX_MATCHES PTCAL_FIT_MAX_POINTS
#define R_C(x) ((ptcal_real)(x))

/* Parse the match lines; returns the count, or -1 after printing an error
 * that names the line. */
static int read_matches(FILE *in, const char *name, ptcal_match *m, int cap, int *frames)
{
    char line[1024];
    int n = 0, lineno = 0, got;
    *frames = 0;
    /* whole lines, no NUL, bounded in length and count (read_line) */
    while ((got = read_line(in, line, sizeof line, &lineno, name)) != 0) {
        if (got < 0)
            return -1;
        char *hash = strchr(line, '#');
        if (hash)
            *hash = 0;
        char *p = line, *end;
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n')
            p++;
        if (!*p)
            continue;
        const long fi = strtol(p, &end, 10);
        double v[4];
        int ok = end != p && fi >= 1 && fi < PTCAL_REFINE_MAX_FRAMES;
        p = end;
        for (int k = 0; ok && k < 4; k++) {
            v[k] = strtod(p, &end);
            ok = end != p && isfinite(v[k]) && fabs(v[k]) < 1e7;
            p = end;
        }
        while (ok && (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n'))
            p++;
        if (!ok || *p) {
            fprintf(stderr, "ptcal: %s:%d: expected: FRAME X0 Y0 XI YI (frame 1..%d, finite pixel coordinates)\n", name,
                    lineno, PTCAL_REFINE_MAX_FRAMES - 1);
            return -1;
        }
        if (n == cap) {
            fprintf(stderr, "ptcal: %s:%d: more than %d matches\n", name, lineno, cap);
            return -1;
        }
        m[n++] = (ptcal_match){0, (int)fi, (ptcal_real)v[0], (ptcal_real)v[1], (ptcal_real)v[2], (ptcal_real)v[3]};
        if ((int)fi + 1 > *frames)
            *frames = (int)fi + 1;
    }
    return n;
}

int solve_matches(FILE *in, const char *name, const ptcal_options *o, ptcal_distortion dist)
{
    if (!(o->width > 0)) {
        fprintf(stderr, "ptcal: --matches needs the image size (--size WxH)\n");
        return 2;
    }
    int rc = 1, frames = 0;
    ptcal_match *m = malloc(sizeof *m * MAX_MATCHES);
    ptcal_real *pts = malloc(sizeof *pts * 4 * MAX_MATCHES);
    const size_t fsize = ptcal_fit_homography_workspace_size(MAX_MATCHES);
    void *fw = malloc(fsize), *rw = NULL;
    static ptcal_real hs[PTCAL_REFINE_MAX_FRAMES][9];
    static int count[PTCAL_REFINE_MAX_FRAMES];
    static unsigned char dlt[PTCAL_REFINE_MAX_FRAMES];
    if (!m || !pts || !fw) {
        fprintf(stderr, "ptcal: cannot allocate for the matches\n");
        goto out;
    }
    const int n = read_matches(in, name, m, MAX_MATCHES, &frames);
    if (n < 0)
        goto out;
    if (frames < 2) {
        fprintf(stderr, "ptcal: %s: no matches\n", name);
        goto out;
    }
    /* every frame's homography from its own matches */
    for (int f = 1; f < frames; f++) {
        int k = 0;
        for (int i = 0; i < n; i++)
            if (m[i].b == f) {
                pts[4 * k] = m[i].xa;
                pts[4 * k + 1] = m[i].ya;
                pts[4 * k + 2] = m[i].xb;
                pts[4 * k + 3] = m[i].yb;
                k++;
            }
        count[f] = k;
        const ptcal_real tol = (ptcal_real)(0.01 * 0.5 * (o->width + o->height));
        /* RANSAC needs 12; below, one DLT over all of them (4 determine
         * H, and no mismatch can be rejected: the JSON says which fit) */
        dlt[f] = k >= 4 && k < 12;
        const ptcal_status st = dlt[f] ? ptcal_fit_homography_dlt(pts, k, hs[f - 1])
                                       : ptcal_fit_homography(pts, k, tol, fw, fsize, hs[f - 1], NULL, NULL);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: frame %d: a homography from %d matches: %s\n", f, k,
                    k == 0 ? "no matches" : ptcal_strerror(st));
            goto out;
        }
    }
    /* the start: the linear method asked for; with few or noisy matches it
     * can fail where Algorithm II does not; else a nominal camera (f =
     * the width, centred), from which the refinement still converges */
    static ptcal_result lin;
    ptcal_status st = ptcal_calibrate(hs[0], frames - 1, o, &lin);
    const char *start = ptcal_method_name(lin.method);
    if (st != PTCAL_OK) {
        ptcal_options o2 = *o;
        o2.method = PTCAL_METHOD_ALG2;
        const ptcal_status s2 = ptcal_calibrate(hs[0], frames - 1, &o2, &lin);
        start = "alg2 (the linear default failed)";
        if (s2 != PTCAL_OK) {
            if (st == PTCAL_ERR_NONFINITE || st == PTCAL_ERR_SINGULAR || st == PTCAL_ERR_NOT_ROTATION ||
                st == PTCAL_ERR_ONE_AXIS) {
                fprintf(stderr, "ptcal: the linear start from %d homographies: %s\n", frames - 1, ptcal_strerror(st));
                goto out;
            }
            const ptcal_real kn[9] = {
                o->width, 0, R_C(0.5) * (o->width - 1), 0, o->width, R_C(0.5) * (o->height - 1), 0, 0, 1};
            memset(&lin, 0, sizeof lin);
            for (int i = 0; i < 9; i++)
                lin.K[i] = kn[i];
            lin.fx = lin.fy = o->width;
            lin.cx = kn[2];
            lin.cy = kn[5];
            start = "nominal (the linear methods failed)";
        }
    }
    ptcal_refine_options ro;
    ptcal_refine_options_default(&ro);
    ro.distortion = dist;
    ro.constraints = o->constraints;
    ro.cx = o->cx;
    ro.cy = o->cy;
    ro.width = o->width;
    ro.height = o->height;
    const size_t rsize = ptcal_refine_workspace_size(frames, n);
    static ptcal_refine_result r;
    if (!rsize || !(rw = malloc(rsize))) {
        fprintf(stderr, "ptcal: cannot allocate the refinement's workspace\n");
        goto out;
    }
    st = ptcal_refine(m, n, frames, lin.K, hs[0], &ro, rw, rsize, NULL, &r);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: refining from %d matches in %d frames: %s\n", n, frames, ptcal_strerror(st));
        goto out;
    }
    json_out j;
    json_begin(&j, stdout);
    json_object(&j, NULL);
    double K[9];
    for (int k = 0; k < 9; k++)
        K[k] = (double)r.K[k];
    const double d[2] = {(double)r.k1, (double)r.k2};
    json_camera(&j, K, d, o->width, o->height);
    json_str(&j, "distortion_model", distortion_name(dist));
    json_int(&j, "matches", n);
    json_refined(&j, &r);
    json_linear(&j, start, (double)lin.fx, (double)lin.fy, (double)lin.skew, (double)lin.cx, (double)lin.cy);
    json_array(&j, "frames");
    for (int f = 1; f < frames; f++) {
        json_object_inline(&j, NULL);
        json_int(&j, "frame", f);
        json_int(&j, "matches", count[f]);
        json_str(&j, "fit", dlt[f] ? "dlt" : "ransac");
        json_int(&j, "observations", r.frame_points[f]);
        json_num_p(&j, "rms_px", (double)r.frame_rms_px[f], 4);
        json_end(&j);
    }
    json_end(&j);
    json_end(&j);
    rc = 0;
out:
    free(rw);
    free(fw);
    free(pts);
    free(m);
    return rc;
}
