/* SPDX-License-Identifier: MIT */
/* Calibration files: the OpenCV and ROS YAML texts. */
#include "calfile.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lines.h"

static const char *distortion_name(ptcal_distortion d)
{
    return d == PTCAL_DISTORTION_NONE ? "none" : d == PTCAL_DISTORTION_K1 ? "k1" : "k1k2";
}

/* The ptcal_rig section (see calfile.h): its length, or -1. */
static int rig_section(char *buf, size_t cap, const ptcal_rig_result *r, const ptcal_rig_plan *p, const char *when)
{
    ptcal_rig_model m;
    double fov[3] = {NAN, NAN, NAN};
    if (ptcal_rig_model_from_result(&m, r) == PTCAL_OK) {
        ptcal_real h, v, d;
        if (ptcal_fov(&m, &h, &v, &d) == PTCAL_OK) {
            fov[0] = (double)h;
            fov[1] = (double)v;
            fov[2] = (double)d;
        }
    }
    /* a fov that cannot be computed is left out: .nan would not read back */
    char fovs[160] = "";
    if (isfinite(fov[0]))
        snprintf(fovs, sizeof fovs, "   fov_deg: { horizontal: %.6g, vertical: %.6g, diagonal: %.6g }\n", fov[0],
                 fov[1], fov[2]);
    const int n =
        snprintf(buf, cap,
                 "ptcal_rig:\n"
                 "   stacking: tilt_on_pan\n"
                 "   pan_axis: [ %.9g, %.9g, %.9g ]\n"
                 "   tilt_axis: [ %.9g, %.9g, %.9g ]\n"
                 "   pan_gain: %.9g\n"
                 "   tilt_gain: %.9g\n"
                 "   pan_zero: 0.\n"
                 "   tilt_zero: 0.\n"
                 "%s"
                 "   calibrated_utc: \"%s\"\n"
                 "   plan: { pan_deg: %.6g, tilt_deg: %.6g, both_directions: %d, settle_ms: %d, frames_per_pose: %d,\n"
                 "      track_points: %d, distortion: %s, method: %s, nominal_hfov_deg: %.6g }\n",
                 (double)r->pan_axis[0], (double)r->pan_axis[1], (double)r->pan_axis[2], (double)r->tilt_axis[0],
                 (double)r->tilt_axis[1], (double)r->tilt_axis[2], (double)r->pan_gain, (double)r->tilt_gain, fovs,
                 when ? when : "", (double)p->pan_deg, (double)p->tilt_deg, p->both_directions, p->settle_ms,
                 p->frames_per_pose, ptcal_rig_track_points(p, r->width, r->height), distortion_name(p->distortion),
                 ptcal_method_name(p->method), (double)p->nominal_hfov_deg);
    return n >= 0 && (size_t)n < cap ? n : -1;
}

int calfile_opencv(char *buf, size_t cap, const ptcal_rig_result *r, const char *method, const ptcal_rig_plan *plan,
                   const char *when)
{
    const ptcal_result *c = &r->calib;
    const ptcal_refine_result *f = &r->refine;
    char extra[1024] = "";
    if (r->refined)
        snprintf(extra, sizeof extra,
                 "reprojection_rms_px: %.6g\n"
                 "sigma: { fx: %.6g, fy: %.6g, skew: %.6g, cx: %.6g, cy: %.6g, k1: %.6g, k2: %.6g }\n"
                 "correspondences: %d\n"
                 "correspondences_kept: %d\n",
                 (double)f->rms_px, (double)f->sigma[PTCAL_P_FX], (double)f->sigma[PTCAL_P_FY],
                 (double)f->sigma[PTCAL_P_SKEW], (double)f->sigma[PTCAL_P_CX], (double)f->sigma[PTCAL_P_CY],
                 (double)f->sigma[PTCAL_P_K1], (double)f->sigma[PTCAL_P_K2], f->n, f->inliers);
    const int n = snprintf(buf, cap,
                           "%%YAML:1.0\n---\n"
                           "image_width: %d\n"
                           "image_height: %d\n"
                           "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                           "   data: [ %.10g, %.10g, %.10g, 0., %.10g, %.10g, 0., 0., 1. ]\n"
                           "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                           "   data: [ %.10g, %.10g, 0., 0., 0. ]\n"
                           "calibration_method: \"ptcal %s%s\"\n"
                           "%s"
                           "rms_rotation_error: %.6g\n"
                           "pan_servo_gain: %.6g\n"
                           "tilt_servo_gain: %.6g\n"
                           "pan_axis: [ %.6g, %.6g, %.6g ]\n"
                           "tilt_axis: [ %.6g, %.6g, %.6g ]\n",
                           r->width, r->height, (double)r->fx, (double)r->skew, (double)r->cx, (double)r->fy,
                           (double)r->cy, (double)r->k1, (double)r->k2, method, r->refined ? ", refined" : "", extra,
                           (double)c->rms_rotation_error, (double)r->pan_gain, (double)r->tilt_gain,
                           (double)r->pan_axis[0], (double)r->pan_axis[1], (double)r->pan_axis[2],
                           (double)r->tilt_axis[0], (double)r->tilt_axis[1], (double)r->tilt_axis[2]);
    if (n < 0 || (size_t)n >= cap)
        return -1;
    if (!plan)
        return n;
    const int m = rig_section(buf + n, cap - (size_t)n, r, plan, when);
    return m < 0 ? -1 : n + m;
}

int calfile_ros(char *buf, size_t cap, const ptcal_rig_result *r, const char *camera_name)
{
    const int n = snprintf(
        buf, cap,
        "image_width: %d\n"
        "image_height: %d\n"
        "camera_name: %s\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [%.10g, %.10g, %.10g, 0, %.10g, %.10g, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [%.10g, %.10g, 0, 0, 0]\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
        "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [%.10g, %.10g, %.10g, 0, 0, %.10g, %.10g, 0, 0, 0, 1, 0]\n",
        r->width, r->height, camera_name, (double)r->fx, (double)r->skew, (double)r->cx, (double)r->fy, (double)r->cy,
        (double)r->k1, (double)r->k2, (double)r->fx, (double)r->skew, (double)r->cx, (double)r->fy, (double)r->cy);
    return n >= 0 && (size_t)n < cap ? n : -1;
}

/* ---- reading a calibration back ---- */

/* up to max numbers of a "[ a, b, ... ]" list from s (may span lines:
 * s runs to the end of the file); the count, or -1 without a ']' */
static int parse_list(const char *s, double *v, int max)
{
    const char *p = strchr(s, '[');
    if (!p)
        return -1;
    p++;
    int n = 0;
    for (;;) {
        while (*p && (isspace((unsigned char)*p) || *p == ','))
            p++;
        if (*p == ']')
            return n;
        char *end;
        errno = 0;
        const double x = strtod(p, &end);
        if (end == p || errno || !isfinite(x) || n >= max)
            return -1;
        v[n++] = x;
        p = end;
    }
}

/* the number after "key:" on this line, or 0 when there is none */
static int parse_value(const char *s, double *v)
{
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    while (*end == ' ' || *end == '\t' || *end == '\r')
        end++;
    return end != s && !errno && isfinite(*v) && (*end == '\n' || *end == '\0' || *end == '#');
}

int calfile_read_model(const char *path, ptcal_rig_model *m, char *err, size_t errcap)
{
    int notreg;
    FILE *f = open_regular(path, &notreg); /* a FIFO must not block */
    if (!f) {
        snprintf(err, errcap, "cannot read %s: %s", path,
                 notreg ? "not a regular file (a FIFO, device or directory)" : strerror(errno));
        return -1;
    }
    enum { CAP = 1 << 20 };
    char *text = malloc(CAP + 1);
    size_t len = text ? fread(text, 1, CAP, f) : 0;
    const int bad = !text || ferror(f) || (len == CAP && fgetc(f) != EOF);
    fclose(f);
    if (bad) {
        snprintf(err, errcap, "cannot read %s: %s", path, text ? "larger than 1 MiB or unreadable" : "out of memory");
        free(text);
        return -1;
    }
    text[len] = '\0';
    const char *nul = memchr(text, 0, len);
    if (nul) {
        int line = 1;
        for (const char *p = text; p < nul; p++)
            line += *p == '\n';
        snprintf(err, errcap, "%s:%d: a NUL byte in the line", path, line);
        free(text);
        return -1;
    }
    double K[9], dist[14] = {0}, w = 0, h = 0, pa[3] = {0, 1, 0}, ta[3] = {1, 0, 0}, gp = 1, gt = 1, z[2] = {0, 0};
    double lim[4] = {0, 0, 0, 0};
    int nk = 0, nd = 0, stacking = PTCAL_TILT_ON_PAN, rig_pa = 0, rig_ta = 0, rig_gp = 0, rig_gt = 0;
    const char *reason = NULL;
    char top[64] = "";
    for (char *line = text; *line && !reason;) {
        char *next = strchr(line, '\n');
        next = next ? next + 1 : line + strlen(line);
        const int indent = (int)strspn(line, " ");
        char *key = line + indent, *colon = strchr(key, ':');
        const int in_line = colon && colon < next && *key != '#' && *key != '%' && *key != '-';
        if (in_line) {
            const size_t kl = (size_t)(colon - key);
            char k[64];
            if (kl >= sizeof k) {
                line = next;
                continue;
            }
            memcpy(k, key, kl);
            k[kl] = '\0';
            const char *val = colon + 1;
            while (*val == ' ')
                val++;
            const int rig = indent > 0 && !strcmp(top, "ptcal_rig");
            double x;
            if (indent == 0)
                snprintf(top, sizeof top, "%s", k);
            if (indent > 0 && !strcmp(k, "data") && !strcmp(top, "camera_matrix")) {
                if ((nk = parse_list(val, K, 9)) != 9)
                    reason = "camera_matrix: expected 9 numbers";
            } else if (indent > 0 && !strcmp(k, "data") && !strcmp(top, "distortion_coefficients")) {
                if ((nd = parse_list(val, dist, 14)) < 2)
                    reason = "distortion_coefficients: expected at least k1 k2";
            } else if (indent == 0 && (!strcmp(k, "image_width") || !strcmp(k, "image_height"))) {
                if (!parse_value(val, &x) || x < 0 || x > PTCAL_FRAME_SIDE_MAX || x != (int)x)
                    reason = "image_width / image_height: expected a frame size";
                else
                    *(k[6] == 'w' ? &w : &h) = x;
            } else if ((rig || indent == 0) && (!strcmp(k, "pan_axis") || !strcmp(k, "tilt_axis"))) {
                const int pan = k[0] == 'p';
                if ((rig || !(pan ? rig_pa : rig_ta)) && parse_list(val, pan ? pa : ta, 3) != 3)
                    reason = "pan_axis / tilt_axis: expected 3 numbers";
                if (rig)
                    *(pan ? &rig_pa : &rig_ta) = 1;
            } else if ((rig && (!strcmp(k, "pan_gain") || !strcmp(k, "tilt_gain"))) ||
                       (indent == 0 && (!strcmp(k, "pan_servo_gain") || !strcmp(k, "tilt_servo_gain")))) {
                const int pan = k[0] == 'p';
                if (rig || !(pan ? rig_gp : rig_gt)) {
                    if (!parse_value(val, pan ? &gp : &gt))
                        reason = "pan_gain / tilt_gain: expected a number";
                }
                if (rig)
                    *(pan ? &rig_gp : &rig_gt) = 1;
            } else if (rig && (!strcmp(k, "pan_zero") || !strcmp(k, "tilt_zero"))) {
                if (!parse_value(val, &z[k[0] == 't']))
                    reason = "pan_zero / tilt_zero: expected a number";
            } else if (rig && (!strcmp(k, "pan_min") || !strcmp(k, "pan_max") || !strcmp(k, "tilt_min") ||
                               !strcmp(k, "tilt_max"))) {
                if (!parse_value(val, &lim[(k[0] == 't') * 2 + (strstr(k, "max") != NULL)]))
                    reason = "pan_min / pan_max / tilt_min / tilt_max: expected a number";
            } else if (rig && !strcmp(k, "stacking")) {
                if (!strncmp(val, "tilt_on_pan", 11))
                    stacking = PTCAL_TILT_ON_PAN;
                else if (!strncmp(val, "pan_on_tilt", 11))
                    stacking = PTCAL_PAN_ON_TILT;
                else
                    reason = "stacking: expected tilt_on_pan or pan_on_tilt";
            }
        }
        line = next;
    }
    free(text);
    if (!reason && nk != 9)
        reason = "no camera_matrix";
    /* the model is OpenCV's k1 k2 only: p1 p2 k3 (and beyond) must be 0 */
    for (int i = 2; !reason && i < nd; i++)
        if (dist[i] != 0)
            reason = "distortion beyond k1 k2 (p1 p2 k3 ...) is not modelled";
    if (reason) {
        snprintf(err, errcap, "%s: %s", path, reason);
        return -1;
    }
    ptcal_rig_model t;
    ptcal_rig_model_init(&t, (ptcal_real)K[0], (ptcal_real)K[4], (ptcal_real)K[2], (ptcal_real)K[5], (int)w, (int)h);
    for (int i = 0; i < 9; i++)
        t.K[i] = (ptcal_real)K[i];
    t.k1 = (ptcal_real)dist[0];
    t.k2 = (ptcal_real)dist[1];
    for (int i = 0; i < 3; i++) {
        t.pan_axis[i] = (ptcal_real)pa[i];
        t.tilt_axis[i] = (ptcal_real)ta[i];
    }
    t.pan_gain = (ptcal_real)gp;
    t.tilt_gain = (ptcal_real)gt;
    t.pan_zero = (ptcal_real)z[0];
    t.tilt_zero = (ptcal_real)z[1];
    t.pan_min = (ptcal_real)lim[0];
    t.pan_max = (ptcal_real)lim[1];
    t.tilt_min = (ptcal_real)lim[2];
    t.tilt_max = (ptcal_real)lim[3];
    t.stacking = stacking;
    const ptcal_status st = ptcal_rig_model_check(&t);
    if (st != PTCAL_OK) {
        snprintf(err, errcap, "%s: not a rig model: %s", path, ptcal_strerror(st));
        return -1;
    }
    *m = t;
    return 0;
}
