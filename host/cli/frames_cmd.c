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

#include "calflags.h"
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


/* The link step's product, the seam between the frames and the solve:
 * every frame i >= 1 tied to the reference by hs[i - 1] (x_i ~ H x_0),
 * directly (via[i] == 0) or through the frame via[i], its H composed; a
 * frame that cannot be tied has via[i] == -1.  used[i] says the frame
 * takes part (the solve may drop more), why[i] the status that left it
 * out.  Frame 0 is the reference. */
typedef struct frame_links {
    ptcal_real hs[PTCAL_MAX_HOMOGRAPHIES][9];
    ptcal_align_quality qs[PTCAL_MAX_HOMOGRAPHIES];
    int used[MAXF], via[MAXF], why[MAXF];
} frame_links;

/* One run of ptcal frames: parse, load, link, solve and print each read
 * what the steps before them left here. */
typedef struct frames_run {
    /* parse */
    calflags cal;
    int linear, strict;
    const char *report;
    double nominal_f;
    manifest s;
    /* load */
    pgm_image img[MAXF];
    int loaded;
    /* link */
    frame_links ln;
    /* solve (co and ro hold the flags from parse): the linear K over the
     * linked frames ... */
    ptcal_options co;
    ptcal_result r;
    ptcal_motion mot[MAXF]; /* by input frame */
    /* ... and the refinement over the frames it sees (the reference and
     * the used ones): fmap[k] is refinement frame k's input frame, fidx
     * the reverse */
    ptcal_refine_options ro;
    int nf, fmap[MAXF], fidx[MAXF];
    char fname[MAXF][256];
    ptcal_real fh[PTCAL_MAX_HOMOGRAPHIES][9];
    ptcal_refine_result rr;
    int nmatch;
} frames_run;

/* The options into x: 0; 1 after --help (printed); 2 after a usage error
 * (printed). */
static int parse_options(frames_run *x, int argc, char **argv, cli_opts *it)
{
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
    cli_opts_init(it, "frames", argc, argv, table);
    const char *a, *v;
    int got;
    while ((got = cli_opts_next(it, &a, &v)) > 0) {
        const calflag_result cf = calflags_option(&x->cal, a, v);
        if (cf == CALFLAG_BAD) {
            calflags_complain(a, v);
            return 2;
        }
        if (cf == CALFLAG_OK)
            continue;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            frames_usage(stdout);
            return 1;
        } else if (!strcmp(a, "--linear")) {
            x->linear = 1;
        } else if (!strcmp(a, "--strict")) {
            x->strict = 1;
        } else if (!strcmp(a, "--report")) {
            if (!v || !*v) {
                fprintf(stderr, "ptcal: --report: expected a file name\n");
                return 2;
            }
            x->report = v;
        } else if (!strcmp(a, "--nominal-f")) {
            char *end;
            x->nominal_f = v ? strtod(v, &end) : 0;
            if (!v || *end || !(x->nominal_f > 0) || !isfinite(x->nominal_f)) {
                fprintf(stderr, "ptcal: --nominal-f: expected a focal length in pixels\n");
                return 2;
            }
        }
    }
    return got < 0 ? 2 : 0;
}

/* The command line into x (the frames named, or a sequence's manifest):
 * 0; -1 after --help; 1 or 2 after printing an error or a usage error. */
static int frames_parse(frames_run *x, int argc, char **argv)
{
    ptcal_options_default(&x->co);
    x->co.constraints = PTCAL_ZERO_SKEW;
    ptcal_refine_options_default(&x->ro);
    x->cal = (calflags){x->co.method, x->co.constraints, x->ro.distortion, 0};
    cli_opts it;
    const int rc = parse_options(x, argc, argv, &it);
    if (rc)
        return rc == 1 ? -1 : rc;
    x->co.method = x->cal.method;
    x->co.constraints = x->cal.constraints;
    x->ro.distortion = x->cal.distortion;
    if (it.npos > MAXF) {
        fprintf(stderr, "ptcal: frames: more than %d frames\n", MAXF);
        return 2;
    }
    manifest *s = &x->s;
    struct stat sb;
    if (it.npos == 1 && stat(it.pos[0], &sb) == 0 && S_ISDIR(sb.st_mode)) {
        if (manifest_read(it.pos[0], s) != 0)
            return 1;
    } else if (it.npos >= 2) {
        for (int i = 0; i < it.npos; i++) {
            snprintf(s->path[i], sizeof s->path[0], "%s", it.pos[i]);
            snprintf(s->name[i], sizeof s->name[0], "%s", manifest_base_name(it.pos[i]));
        }
        s->n = it.npos;
    } else {
        fprintf(stderr, "ptcal: frames: expected a sequence directory or a reference and at least one frame\n");
        return 2;
    }
    if (x->report && x->linear) {
        fprintf(stderr, "ptcal: --report needs the refinement (not --linear)\n");
        return 2;
    }
    if (x->nominal_f > 0 && !s->has_cmd) {
        fprintf(stderr, "ptcal: --nominal-f needs commanded pan/tilt for every frame (a manifest)\n");
        return 2;
    }
    return 0;
}

/* Read every frame, all of the reference's size: 0, or 1 after printing
 * the error.  x->loaded counts the images to free. */
static int frames_load(frames_run *x)
{
    const manifest *s = &x->s;
    char err[256];
    for (int i = 0; i < s->n; i++, x->loaded++)
        if (image_read(s->path[i], &x->img[i], err, sizeof err) != 0) {
            fprintf(stderr, "ptcal: frame %s: %s\n", s->name[i], err);
            return 1;
        }
    const pgm_image *img = x->img;
    for (int i = 1; i < s->n; i++)
        if (img[i].width != img[0].width || img[i].height != img[0].height) {
            fprintf(stderr, "ptcal: frame %s: %dx%d, but the reference is %dx%d\n", s->name[i], img[i].width,
                    img[i].height, img[0].width, img[0].height);
            return 1;
        }
    return 0;
}

static ptcal_image view_of(const pgm_image *im) { return (ptcal_image){im->width, im->height, im->width, im->gray8}; }

/* The aligner's state over the link step. */
typedef struct aligner {
    ptcal_align_options ao;
    void *work;
    size_t need;
} aligner;

/* Align frame a to frame b (x_b ~ H x_a), started, with --nominal-f, from
 * the commanded rotation between them. */
static ptcal_status align_pair(const frames_run *x, aligner *al, int a, int b, ptcal_real h[9],
                               ptcal_align_quality *q)
{
    const manifest *s = &x->s;
    const ptcal_image fa = view_of(&x->img[a]), fb = view_of(&x->img[b]);
    ptcal_real init[9];
    al->ao.initial = NULL;
    if (x->nominal_f > 0) {
        ptcal_rig_commanded_h((ptcal_real)x->nominal_f, x->img[0].width, x->img[0].height,
                              (ptcal_real)(s->pan[b] - s->pan[a]), (ptcal_real)(s->tilt[b] - s->tilt[a]), init);
        al->ao.initial = init;
    }
    return ptcal_align(&fa, &fb, &al->ao, al->work, al->need, h, q);
}

/* Frame i through the nearest frame already linked (the lower first at
 * each distance), its H composed: 1 when linked. */
static int link_through(const frames_run *x, aligner *al, frame_links *ln, int i)
{
    const int n = x->s.n;
    for (int d = 1; d < n; d++)
        for (int sg = -1; sg <= 1; sg += 2) {
            const int k = i + sg * d;
            if (k < 1 || k >= n || !ln->used[k])
                continue;
            ptcal_real hki[9];
            if (align_pair(x, al, k, i, hki, &ln->qs[i - 1]) != PTCAL_OK)
                continue;
            ptcal_mat3_mul(hki, ln->hs[k - 1], ln->hs[i - 1]); /* ref -> k -> i */
            for (int e = 0; e < 9; e++)
                ln->hs[i - 1][e] /= ln->hs[i - 1][8];
            ln->used[i] = 1;
            ln->via[i] = k;
            return 1;
        }
    return 0;
}

/* The link step: every frame tied to the reference, directly, else (not
 * --strict) through the nearest frame already tied, until no frame more
 * can be; a frame that cannot be is left out and reported.  0, or 1 after
 * printing the error.  (A graph of frames would replace this function.) */
static int frames_link(const frames_run *x, frame_links *ln)
{
    const manifest *s = &x->s;
    aligner al;
    ptcal_align_options_default(&al.ao);
    al.need = ptcal_align_workspace_size(x->img[0].width, x->img[0].height, al.ao.max_points);
    if (!al.need || !(al.work = malloc(al.need))) {
        fprintf(stderr, "ptcal: frame %s: cannot align frames of %dx%d\n", s->name[0], x->img[0].width,
                x->img[0].height);
        return 1;
    }
    int rc = 0;
    ln->used[0] = 1;
    ln->via[0] = -1;
    for (int i = 1; i < s->n && !rc; i++) {
        const ptcal_status st = align_pair(x, &al, 0, i, ln->hs[i - 1], &ln->qs[i - 1]);
        ln->used[i] = st == PTCAL_OK;
        ln->via[i] = st == PTCAL_OK ? 0 : -1;
        ln->why[i] = st;
        if (st != PTCAL_OK && x->strict) {
            fprintf(stderr, "ptcal: frame %s: aligning to %s: %s\n", s->name[i], s->name[0], ptcal_strerror(st));
            rc = 1;
        }
    }
    for (int progress = 1; progress && !x->strict && !rc;) {
        progress = 0;
        for (int i = 1; i < s->n; i++)
            if (!ln->used[i] && link_through(x, &al, ln, i))
                progress = 1;
    }
    free(al.work);
    return rc;
}

/* The linear start over the linked frames (robust with three or more,
 * unless --strict), compacted; the frames it excludes are left out.  0,
 * or 1 after printing the error. */
static int solve_linear(frames_run *x)
{
    frame_links *ln = &x->ln;
    static ptcal_real uh[PTCAL_MAX_HOMOGRAPHIES][9];
    int map[MAXF], nu = 0;
    for (int i = 1; i < x->s.n; i++)
        if (ln->used[i]) {
            map[nu] = i;
            memcpy(uh[nu++], ln->hs[i - 1], sizeof uh[0]);
        }
    if (nu == 0) {
        fprintf(stderr, "ptcal: no frame could be linked to %s (frame %s: %s)\n", x->s.name[0], x->s.name[1],
                ptcal_strerror(ln->why[1]));
        return 1;
    }
    x->co.width = (ptcal_real)x->img[0].width;
    x->co.height = (ptcal_real)x->img[0].height;
    const ptcal_status st = x->strict || nu < 3 ? ptcal_calibrate(uh[0], nu, &x->co, &x->r)
                                                : ptcal_calibrate_robust(uh[0], nu, &x->co, &x->r);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: calibrating from %d homographies: %s\n", nu, ptcal_strerror(st));
        return 1;
    }
    for (int k = 0; k < nu; k++) {
        x->mot[map[k]] = x->r.motion[k];
        if (x->r.excluded & (1ul << k)) {
            ln->used[map[k]] = 0;
            ln->why[map[k]] = x->r.motion[k].status;
        }
    }
    return 0;
}

/* The solve step: the linear K, then (not --linear) patches tracked over
 * the used frames and K, the lens and the rotations refined from them.
 * 0, or 1 after printing the error. */
static int frames_solve(frames_run *x)
{
    if (solve_linear(x) != 0)
        return 1;
    for (int i = 0; i < x->s.n; i++)
        if (x->ln.used[i]) {
            x->fmap[x->nf] = i;
            x->fidx[i] = x->nf;
            memcpy(x->fname[x->nf], x->s.name[i], sizeof x->fname[0]);
            if (x->nf > 0)
                memcpy(x->fh[x->nf - 1], x->ln.hs[i - 1], sizeof x->fh[0]);
            x->nf++;
        }
    if (x->linear)
        return 0;
    if (x->nf < 3 && !(x->co.constraints & PTCAL_SQUARE_PIXEL)) {
        fprintf(stderr, "ptcal: refining: %s (use --linear or --square with one frame)\n",
                ptcal_strerror(PTCAL_ERR_FRAMES));
        return 1;
    }
    frame_view fv[MAXF];
    for (int k = 0; k < x->nf; k++)
        fv[k] = view_of(&x->img[x->fmap[k]]);
    x->ro.constraints = x->co.constraints;
    x->ro.width = x->co.width;
    x->ro.height = x->co.height;
    const ptcal_status st =
        track_and_refine(fv, x->nf, x->fh[0], x->r.K, &x->ro, &x->rr, &x->nmatch, x->fname, x->report);
    return st == PTCAL_OK ? 0 : 1;
}

/* Input frame i's entry of the "homographies" array. */
static void print_frame(json_out *j, const frames_run *x, int i)
{
    const frame_links *ln = &x->ln;
    json_object_inline(j, NULL);
    json_str(j, "frame", x->s.name[i]);
    json_bool(j, "used", ln->used[i]);
    if (!ln->used[i])
        json_str(j, "reason", ptcal_strerror(ln->why[i]));
    if (ln->via[i] > 0)
        json_str(j, "linked_through", x->s.name[ln->via[i]]);
    if (ln->via[i] >= 0) {
        const ptcal_real *h = ln->hs[i - 1];
        const ptcal_align_quality *q = &ln->qs[i - 1];
        const ptcal_motion *m = &x->mot[i];
        double hd[9];
        for (int k = 0; k < 9; k++)
            hd[k] = (double)h[k];
        json_nums(j, "H", hd, 9, 10);
        json_object_inline(j, "quality");
        json_num_p(j, "rms", (double)q->rms, 5);
        json_num_p(j, "overlap", (double)q->overlap, 4);
        json_int(j, "points", q->points);
        json_int(j, "inliers", q->inliers);
        json_int(j, "iterations", q->iterations);
        json_num_p(j, "gain", (double)q->gain, 5);
        json_num_p(j, "bias", (double)q->bias, 5);
        json_num_p(j, "corner_sigma", (double)q->corner_sigma, 4);
        json_end(j);
        if (!x->linear && ln->used[i]) {
            json_num_p(j, "rms_px", (double)x->rr.frame_rms_px[x->fidx[i]], 4);
            json_int(j, "observations", x->rr.frame_points[x->fidx[i]]);
        }
        json_num_p(j, "angle_deg", (double)m->angle * 180 / M_PI, 6);
        const double ax[3] = {(double)m->axis[0], (double)m->axis[1], (double)m->axis[2]};
        json_nums(j, "axis", ax, 3, 6);
        json_num_p(j, "rotation_error", (double)m->rotation_error, 4);
    }
    json_end(j);
}

/* The rendered truth from the manifest, beside the estimate. */
static void print_truth(json_out *j, const manifest *s)
{
    json_object_inline(j, "truth");
    json_num(j, "fx", s->truth[0]);
    json_num(j, "fy", s->truth[1]);
    json_num(j, "skew", s->truth[2]);
    json_num(j, "cx", s->truth[3]);
    json_num(j, "cy", s->truth[4]);
    const double td[5] = {s->has_dist ? s->dist[0] : 0.0, s->has_dist ? s->dist[1] : 0.0, 0, 0, 0};
    json_nums(j, "distortion", td, 5, 8);
    json_end(j);
}

/* The print step: the JSON on standard output. */
static void frames_print(const frames_run *x)
{
    const int linear = x->linear;
    const ptcal_real *K = linear ? x->r.K : x->rr.K;
    json_out j;
    json_begin(&j, stdout);
    json_object(&j, NULL);
    double Kd[9];
    for (int k = 0; k < 9; k++)
        Kd[k] = (double)K[k];
    const double d[2] = {linear ? 0.0 : (double)x->rr.k1, linear ? 0.0 : (double)x->rr.k2};
    json_camera(&j, Kd, d, x->img[0].width, x->img[0].height);
    if (!linear) {
        json_int(&j, "matches", x->nmatch);
        json_refined(&j, &x->rr);
        json_linear(&j, NULL, (double)x->r.fx, (double)x->r.fy, (double)x->r.skew, (double)x->r.cx,
                    (double)x->r.cy);
    }
    json_bool(&j, "refined", !linear);
    json_str(&j, "distortion_model", linear ? "none" : distortion_name(x->ro.distortion));
    json_num_p(&j, "rms_rotation_error", (double)x->r.rms_rotation_error, 6); /* of the linear K, as solve says */
    json_str(&j, "method", ptcal_method_name(x->r.method));
    json_str(&j, "reference", x->s.name[0]);
    json_int(&j, "frames_used", x->nf);
    if (x->s.has_truth)
        print_truth(&j, &x->s);
    json_array(&j, "homographies");
    for (int i = 1; i < x->s.n; i++)
        print_frame(&j, x, i);
    json_end(&j);
    json_end(&j);
}

int cmd_frames(int argc, char **argv)
{
    static frames_run run; /* large (the manifest's paths, the images' table): not on the stack */
    memset(&run, 0, sizeof run);
    int rc = frames_parse(&run, argc, argv);
    if (rc)
        return rc < 0 ? 0 : rc;
    rc = frames_load(&run);
    if (!rc)
        rc = frames_link(&run, &run.ln);
    if (!rc)
        rc = frames_solve(&run);
    if (!rc)
        frames_print(&run);
    for (int i = 0; i < run.loaded; i++)
        pgm_free(&run.img[i]);
    return rc;
}
