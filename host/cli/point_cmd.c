/* SPDX-License-Identifier: MIT */
/*
 * ptcal point --calib FILE X Y: the pan and tilt command that brings what
 * pixel (X, Y) shows now to the principal point (or --to U,V), from the
 * current pose --from P,T (default 0,0), through the calibration's lens,
 * axes and gains (include/ptcal/point.h).  Prints {"pan_deg", "tilt_deg"}:
 * relative to --from, or with --absolute the command to send.
 *
 * With --move --pan SPEC --tilt SPEC it also sends that command to the
 * axes through the drivers of ptcal rig (maestro:, pca9685:, gpiod:; sim
 * for a dry run), waits for them to settle and checks their read-back.
 *
 * ptcal fov --calib FILE: the field of view through the lens.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "calfile.h"
#include "cmds.h"
#include "json.h"
#include "opts.h"
#include "ptcal/ptcal.h"
#include "rig_common.h"

static void point_usage(FILE *f)
{
    fprintf(f, "usage: ptcal point --calib CALIB.yaml [options] X Y\n"
               "  the command that brings what pixel (X, Y) shows now to the principal point\n"
               "  (a positive pan turns the view right, a positive tilt up; degrees)\n"
               "  --calib FILE      the OpenCV YAML of ptcal rig (or any OpenCV camera_matrix file:\n"
               "                    then nominal axes and gains 1)\n"
               "  --to U,V          the target pixel (default the principal point)\n"
               "  --from P,T        the current command, degrees (default 0,0)\n"
               "  --absolute        print the command to send (--from + the move), not the move\n"
               "  --move            send that command to the axes (implies --absolute), wait for them\n"
               "                    and check their read-back position (within 0.5 degrees)\n"
               "  --pan SPEC, --tilt SPEC  the axes for --move, as for ptcal rig: maestro:PORT:CH[:US_PER_DEG],\n"
               "                    pca9685:I2CDEV:ADDR:CH[:US_PER_DEG], gpiod:STEP,DIR[,EN[,HOME]][:STEPS_PER_DEG],\n"
               "                    sim (both: a simulated rig, a dry run)\n"
               "  (use -- before negative pixel coordinates)\n");
}

static void fov_usage(FILE *f)
{
    fprintf(f, "usage: ptcal fov --calib CALIB.yaml\n"
               "  the horizontal, vertical and diagonal field of view through the lens, degrees\n");
}

/* "a,b" -> two finite numbers */
static int parse_pair(const char *s, double v[2])
{
    char *end;
    errno = 0;
    v[0] = strtod(s, &end);
    if (end == s || *end != ',' || errno || !isfinite(v[0]))
        return 0;
    const char *p = end + 1;
    v[1] = strtod(p, &end);
    return end != p && !*end && !errno && isfinite(v[1]);
}

static int parse_num(const char *s, double *v)
{
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    return end != s && !*end && !errno && isfinite(*v);
}

/* Send (pan, tilt) to the axes, wait, check the read-back: 0, or 1 after
 * printing the error. */
static int move_axes(const char *pan_spec, const char *tilt_spec, double pan, double tilt)
{
    static backends b;
    static simrig sim;
    memset(&b, 0, sizeof b);
    const int sp = !strcmp(pan_spec, "sim"), st_ = !strcmp(tilt_spec, "sim");
    if (sp || st_) {
        if (!(sp && st_)) {
            fprintf(stderr, "ptcal: point: sim must be used for both axes\n");
            return 2;
        }
        simrig_default(&sim);
        b.rig.pan = (ptcal_rig_axis){&simrig_pan_ops, &sim};
        b.rig.tilt = (ptcal_rig_axis){&simrig_tilt_ops, &sim};
    } else {
        const int rc = open_axes(&b, pan_spec, tilt_spec, "the rig");
        if (rc)
            return rc;
    }
    const ptcal_rig_axis *ax[2] = {&b.rig.pan, &b.rig.tilt};
    const double cmd[2] = {pan, tilt};
    const char *name[2] = {"pan", "tilt"};
    int rc = 0;
    for (int k = 0; k < 2 && !rc; k++) {
        const ptcal_status st = ax[k]->ops->move(ax[k]->ctx, (ptcal_real)cmd[k]);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: point: moving %s to %g degrees: %s%s\n", name[k], cmd[k], ptcal_strerror(st),
                    st == PTCAL_ERR_ARG ? " (outside the axis's range)" : "");
            rc = 1;
        }
    }
    for (int k = 0; k < 2 && !rc; k++) {
        ptcal_status st = ax[k]->ops->wait ? ax[k]->ops->wait(ax[k]->ctx, 3000) : PTCAL_OK;
        ptcal_real at = 0;
        if (st == PTCAL_OK && ax[k]->ops->position && (st = ax[k]->ops->position(ax[k]->ctx, &at)) == PTCAL_OK &&
            fabs((double)at - cmd[k]) > 0.5) {
            fprintf(stderr, "ptcal: point: the %s axis reads back %g degrees for %g\n", name[k], (double)at, cmd[k]);
            rc = 1;
        } else if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: point: the %s axis: %s\n", name[k], ptcal_strerror(st));
            rc = 1;
        }
    }
    close_backends(&b);
    return rc;
}

int cmd_point(int argc, char **argv)
{
    static const struct option table[] = {
        {"help", no_argument, NULL, 0},       {"calib", required_argument, NULL, 0}, {"to", required_argument, NULL, 0},
        {"from", required_argument, NULL, 0}, {"absolute", no_argument, NULL, 0},    {"move", no_argument, NULL, 0},
        {"pan", required_argument, NULL, 0},  {"tilt", required_argument, NULL, 0},  {NULL, 0, NULL, 0},
    };
    const char *calib = NULL, *pan_spec = NULL, *tilt_spec = NULL;
    int move = 0;
    double to[2], from[2] = {0, 0};
    int have_to = 0, absolute = 0;
    cli_opts it;
    cli_opts_init(&it, "point", argc, argv, table);
    const char *opt, *val;
    int got;
    while ((got = cli_opts_next(&it, &opt, &val)) > 0) {
        if (!strcmp(opt, "--help")) {
            point_usage(stdout);
            return 0;
        } else if (!strcmp(opt, "--calib")) {
            calib = val;
        } else if (!strcmp(opt, "--to")) {
            if (!parse_pair(val, to)) {
                fprintf(stderr, "ptcal: point: --to expects U,V (two numbers), got '%s'\n", val);
                return 2;
            }
            have_to = 1;
        } else if (!strcmp(opt, "--from")) {
            if (!parse_pair(val, from)) {
                fprintf(stderr, "ptcal: point: --from expects P,T (two numbers), got '%s'\n", val);
                return 2;
            }
        } else if (!strcmp(opt, "--absolute")) {
            absolute = 1;
        } else if (!strcmp(opt, "--move")) {
            move = absolute = 1;
        } else if (!strcmp(opt, "--pan")) {
            pan_spec = val;
        } else if (!strcmp(opt, "--tilt")) {
            tilt_spec = val;
        }
    }
    if (got < 0)
        return 2;
    if (move != (pan_spec != NULL) || move != (tilt_spec != NULL)) {
        fprintf(stderr, "ptcal: point: --move takes --pan SPEC and --tilt SPEC, and they only go with --move\n");
        return 2;
    }
    if (!calib) {
        fprintf(stderr, "ptcal: point: --calib FILE is required (see ptcal point --help)\n");
        return 2;
    }
    double xy[2];
    if (it.npos != 2 || !parse_num(it.pos[0], &xy[0]) || !parse_num(it.pos[1], &xy[1])) {
        fprintf(stderr, "ptcal: point: expected the pixel X Y (two numbers; see ptcal point --help)\n");
        return 2;
    }
    ptcal_rig_model m;
    char err[4200];
    if (calfile_read_model(calib, &m, err, sizeof err) != 0) {
        fprintf(stderr, "ptcal: point: %s\n", err);
        return 1;
    }
    if (!have_to) {
        to[0] = (double)m.K[2];
        to[1] = (double)m.K[5];
    }
    ptcal_real dp, dt;
    const ptcal_status st = ptcal_point(&m, (ptcal_real)from[0], (ptcal_real)from[1], (ptcal_real)xy[0],
                                        (ptcal_real)xy[1], (ptcal_real)to[0], (ptcal_real)to[1], &dp, &dt);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: point: pixel %g %g to %g %g from pan %g tilt %g: %s\n", xy[0], xy[1], to[0], to[1],
                from[0], from[1], ptcal_strerror(st));
        return 1;
    }
    const double out[2] = {(double)dp + (absolute ? from[0] : 0), (double)dt + (absolute ? from[1] : 0)};
    if (move) {
        const int rc = move_axes(pan_spec, tilt_spec, out[0], out[1]);
        if (rc)
            return rc;
    }
    json_out j;
    json_begin(&j, stdout);
    json_object_inline(&j, NULL);
    json_num_p(&j, "pan_deg", out[0], 8);
    json_num_p(&j, "tilt_deg", out[1], 8);
    if (move)
        json_bool(&j, "moved", 1);
    json_end(&j);
    return 0;
}

int cmd_fov(int argc, char **argv)
{
    static const struct option table[] = {
        {"help", no_argument, NULL, 0},
        {"calib", required_argument, NULL, 0},
        {NULL, 0, NULL, 0},
    };
    const char *calib = NULL;
    cli_opts it;
    cli_opts_init(&it, "fov", argc, argv, table);
    const char *opt, *val;
    int got;
    while ((got = cli_opts_next(&it, &opt, &val)) > 0) {
        if (!strcmp(opt, "--help")) {
            fov_usage(stdout);
            return 0;
        } else if (!strcmp(opt, "--calib")) {
            calib = val;
        }
    }
    if (got < 0)
        return 2;
    if (!calib || it.npos != 0) {
        fprintf(stderr, "ptcal: fov: %s (see ptcal fov --help)\n",
                calib ? "unexpected argument" : "--calib FILE is required");
        return 2;
    }
    ptcal_rig_model m;
    char err[4200];
    if (calfile_read_model(calib, &m, err, sizeof err) != 0) {
        fprintf(stderr, "ptcal: fov: %s\n", err);
        return 1;
    }
    ptcal_real f[3];
    const ptcal_status st = ptcal_fov(&m, &f[0], &f[1], &f[2]);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: fov: %s: %s%s\n", calib, ptcal_strerror(st),
                st == PTCAL_ERR_ARG ? " (no image_width / image_height?)" : "");
        return 1;
    }
    json_out j;
    json_begin(&j, stdout);
    json_object_inline(&j, NULL);
    json_num_p(&j, "horizontal_deg", (double)f[0], 6);
    json_num_p(&j, "vertical_deg", (double)f[1], 6);
    json_num_p(&j, "diagonal_deg", (double)f[2], 6);
    json_int(&j, "width", m.width);
    json_int(&j, "height", m.height);
    json_end(&j);
    return 0;
}
