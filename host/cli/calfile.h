/* SPDX-License-Identifier: MIT */
/* Calibration files: the texts of OpenCV FileStorage YAML and ROS
 * camera_info YAML (atomic.h writes them, both or neither). */
#ifndef PTCAL_HOST_CALFILE_H
#define PTCAL_HOST_CALFILE_H

#include <stddef.h>

#include "ptcal/ptcal.h"

#define CALFILE_MAX 4096 /* bytes either text needs at most */

/* The text into buf (cap bytes): its length, or -1 when it does not fit. */
int calfile_opencv(char *buf, size_t cap, const ptcal_rig_result *r, const char *method);
int calfile_ros(char *buf, size_t cap, const ptcal_rig_result *r, const char *camera_name);

#endif
