/* SPDX-License-Identifier: MIT */
/* Calibration files, written atomically. */
#include "calfile.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

/* fsync the directory holding path, so that the rename itself survives a
 * power cut (the file's data was synced before it). */
static int sync_dir(const char *path)
{
    const char *slash = strrchr(path, '/');
    char *dir = slash ? strndup(path, slash == path ? 1 : (size_t)(slash - path)) : strdup(".");
    if (!dir)
        return -1;
    const int fd = open(dir, O_RDONLY | O_DIRECTORY);
    free(dir);
    if (fd < 0) /* a directory we may write but not read: nothing to sync by */
        return 0;
    const int rc = fsync(fd);
    close(fd);
    return rc;
}

/* Write text to path through a temporary file in the same directory: the
 * file appears whole or not at all, with the mode the umask gives a new
 * file (0644 under the usual 022: the camera node reading it may run as
 * another user; mkstemp alone would leave it 0600). */
int calfile_write_text(const char *path, const char *text)
{
    size_t n = strlen(path);
    char *tmp = malloc(n + 16);
    if (!tmp)
        return -1;
    snprintf(tmp, n + 16, "%s.tmp.XXXXXX", path);
    int fd = mkstemp(tmp);
    if (fd < 0) {
        free(tmp);
        return -1;
    }
    const mode_t um = umask(0);
    umask(um);
    size_t len = strlen(text), off = 0;
    int ok = fchmod(fd, 0666 & ~um) == 0;
    while (ok && off < len) {
        ssize_t w = write(fd, text + off, len - off);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            ok = 0;
        else
            off += (size_t)w;
    }
    if (ok && fsync(fd) != 0)
        ok = 0;
    if (close(fd) != 0)
        ok = 0;
    if (ok && rename(tmp, path) != 0)
        ok = 0;
    if (ok && sync_dir(path) != 0)
        ok = 0; /* renamed, but not known to be durable: say so */
    int saved = errno;
    if (!ok)
        unlink(tmp);
    free(tmp);
    errno = saved;
    return ok ? 0 : -1;
}

int calfile_write_opencv(const char *path, const ptcal_rig_result *r, const char *method)
{
    char buf[4096];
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
    snprintf(buf, sizeof buf,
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
             r->width, r->height, (double)r->fx, (double)r->skew, (double)r->cx, (double)r->fy, (double)r->cy,
             (double)r->k1, (double)r->k2, method, r->refined ? ", refined" : "", extra,
             (double)c->rms_rotation_error, (double)r->pan_gain, (double)r->tilt_gain, (double)r->pan_axis[0],
             (double)r->pan_axis[1], (double)r->pan_axis[2], (double)r->tilt_axis[0], (double)r->tilt_axis[1],
             (double)r->tilt_axis[2]);
    return calfile_write_text(path, buf);
}

int calfile_write_ros(const char *path, const ptcal_rig_result *r, const char *camera_name)
{
    char buf[4096];
    snprintf(buf, sizeof buf,
             "image_width: %d\n"
             "image_height: %d\n"
             "camera_name: %s\n"
             "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [%.10g, %.10g, %.10g, 0, %.10g, %.10g, 0, 0, 1]\n"
             "distortion_model: plumb_bob\n"
             "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [%.10g, %.10g, 0, 0, 0]\n"
             "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
             "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [%.10g, %.10g, %.10g, 0, 0, %.10g, %.10g, 0, 0, 0, 1, 0]\n",
             r->width, r->height, camera_name, (double)r->fx, (double)r->skew, (double)r->cx, (double)r->fy,
             (double)r->cy, (double)r->k1, (double)r->k2, (double)r->fx, (double)r->skew, (double)r->cx,
             (double)r->fy, (double)r->cy);
    return calfile_write_text(path, buf);
}
