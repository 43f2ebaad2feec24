/* SPDX-License-Identifier: MIT */
/*
 * ptcal align A.pgm B.pgm: the homography from A's pixels to B's by direct
 * alignment, with its quality report, as JSON; --overlay writes a
 * checkerboard of A and B warped into A's frame, to judge it by eye.
 */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cmds.h"
#include "image.h"
#include "pgm.h"
#include "ptcal/ptcal.h"
#include "atomic.h"
#include "json.h"
#include "opts.h"

static void align_usage(FILE *f)
{
    fprintf(f, "usage: ptcal align [options] A.pgm B.pgm\n"
               "  --initial h0,...,h8   initial H (A -> B, row-major), e.g. from the commanded rotation\n"
               "  --overlay OUT.pgm     write A and the aligned B as a 32 px checkerboard\n"
               "  --levels N            pyramid levels (default automatic)\n"
               "  --max-points N        template pixels at the finest level (default 10000)\n"
               "  --search R            coarse search radius, top-level pixels (default 12, 6 with\n"
               "                        --initial; 0 = none)\n"
               "  --no-photometric      no gain, bias, tone or vignetting model\n");
}

static int parse_int(const char *s, int lo, int hi, int *out)
{
    char *end;
    errno = 0;
    long v = s ? strtol(s, &end, 10) : 0;
    if (!s || *end || errno || v < lo || v > hi)
        return 0;
    *out = (int)v;
    return 1;
}

static unsigned char bilinear(const unsigned char *g, int w, int h, double x, double y)
{
    if (!(x >= 0 && y >= 0 && x < w - 1 && y < h - 1))
        return 0;
    int ix = (int)x, iy = (int)y;
    double fx = x - ix, fy = y - iy;
    const unsigned char *p = g + (size_t)iy * w + ix;
    double v = (p[0] * (1 - fx) + p[1] * fx) * (1 - fy) + (p[w] * (1 - fx) + p[w + 1] * fx) * fy;
    return (unsigned char)(v + 0.5);
}

/* The overlay as a PGM, written atomically (whole or not at all). */
static int write_overlay(const char *path, const pgm_image *a, const pgm_image *b, const ptcal_real hr[9], char *err,
                         size_t errlen)
{
    char head[64];
    const int hl = snprintf(head, sizeof head, "P5\n%d %d\n255\n", a->width, a->height);
    unsigned char *file = malloc((size_t)hl + (size_t)a->width * a->height);
    if (!file) {
        snprintf(err, errlen, "cannot write %s: out of memory", path);
        return -1;
    }
    memcpy(file, head, (size_t)hl);
    unsigned char *o = file + hl;
    double h[9];
    for (int i = 0; i < 9; i++)
        h[i] = hr[i];
    for (int y = 0; y < a->height; y++)
        for (int x = 0; x < a->width; x++) {
            unsigned char v;
            if (((x / 32) + (y / 32)) & 1) {
                v = a->gray8[(size_t)y * a->width + x];
            } else {
                double z = h[6] * x + h[7] * y + h[8];
                v = z > 0 ? bilinear(b->gray8, b->width, b->height, (h[0] * x + h[1] * y + h[2]) / z,
                                     (h[3] * x + h[4] * y + h[5]) / z)
                          : 0;
            }
            o[(size_t)y * a->width + x] = v;
        }
    const char *const paths[1] = {path};
    const void *const data[1] = {file};
    const size_t sizes[1] = {(size_t)hl + (size_t)a->width * a->height};
    const int r = atomic_write(1, paths, data, sizes, err, errlen);
    free(file);
    return r;
}

int cmd_align(int argc, char **argv)
{
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    const char *files[2] = {NULL, NULL}, *overlay = NULL;
    ptcal_real init[9];
    static const struct option table[] = {
        {"help", no_argument, NULL, 0},
        {"initial", required_argument, NULL, 0},
        {"overlay", required_argument, NULL, 0},
        {"levels", required_argument, NULL, 0},
        {"max-points", required_argument, NULL, 0},
        {"search", required_argument, NULL, 0},
        {"no-photometric", no_argument, NULL, 0},
        {NULL, 0, NULL, 0},
    };
    cli_opts it;
    cli_opts_init(&it, "align", argc, argv, table);
    const char *opt, *val;
    int got;
    while ((got = cli_opts_next(&it, &opt, &val)) > 0) {
        if (!strcmp(opt, "-h") || !strcmp(opt, "--help")) {
            align_usage(stdout);
            return 0;
        } else if (!strcmp(opt, "--initial")) {
            int k = 0;
            const char *p = val;
            char *end;
            while (p && k < 9) {
                double v = strtod(p, &end);
                if (end == p || !isfinite(v))
                    break;
                init[k++] = (ptcal_real)v;
                p = *end == ',' ? end + 1 : (*end ? NULL : end);
                if (p && !*p)
                    break;
            }
            if (k != 9 || (p && *p)) {
                fprintf(stderr, "ptcal: --initial: expected 9 comma-separated numbers\n");
                return 2;
            }
            o.initial = init;
        } else if (!strcmp(opt, "--overlay")) {
            if (!val) {
                fprintf(stderr, "ptcal: --overlay: expected an output file\n");
                return 2;
            }
            overlay = val;
        } else if (!strcmp(opt, "--levels")) {
            if (!parse_int(val, 1, PTCAL_ALIGN_MAX_LEVELS, &o.levels)) {
                fprintf(stderr, "ptcal: --levels: expected 1..%d\n", PTCAL_ALIGN_MAX_LEVELS);
                return 2;
            }
        } else if (!strcmp(opt, "--max-points")) {
            if (!parse_int(val, 100, 1000000, &o.max_points)) {
                fprintf(stderr, "ptcal: --max-points: expected 100..1000000\n");
                return 2;
            }
        } else if (!strcmp(opt, "--search")) {
            if (!parse_int(val, 0, 64, &o.search)) {
                fprintf(stderr, "ptcal: --search: expected 0..64\n");
                return 2;
            }
        } else if (!strcmp(opt, "--no-photometric")) {
            o.photometric = 0;
        }
    }
    if (got < 0)
        return 2;
    if (it.npos != 2) {
        fprintf(stderr, "ptcal: align: expected exactly two images (see ptcal align --help)\n");
        return 2;
    }
    files[0] = it.pos[0];
    files[1] = it.pos[1];
    pgm_image img[2];
    char err[256];
    for (int k = 0; k < 2; k++)
        if (image_read(files[k], &img[k], err, sizeof err) != 0) {
            fprintf(stderr, "ptcal: %s: %s\n", files[k], err);
            if (k == 1)
                pgm_free(&img[0]);
            return 1;
        }
    int rc = 1;
    void *work = NULL;
    if (img[0].width != img[1].width || img[0].height != img[1].height) {
        fprintf(stderr, "ptcal: %s is %dx%d but %s is %dx%d\n", files[0], img[0].width, img[0].height, files[1],
                img[1].width, img[1].height);
        goto out;
    }
    size_t need = ptcal_align_workspace_size(img[0].width, img[0].height, o.max_points);
    if (need == 0) {
        fprintf(stderr, "ptcal: %s: image too small to align (%dx%d)\n", files[0], img[0].width, img[0].height);
        goto out;
    }
    work = malloc(need);
    if (!work) {
        fprintf(stderr, "ptcal: out of memory\n");
        goto out;
    }
    ptcal_image a = {img[0].width, img[0].height, img[0].width, img[0].gray8};
    ptcal_image b = {img[1].width, img[1].height, img[1].width, img[1].gray8};
    ptcal_real h[9];
    ptcal_align_quality q;
    int st = ptcal_align(&a, &b, &o, work, need, h, &q);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: aligning %s to %s: %s\n", files[0], files[1], ptcal_strerror(st));
        goto out;
    }
    char werr[PATH_MAX + 128];
    if (overlay && write_overlay(overlay, &img[0], &img[1], h, werr, sizeof werr) != 0) {
        fprintf(stderr, "ptcal: align: %s\n", werr);
        goto out;
    }
    json_out j;
    json_begin(&j, stdout);
    json_object(&j, NULL);
    json_int(&j, "width", a.width);
    json_int(&j, "height", a.height);
    double hd[9];
    for (int k = 0; k < 9; k++)
        hd[k] = (double)h[k];
    json_nums(&j, "H", hd, 9, 12);
    json_object_inline(&j, "quality");
    json_num_p(&j, "rms", (double)q.rms, 6);
    json_num_p(&j, "overlap", (double)q.overlap, 6);
    json_int(&j, "points", q.points);
    json_int(&j, "inliers", q.inliers);
    json_int(&j, "iterations", q.iterations);
    json_int(&j, "levels", q.levels);
    json_num_p(&j, "gain", (double)q.gain, 6);
    json_num_p(&j, "bias", (double)q.bias, 6);
    json_num_p(&j, "corner_sigma", (double)q.corner_sigma, 6);
    json_num_p(&j, "ncc", (double)q.ncc, 4);
    json_str(&j, "path", q.path ? "features" : "direct");
    json_int(&j, "feature_matches", q.feature_matches);
    json_int(&j, "feature_inliers", q.feature_inliers);
    json_end(&j);
    json_int(&j, "workspace_bytes", (long long)need);
    if (overlay)
        json_str(&j, "overlay", overlay);
    json_end(&j);
    rc = 0;
out:
    free(work);
    pgm_free(&img[0]);
    pgm_free(&img[1]);
    return rc;
}
