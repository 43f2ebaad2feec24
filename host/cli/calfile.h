/* SPDX-License-Identifier: MIT */
/* Calibration files: OpenCV FileStorage YAML and ROS camera_info YAML,
 * written atomically (temporary file in the same directory, fsync, rename),
 * so a failed run leaves the previous file as it was. */
#ifndef PTCAL_HOST_CALFILE_H
#define PTCAL_HOST_CALFILE_H

#include "ptcal/ptcal.h"

/* Returns 0, or -1 with errno set (the target is untouched). */
int calfile_write_opencv(const char *path, const ptcal_rig_result *r, const char *method);
int calfile_write_ros(const char *path, const ptcal_rig_result *r, const char *camera_name);

/* Any text, written atomically: 0, or -1 with errno set. */
int calfile_write_text(const char *path, const char *text);

#endif
