/* SPDX-License-Identifier: MIT */
/* "replay:DIR" port: a recorded sequence served by the commanded pose, so
 * that the startup routine runs on recorded data.  The camera and both axes
 * share one replay context.  Host code (reads files, allocates). */
#ifndef PTCAL_PORTS_REPLAY_H
#define PTCAL_PORTS_REPLAY_H

#include "image.h"
#include "pgm.h"
#include "ptcal/ptcal.h"

#define REPLAY_MAX 16

typedef struct replay {
    int n;
    double pan[REPLAY_MAX], tilt[REPLAY_MAX];
    pgm_image img[REPLAY_MAX];
    double pan_cmd, tilt_cmd;
} replay;

/* Read DIR/manifest.txt and every frame with a commanded pose.
 * PTCAL_ERR_NO_DEVICE when there is no manifest, PTCAL_ERR_DEVICE for a
 * bad or empty one or an unreadable frame (nothing is kept then). */
ptcal_status replay_open(const char *dir, replay *r);
void replay_close(replay *r);
/* The whole rig (no clock: a replay needs no settle time). */
void replay_rig(replay *r, ptcal_rig *rig);

#endif
