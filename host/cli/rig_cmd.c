/* SPDX-License-Identifier: MIT */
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
#include <signal.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "atomic.h"
#include "calfile.h"
#include "cmds.h"
#include "json.h"
#include "report.h"
#include "rig_common.h"

/* The result as JSON, printed after the files are written (so that a
 * "pass" is never followed by a failing write): written says whether
 * they were. */
static void print_result(const ptcal_rig_result *rr, int written)
{
    json_out j;
    json_begin(&j, stdout);
    json_object(&j, NULL);
    double K[9];
    for (int k = 0; k < 9; k++)
        K[k] = (double)rr->K[k];
    const double d[2] = {(double)rr->k1, (double)rr->k2};
    json_camera(&j, K, d, rr->width, rr->height);
    json_bool(&j, "refined", rr->refined);
    if (rr->refined) {
        json_int(&j, "matches", rr->refine.n);
        json_refined(&j, &rr->refine);
        json_linear(&j, NULL, (double)rr->calib.fx, (double)rr->calib.fy, (double)rr->calib.skew, (double)rr->calib.cx,
                    (double)rr->calib.cy);
    }
    json_str(&j, "method", ptcal_method_name(rr->calib.method));
    json_num_p(&j, "rms_rotation_error", (double)rr->calib.rms_rotation_error, 6);
    json_num_p(&j, "pan_gain", (double)rr->pan_gain, 6);
    json_num_p(&j, "tilt_gain", (double)rr->tilt_gain, 6);
    const double pa[3] = {(double)rr->pan_axis[0], (double)rr->pan_axis[1], (double)rr->pan_axis[2]};
    const double ta[3] = {(double)rr->tilt_axis[0], (double)rr->tilt_axis[1], (double)rr->tilt_axis[2]};
    json_nums(&j, "pan_axis", pa, 3, 6);
    json_nums(&j, "tilt_axis", ta, 3, 6);
    /* what aiming adds (the YAML's ptcal_rig section): the stacking and
     * the field of view through the lens */
    json_str(&j, "stacking", "tilt_on_pan");
    ptcal_rig_model m;
    ptcal_real fov[3];
    if (ptcal_rig_model_from_result(&m, rr) == PTCAL_OK && ptcal_fov(&m, &fov[0], &fov[1], &fov[2]) == PTCAL_OK) {
        json_object_inline(&j, "fov_deg");
        json_num_p(&j, "horizontal", (double)fov[0], 6);
        json_num_p(&j, "vertical", (double)fov[1], 6);
        json_num_p(&j, "diagonal", (double)fov[2], 6);
        json_end(&j);
    } else {
        json_null(&j, "fov_deg");
    }
    json_array(&j, "rotations");
    for (int i = 0; i < rr->n; i++) {
        json_object_inline(&j, NULL);
        json_num_p(&j, "commanded_deg", (double)rr->commanded_deg[i], 6);
        json_num_p(&j, "measured_deg", (double)rr->measured_deg[i], 6);
        json_num_p(&j, "rotation_error", (double)rr->calib.motion[i].rotation_error, 4);
        json_num_p(&j, "corner_sigma", (double)rr->align[i].corner_sigma, 4);
        if (rr->refined)
            json_num_p(&j, "rms_px", (double)rr->refine.frame_rms_px[i + 1], 4);
        json_end(&j);
    }
    json_end(&j);
    json_bool(&j, "pass", rr->pass);
    json_int(&j, "gate", rr->gate);
    json_bool(&j, "written", written);
    json_end(&j);
}

/* The calibration's time, UTC, ISO 8601: now, or SOURCE_DATE_EPOCH's
 * (reproducible files). */
static void utc_now(char *buf, size_t cap)
{
    time_t t = time(NULL);
    const char *e = getenv("SOURCE_DATE_EPOCH");
    if (e && *e) {
        char *end;
        const long long v = strtoll(e, &end, 10);
        if (!*end && v >= 0)
            t = (time_t)v;
    }
    struct tm tm;
    if (!gmtime_r(&t, &tm) || !strftime(buf, cap, "%Y-%m-%dT%H:%M:%SZ", &tm))
        snprintf(buf, cap, "unknown");
}

static void on_signal(int sig)
{
    (void)sig;
    rig_cancel = 1;
}

int cmd_rig(int argc, char **argv)
{
    static rig_cfg c;
    static backends b;
    int rc = rig_setup(argc, argv, &c, &b, 0);
    if (rc)
        return rc < 0 ? 0 : rc;
    rc = 1;
    {
        /* what the writes at the end would refuse, refused before the run */
        const char *const paths[3] = {c.out, c.ros, c.report}, *const labels[3] = {"--out", "--ros", "--report"};
        char err[3 * PATH_MAX + 128];
        if (atomic_check(3, paths, labels, err, sizeof err) != 0) {
            fprintf(stderr, "ptcal: rig: %s; nothing written\n", err);
            goto out;
        }
    }
    /* the camera's size before it streams where it says (V4L2, the
     * simulation, a replay), else room for frames up to 1280 x 960 */
    int fw = 1280, fh = 960;
    (void)ptcal_rig_frame_size(&b.rig, &fw, &fh); /* untouched where it cannot say */
    size_t need = ptcal_rig_workspace_size(&c.plan, fw, fh);
    void *work = need ? aligned_alloc(8, (need + 7) & ~(size_t)7) : NULL;
    ptcal_rig_result r;
    if (!work) {
        fprintf(stderr, "ptcal: rig: cannot allocate the workspace\n");
        goto out;
    }
    /* Ctrl-C or a service stop: the routine cancels at its next poll,
     * homes the axes, stops the camera and leaves the files as they were */
    struct sigaction sa, old_int, old_term;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    rig_cancel = 0;
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
    ptcal_status st = ptcal_rig_calibrate(&b.rig, &c.plan, rig_progress, &c.quiet, work, need, &r);
    sigaction(SIGINT, &old_int, NULL);
    sigaction(SIGTERM, &old_term, NULL);
    ptcal_rig_view view;
    if (st == PTCAL_OK && c.report && r.refined && ptcal_rig_workspace_view(&c.plan, &r, work, &view) == PTCAL_OK) {
        const ptcal_image ref = {view.width, view.height, view.width, view.reference};
        char title[400];
        snprintf(title, sizeof title, "ptcal rig: %d poses, camera %s, %s", r.n, c.camera,
                 r.pass ? "pass" : "gate failed");
        char err[PATH_MAX + 256];
        if (report_svg(c.report, title, &ref, &r.refine, view.matches, view.n, err, sizeof err) != 0)
            fprintf(stderr, "ptcal: rig: the report: %s\n", err);
    }
    free(work);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: rig: %s; %s left as it was\n", ptcal_strerror(st), c.out);
        goto out;
    }
    if (r.pass) {
        /* the files first, both or neither: the JSON then says what
         * happened */
        static char yaml[2][CALFILE_MAX];
        const char *paths[2] = {c.out, c.ros};
        const void *data[2] = {yaml[0], yaml[1]};
        size_t sizes[2];
        char when[32];
        utc_now(when, sizeof when);
        const int n0 = calfile_opencv(yaml[0], sizeof yaml[0], &r, ptcal_method_name(r.calib.method), &c.plan, when);
        const int n1 = c.ros ? calfile_ros(yaml[1], sizeof yaml[1], &r, c.camera_name) : 0;
        char err[PATH_MAX + 128];
        if (n0 < 0 || n1 < 0) {
            fprintf(stderr, "ptcal: rig: the calibration text does not fit; %s left as it was\n", c.out);
            goto out;
        }
        sizes[0] = (size_t)n0;
        sizes[1] = (size_t)n1;
        if (atomic_write(c.ros ? 2 : 1, paths, data, sizes, err, sizeof err) != 0) {
            fprintf(stderr, "ptcal: rig: %s; %s%s%s left as %s\n", err, c.out, c.ros ? " and " : "", c.ros ? c.ros : "",
                    c.ros ? "they were" : "it was");
            goto out;
        }
    }
    print_result(&r, r.pass);
    if (!r.pass) {
        fprintf(stderr, "ptcal: rig: the result failed the gate (%s%s%s%s%s%s%s); %s left as it was\n",
                r.gate & PTCAL_GATE_ROTATION ? " rotation" : "", r.gate & PTCAL_GATE_ALIGN ? " alignment" : "",
                r.gate & PTCAL_GATE_SERVO ? " servo-gain" : "", r.gate & PTCAL_GATE_ASPECT ? " aspect" : "",
                r.gate & PTCAL_GATE_RMS ? " reprojection-rms" : "", r.gate & PTCAL_GATE_SIGMA ? " focal-sigma" : "",
                r.gate & PTCAL_GATE_MODEL ? " unmodelled-distortion" : "", c.out);
        goto out;
    }
    rc = 0;
out:
    close_backends(&b);
    return rc;
}
