/* SPDX-License-Identifier: MIT */
/* Calibration files: the OpenCV and ROS YAML texts. */
#include "calfile.h"

#include <stdio.h>

int calfile_opencv(char *buf, size_t cap, const ptcal_rig_result *r, const char *method)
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
             r->width, r->height, (double)r->fx, (double)r->skew, (double)r->cx, (double)r->fy, (double)r->cy,
             (double)r->k1, (double)r->k2, method, r->refined ? ", refined" : "", extra,
             (double)c->rms_rotation_error, (double)r->pan_gain, (double)r->tilt_gain, (double)r->pan_axis[0],
             (double)r->pan_axis[1], (double)r->pan_axis[2], (double)r->tilt_axis[0], (double)r->tilt_axis[1],
             (double)r->tilt_axis[2]);
    return n >= 0 && (size_t)n < cap ? n : -1;
}

int calfile_ros(char *buf, size_t cap, const ptcal_rig_result *r, const char *camera_name)
{
    const int n = snprintf(buf, cap,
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
    return n >= 0 && (size_t)n < cap ? n : -1;
}
