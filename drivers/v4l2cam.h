/* SPDX-License-Identifier: MIT */
/*
 * V4L2 camera (libv4l2) behind ptcal_camera_ops.  Frames are grey: the
 * camera's GREY format when it lists one, else libv4lconvert's YUV420 whose
 * Y plane is the grey image.  grab() hands out the mmap'ed buffer in place
 * (valid until the next grab or stop).  Statuses: PTCAL_ERR_NO_DEVICE (no
 * such device, unplugged: ENODEV), PTCAL_ERR_TIMEOUT (no frame in time),
 * PTCAL_ERR_DEVICE (not a capture/streaming device, format refused, EIO
 * that persists through a restart of streaming, short buffers).  Three EIO
 * in a row restart streaming (STREAMOFF, requeue, STREAMON) once.  Buffers flagged V4L2_BUF_FLAG_ERROR
 * are requeued and skipped; gaps in the sequence numbers count as dropped.
 */
#ifndef PTCAL_V4L2CAM_H
#define PTCAL_V4L2CAM_H

#include <stddef.h>

#include "ptcal/rig.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PTCAL_V4L2_BUFFERS 4
#define PTCAL_V4L2_SAVED 8

typedef struct ptcal_v4l2 {
    const char *path;
    int want_width, want_height;
    int fd, width, height, stride;
    struct {
        void *start;
        size_t length;
    } buf[PTCAL_V4L2_BUFFERS];
    int nbuf, held;
    long last_seq, dropped, flagged, restarts;
    struct {
        unsigned id;
        int value;
    } saved[PTCAL_V4L2_SAVED];
    int nsaved;
} ptcal_v4l2;

typedef struct ptcal_v4l2_config {
    const char *path;  /* /dev/videoN; kept, not copied */
    int width, height; /* wanted; the driver may choose another size */
} ptcal_v4l2_config;

/* Open the device, check it captures and streams, and set the grey format
 * (controls can be set from here on, before streaming starts).  The size
 * the driver chose is in c->width, c->height.  PTCAL_ERR_ARG for a NULL
 * path or a size below 16 x 16. */
ptcal_status ptcal_v4l2_open(const ptcal_v4l2_config *cfg, ptcal_v4l2 *c);
/* Restore any control still changed, and close. */
ptcal_status ptcal_v4l2_close(ptcal_v4l2 *c);

/* The camera ops (lock_exposure, start, grab, stop; the device's open and
 * close are the two functions above); the context is an open ptcal_v4l2. */
extern const ptcal_camera_ops ptcal_v4l2_camera_ops;

#ifdef __cplusplus
}
#endif

#endif
