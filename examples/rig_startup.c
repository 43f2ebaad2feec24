/* SPDX-License-Identifier: MIT */
/*
 * rig_startup: what firmware on a Linux board does at power-on with ptcal —
 * open a V4L2 camera and two servos on a Pololu Maestro, run the startup
 * routine, and write the OpenCV YAML only when the gate passes.
 *
 *   rig_startup /dev/video0 /dev/ttyACM0 calib.yaml
 *
 * Built by `make examples` against the installed-style headers and the
 * static libraries (ptcal-drivers for the shims).  Exit status 0 when a
 * calibration was written, 1 when anything failed (nothing written).
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>

#include "maestro.h"
#include "posix_clock.h"
#include "ptcal/ptcal.h"
#include "servo_map.h"
#include "v4l2cam.h"

/* Each step once (the routine calls again inside the long ones: the place
 * to feed a watchdog); 0: go on. */
static int progress(void *user, int step, int total, const char *what)
{
    int *last = user;
    if (step != *last)
        fprintf(stderr, "[%d/%d] %s\n", step, total, what);
    *last = step;
    return 0;
}

/* OpenCV FileStorage YAML: K and the distortion, as cv::FileStorage reads. */
static int write_yaml(const char *path, const ptcal_rig_result *r)
{
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "w");
    if (!f)
        return -1;
    fprintf(f,
            "%%YAML:1.0\n---\nimage_width: %d\nimage_height: %d\n"
            "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
            "   data: [ %.9g, %.9g, %.9g, 0., %.9g, %.9g, 0., 0., 1. ]\n"
            "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
            "   data: [ %.9g, %.9g, 0., 0., 0. ]\n",
            r->width, r->height, (double)r->fx, (double)r->skew, (double)r->cx, (double)r->fy, (double)r->cy,
            (double)r->k1, (double)r->k2);
    if (fclose(f) != 0 || rename(tmp, path) != 0) {
        remove(tmp);
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: rig_startup /dev/videoN /dev/ttyACMn CALIB.yaml\n");
        return 2;
    }
    /* the devices: a camera, one controller with the pan servo on channel
     * 0 and the tilt servo on channel 1 */
    ptcal_v4l2 cam;
    ptcal_v4l2_config cc = {argv[1], 640, 480};
    ptcal_status st = ptcal_v4l2_open(&cc, &cam);
    if (st != PTCAL_OK) {
        fprintf(stderr, "rig_startup: %s: %s\n", argv[1], ptcal_strerror(st));
        return 1;
    }
    ptcal_maestro dev;
    ptcal_maestro_config mc;
    ptcal_maestro_config_default(&mc);
    mc.path = argv[2];
    if ((st = ptcal_maestro_open(&mc, &dev)) != PTCAL_OK) {
        fprintf(stderr, "rig_startup: %s: %s\n", argv[2], ptcal_strerror(st));
        ptcal_v4l2_close(&cam);
        return 1;
    }
    ptcal_maestro_axis pan, tilt;
    ptcal_maestro_axis_config pc, tc;
    pc.dev = tc.dev = &dev;
    pc.channel = 0;
    tc.channel = 1;
    ptcal_servo_map_default(&pc.map);
    ptcal_servo_map_default(&tc.map);
    ptcal_maestro_axis_open(&pc, &pan);
    ptcal_maestro_axis_open(&tc, &tilt);

    /* the rig: const ops tables, each with its instance */
    const ptcal_rig rig = {
        .camera = {&ptcal_v4l2_camera_ops, &cam},
        .pan = {&ptcal_maestro_axis_ops, &pan},
        .tilt = {&ptcal_maestro_axis_ops, &tilt},
        .clock = {&ptcal_posix_clock_ops, NULL},
    };
    ptcal_rig_plan plan;
    ptcal_rig_plan_default(&plan);

    /* the caller owns the memory: ask (the size the camera set at open,
     * before it streams), then give it */
    int fw = cc.width, fh = cc.height;
    (void)ptcal_rig_frame_size(&rig, &fw, &fh); /* untouched where it cannot say */
    const size_t need = ptcal_rig_workspace_size(&plan, fw, fh);
    void *work = need ? malloc(need) : NULL;
    int rc = 1;
    /* static: the full result is 7 KiB in double (see ptcal/rig.h), too
     * much for a small stack; firmware that needs only K and the gate
     * takes ptcal_rig_summary from ptcal_rig_calibrate_summary */
    static ptcal_rig_result r;
    int last_step = 0;
    if (!work) {
        fprintf(stderr, "rig_startup: no memory for the %zu-byte workspace\n", need);
    } else if ((st = ptcal_rig_calibrate(&rig, &plan, progress, &last_step, work, need, &r)) != PTCAL_OK) {
        fprintf(stderr, "rig_startup: %s\n", ptcal_strerror(st));
    } else if (!r.pass) {
        fprintf(stderr, "rig_startup: the calibration failed its gate (0x%x); %s not written\n", r.gate, argv[3]);
    } else if (write_yaml(argv[3], &r) != 0) {
        fprintf(stderr, "rig_startup: cannot write %s\n", argv[3]);
    } else {
        printf("fx %.2f fy %.2f cx %.2f cy %.2f k1 %.4f k2 %.4f, RMS %.3f px\n", (double)r.fx, (double)r.fy,
               (double)r.cx, (double)r.cy, (double)r.k1, (double)r.k2, (double)r.refine.rms_px);
        rc = 0;
    }
    free(work);
    ptcal_maestro_close(&dev);
    ptcal_v4l2_close(&cam);
    return rc;
}
