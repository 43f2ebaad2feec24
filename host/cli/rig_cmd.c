/*
 * ptcal rig: run the startup calibration routine on a camera and two axes
 * and write the calibration file (OpenCV FileStorage YAML; ROS camera_info
 * YAML with --ros) atomically.  When the gate fails, or anything fails, the
 * previous files stay as they were and the exit status is non-zero.
 *
 * Backends: camera "sim" | "harness:SOCKET" (frames from a rig emulator,
 * host/harness/rig_emu.py) | "v4l2:DEVICE[:WxH]" (libv4l2); axes "sim" | "maestro:PORT:CHANNEL[:US_PER_DEG]"
 * (Pololu Maestro, compact protocol).  "sim" is a simulated rig (a rendered
 * camera driven by virtual servos, host/sim/simrig.h; --sim-* set its truth)
 * and must be used for all three or none.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "calfile.h"
#include "cmds.h"
#include "harness_cam.h"
#include "maestro.h"
#include "v4l2cam.h"
#include "ptcal/ptcal.h"
#include "simrig.h"

static void rig_usage(FILE *f)
{
    fprintf(f, "usage: ptcal rig --camera SPEC --pan SPEC --tilt SPEC --out CALIB.yaml [options]\n"
               "  --camera sim | harness:SOCKET | v4l2:DEVICE[:WxH]   simulated rig, rig emulator, V4L2 camera\n"
               "  --pan/--tilt sim | maestro:PORT:CH[:US_PER_DEG]   servo on a Pololu Maestro\n"
               "  --out FILE              OpenCV FileStorage YAML (camera_matrix, distortion_coefficients, ...)\n"
               "  --ros FILE              also a ROS camera_info YAML\n"
               "  --pan-deg D, --tilt-deg D   commanded rotations (default 8, 6)\n"
               "  --frames N              frames averaged per pose (default 2)\n"
               "  --settle MS             settle time after a move (default 300)\n"
               "  --deadline MS           the whole routine (default 60000)\n"
               "  --hfov DEG              nominal horizontal field of view for the seed (default 60)\n"
               "  --one-direction         only +pan and +tilt\n"
               "  --quiet                 no progress on stderr\n"
               "  simulation truth: --sim-size WxH --sim-K fx,fy,skew,cx,cy --sim-gains pan,tilt\n"
               "                    --sim-fail grab:N | wait   (inject a fault)\n");
}

static void progress(void *user, int step, int total, const char *what)
{
    if (!*(int *)user)
        fprintf(stderr, "ptcal: [%d/%d] %s\n", step, total, what);
}

static int parse_doubles(const char *s, double *v, int n)
{
    char *end;
    for (int i = 0; i < n; i++) {
        if (!s)
            return 0;
        v[i] = strtod(s, &end);
        if (end == s || !isfinite(v[i]))
            return 0;
        if (i + 1 < n) {
            if (*end != ',')
                return 0;
            s = end + 1;
        } else if (*end) {
            return 0;
        }
    }
    return 1;
}

static long mono_ms(void *ctx)
{
    (void)ctx;
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)t.tv_sec * 1000 + t.tv_nsec / 1000000;
}

static void sleep_ms(void *ctx, int ms)
{
    (void)ctx;
    struct timespec t = {ms / 1000, (long)(ms % 1000) * 1000000L};
    while (nanosleep(&t, &t) != 0 && errno == EINTR) {
    }
}

int cmd_rig(int argc, char **argv)
{
    const char *camera = NULL, *pans = NULL, *tilts = NULL, *out = NULL, *ros = NULL;
    ptcal_rig_plan plan;
    ptcal_rig_plan_default(&plan);
    int quiet = 0;
    static simrig sim;
    simrig_default(&sim);
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        double d[5] = {0, 0, 0, 0, 0};
        int ok = 1, takes = 1;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            rig_usage(stdout);
            return 0;
        } else if (!strcmp(a, "--camera")) {
            camera = v;
        } else if (!strcmp(a, "--pan")) {
            pans = v;
        } else if (!strcmp(a, "--tilt")) {
            tilts = v;
        } else if (!strcmp(a, "--out")) {
            out = v;
        } else if (!strcmp(a, "--ros")) {
            ros = v;
        } else if (!strcmp(a, "--pan-deg")) {
            ok = parse_doubles(v, d, 1);
            plan.pan_deg = (ptcal_real)d[0];
        } else if (!strcmp(a, "--tilt-deg")) {
            ok = parse_doubles(v, d, 1);
            plan.tilt_deg = (ptcal_real)d[0];
        } else if (!strcmp(a, "--frames")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 1 && d[0] <= 16;
            plan.frames_per_pose = (int)d[0];
        } else if (!strcmp(a, "--settle")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 0 && d[0] <= 60000;
            plan.settle_ms = (int)d[0];
        } else if (!strcmp(a, "--deadline")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 0;
            plan.deadline_ms = (long)d[0];
        } else if (!strcmp(a, "--hfov")) {
            ok = parse_doubles(v, d, 1);
            plan.nominal_hfov_deg = (ptcal_real)d[0];
        } else if (!strcmp(a, "--one-direction")) {
            plan.both_directions = 0;
            takes = 0;
        } else if (!strcmp(a, "--quiet")) {
            quiet = 1;
            takes = 0;
        } else if (!strcmp(a, "--sim-size")) {
            ok = v && sscanf(v, "%dx%d", &sim.w, &sim.h) == 2 && sim.w >= 32 && sim.h >= 32 && sim.w <= 4096 &&
                 sim.h <= 4096;
        } else if (!strcmp(a, "--sim-K")) {
            ok = parse_doubles(v, sim.k, 5) && sim.k[0] > 0 && sim.k[1] > 0;
        } else if (!strcmp(a, "--sim-gains")) {
            ok = parse_doubles(v, d, 2);
            sim.pan_gain = d[0];
            sim.tilt_gain = d[1];
        } else if (!strcmp(a, "--sim-fail")) {
            if (v && !strcmp(v, "wait")) {
                sim.wait_fail = 1;
            } else if (v && sscanf(v, "grab:%d", &sim.grab_fail_at) == 1 && sim.grab_fail_at > 0) {
                sim.grab_fail_status = PTCAL_ERR_NO_DEVICE;
            } else {
                ok = 0;
            }
        } else {
            fprintf(stderr, "ptcal: rig: unknown option '%s' (see ptcal rig --help)\n", a);
            return 2;
        }
        if (takes && !v)
            ok = 0;
        if (!ok) {
            fprintf(stderr, "ptcal: rig: bad value for %s\n", a);
            return 2;
        }
        i += takes;
    }
    if (!camera || !pans || !tilts || !out) {
        fprintf(stderr, "ptcal: rig: --camera, --pan, --tilt and --out are required (see ptcal rig --help)\n");
        return 2;
    }
    ptcal_camera_ops cam;
    ptcal_axis_ops pan, tilt;
    ptcal_clock_ops clock;
    static harness_cam hcam;
    static ptcal_maestro ports[2];
    static char port_path[2][256];
    static ptcal_maestro_axis maxes[2];
    int nports = 0, rc = 1, wsz_w, wsz_h;
    const int all_sim = !strcmp(camera, "sim") && !strcmp(pans, "sim") && !strcmp(tilts, "sim");
    if (all_sim) {
        simrig_ops(&sim, &cam, &pan, &tilt, &clock);
        wsz_w = sim.w;
        wsz_h = sim.h;
    } else {
        static ptcal_v4l2 vcam;
        static char vpath[256];
        int vw = 640, vh = 480;
        if (!strncmp(camera, "harness:", 8)) {
            harness_cam_ops(&hcam, camera + 8, &cam);
        } else if (!strncmp(camera, "v4l2:", 5) && sscanf(camera + 5, "%255[^:]", vpath) == 1 &&
                   (camera[5 + strlen(vpath)] == 0 ||
                    (sscanf(camera + 6 + strlen(vpath), "%dx%d", &vw, &vh) == 2 && vw >= 16 && vh >= 16))) {
            ptcal_v4l2_ops(&vcam, vpath, vw, vh, &cam);
        } else {
            fprintf(stderr, "ptcal: rig: unsupported camera '%s' (sim, harness:SOCKET, v4l2:DEVICE[:WxH])\n",
                    camera);
            return 2;
        }
        const char *specs[2] = {pans, tilts};
        ptcal_axis_ops *ops[2] = {&pan, &tilt};
        for (int k = 0; k < 2; k++) {
            char path[256];
            int ch = -1, n = 0;
            double usd = 10;
            if (strncmp(specs[k], "maestro:", 8) ||
                sscanf(specs[k] + 8, "%255[^:]:%d%n", path, &ch, &n) != 2 || ch < 0 || ch > 23 ||
                (specs[k][8 + n] == ':' && sscanf(specs[k] + 9 + n, "%lf", &usd) != 1) || !(usd > 0)) {
                fprintf(stderr, "ptcal: rig: unsupported axis '%s' (sim, maestro:PORT:CHANNEL[:US_PER_DEG])\n",
                        specs[k]);
                return 2;
            }
            int p = -1;
            for (int i = 0; i < nports; i++)
                if (!strcmp(port_path[i], path))
                    p = i;
            if (p < 0) {
                p = nports++;
                snprintf(port_path[p], sizeof port_path[p], "%s", path);
                int st = ptcal_maestro_open(&ports[p], path, 500);
                if (st != PTCAL_OK) {
                    fprintf(stderr, "ptcal: rig: %s: %s; %s left as it was\n", path, ptcal_strerror(st), out);
                    goto close_ports;
                }
            }
            memset(&maxes[k], 0, sizeof maxes[k]);
            maxes[k].dev = &ports[p];
            maxes[k].channel = ch;
            ptcal_servo_map_default(&maxes[k].map);
            maxes[k].map.us_per_deg = usd;
            ptcal_maestro_axis_ops(&maxes[k], ops[k]);
        }
        wsz_w = wsz_h = 0; /* known once the camera has started: size for up to VGA */
    }
    /* real time for the deadline and the settle delay */
    clock.ctx = NULL;
    clock.now_ms = mono_ms;
    clock.sleep_ms = sleep_ms;
    size_t need = wsz_w ? ptcal_rig_workspace_size(wsz_w, wsz_h) : ptcal_rig_workspace_size(1280, 960);
    void *work = need ? aligned_alloc(8, (need + 7) & ~(size_t)7) : NULL;
    if (!work) {
        fprintf(stderr, "ptcal: rig: cannot allocate the workspace\n");
        goto close_ports;
    }
    ptcal_rig_result r;
    int st = ptcal_rig_calibrate(&cam, &pan, &tilt, &clock, &plan, progress, &quiet, work, need, &r);
    free(work);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: rig: %s; %s left as it was\n", ptcal_strerror(st), out);
        goto close_ports;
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
                r.gate & PTCAL_GATE_SERVO ? " servo-gain" : "", r.gate & PTCAL_GATE_ASPECT ? " aspect" : "", out);
        goto close_ports;
    }
    if (calfile_write_opencv(out, &r, ptcal_method_name(r.calib.method)) != 0) {
        fprintf(stderr, "ptcal: rig: cannot write %s: %s\n", out, strerror(errno));
        goto close_ports;
    }
    if (ros && calfile_write_ros(ros, &r, "ptcal") != 0) {
        fprintf(stderr, "ptcal: rig: cannot write %s: %s\n", ros, strerror(errno));
        goto close_ports;
    }
    rc = 0;
close_ports:
    for (int i = 0; i < nports; i++)
        ptcal_maestro_close(&ports[i]);
    return rc;
}
