/* SPDX-License-Identifier: MIT */
/* A recorded sequence as a rig: frames served by the commanded pose. */
#include "replay.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "manifest.h"

void replay_close(replay *r)
{
    for (int i = 0; i < r->n; i++)
        pgm_free(&r->img[i]);
    r->n = 0;
}

ptcal_status replay_open(const char *dir, replay *r)
{
    /* the frames' manifest through the one strict reader of ptcal frames
     * (its error names the line); the frames with a commanded pose */
    static manifest m;
    char mp[4200];
    struct stat sb;
    memset(r, 0, sizeof *r);
    if (snprintf(mp, sizeof mp, "%s/manifest.txt", dir) >= (int)sizeof mp)
        return PTCAL_ERR_ARG;
    if (stat(mp, &sb) != 0)
        return PTCAL_ERR_NO_DEVICE;
    if (manifest_read(dir, &m) != 0)
        return PTCAL_ERR_DEVICE;
    ptcal_status st = PTCAL_OK;
    for (int i = 0; i < m.n && st == PTCAL_OK; i++) {
        if (!isfinite(m.pan[i]) || !isfinite(m.tilt[i]))
            continue;
        char err[200];
        if (r->n == REPLAY_MAX || image_read(m.path[i], &r->img[r->n], err, sizeof err) != 0) {
            st = PTCAL_ERR_DEVICE;
            break;
        }
        r->pan[r->n] = m.pan[i];
        r->tilt[r->n] = m.tilt[i];
        r->n++;
    }
    if (st == PTCAL_OK && r->n == 0)
        st = PTCAL_ERR_DEVICE;
    if (st != PTCAL_OK)
        replay_close(r);
    return st;
}

static ptcal_status rp_start(void *ctx, int *w, int *h)
{
    replay *r = ctx;
    *w = r->img[0].width;
    *h = r->img[0].height;
    return PTCAL_OK;
}

static ptcal_status rp_grab(void *ctx, ptcal_image *f, int timeout_ms)
{
    (void)timeout_ms;
    replay *r = ctx;
    for (int i = 0; i < r->n; i++)
        if (fabs(r->pan[i] - r->pan_cmd) < 1e-6 && fabs(r->tilt[i] - r->tilt_cmd) < 1e-6) {
            f->width = r->img[i].width;
            f->height = r->img[i].height;
            f->stride = r->img[i].width;
            f->data = r->img[i].gray8;
            return PTCAL_OK;
        }
    return PTCAL_ERR_DEVICE; /* no frame recorded at this pose */
}

static ptcal_status rp_stop(void *ctx)
{
    (void)ctx;
    return PTCAL_OK;
}

static ptcal_status rp_pan(void *ctx, ptcal_real d)
{
    ((replay *)ctx)->pan_cmd = (double)d;
    return PTCAL_OK;
}

static ptcal_status rp_tilt(void *ctx, ptcal_real d)
{
    ((replay *)ctx)->tilt_cmd = (double)d;
    return PTCAL_OK;
}

static ptcal_status rp_home_pan(void *ctx) { return rp_pan(ctx, 0); }
static ptcal_status rp_home_tilt(void *ctx) { return rp_tilt(ctx, 0); }

static ptcal_status rp_wait(void *ctx, int ms)
{
    (void)ctx;
    (void)ms;
    return PTCAL_OK;
}

static const ptcal_camera_ops replay_camera_ops = {
    .start = rp_start, .grab = rp_grab, .stop = rp_stop, .size = rp_start};
static const ptcal_axis_ops replay_pan_ops = {.home = rp_home_pan, .move = rp_pan, .wait = rp_wait};
static const ptcal_axis_ops replay_tilt_ops = {.home = rp_home_tilt, .move = rp_tilt, .wait = rp_wait};

void replay_rig(replay *r, ptcal_rig *rig)
{
    rig->camera = (ptcal_rig_camera){&replay_camera_ops, r};
    rig->pan = (ptcal_rig_axis){&replay_pan_ops, r};
    rig->tilt = (ptcal_rig_axis){&replay_tilt_ops, r};
    rig->clock = (ptcal_rig_clock){0, 0};
}
