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
#include "graph.h"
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
               "                   (needs the manifest's commanded pan/tilt)\n"
               "  --focal-prior F  start the refinement from focal length F (pixels), the principal point\n"
               "                   at the centre (default: the linear K, or where the motion cannot\n"
               "                   determine it, the median of the per-pair focal estimates)\n");
}


/* The link step's product, the seam between the frames and the solve: the
 * frame graph (graph.h) and, by input frame, whether the frame takes part
 * (used[i]: in the component that is solved; the solve may drop more),
 * why not (why[i], static text) and the frame it is linked through (via[i]:
 * its parent in the spanning tree, -1 at the root or outside).  ref is the
 * solved component's root: the reference of the rotations. */
typedef struct frame_links {
    frame_graph g;
    int ref;
    int used[MAXF], via[MAXF];
    const char *why[MAXF];
} frame_links;

/* One run of ptcal frames: parse, load, link, solve and print each read
 * what the steps before them left here. */
typedef struct frames_run {
    /* parse */
    calflags cal;
    int linear, strict;
    const char *report;
    double nominal_f, focal_prior;
    manifest s;
    /* load */
    pgm_image img[MAXF];
    int loaded;
    /* link */
    frame_links ln;
    /* solve (co and ro hold the flags from parse): the linear K over the
     * verified pairs (lin_st its status, lin_n the pairs it saw) ... */
    ptcal_options co;
    ptcal_result r;
    ptcal_status lin_st;
    int lin_n;
    /* ... the start of the refinement: K0 from start (the linear K, the
     * focal median or the prior), the median's focal length and count,
     * how far the rotation axes spread (radians, under K0), what was
     * assumed where the data could not decide ... */
    ptcal_real K0[9];
    const char *start;
    double fmed, spread;
    int fmed_n;
    const char *assumed[4];
    int nassumed;
    ptcal_motion mot[MAXF];  /* by input frame: its H from the reference under K0 */
    ptcal_real rot[MAXF][9]; /* ... and that rotation, made orthonormal */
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
        {"focal-prior", required_argument, NULL, 0},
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
        } else if (!strcmp(a, "--focal-prior")) {
            char *end;
            x->focal_prior = v ? strtod(v, &end) : 0;
            if (!v || *end || !(x->focal_prior > 0) || !isfinite(x->focal_prior)) {
                fprintf(stderr, "ptcal: --focal-prior: expected a focal length in pixels\n");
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

static int aligner_open(const frames_run *x, aligner *al)
{
    ptcal_align_options_default(&al->ao);
    al->need = ptcal_align_workspace_size(x->img[0].width, x->img[0].height, al->ao.max_points);
    if (!al->need || !(al->work = malloc(al->need))) {
        fprintf(stderr, "ptcal: frame %s: cannot align frames of %dx%d\n", x->s.name[0], x->img[0].width,
                x->img[0].height);
        return 1;
    }
    return 0;
}

/* Align frame a to frame b (x_b ~ H x_a), started from guess (may be
 * NULL) or, with --nominal-f, from the commanded rotation between them. */
static ptcal_status align_pair(const frames_run *x, aligner *al, int a, int b, const ptcal_real *guess, ptcal_real h[9],
                               ptcal_align_quality *q)
{
    const manifest *s = &x->s;
    const ptcal_image fa = view_of(&x->img[a]), fb = view_of(&x->img[b]);
    ptcal_real init[9];
    al->ao.initial = guess;
    if (!guess && x->nominal_f > 0) {
        ptcal_rig_commanded_h((ptcal_real)x->nominal_f, x->img[0].width, x->img[0].height,
                              (ptcal_real)(s->pan[b] - s->pan[a]), (ptcal_real)(s->tilt[b] - s->tilt[a]), init);
        al->ao.initial = init;
    }
    return ptcal_align(&fa, &fb, &al->ao, al->work, al->need, h, q);
}

/* The thumbnails' scores and shifts, pair by pair. */
static struct similar {
    thumb th[MAXF];
    double sc[MAXF][MAXF];
    double dx[MAXF][MAXF], dy[MAXF][MAXF];
} sim;

/* The shift the thumbnails of a and b agree best on, as a start for
 * aligning a to b (x_b ~ H x_a): 1, or 0 when they are not alike. */
#define THUMB_GUESS_SCORE 0.3
static int similar_guess(int a, int b, ptcal_real h[9])
{
    if (!(sim.sc[a][b] >= THUMB_GUESS_SCORE))
        return 0;
    const int st = sim.th[a].step;
    const ptcal_real t[9] = {1, 0, (ptcal_real)(-sim.dx[a][b] * st), 0, 1, (ptcal_real)(-sim.dy[a][b] * st), 0, 0, 1};
    memcpy(h, t, sizeof t);
    return 1;
}

/* Align a to b from guess, and where that fails, b to a from its inverse
 * (the aligner's template is the first frame's texture: a frame half sky
 * makes a poor one), the result inverted. */
static ptcal_status align_guessed(const frames_run *x, aligner *al, int a, int b, const ptcal_real guess[9],
                                  ptcal_real h[9], ptcal_align_quality *q)
{
    ptcal_status st = align_pair(x, al, a, b, guess, h, q);
    ptcal_real gi[9], hba[9];
    if (st == PTCAL_OK || ptcal_mat3_inverse(guess, gi) != PTCAL_OK || !(gi[8] != 0))
        return st;
    for (int i = 0; i < 9; i++)
        gi[i] /= gi[8];
    ptcal_align_quality qb;
    if (align_pair(x, al, b, a, gi, hba, &qb) != PTCAL_OK || ptcal_mat3_inverse(hba, h) != PTCAL_OK || !(h[8] != 0))
        return st;
    for (int i = 0; i < 9; i++)
        h[i] /= h[8];
    *q = qb;
    return PTCAL_OK;
}

/* Align the candidate pair k once; only a verified homography is used. */
static void align_edge(const frames_run *x, aligner *al, frame_graph *g, int k, const ptcal_real *guess)
{
    graph_edge *e = &g->e[k];
    if (e->tried)
        return;
    e->tried = 1;
    e->st = align_pair(x, al, e->a, e->b, guess, e->h, &e->q);
    ptcal_real shift[9];
    if (e->st != PTCAL_OK && !guess && similar_guess(e->a, e->b, shift)) {
        /* beyond the aligner's own search: from the thumbnails' shift */
        const ptcal_status st = align_guessed(x, al, e->a, e->b, shift, e->h, &e->q);
        if (st == PTCAL_OK)
            e->st = st;
    }
    e->used = e->st == PTCAL_OK;
    e->reason = e->used ? NULL : ptcal_strerror(e->st);
}

/* Whole-frame similarity proposes each frame's THUMB_PARTNERS most similar
 * frames (a correlation of at least THUMB_MIN_SCORE over the shifts) as
 * candidates: neighbours whatever the order of the files.  A 32 x 24
 * thumbnail against 32 others over every shift is about 50 M operations. */
#define THUMB_PARTNERS 2
#define THUMB_MIN_SCORE 0.5

static void propose_similar(const frames_run *x, frame_graph *g)
{
    thumb *th = sim.th;
    double(*sc)[MAXF] = sim.sc;
    const int n = x->s.n;
    for (int i = 0; i < n; i++) {
        const ptcal_image v = view_of(&x->img[i]);
        thumb_make(&v, &th[i]);
    }
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++) {
            sc[i][j] = sc[j][i] = thumb_score(&th[i], &th[j], &sim.dx[i][j], &sim.dy[i][j]);
            sim.dx[j][i] = -sim.dx[i][j];
            sim.dy[j][i] = -sim.dy[i][j];
        }
    for (int i = 0; i < n; i++) {
        int taken[MAXF] = {0};
        for (int p = 0; p < THUMB_PARTNERS; p++) {
            int best = -1;
            for (int j = 0; j < n; j++)
                if (j != i && !taken[j] && sc[i][j] >= THUMB_MIN_SCORE && (best < 0 || sc[i][j] > sc[i][best]))
                    best = j;
            if (best < 0)
                break;
            taken[best] = 1;
            graph_candidate(g, i, best, GRAPH_FROM_THUMB);
        }
    }
}

/* The link step, first round: the candidate pairs (neighbours in the
 * given order, the loop's last and first, the similar frames, and with
 * --strict every frame with the reference) aligned, and the graph of the
 * verified ones.  0, or 1 after printing the error. */
static int frames_link(const frames_run *x, frame_links *ln)
{
    const manifest *s = &x->s;
    frame_graph *g = &ln->g;
    const int n = s->n;
    g->n = n;
    for (int i = 0; i < n; i++) {
        graph_candidate(g, i, i + 1, GRAPH_FROM_ORDER);
        graph_candidate(g, i, i + 2, GRAPH_FROM_ORDER);
    }
    if (n >= 4)
        graph_candidate(g, n - 1, 0, GRAPH_FROM_LOOP);
    if (x->strict)
        for (int i = 1; i < n; i++)
            graph_candidate(g, 0, i, GRAPH_FROM_STRICT);
    propose_similar(x, g);
    aligner al;
    if (aligner_open(x, &al) != 0)
        return 1;
    for (int k = 0; k < g->ne; k++)
        align_edge(x, &al, g, k, NULL);
    free(al.work);
    graph_build(g, 0);
    if (x->strict)
        for (int i = 1; i < n; i++)
            if (g->comp[i] != g->comp[0]) {
                const graph_edge *e = &g->e[graph_find(g, 0, i)];
                fprintf(stderr, "ptcal: frame %s: aligning to %s: %s\n", s->name[i], s->name[0],
                        e->reason ? e->reason : "not linked");
                return 1;
            }
    return 0;
}

/* The principal point the project assumes without data: the image centre
 * in OpenCV's pixel convention (the origin at the top-left pixel's
 * centre). */
static void centred_k(const frames_run *x, double f, ptcal_real K[9])
{
    const ptcal_real k[9] = {(ptcal_real)f,
                             0,
                             (ptcal_real)(x->img[0].width / 2.0 - 0.5),
                             0,
                             (ptcal_real)f,
                             (ptcal_real)(x->img[0].height / 2.0 - 0.5),
                             0,
                             0,
                             1};
    memcpy(K, k, sizeof k);
}

/* Rotation axes closer than this (degrees) do not determine the
 * intrinsics apart (fx from fy, the principal point across the axis):
 * square pixels are then assumed. */
#define SPREAD_MIN_DEG 10.0
/* A linear K this far from the per-pair focal median (ratio) or with its
 * principal point outside the frame is no start. */
#define LINEAR_MAX_RATIO 1.5

typedef struct scored {
    int k;
    double s;
} scored;

static int by_score(const void *a, const void *b)
{
    const double x = ((const scored *)a)->s, y = ((const scored *)b)->s;
    return x < y ? 1 : x > y ? -1 : ((const scored *)a)->k - ((const scored *)b)->k;
}

static void assume(frames_run *x, const char *what)
{
    for (int i = 0; i < x->nassumed; i++)
        if (!strcmp(x->assumed[i], what))
            return;
    if (x->nassumed < 4)
        x->assumed[x->nassumed++] = what;
}

/* The spread of the verified pairs' rotation axes under K (weighted by
 * the angle), radians. */
static double axis_spread(const frame_graph *g, const ptcal_real K[9])
{
    static ptcal_real ax[GRAPH_MAX_EDGES][3];
    static double w[GRAPH_MAX_EDGES];
    int n = 0;
    for (int k = 0; k < g->ne; k++) {
        ptcal_real R[9], ang;
        if (!g->e[k].used || graph_rotation(K, g->e[k].h, R, NULL) != 0)
            continue;
        graph_axis_angle(R, ax[n], &ang);
        w[n++] = (double)ang;
    }
    return graph_axis_spread((const ptcal_real(*)[3])ax, w, n);
}

/* The start of the refinement: the linear K from the best verified pairs
 * (at most PTCAL_MAX_HOMOGRAPHIES, by correlation times angle; robust with
 * three or more unless --strict), the median of the per-pair focal
 * estimates, how far the axes spread; K0 from --focal-prior, else the
 * linear K where it is a camera the motion determines, else the median.
 * A linear K that is used excludes the pairs it disagrees with.  0, or 1
 * after printing the error. */
/* The median of the used pairs' focal estimates (the principal point at
 * the centre, square pixels) into x->fmed, x->fmed_n (0: none). */
static void focal_median(frames_run *x)
{
    const frame_graph *g = &x->ln.g;
    const int w = x->img[0].width, h = x->img[0].height;
    static ptcal_real hm[GRAPH_MAX_EDGES][9], scratch[GRAPH_MAX_EDGES];
    int nm = 0;
    for (int k = 0; k < g->ne; k++)
        if (g->e[k].used)
            memcpy(hm[nm++], g->e[k].h, sizeof hm[0]);
    ptcal_real f;
    x->fmed = 0;
    if (nm == 0 || ptcal_focal_median(hm[0], nm, (ptcal_real)(w / 2.0 - 0.5), (ptcal_real)(h / 2.0 - 0.5),
                                      (ptcal_real)((w + h) / 2.0), scratch, &f, &x->fmed_n) != PTCAL_OK)
        x->fmed_n = 0;
    else
        x->fmed = (double)f;
}

/* A pair whose K^-1 H K, under the median's K, is this much farther from
 * a rotation than the median pair (and than ROT_ERR_MIN) is a wrong
 * alignment: the verification passes some between frames that do not
 * overlap (a correlation just above its bound). */
#define ROT_ERR_FACTOR 4.0
#define ROT_ERR_MIN 0.1

/* Leave out the pairs that are no rotation under K: their number, or -1
 * after printing the error (--strict). */
static int exclude_non_rotations(const frames_run *x, frame_graph *g, const ptcal_real K[9])
{
    static double err[GRAPH_MAX_EDGES], sorted[GRAPH_MAX_EDGES];
    int n = 0, out = 0;
    for (int k = 0; k < g->ne; k++) {
        ptcal_real R[9], e = 0;
        err[k] = -1;
        if (g->e[k].used && graph_rotation(K, g->e[k].h, R, &e) == 0)
            sorted[n++] = err[k] = (double)e;
    }
    if (n < 3)
        return 0;
    for (int i = 1; i < n; i++) /* insertion sort: a few hundred at most */
        for (int j = i; j > 0 && sorted[j - 1] > sorted[j]; j--) {
            const double t = sorted[j];
            sorted[j] = sorted[j - 1];
            sorted[j - 1] = t;
        }
    const double med = sorted[n / 2], bound = ROT_ERR_FACTOR * med > ROT_ERR_MIN ? ROT_ERR_FACTOR * med : ROT_ERR_MIN;
    for (int k = 0; k < g->ne; k++)
        if (err[k] > bound) {
            if (x->strict) {
                fprintf(stderr, "ptcal: frames %s and %s: not a rotation under the other pairs' focal length\n",
                        x->s.name[g->e[k].a], x->s.name[g->e[k].b]);
                return -1;
            }
            g->e[k].used = 0;
            g->e[k].reason = "not a rotation under the other pairs' focal length";
            out++;
        }
    if (out)
        graph_build(g, 0);
    return out;
}

static int solve_start(frames_run *x)
{
    frame_graph *g = &x->ln.g;
    const int w = x->img[0].width, h = x->img[0].height;
    x->co.width = (ptcal_real)w;
    x->co.height = (ptcal_real)h;
    ptcal_real Km[9];
    focal_median(x);
    if (x->fmed_n > 0) {
        centred_k(x, x->fmed, Km);
        const int out = exclude_non_rotations(x, g, Km);
        if (out < 0)
            return 1;
        if (out > 0) {
            focal_median(x);
            if (x->fmed_n > 0)
                centred_k(x, x->fmed, Km);
        }
    }
    static scored c[GRAPH_MAX_EDGES];
    static ptcal_real hl[PTCAL_MAX_HOMOGRAPHIES][9];
    int nc = 0;
    ptcal_status first = PTCAL_ERR_FRAMES;
    /* the known-axis methods read each homography as a rotation about a
     * camera axis from the reference: they take the frames' homographies
     * from the root (c[].k a frame), the others every pair's (an edge) */
    const int by_frame = x->co.method == PTCAL_METHOD_FORMULA || x->co.method == PTCAL_METHOD_ALG1;
    for (int k = 0; k < (by_frame ? g->n : g->ne); k++) {
        if (by_frame ? g->comp[k] != 0 || k == g->root[0] : !g->e[k].used)
            continue;
        const ptcal_real *hk = by_frame ? g->g[k] : g->e[k].h;
        ptcal_real ang;
        const ptcal_status st = ptcal_analyze(hk, &x->co, &ang, NULL, NULL);
        if (st != PTCAL_OK) {
            if (first == PTCAL_ERR_FRAMES)
                first = st;
            continue;
        }
        const double a = (double)ang * 180 / M_PI, ncc = by_frame ? 1 : (double)g->e[k].q.ncc;
        c[nc++] = (scored){k, ncc * (a < 15 ? a : 15)};
    }
    qsort(c, (size_t)nc, sizeof c[0], by_score);
    const int nl = nc < PTCAL_MAX_HOMOGRAPHIES ? nc : PTCAL_MAX_HOMOGRAPHIES;
    for (int i = 0; i < nl; i++)
        memcpy(hl[i], by_frame ? g->g[c[i].k] : g->e[c[i].k].h, sizeof hl[0]);
    x->lin_n = nl;
    x->lin_st = nl == 0               ? first
                : x->strict || nl < 3 ? ptcal_calibrate(hl[0], nl, &x->co, &x->r)
                                      : ptcal_calibrate_robust(hl[0], nl, &x->co, &x->r);
    int lin_good = x->lin_st == PTCAL_OK;
    if (lin_good && x->fmed_n > 0) {
        const double rx = (double)x->r.fx / x->fmed, ry = (double)x->r.fy / x->fmed;
        lin_good = rx < LINEAR_MAX_RATIO && rx > 1 / LINEAR_MAX_RATIO && ry < LINEAR_MAX_RATIO &&
                   ry > 1 / LINEAR_MAX_RATIO && x->r.cx >= 0 && x->r.cx <= w - 1 && x->r.cy >= 0 && x->r.cy <= h - 1;
    }
    /* the axes under the median's K: it needs no more than one rotation,
     * where a linear K the motion does not determine bends the axes */
    x->spread = x->fmed_n > 0 ? axis_spread(g, Km) : lin_good ? axis_spread(g, x->r.K) : 0;
    if (x->spread < SPREAD_MIN_DEG * M_PI / 180 && x->fmed_n > 0)
        lin_good = 0; /* the motion does not determine the linear K */
    if (x->linear) {
        if (x->lin_st != PTCAL_OK) {
            fprintf(stderr, "ptcal: calibrating from %d homographies: %s\n", nl, ptcal_strerror(x->lin_st));
            return 1;
        }
        lin_good = 1; /* asked for */
    }
    if (x->focal_prior > 0) {
        centred_k(x, x->focal_prior, x->K0);
        x->start = "focal prior";
    } else if (lin_good) {
        memcpy(x->K0, x->r.K, sizeof x->K0);
        x->start = "linear";
    } else if (x->fmed_n > 0) {
        memcpy(x->K0, Km, sizeof x->K0);
        x->start = "focal median";
    } else {
        fprintf(stderr, "ptcal: calibrating from %d homographies: %s\n", nl, ptcal_strerror(x->lin_st));
        return 1;
    }
    if (lin_good && x->lin_st == PTCAL_OK && x->r.excluded && !by_frame) {
        for (int i = 0; i < nl; i++)
            if (x->r.excluded & (1ul << i)) {
                graph_edge *e = &g->e[c[i].k];
                e->used = 0;
                e->reason = ptcal_strerror(x->r.motion[i].status);
            }
        graph_build(g, 0);
    }
    return 0;
}

/* The link step, second round: the pairs of a component that the start's
 * K and rotations predict to overlap by more than PREDICTED_OVERLAP and
 * that were not tried, aligned from that prediction (it closes loops and
 * joins rows).  The number aligned; -1 after printing an error. */
#define PREDICTED_OVERLAP 0.25

static int link_predicted(const frames_run *x, frame_graph *g)
{
    static ptcal_real R[MAXF][9];
    int ok[MAXF], added = 0;
    static int want[GRAPH_MAX_EDGES];
    static ptcal_real guess[GRAPH_MAX_EDGES][9];
    for (int i = 0; i < g->n; i++)
        ok[i] = graph_rotation(x->K0, g->g[i], R[i], NULL) == 0;
    ptcal_real ki[9];
    if (ptcal_mat3_inverse(x->K0, ki) != PTCAL_OK)
        return 0;
    for (int a = 0; a < g->n; a++)
        for (int b = a + 1; b < g->n; b++) {
            if (!ok[a] || !ok[b] || g->comp[a] != g->comp[b] || graph_find(g, a, b) >= 0)
                continue;
            ptcal_real rat[9], rba[9], t[9], hp[9];
            ptcal_mat3_transpose(R[a], rat);
            ptcal_mat3_mul(R[b], rat, rba);
            ptcal_mat3_mul(x->K0, rba, t);
            ptcal_mat3_mul(t, ki, hp);
            if (graph_overlap(hp, x->img[0].width, x->img[0].height) <= PREDICTED_OVERLAP || !(hp[8] > 0))
                continue;
            const int k = graph_candidate(g, a, b, GRAPH_FROM_PREDICTED);
            if (k < 0)
                continue;
            for (int e = 0; e < 9; e++)
                guess[k][e] = hp[e] / hp[8];
            want[added++] = k;
        }
    if (!added)
        return 0;
    aligner al;
    if (aligner_open(x, &al) != 0)
        return -1;
    for (int i = 0; i < added; i++)
        align_edge(x, &al, g, want[i], guess[want[i]]);
    free(al.work);
    graph_build(g, 0);
    return added;
}

static void renumber(frames_run *x);

/* The rotation guess for aligning a to b from the thumbnails' shift s
 * under K0: the rotation without roll that takes a's centre ray to where
 * b shows it (c - s); across a wide lens's frame a shift is no
 * homography, a rotation is.  1, or 0 without a shift. */
static int rotation_guess(const frames_run *x, int a, int b, ptcal_real h[9])
{
    if (!(sim.sc[a][b] >= THUMB_GUESS_SCORE))
        return 0;
    const int st = sim.th[a].step;
    const double f = (double)x->K0[0];
    double v[3] = {-sim.dx[a][b] * st / f, -sim.dy[a][b] * st / f * f / (double)x->K0[4], 1};
    const double l = sqrt(v[0] * v[0] + v[1] * v[1] + 1);
    for (int i = 0; i < 3; i++)
        v[i] /= l;
    /* Rodrigues about e_z x v = (-v1, v0, 0) by acos(v2) */
    const double ax = -v[1], ay = v[0], sn = sqrt(ax * ax + ay * ay), cs = v[2];
    ptcal_real R[9];
    ptcal_mat3_identity(R);
    if (sn > 1e-12) {
        const double ux = ax / sn, uy = ay / sn, t = 1 - cs;
        const ptcal_real r[9] = {(ptcal_real)(cs + ux * ux * t), (ptcal_real)(ux * uy * t),      (ptcal_real)(uy * sn),
                                 (ptcal_real)(ux * uy * t),      (ptcal_real)(cs + uy * uy * t), (ptcal_real)(-ux * sn),
                                 (ptcal_real)(-uy * sn),         (ptcal_real)(ux * sn),          (ptcal_real)cs};
        memcpy(R, r, sizeof R);
    }
    ptcal_real ki[9], t9[9];
    if (ptcal_mat3_inverse(x->K0, ki) != PTCAL_OK)
        return 0;
    ptcal_mat3_mul(x->K0, R, t9);
    ptcal_mat3_mul(t9, ki, h);
    for (int i = 0; i < 9; i++)
        h[i] /= h[8];
    return 1;
}

/* The pairs that failed, aligned once more from a rotation guess (their
 * thumbnails' shift through the start's K): the number that now align, or
 * -1 after printing an error. */
static int realign_failed(const frames_run *x, frame_graph *g)
{
    aligner al;
    int opened = 0, got = 0;
    for (int k = 0; k < g->ne; k++) {
        graph_edge *e = &g->e[k];
        ptcal_real guess[9];
        if (!e->tried || e->st == PTCAL_OK || !rotation_guess(x, e->a, e->b, guess))
            continue;
        if (!opened && aligner_open(x, &al) != 0)
            return -1;
        opened = 1;
        const ptcal_status st = align_guessed(x, &al, e->a, e->b, guess, e->h, &e->q);
        if (st == PTCAL_OK) {
            e->st = st;
            e->used = 1;
            e->reason = NULL;
            got++;
        }
    }
    if (opened)
        free(al.work);
    if (got)
        graph_build(g, 0);
    return got;
}

/* The frames the solve takes: the largest component (today's refinement
 * takes one, with its root as the fixed reference), numbered from its
 * root; the others left out with the reason. */
static void choose_component(frames_run *x)
{
    frame_links *ln = &x->ln;
    const frame_graph *g = &ln->g;
    ln->ref = g->root[0];
    x->nf = 0;
    x->fmap[x->nf++] = ln->ref;
    for (int i = 0; i < g->n; i++) {
        ln->used[i] = g->comp[i] == 0;
        ln->via[i] = ln->used[i] && i != ln->ref ? g->parent[i] : -1;
        ln->why[i] = NULL;
        if (ln->used[i] && i != ln->ref)
            x->fmap[x->nf++] = i;
        if (ln->used[i])
            continue;
        if (g->csize[g->comp[i]] > 1) {
            ln->why[i] = "in another component: no verified pair links it to the reference's";
            continue;
        }
        /* alone: why its pair with the reference (else its first) failed */
        int k = graph_find(g, i, ln->ref);
        for (int j = 0; j < g->ne && (k < 0 || !g->e[k].tried); j++)
            if ((g->e[j].a == i || g->e[j].b == i) && g->e[j].tried)
                k = j;
        ln->why[i] = k >= 0 && g->e[k].reason ? g->e[k].reason : "no pair with it aligned";
    }
    /* every frame's rotation from its component's root under K0 */
    ptcal_real(*R)[9] = x->rot;
    for (int i = 0; i < g->n; i++) {
        ptcal_motion *m = &x->mot[i];
        memset(m, 0, sizeof *m);
        if (graph_rotation(x->K0, g->g[i], R[i], &m->rotation_error) != 0) {
            m->status = PTCAL_ERR_SINGULAR;
            ptcal_mat3_identity(R[i]);
            continue;
        }
        graph_axis_angle(R[i], m->axis, &m->angle);
    }
    renumber(x);
}

/* The refinement's numbering of the used frames (the root first), its
 * names and start homographies: K0 R K0^-1 of the rotations made
 * orthonormal here, so that the refinement's own projection onto the
 * rotations starts from an exact one however far the frame turned
 * under a K0 that is only near. */
static void renumber(frames_run *x)
{
    ptcal_real ki[9];
    if (ptcal_mat3_inverse(x->K0, ki) != PTCAL_OK)
        ptcal_mat3_identity(ki); /* cannot happen: K0 has f > 0 */
    for (int k = 0; k < x->nf; k++) {
        const int i = x->fmap[k];
        x->fidx[i] = k;
        memcpy(x->fname[k], x->s.name[i], sizeof x->fname[0]);
        if (k > 0) {
            ptcal_real t[9];
            ptcal_mat3_mul(x->K0, x->rot[i], t);
            ptcal_mat3_mul(t, ki, x->fh[k - 1]);
        }
    }
}

/* A frame the refinement takes needs this many tracked patches. */
#define MIN_FRAME_MATCHES 8

/* Leave out the frames with fewer than MIN_FRAME_MATCHES patches tracked
 * and those the patches do not tie to the reference, renumbering the
 * rest and their matches (m, *nm). */
static void prune_frames(frames_run *x, ptcal_match *m, int *nm)
{
    for (;;) {
        int cnt[MAXF] = {0}, p[MAXF], keep[MAXF], nidx[MAXF], drop = 0;
        for (int k = 0; k < x->nf; k++)
            p[k] = k;
        for (int i = 0; i < *nm; i++) {
            cnt[m[i].a]++;
            cnt[m[i].b]++;
        }
        for (int i = 0; i < *nm; i++) {
            if (cnt[m[i].a] < MIN_FRAME_MATCHES || cnt[m[i].b] < MIN_FRAME_MATCHES)
                continue;
            int ra = m[i].a, rb = m[i].b;
            while (p[ra] != ra)
                ra = p[ra];
            while (p[rb] != rb)
                rb = p[rb];
            p[ra < rb ? rb : ra] = ra < rb ? ra : rb;
        }
        for (int k = 0; k < x->nf; k++) {
            int r = k;
            while (p[r] != r)
                r = p[r];
            keep[k] = k == 0 || (cnt[k] >= MIN_FRAME_MATCHES && r == 0);
            drop += !keep[k];
        }
        if (!drop)
            return;
        int nf = 0;
        for (int k = 0; k < x->nf; k++) {
            const int i = x->fmap[k];
            nidx[k] = keep[k] ? nf : -1;
            if (keep[k]) {
                x->fmap[nf++] = i;
                continue;
            }
            x->ln.used[i] = 0;
            x->ln.via[i] = -1;
            x->ln.why[i] = "too few patches tracked";
        }
        int n = 0;
        for (int i = 0; i < *nm; i++)
            if (keep[m[i].a] && keep[m[i].b]) {
                m[n] = m[i];
                m[n].a = nidx[m[i].a];
                m[n].b = nidx[m[i].b];
                n++;
            }
        *nm = n;
        x->nf = nf;
        renumber(x);
    }
}

static int retry_square(ptcal_status st)
{
    return st == PTCAL_ERR_ONE_AXIS || st == PTCAL_ERR_NOT_POSDEF || st == PTCAL_ERR_FRAMES || st == PTCAL_ERR_SINGULAR;
}

/* The solve step: the start (linear K or focal estimates), the pairs it
 * predicts aligned and the start again, then (not --linear) patches
 * tracked over every verified pair of the component solved and K, the
 * lens and the rotations refined from them, with square pixels assumed
 * where the motion cannot tell fx from fy.  0, or 1 after printing the
 * error. */
static int frames_solve(frames_run *x)
{
    frame_graph *g = &x->ln.g;
    if (g->csize[0] < 2) {
        const int k = graph_find(g, 0, 1);
        fprintf(stderr, "ptcal: no frame could be linked to %s (frame %s: %s)\n", x->s.name[0], x->s.name[1],
                k >= 0 && g->e[k].reason ? g->e[k].reason : "not aligned");
        return 1;
    }
    if (solve_start(x) != 0)
        return 1;
    const int again = x->linear ? 0 : realign_failed(x, g);
    if (again < 0)
        return 1;
    const int more = x->linear ? 0 : link_predicted(x, g);
    if (more < 0 || ((more > 0 || again > 0) && solve_start(x) != 0))
        return 1;
    choose_component(x);
    if (x->linear)
        return 0;
    frame_view fv[MAXF];
    for (int k = 0; k < x->nf; k++)
        fv[k] = view_of(&x->img[x->fmap[k]]);
    static track_edge te[GRAPH_MAX_EDGES];
    int ne = 0;
    for (int k = 0; k < g->ne; k++) {
        const graph_edge *e = &g->e[k];
        if (!e->used || !x->ln.used[e->a] || !x->ln.used[e->b])
            continue;
        const int a = x->fidx[e->a], b = x->fidx[e->b];
        if (a < b) {
            te[ne] = (track_edge){a, b, {0}};
            memcpy(te[ne].h, e->h, sizeof te[ne].h);
        } else {
            te[ne] = (track_edge){b, a, {0}};
            if (ptcal_mat3_inverse(e->h, te[ne].h) != PTCAL_OK)
                continue;
        }
        ne++;
    }
    ptcal_match *m = NULL;
    if (track_edges(fv, te, ne, &m, &x->nmatch, NULL) != PTCAL_OK) {
        free(m);
        return 1;
    }
    prune_frames(x, m, &x->nmatch);
    if (x->nf < 2) {
        fprintf(stderr, "ptcal: refining: no patches tracked from %s (%d matches)\n", x->fname[0], x->nmatch);
        free(m);
        return 1;
    }
    unsigned cons = x->co.constraints;
    if ((x->spread < SPREAD_MIN_DEG * M_PI / 180 || x->nf < 3) && !(cons & PTCAL_SQUARE_PIXEL)) {
        cons |= PTCAL_SQUARE_PIXEL;
        assume(x, "square pixels");
    }
    x->ro.width = x->co.width;
    x->ro.height = x->co.height;
    char title[400];
    snprintf(title, sizeof title, "ptcal frames: %d frames from %s", x->nf, x->fname[0]);
    ptcal_status st;
    for (;;) {
        x->ro.constraints = cons;
        st = refine_matches(fv, x->nf, m, x->nmatch, x->fh[0], x->K0, &x->ro, &x->rr, title, x->report);
        if (!retry_square(st) || (cons & PTCAL_SQUARE_PIXEL))
            break;
        cons |= PTCAL_SQUARE_PIXEL;
        assume(x, "square pixels");
    }
    free(m);
    if (st != PTCAL_OK && st != PTCAL_ERR_DEVICE)
        fprintf(stderr, "ptcal: refining from %d correspondences in %d frames: %s\n", x->nmatch, x->nf,
                ptcal_strerror(st));
    return st == PTCAL_OK ? 0 : 1;
}

/* Input frame i's entry of the "homographies" array. */
static void print_frame(json_out *j, const frames_run *x, int i)
{
    const frame_links *ln = &x->ln;
    const frame_graph *g = &ln->g;
    json_object_inline(j, NULL);
    json_str(j, "frame", x->s.name[i]);
    json_bool(j, "used", ln->used[i]);
    if (!ln->used[i])
        json_str(j, "reason", ln->why[i]);
    if (ln->via[i] >= 0 && ln->via[i] != ln->ref)
        json_str(j, "linked_through", x->s.name[ln->via[i]]);
    if (ln->used[i]) {
        const ptcal_real *h = g->g[i];
        const ptcal_align_quality *q = &g->e[g->pedge[i]].q;
        const ptcal_motion *m = &x->mot[i];
        double hd[9];
        for (int k = 0; k < 9; k++)
            hd[k] = (double)h[k] / (double)h[8]; /* h[8] = 1, as ever */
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
        if (!x->linear) {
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

/* The graph: every candidate pair, and the components (largest first). */
static void print_graph(json_out *j, const frames_run *x)
{
    const frame_graph *g = &x->ln.g;
    static const char *const from[] = {"order", "loop", "similar", "predicted", "strict"};
    json_array(j, "pairs");
    for (int k = 0; k < g->ne; k++) {
        const graph_edge *e = &g->e[k];
        const int used = e->used && x->ln.used[e->a] && x->ln.used[e->b];
        json_object_inline(j, NULL);
        json_str(j, "a", x->s.name[e->a]);
        json_str(j, "b", x->s.name[e->b]);
        json_bool(j, "used", used);
        char why[400];
        if (!used && !e->reason) { /* verified, but a frame of it is not solved: why not */
            const int f = x->ln.used[e->a] ? e->b : e->a;
            snprintf(why, sizeof why, "frame %s left out: %s", x->s.name[f], x->ln.why[f] ? x->ln.why[f] : "");
        }
        if (!used)
            json_str(j, "reason", e->reason ? e->reason : why);
        json_array_inline(j, "from");
        for (int b = 0; b < 5; b++)
            if (e->from & (1u << b))
                json_str(j, NULL, from[b]);
        json_end(j);
        if (e->st == PTCAL_OK && e->tried) {
            json_num_p(j, "overlap", (double)e->q.overlap, 4);
            json_num_p(j, "ncc", (double)e->q.ncc, 4);
        }
        json_end(j);
    }
    json_end(j);
    json_array(j, "components");
    for (int c = 0; c < g->ncomp; c++) {
        json_array_inline(j, NULL);
        for (int i = 0; i < g->n; i++)
            if (g->comp[i] == c)
                json_str(j, NULL, x->s.name[i]);
        json_end(j);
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
        if (x->lin_st == PTCAL_OK)
            json_linear(&j, NULL, (double)x->r.fx, (double)x->r.fy, (double)x->r.skew, (double)x->r.cx,
                        (double)x->r.cy);
        json_object_inline(&j, "start");
        json_str(&j, "source", x->start);
        json_num_p(&j, "fx", (double)x->K0[0], 10);
        json_num_p(&j, "fy", (double)x->K0[4], 10);
        json_num_p(&j, "cx", (double)x->K0[2], 10);
        json_num_p(&j, "cy", (double)x->K0[5], 10);
        json_end(&j);
        json_array_inline(&j, "assumed");
        for (int i = 0; i < x->nassumed; i++)
            json_str(&j, NULL, x->assumed[i]);
        json_end(&j);
    }
    if (x->lin_st != PTCAL_OK)
        json_str(&j, "linear_status", ptcal_strerror(x->lin_st));
    if (x->fmed_n > 0) {
        json_num_p(&j, "focal_median", x->fmed, 10);
        json_int(&j, "focal_median_pairs", x->fmed_n);
    }
    json_num_p(&j, "axis_spread_deg", x->spread * 180 / M_PI, 4);
    json_bool(&j, "refined", !linear);
    json_str(&j, "distortion_model", linear ? "none" : distortion_name(x->ro.distortion));
    double rre = (double)x->r.rms_rotation_error; /* of the linear K, as solve says ... */
    if (x->lin_st != PTCAL_OK) {                  /* ... or, without one, of the start's over the frames */
        double s2 = 0;
        int n = 0;
        for (int i = 0; i < x->s.n; i++)
            if (x->ln.used[i] && i != x->ln.ref) {
                s2 += (double)x->mot[i].rotation_error * (double)x->mot[i].rotation_error;
                n++;
            }
        rre = n ? sqrt(s2 / n) : 0;
    }
    json_num_p(&j, "rms_rotation_error", rre, 6);
    json_str(&j, "method", ptcal_method_name(x->lin_st == PTCAL_OK ? x->r.method : x->co.method));
    json_str(&j, "reference", x->s.name[x->ln.ref]);
    json_int(&j, "frames_used", x->nf);
    if (x->s.has_truth)
        print_truth(&j, &x->s);
    json_array(&j, "homographies");
    for (int i = 0; i < x->s.n; i++)
        if (i != x->ln.ref)
            print_frame(&j, x, i);
    json_end(&j);
    print_graph(&j, x);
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
