/* SPDX-License-Identifier: MIT */
/* "harness:SOCKET" camera port: frames from a rig emulator over a Unix
 * socket (send 'G', receive one P5 PGM).  Host code. */
#ifndef PTCAL_HOST_HARNESS_CAM_H
#define PTCAL_HOST_HARNESS_CAM_H

#include "ptcal/ptcal.h"

typedef struct harness_cam {
    char path[108];
    int fd;
    int width, height;
    unsigned char *frame;
    unsigned char *buf;
    size_t cap;
} harness_cam;

/* Prepare (the connection is made by start).  PTCAL_ERR_ARG for a path
 * longer than a Unix socket address holds. */
ptcal_status harness_cam_open(const char *socket_path, harness_cam *c);
/* Context: a harness_cam. */
extern const ptcal_camera_ops harness_cam_ops;

#endif
