/* SPDX-License-Identifier: MIT */
/* The backends behind ptcal rig's and ptcal record's ports: the drivers
 * (Maestro, PCA9685, libgpiod stepper, V4L2), the harness camera, the
 * simulated rig and replay, and the host clock. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "posix_clock.h"
#include "rig_common.h"

void close_backends(backends *b)
{
    for (int i = 0; i < b->nports; i++)
        ptcal_maestro_close(&b->ports[i]);
    b->nports = 0;
    for (int i = 0; i < 2; i++)
        ptcal_i2c_close(&b->i2c[i]);
    for (int i = 0; i < b->nstp; i++)
        ptcal_stepper_close(&b->stp[i]);
    b->nstp = 0;
    if (b->vcam_open)
        ptcal_v4l2_close(&b->vcam);
    b->vcam_open = 0;
    replay_close(&b->rp);
}

/* A hobby servo's map, with the spec's microseconds per degree if given. */
static ptcal_servo_map servo_map(double us_per_deg)
{
    ptcal_servo_map m;
    ptcal_servo_map_default(&m);
    if (us_per_deg > 0)
        m.us_per_deg = (ptcal_real)us_per_deg;
    return m;
}

/* The tail of an axis spec after its channel: nothing, or ":US_PER_DEG"
 * with a finite positive number and nothing after it (0: the default). */
static int spec_scale(const char *tail, double *scale)
{
    *scale = 0;
    if (!*tail)
        return 1;
    if (*tail != ':')
        return 0;
    char *end;
    const double v = strtod(tail + 1, &end);
    if (end == tail + 1 || *end || !isfinite(v) || !(v > 0) || v > 1e4)
        return 0;
    *scale = v;
    return 1;
}

static int open_axis(backends *b, int k, const char *spec, const char *out)
{
    ptcal_rig_axis *axis = k ? &b->rig.tilt : &b->rig.pan;
    char path[256];
    int ch = -1, n = 0;
    double scale = 0;
    if (!strncmp(spec, "maestro:", 8)) {
        if (sscanf(spec + 8, "%255[^:]:%d%n", path, &ch, &n) != 2 || ch < 0 || ch > 23 ||
            !spec_scale(spec + 8 + n, &scale))
            return 2;
        int p = -1;
        for (int i = 0; i < b->nports; i++)
            if (!strcmp(b->port_path[i], path))
                p = i;
        if (p < 0) {
            p = b->nports;
            snprintf(b->port_path[p], sizeof b->port_path[p], "%s", path);
            ptcal_maestro_config mc;
            ptcal_maestro_config_default(&mc);
            mc.path = b->port_path[p];
            ptcal_status st = ptcal_maestro_open(&mc, &b->ports[p]);
            if (st != PTCAL_OK) {
                fprintf(stderr, "ptcal: %s: %s; %s left as it was\n", path, ptcal_strerror(st), out);
                return 1;
            }
            b->nports++;
        }
        ptcal_maestro_axis_config ac = {&b->ports[p], ch, servo_map(scale)};
        if (ptcal_maestro_axis_open(&ac, &b->max[k]) != PTCAL_OK)
            return 2;
        *axis = (ptcal_rig_axis){&ptcal_maestro_axis_ops, &b->max[k]};
        return 0;
    }
    if (!strncmp(spec, "pca9685:", 8)) {
        int addr = 0x40;
        if (sscanf(spec + 8, "%255[^:]:%i:%d%n", path, &addr, &ch, &n) != 3 || ch < 0 || ch > 15 ||
            !spec_scale(spec + 8 + n, &scale))
            return 2;
        ptcal_status st = ptcal_i2c_open(&(ptcal_i2c_config){path, addr}, &b->i2c[k]);
        if (st == PTCAL_OK)
            st = ptcal_pca9685_open(&(ptcal_pca9685_config){{&ptcal_i2c_regs_ops, &b->i2c[k]}, 50}, &b->pca[k]);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: %s: %s; %s left as it was\n", path, ptcal_strerror(st), out);
            return 1;
        }
        ptcal_pca9685_axis_config ac = {&b->pca[k], ch, servo_map(scale)};
        if (ptcal_pca9685_axis_open(&ac, &b->pax[k]) != PTCAL_OK)
            return 2;
        *axis = (ptcal_rig_axis){&ptcal_pca9685_axis_ops, &b->pax[k]};
        return 0;
    }
    if (!strncmp(spec, "gpiod:", 6)) {
        char list[256];
        if (sscanf(spec + 6, "%255[^:]%n", list, &n) != 1 ||
            (spec[6 + n] == ':' && sscanf(spec + 7 + n, "%lf", &scale) != 1))
            return 2;
        int nn = 0;
        for (char *tok = strtok(list, ","); tok && nn < 4; tok = strtok(NULL, ","))
            snprintf(b->gpio_names[k][nn++], sizeof b->gpio_names[k][0], "%s", tok);
        if (nn < 2)
            return 2;
        ptcal_stepper_config sc;
        ptcal_stepper_config_default(&sc);
        sc.step_line = b->gpio_names[k][0];
        sc.dir_line = b->gpio_names[k][1];
        sc.enable_line = nn > 2 ? b->gpio_names[k][2] : NULL;
        sc.home_line = nn > 3 ? b->gpio_names[k][3] : NULL;
        if (scale > 0)
            sc.steps_per_deg = (ptcal_real)scale;
        ptcal_status st = ptcal_stepper_open(&sc, &b->stp[b->nstp]);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: gpio lines %s: %s; %s left as it was\n", spec + 6, ptcal_strerror(st), out);
            return 1;
        }
        *axis = (ptcal_rig_axis){&ptcal_stepper_axis_ops, &b->stp[b->nstp]};
        b->nstp++;
        return 0;
    }
    return 2;
}

/* 0; 1 after printing a device error; 2 after printing a usage error */
int open_backends(backends *b, rig_cfg *c)
{
    memset(b, 0, sizeof *b);
    b->i2c[0].fd = b->i2c[1].fd = -1;
    b->rig.clock = (ptcal_rig_clock){&ptcal_posix_clock_ops, NULL};
    const int sim = !strcmp(c->camera, "sim"), rep = !strncmp(c->camera, "replay:", 7);
    if (sim || !strcmp(c->pan, "sim") || !strcmp(c->tilt, "sim")) {
        if (!(sim && !strcmp(c->pan, "sim") && !strcmp(c->tilt, "sim"))) {
            fprintf(stderr, "ptcal: sim must be used for the camera and both axes\n");
            return 2;
        }
        ptcal_rig_clock host = b->rig.clock;
        simrig_rig(&c->sim, &b->rig);
        b->rig.clock = host; /* settle times really pass */
        return 0;
    }
    if (rep || !strcmp(c->pan, "replay") || !strcmp(c->tilt, "replay")) {
        if (!(rep && !strcmp(c->pan, "replay") && !strcmp(c->tilt, "replay"))) {
            fprintf(stderr, "ptcal: replay must be used for the camera and both axes\n");
            return 2;
        }
        errno = 0;
        ptcal_status st = replay_open(c->camera + 7, &b->rp);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: replay %s: cannot read the recorded sequence (%s); %s left as it was\n",
                    c->camera + 7, errno ? strerror(errno) : ptcal_strerror(st), c->out);
            return 1;
        }
        replay_rig(&b->rp, &b->rig);
        return 0;
    }
    int vw = 640, vh = 480;
    if (!strncmp(c->camera, "harness:", 8)) {
        if (harness_cam_open(c->camera + 8, &b->hcam) != PTCAL_OK) {
            fprintf(stderr, "ptcal: harness socket path too long: %s\n", c->camera + 8);
            return 2;
        }
        b->rig.camera = (ptcal_rig_camera){&harness_cam_ops, &b->hcam};
    } else if (!strncmp(c->camera, "v4l2:", 5) && sscanf(c->camera + 5, "%255[^:]", b->vpath) == 1 &&
               (c->camera[5 + strlen(b->vpath)] == 0 ||
                (sscanf(c->camera + 6 + strlen(b->vpath), "%dx%d", &vw, &vh) == 2 && vw >= 16 && vh >= 16))) {
        ptcal_status st = ptcal_v4l2_open(&(ptcal_v4l2_config){b->vpath, vw, vh}, &b->vcam);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: %s: %s; %s left as it was\n", b->vpath, ptcal_strerror(st), c->out);
            return 1;
        }
        b->vcam_open = 1;
        b->rig.camera = (ptcal_rig_camera){&ptcal_v4l2_camera_ops, &b->vcam};
    } else {
        fprintf(stderr, "ptcal: unsupported camera '%s' (sim, harness:SOCKET, v4l2:DEVICE[:WxH], replay:DIR)\n",
                c->camera);
        return 2;
    }
    return open_axes(b, c->pan, c->tilt, c->out);
}

int open_axes(backends *b, const char *pan, const char *tilt, const char *out)
{
    const char *specs[2] = {pan, tilt};
    for (int k = 0; k < 2; k++) {
        int rc = open_axis(b, k, specs[k], out);
        if (rc == 2)
            fprintf(stderr,
                    "ptcal: unsupported axis '%s' (sim, maestro:PORT:CH[:US_PER_DEG], "
                    "pca9685:I2CDEV:ADDR:CH[:US_PER_DEG], gpiod:STEP,DIR[,EN[,HOME]][:STEPS_PER_DEG], replay)\n",
                    specs[k]);
        if (rc) {
            close_backends(b);
            return rc;
        }
    }
    return 0;
}

int rig_setup(int argc, char **argv, rig_cfg *c, backends *b, int record)
{
    const int rc = rig_parse(argc, argv, c, record);
    return rc ? rc : open_backends(b, c);
}
