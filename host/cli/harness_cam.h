/* "harness:SOCKET" camera backend: frames from a rig emulator over a Unix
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

void harness_cam_ops(harness_cam *c, const char *socket_path, ptcal_camera_ops *ops);

#endif
