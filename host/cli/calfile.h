/* SPDX-License-Identifier: MIT */
/* Calibration files: the texts of OpenCV FileStorage YAML and ROS
 * camera_info YAML (atomic.h writes them, both or neither). */
#ifndef PTCAL_HOST_CALFILE_H
#define PTCAL_HOST_CALFILE_H

#include <stddef.h>

#include "ptcal/ptcal.h"

#define CALFILE_MAX 4096 /* bytes either text needs at most */

/* The text into buf (cap bytes): its length, or -1 when it does not fit.
 * With plan (not NULL) the OpenCV text ends with the ptcal_rig section:
 * what aiming needs (ptcal point, ptcal fov, ptcal.load): the axes, gains,
 * zeros and stacking of include/ptcal/point.h, the field of view, the
 * calibration's time (when, UTC, ISO 8601) and the plan used.  OpenCV's
 * FileStorage reads it as a nested map; every key outside it is as before. */
int calfile_opencv(char *buf, size_t cap, const ptcal_rig_result *r, const char *method, const ptcal_rig_plan *plan,
                   const char *when);

/* Read an OpenCV FileStorage YAML calibration (ptcal rig's, or OpenCV's
 * own camera_matrix / distortion_coefficients / image_width /
 * image_height) into an aiming model.  The ptcal_rig section, where
 * there, gives the axes, gains, zeros, stacking and limits
 * (pan_min/pan_max/tilt_min/tilt_max); without it the top-level pan_axis,
 * tilt_axis, pan_servo_gain, tilt_servo_gain, else the nominal axes (+y,
 * +x) and gains 1.  0, or -1 with a one-line reason in err (unreadable,
 * no camera_matrix, distortion beyond k1 k2, not a model). */
int calfile_read_model(const char *path, ptcal_rig_model *m, char *err, size_t errcap);
int calfile_ros(char *buf, size_t cap, const ptcal_rig_result *r, const char *camera_name);

#endif
