/* SPDX-License-Identifier: MIT */
/*
 * ptcal frames REF.pgm F1.pgm [F2.pgm ...]   or   ptcal frames DIR
 *
 * Aligns the reference frame to every other frame (direct alignment),
 * calibrates from the homographies with the library's linear method, then
 * tracks patches (reference -> every frame, each frame -> the next) and
 * refines K, the lens distortion and the rotations from them (by default
 * zero skew and k1 k2, as OpenCV and Kalibr do), and prints K, the
 * distortion, their 1-sigma, the reprojection error, the homographies and
 * their quality as JSON.  DIR is a recorded
 * sequence: DIR/manifest.txt names the frames (the first is the reference)
 * and may carry the commanded pan/tilt and, for rendered sequences, the true
 * K, which is then reported next to the estimate.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cmds.h"
#include "refine_host.h"
#include "image.h"
#include "lines.h"
#include "pgm.h"
#include "ptcal/ptcal.h"
#include "json.h"
#include "manifest.h"
#include "opts.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static void frames_usage(FILE *f)
{
    fprintf(f, "usage: ptcal frames [options] REF.pgm F1.pgm [F2.pgm ...]\n"
               "       ptcal frames [options] DIR      (a recorded sequence: DIR/manifest.txt)\n"
               "  --method M       linear method that starts the refinement (default auto)\n"
               "  --distortion D   none | k1 | k1k2 (default k1k2)\n"
               "  --free-skew      estimate the skew too (default: skew = 0)\n"
               "  --zero-skew      skew = 0 (the default)\n"
               "  --square         constrain fx = fy, skew = 0\n"
               "  --linear         the linear method's K only: no tracking, no refinement\n"
               "  --report F.svg   write a calibration report (residuals, coverage, distortion curve)\n"
               "  --strict         any frame that cannot be aligned to the reference, or any homography the\n"
               "                   others disagree with, is an error (default: left out, reported as used: false)\n"
               "  --nominal-f F    start each alignment from K0 R_commanded K0^-1, K0 with focal F\n"
               "                   (needs the manifest's commanded pan/tilt)\n");
}


int cmd_frames(int argc, char **argv)
{
    static manifest s;
    memset(&s, 0, sizeof s);
    ptcal_options co;
    ptcal_options_default(&co);
    co.constraints = PTCAL_ZERO_SKEW;
    ptcal_refine_options ro;
    ptcal_refine_options_default(&ro);
    int linear = 0, strict = 0;
    const char *report = NULL;
    double nominal_f = 0;
    static const struct option table[] = {
        {"help", no_argument, NULL, 0},
        {"method", required_argument, NULL, 0},
        {"zero-skew", no_argument, NULL, 0},
        {"free-skew", no_argument, NULL, 0},
        {"linear", no_argument, NULL, 0},
        {"strict", no_argument, NULL, 0},
        {"report", required_argument, NULL, 0},
        {"distortion", required_argument, NULL, 0},
        {"square", no_argument, NULL, 0},
        {"nominal-f", required_argument, NULL, 0},
        {NULL, 0, NULL, 0},
    };
    cli_opts it;
    cli_opts_init(&it, "frames", argc, argv, table);
    const char *a, *v;
    int got;
    while ((got = cli_opts_next(&it, &a, &v)) > 0) {
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            frames_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--method")) {
            if (!v || ptcal_method_from_name(v) < 0) {
                fprintf(stderr, "ptcal: --method: unknown method '%s'\n", v ? v : "");
                return 2;
            }
            co.method = (ptcal_method)ptcal_method_from_name(v);
        } else if (!strcmp(a, "--zero-skew")) {
            co.constraints |= PTCAL_ZERO_SKEW;
        } else if (!strcmp(a, "--free-skew")) {
            co.constraints &= ~PTCAL_ZERO_SKEW;
        } else if (!strcmp(a, "--linear")) {
            linear = 1;
        } else if (!strcmp(a, "--strict")) {
            strict = 1;
        } else if (!strcmp(a, "--report")) {
            if (!v || !*v) {
                fprintf(stderr, "ptcal: --report: expected a file name\n");
                return 2;
            }
            report = v;
        } else if (!strcmp(a, "--distortion")) {
            if (!v || parse_distortion(v, &ro.distortion) != 0) {
                fprintf(stderr, "ptcal: --distortion: expected none, k1 or k1k2\n");
                return 2;
            }
        } else if (!strcmp(a, "--square")) {
            co.constraints |= PTCAL_SQUARE_PIXEL | PTCAL_ZERO_SKEW;
        } else if (!strcmp(a, "--nominal-f")) {
            char *end;
            nominal_f = v ? strtod(v, &end) : 0;
            if (!v || *end || !(nominal_f > 0) || !isfinite(nominal_f)) {
                fprintf(stderr, "ptcal: --nominal-f: expected a focal length in pixels\n");
                return 2;
            }
        }
    }
    if (got < 0)
        return 2;
    if (it.npos > MAXF) {
        fprintf(stderr, "ptcal: frames: more than %d frames\n", MAXF);
        return 2;
    }
    const int nargs = it.npos;
    char *const *args = it.pos;
    struct stat sb;
    if (nargs == 1 && stat(args[0], &sb) == 0 && S_ISDIR(sb.st_mode)) {
        if (manifest_read(args[0], &s) != 0)
            return 1;
    } else if (nargs >= 2) {
        for (int i = 0; i < nargs; i++) {
            snprintf(s.path[i], sizeof s.path[0], "%s", args[i]);
            snprintf(s.name[i], sizeof s.name[0], "%s", manifest_base_name(args[i]));
        }
        s.n = nargs;
    } else {
        fprintf(stderr, "ptcal: frames: expected a sequence directory or a reference and at least one frame\n");
        return 2;
    }
    if (report && linear) {
        fprintf(stderr, "ptcal: --report needs the refinement (not --linear)\n");
        return 2;
    }
    if (nominal_f > 0 && !s.has_cmd) {
        fprintf(stderr, "ptcal: --nominal-f needs commanded pan/tilt for every frame (a manifest)\n");
        return 2;
    }
    static pgm_image img[MAXF];
    char err[256];
    int loaded = 0, rc = 1;
    void *work = NULL;
    static ptcal_real hs[PTCAL_MAX_HOMOGRAPHIES][9];
    static ptcal_align_quality qs[PTCAL_MAX_HOMOGRAPHIES];
    for (int i = 0; i < s.n; i++, loaded++)
        if (image_read(s.path[i], &img[i], err, sizeof err) != 0) {
            fprintf(stderr, "ptcal: frame %s: %s\n", s.name[i], err);
            goto out;
        }
    for (int i = 1; i < s.n; i++)
        if (img[i].width != img[0].width || img[i].height != img[0].height) {
            fprintf(stderr, "ptcal: frame %s: %dx%d, but the reference is %dx%d\n", s.name[i], img[i].width,
                    img[i].height, img[0].width, img[0].height);
            goto out;
        }
    ptcal_align_options ao;
    ptcal_align_options_default(&ao);
    size_t need = ptcal_align_workspace_size(img[0].width, img[0].height, ao.max_points);
    if (!need || !(work = malloc(need))) {
        fprintf(stderr, "ptcal: frame %s: cannot align frames of %dx%d\n", s.name[0], img[0].width, img[0].height);
        goto out;
    }
    ptcal_image ref = {img[0].width, img[0].height, img[0].width, img[0].gray8};
    /* every frame linked to the reference: directly, else (not --strict)
     * through the nearest frame already linked, its H composed; a frame
     * that cannot be linked is left out and reported */
    static int used[MAXF], via[MAXF], why[MAXF];
    used[0] = 1;
    via[0] = -1;
    for (int i = 1; i < s.n; i++) {
        ptcal_image fi = {img[i].width, img[i].height, img[i].width, img[i].gray8};
        ptcal_real init[9];
        ao.initial = NULL;
        if (nominal_f > 0) {
            ptcal_rig_commanded_h((ptcal_real)nominal_f, ref.width, ref.height, (ptcal_real)(s.pan[i] - s.pan[0]),
                                  (ptcal_real)(s.tilt[i] - s.tilt[0]), init);
            ao.initial = init;
        }
        const int st = ptcal_align(&ref, &fi, &ao, work, need, hs[i - 1], &qs[i - 1]);
        used[i] = st == PTCAL_OK;
        via[i] = st == PTCAL_OK ? 0 : -1;
        why[i] = st;
        if (st != PTCAL_OK && strict) {
            fprintf(stderr, "ptcal: frame %s: aligning to %s: %s\n", s.name[i], s.name[0], ptcal_strerror(st));
            goto out;
        }
    }
    for (int progress = 1; progress && !strict;) {
        progress = 0;
        for (int i = 1; i < s.n; i++) {
            if (used[i])
                continue;
            for (int d = 1; d < s.n && !used[i]; d++)
                for (int sg = -1; sg <= 1 && !used[i]; sg += 2) {
                    const int k = i + sg * d;
                    if (k < 1 || k >= s.n || !used[k])
                        continue;
                    ptcal_image fk = {img[k].width, img[k].height, img[k].width, img[k].gray8};
                    ptcal_image fi = {img[i].width, img[i].height, img[i].width, img[i].gray8};
                    ptcal_real init[9], hki[9];
                    ao.initial = NULL;
                    if (nominal_f > 0) {
                        ptcal_rig_commanded_h((ptcal_real)nominal_f, ref.width, ref.height,
                                              (ptcal_real)(s.pan[i] - s.pan[k]), (ptcal_real)(s.tilt[i] - s.tilt[k]),
                                              init);
                        ao.initial = init;
                    }
                    if (ptcal_align(&fk, &fi, &ao, work, need, hki, &qs[i - 1]) != PTCAL_OK)
                        continue;
                    ptcal_mat3_mul(hki, hs[k - 1], hs[i - 1]); /* ref -> k -> i */
                    for (int e = 0; e < 9; e++)
                        hs[i - 1][e] /= hs[i - 1][8];
                    used[i] = 1;
                    via[i] = k;
                    progress = 1;
                }
        }
    }
    co.width = (ptcal_real)ref.width;
    co.height = (ptcal_real)ref.height;
    /* the linear start over the linked frames (robust with three or more,
     * unless --strict), compacted */
    static ptcal_real uh[PTCAL_MAX_HOMOGRAPHIES][9];
    static int map[MAXF];
    int nu = 0;
    for (int i = 1; i < s.n; i++)
        if (used[i]) {
            map[nu] = i;
            memcpy(uh[nu++], hs[i - 1], sizeof uh[0]);
        }
    if (nu == 0) {
        fprintf(stderr, "ptcal: no frame could be linked to %s (frame %s: %s)\n", s.name[0], s.name[1],
                ptcal_strerror(why[1]));
        goto out;
    }
    static ptcal_result r;
    int st = strict || nu < 3 ? ptcal_calibrate(uh[0], nu, &co, &r) : ptcal_calibrate_robust(uh[0], nu, &co, &r);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: calibrating from %d homographies: %s\n", nu, ptcal_strerror(st));
        goto out;
    }
    static ptcal_motion mot[MAXF];
    for (int k = 0; k < nu; k++) {
        mot[map[k]] = r.motion[k];
        if (r.excluded & (1ul << k)) {
            used[map[k]] = 0;
            why[map[k]] = r.motion[k].status;
        }
    }
    /* the frames the refinement sees: the reference and the used ones */
    static int fmap[MAXF];
    static char fname[MAXF][256];
    static ptcal_real fh[PTCAL_MAX_HOMOGRAPHIES][9];
    int nf = 0;
    for (int i = 0; i < s.n; i++)
        if (used[i]) {
            fmap[nf] = i;
            memcpy(fname[nf], s.name[i], sizeof fname[0]);
            if (nf > 0)
                memcpy(fh[nf - 1], hs[i - 1], sizeof fh[0]);
            nf++;
        }
    static ptcal_refine_result rr;
    int nmatch = 0;
    if (!linear) {
        if (nf < 3 && !(co.constraints & PTCAL_SQUARE_PIXEL)) {
            fprintf(stderr, "ptcal: refining: %s (use --linear or --square with one frame)\n",
                    ptcal_strerror(PTCAL_ERR_FRAMES));
            goto out;
        }
        frame_view fv[MAXF];
        for (int k = 0; k < nf; k++) {
            const pgm_image *im = &img[fmap[k]];
            fv[k] = (frame_view){im->width, im->height, im->width, im->gray8};
        }
        ro.constraints = co.constraints;
        ro.width = co.width;
        ro.height = co.height;
        st = track_and_refine(fv, nf, fh[0], r.K, &ro, &rr, &nmatch, fname, report);
        if (st != PTCAL_OK)
            goto out;
    }
    static int fidx[MAXF]; /* input frame -> the refinement's frame */
    for (int k = 0; k < nf; k++)
        fidx[fmap[k]] = k;
    const ptcal_real *K = linear ? r.K : rr.K;
    json_out j;
    json_begin(&j, stdout);
    json_object(&j, NULL);
    double Kd[9];
    for (int k = 0; k < 9; k++)
        Kd[k] = (double)K[k];
    const double d[2] = {linear ? 0.0 : (double)rr.k1, linear ? 0.0 : (double)rr.k2};
    json_camera(&j, Kd, d, ref.width, ref.height);
    if (!linear) {
        json_int(&j, "matches", nmatch);
        json_refined(&j, &rr);
        json_linear(&j, NULL, (double)r.fx, (double)r.fy, (double)r.skew, (double)r.cx, (double)r.cy);
    }
    json_bool(&j, "refined", !linear);
    json_str(&j, "distortion_model", linear ? "none" : distortion_name(ro.distortion));
    json_num_p(&j, "rms_rotation_error", (double)r.rms_rotation_error, 6); /* of the linear K, as solve says */
    json_str(&j, "method", ptcal_method_name(r.method));
    json_str(&j, "reference", s.name[0]);
    json_int(&j, "frames_used", nf);
    if (s.has_truth) {
        json_object_inline(&j, "truth");
        json_num(&j, "fx", s.truth[0]);
        json_num(&j, "fy", s.truth[1]);
        json_num(&j, "skew", s.truth[2]);
        json_num(&j, "cx", s.truth[3]);
        json_num(&j, "cy", s.truth[4]);
        const double td[5] = {s.has_dist ? s.dist[0] : 0.0, s.has_dist ? s.dist[1] : 0.0, 0, 0, 0};
        json_nums(&j, "distortion", td, 5, 8);
        json_end(&j);
    }
    json_array(&j, "homographies");
    for (int i = 1; i < s.n; i++) {
        const ptcal_real *h = hs[i - 1];
        const ptcal_align_quality *q = &qs[i - 1];
        json_object_inline(&j, NULL);
        json_str(&j, "frame", s.name[i]);
        json_bool(&j, "used", used[i]);
        if (!used[i])
            json_str(&j, "reason", ptcal_strerror(why[i]));
        if (via[i] > 0)
            json_str(&j, "linked_through", s.name[via[i]]);
        if (via[i] >= 0) {
            const ptcal_motion *m = &mot[i];
            double hd[9];
            for (int k = 0; k < 9; k++)
                hd[k] = (double)h[k];
            json_nums(&j, "H", hd, 9, 10);
            json_object_inline(&j, "quality");
            json_num_p(&j, "rms", (double)q->rms, 5);
            json_num_p(&j, "overlap", (double)q->overlap, 4);
            json_int(&j, "points", q->points);
            json_int(&j, "inliers", q->inliers);
            json_int(&j, "iterations", q->iterations);
            json_num_p(&j, "gain", (double)q->gain, 5);
            json_num_p(&j, "bias", (double)q->bias, 5);
            json_num_p(&j, "corner_sigma", (double)q->corner_sigma, 4);
            json_end(&j);
            if (!linear && used[i]) {
                json_num_p(&j, "rms_px", (double)rr.frame_rms_px[fidx[i]], 4);
                json_int(&j, "observations", rr.frame_points[fidx[i]]);
            }
            json_num_p(&j, "angle_deg", (double)m->angle * 180 / M_PI, 6);
            const double ax[3] = {(double)m->axis[0], (double)m->axis[1], (double)m->axis[2]};
            json_nums(&j, "axis", ax, 3, 6);
            json_num_p(&j, "rotation_error", (double)m->rotation_error, 4);
        }
        json_end(&j);
    }
    json_end(&j);
    json_end(&j);
    rc = 0;
out:
    free(work);
    for (int i = 0; i < loaded; i++)
        pgm_free(&img[i]);
    return rc;
}
