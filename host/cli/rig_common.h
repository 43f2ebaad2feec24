/* SPDX-License-Identifier: MIT */
/* Shared by ptcal rig and ptcal record: their options (command line and
 * --config files) and the backends behind the rig's ports.  Host code. */
#ifndef PTCAL_HOST_RIG_COMMON_H
#define PTCAL_HOST_RIG_COMMON_H

#include <stdio.h>

#include "harness_cam.h"
#include "maestro.h"
#include "pca9685.h"
#include "ptcal/ptcal.h"
#include "replay.h"
#include "simrig.h"
#include "stepper.h"
#include "v4l2cam.h"

typedef struct rig_cfg {
    const char *camera, *pan, *tilt, *out, *ros, *report;
    const char *camera_name; /* the ROS file's camera_name */
    ptcal_rig_plan plan;
    int quiet;
    simrig sim;
} rig_cfg;

typedef struct backends {
    ptcal_rig rig;
    harness_cam hcam;
    ptcal_v4l2 vcam;
    int vcam_open;
    char vpath[256];
    replay rp;
    ptcal_maestro ports[2];
    char port_path[2][256];
    int nports;
    ptcal_maestro_axis max[2];
    ptcal_i2c i2c[2];
    ptcal_pca9685 pca[2];
    ptcal_pca9685_axis pax[2];
    ptcal_stepper stp[2];
    int nstp;
    char gpio_names[2][4][64];
} backends;

/* rig_opts.c: the options (command line, then any --config file) into c,
 * from the defaults: 0; -1 after --help; 2 after printing a usage error. */
int rig_parse(int argc, char **argv, rig_cfg *c, int record);
/* rig_backends.c: rig_parse, then open the backends: 0; -1 after --help;
 * 1 or 2 after printing a device or usage error. */
int rig_setup(int argc, char **argv, rig_cfg *c, backends *b, int record);
int open_backends(backends *b, rig_cfg *c);
/* The two axes alone (the drivers' specs, not sim or replay), for ptcal
 * point --move: 0; 1 or 2 after printing a device or usage error (out
 * names what is left as it was in the messages). */
int open_axes(backends *b, const char *pan, const char *tilt, const char *out);
void close_backends(backends *b);
/* progress on stderr unless *(int *)user (quiet) */
int rig_progress(void *user, int step, int total, const char *what);
/* Set by SIGINT / SIGTERM during ptcal rig: rig_progress then cancels. */
#include <signal.h>
extern volatile sig_atomic_t rig_cancel;

#endif
