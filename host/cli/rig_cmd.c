/*
 * ptcal rig: run the startup calibration routine on a camera and two axes
 * and write the calibration file (OpenCV FileStorage YAML; ROS camera_info
 * YAML with --ros) atomically.  When the gate fails, or anything fails, the
 * previous files stay as they were and the exit status is non-zero.
 *
 * Backends (rig_backends.c, all behind the core's ports):
 *   camera  sim | harness:SOCKET | v4l2:DEVICE[:WxH] | replay:DIR
 *   axes    sim | maestro:PORT:CHANNEL[:US_PER_DEG] | pca9685:I2CDEV:ADDR:CHANNEL[:US_PER_DEG]
 *           | gpiod:STEP,DIR[,ENABLE[,HOME]][:STEPS_PER_DEG] | replay
 * "sim" (a simulated rig, ports/sim/simrig.h; --sim-* set its truth) and
 * "replay" go together for all three.  Options: rig_opts.c.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "calfile.h"
#include "cmds.h"
#include "rig_common.h"

int cmd_rig(int argc, char **argv)
{
    static rig_cfg c;
    static backends b;
    int rc = rig_setup(argc, argv, &c, &b, 0);
    if (rc)
        return rc < 0 ? 0 : rc;
    rc = 1;
    size_t need = b.width_hint ? ptcal_rig_workspace_size(b.width_hint, b.height_hint)
                               : ptcal_rig_workspace_size(1280, 960);
    void *work = need ? aligned_alloc(8, (need + 7) & ~(size_t)7) : NULL;
    ptcal_rig_result r;
    if (!work) {
        fprintf(stderr, "ptcal: rig: cannot allocate the workspace\n");
        goto out;
    }
    ptcal_status st = ptcal_rig_calibrate(&b.rig, &c.plan, rig_progress, &c.quiet, work, need, &r);
    free(work);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: rig: %s; %s left as it was\n", ptcal_strerror(st), c.out);
        goto out;
    }
    printf("{\n  \"fx\": %.8g,\n  \"fy\": %.8g,\n  \"skew\": %.8g,\n  \"cx\": %.8g,\n  \"cy\": %.8g,\n", (double)r.calib.fx,
           (double)r.calib.fy, (double)r.calib.skew, (double)r.calib.cx, (double)r.calib.cy);
    printf("  \"width\": %d,\n  \"height\": %d,\n  \"method\": \"%s\",\n", r.width, r.height,
           ptcal_method_name(r.calib.method));
    printf("  \"pan_gain\": %.6g,\n  \"tilt_gain\": %.6g,\n", (double)r.pan_gain, (double)r.tilt_gain);
    printf("  \"pan_axis\": [%.6g, %.6g, %.6g],\n  \"tilt_axis\": [%.6g, %.6g, %.6g],\n", (double)r.pan_axis[0],
           (double)r.pan_axis[1], (double)r.pan_axis[2], (double)r.tilt_axis[0], (double)r.tilt_axis[1],
           (double)r.tilt_axis[2]);
    printf("  \"rotations\": [\n");
    for (int i = 0; i < r.n; i++)
        printf("    {\"commanded_deg\": %.6g, \"measured_deg\": %.6g, \"rotation_error\": %.4g, \"corner_sigma\": %.4g}%s\n",
               (double)r.commanded_deg[i], (double)r.measured_deg[i], (double)r.calib.motion[i].rotation_error,
               (double)r.align[i].corner_sigma, i + 1 < r.n ? "," : "");
    printf("  ],\n  \"pass\": %s,\n  \"gate\": %u\n}\n", r.pass ? "true" : "false", r.gate);
    fflush(stdout);
    if (!r.pass) {
        fprintf(stderr, "ptcal: rig: the result failed the gate (%s%s%s%s); %s left as it was\n",
                r.gate & PTCAL_GATE_ROTATION ? " rotation" : "", r.gate & PTCAL_GATE_ALIGN ? " alignment" : "",
                r.gate & PTCAL_GATE_SERVO ? " servo-gain" : "", r.gate & PTCAL_GATE_ASPECT ? " aspect" : "", c.out);
        goto out;
    }
    if (calfile_write_opencv(c.out, &r, ptcal_method_name(r.calib.method)) != 0) {
        fprintf(stderr, "ptcal: rig: cannot write %s: %s\n", c.out, strerror(errno));
        goto out;
    }
    if (c.ros && calfile_write_ros(c.ros, &r, "ptcal") != 0) {
        fprintf(stderr, "ptcal: rig: cannot write %s: %s\n", c.ros, strerror(errno));
        goto out;
    }
    rc = 0;
out:
    close_backends(&b);
    return rc;
}

