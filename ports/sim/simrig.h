/* SPDX-License-Identifier: MIT */
/* A simulated pan-tilt rig behind the ptcal ops tables: the virtual servos
 * drive a virtual camera that renders the procedural texture for the
 * current pose, with a known K, rig axes a few degrees off the camera axes
 * and servo gains that are not exactly nominal.  Faults on demand. */
#ifndef PTCAL_SIMRIG_H
#define PTCAL_SIMRIG_H

#include <stdlib.h>
#include <string.h>

#include "texture.h"
#include "util/m3.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct simrig {
    int w, h;
    double k[5];   /* fx fy skew cx cy */
    double k1, k2; /* radial distortion (OpenCV's model) */
    double pan_axis[3], tilt_axis[3];
    double pan_gain, tilt_gain; /* real degrees per commanded degree */
    double pan_cmd, tilt_cmd;
    double noise;
    unsigned seed;
    unsigned char *frame;
    int started, stopped, locked, grabs;
    /* faults */
    int grab_fail_at; /* grab number that fails (0 = never) */
    int grab_fail_status;
    int shrink_at;        /* from this grab on, 16 x 16 frames (0 = never) */
    int wait_fail;        /* axis wait returns PTCAL_ERR_TIMEOUT */
    int wait_hang;        /* ... after using up its whole timeout on the clock */
    long longest_wait_ms; /* the longest timeout a wait was given */
    double stuck_deg;     /* the pan servo reads back this far off */
    long clock_ms, ms_per_sleep;
} simrig;

static ptcal_status sim_start(void *ctx, int *w, int *h)
{
    simrig *s = ctx;
    s->started = 1;
    s->frame = malloc((size_t)s->w * s->h);
    *w = s->w;
    *h = s->h;
    return s->frame ? PTCAL_OK : PTCAL_ERR_DEVICE;
}

static ptcal_status sim_lock(void *ctx)
{
    ((simrig *)ctx)->locked = 1;
    return PTCAL_OK;
}

static ptcal_status sim_grab(void *ctx, ptcal_image *f, int timeout_ms)
{
    (void)timeout_ms;
    simrig *s = ctx;
    s->grabs++;
    if (s->grab_fail_at && s->grabs >= s->grab_fail_at)
        return s->grab_fail_status;
    if (s->shrink_at && s->grabs >= s->shrink_at) /* a camera that changes its mode mid-run */
        s->w = s->h = 16;
    /* camera rotation R = Rot(pan_axis, g_p pan) Rot(tilt_axis, g_t tilt);
     * a pixel x sees reference pixel K R K^-1 x; the texture at 2x density */
    double rp[9], rt[9], r[9], t[9], hinv[9];
    m3_rot(s->pan_axis, s->pan_gain * s->pan_cmd * M_PI / 180, rp);
    m3_rot(s->tilt_axis, s->tilt_gain * s->tilt_cmd * M_PI / 180, rt);
    m3_mul(rp, rt, r);
    const double s2[9] = {2, 0, 0, 0, 2, 0, 0, 0, 1};
    m3_conj(s->k, r, t);
    m3_mul(s2, t, hinv);
    if (s->k1 == 0 && s->k2 == 0) {
        ti_render(s->frame, s->w, s->h, s->w, hinv, 1, 0, s->noise, s->seed + (unsigned)s->grabs * 7919u, 7);
    } else {
        /* through the lens: pixel -> undistorted -> the ideal pixel that
         * K R K^-1 maps into the reference, 2x2 samples a pixel */
        unsigned sd = s->seed + (unsigned)s->grabs * 7919u;
        const double fx = s->k[0], fy = s->k[1], sk = s->k[2], cx = s->k[3], cy = s->k[4];
        for (int y = 0; y < s->h; y++)
            for (int x = 0; x < s->w; x++) {
                double acc = 0;
                for (int q = 0; q < 4; q++) {
                    const double u = x - 0.25 + 0.5 * (q & 1), v = y - 0.25 + 0.5 * (q >> 1);
                    const double yd = (v - cy) / fy, xd = (u - cx - sk * yd) / fx;
                    double px = xd, py = yd;
                    for (int it = 0; it < 12; it++) {
                        const double r2 = px * px + py * py, g = 1 + s->k1 * r2 + s->k2 * r2 * r2;
                        px = xd / g;
                        py = yd / g;
                    }
                    const double iu = fx * px + sk * py + cx, iv = fy * py + cy;
                    const double z = hinv[6] * iu + hinv[7] * iv + hinv[8];
                    acc += ti_texture((hinv[0] * iu + hinv[1] * iv + hinv[2]) / z,
                                      (hinv[3] * iu + hinv[4] * iv + hinv[5]) / z, 7);
                }
                const double val = acc / 4 + (s->noise > 0 ? s->noise * ti_gauss(&sd) : 0);
                s->frame[(size_t)y * s->w + x] = (unsigned char)(val < 0 ? 0 : val > 255 ? 255 : val + 0.5);
            }
    }
    f->width = s->w;
    f->height = s->h;
    f->stride = s->w;
    f->data = s->frame;
    return PTCAL_OK;
}

static ptcal_status sim_stop(void *ctx)
{
    simrig *s = ctx;
    s->stopped++;
    free(s->frame);
    s->frame = NULL;
    return PTCAL_OK;
}

static ptcal_status sim_pan_move(void *ctx, ptcal_real deg)
{
    ((simrig *)ctx)->pan_cmd = deg;
    return PTCAL_OK;
}

static ptcal_status sim_tilt_move(void *ctx, ptcal_real deg)
{
    ((simrig *)ctx)->tilt_cmd = deg;
    return PTCAL_OK;
}

static ptcal_status sim_wait(void *ctx, int timeout_ms)
{
    simrig *s = ctx;
    if (timeout_ms > s->longest_wait_ms)
        s->longest_wait_ms = timeout_ms;
    if (s->wait_hang) {
        s->clock_ms += timeout_ms; /* a servo that never settles: the wait runs out */
        return PTCAL_ERR_TIMEOUT;
    }
    return s->wait_fail ? PTCAL_ERR_TIMEOUT : PTCAL_OK;
}

static ptcal_status sim_pan_position(void *ctx, ptcal_real *deg)
{
    simrig *s = ctx;
    *deg = (ptcal_real)(s->pan_cmd + s->stuck_deg);
    return PTCAL_OK;
}

static ptcal_status sim_tilt_position(void *ctx, ptcal_real *deg)
{
    *deg = (ptcal_real)((simrig *)ctx)->tilt_cmd;
    return PTCAL_OK;
}

static ptcal_status sim_pan_home(void *ctx)
{
    ((simrig *)ctx)->pan_cmd = 0;
    return PTCAL_OK;
}

static ptcal_status sim_tilt_home(void *ctx)
{
    ((simrig *)ctx)->tilt_cmd = 0;
    return PTCAL_OK;
}

static long sim_now(void *ctx) { return ((simrig *)ctx)->clock_ms; }

static void sim_sleep(void *ctx, int ms)
{
    simrig *s = ctx;
    s->clock_ms += ms + s->ms_per_sleep;
}

static inline void simrig_default(simrig *s)
{
    memset(s, 0, sizeof *s);
    s->w = 320;
    s->h = 240;
    const double k[5] = {300, 305, 0.3, 165, 118};
    memcpy(s->k, k, sizeof k);
    const double pa[3] = {0.03, 1, -0.02}, ta[3] = {1, 0.02, 0.035};
    memcpy(s->pan_axis, pa, sizeof pa);
    memcpy(s->tilt_axis, ta, sizeof ta);
    s->pan_gain = 1.07;
    s->tilt_gain = 0.95;
    s->noise = 1.0;
    s->seed = 17;
}

static ptcal_status sim_size(void *ctx, int *w, int *h)
{
    const simrig *s = ctx;
    *w = s->w;
    *h = s->h;
    return PTCAL_OK;
}

static const ptcal_camera_ops simrig_camera_ops = {
    .lock_exposure = sim_lock, .start = sim_start, .grab = sim_grab, .stop = sim_stop, .size = sim_size};
static const ptcal_axis_ops simrig_pan_ops = {
    .home = sim_pan_home, .move = sim_pan_move, .wait = sim_wait, .position = sim_pan_position};
static const ptcal_axis_ops simrig_tilt_ops = {
    .home = sim_tilt_home, .move = sim_tilt_move, .wait = sim_wait, .position = sim_tilt_position};
static const ptcal_clock_ops simrig_clock_ops = {.now_ms = sim_now, .sleep_ms = sim_sleep};

/* The whole simulated rig, its virtual clock included. */
static inline void simrig_rig(simrig *s, ptcal_rig *rig)
{
    rig->camera = (ptcal_rig_camera){&simrig_camera_ops, s};
    rig->pan = (ptcal_rig_axis){&simrig_pan_ops, s};
    rig->tilt = (ptcal_rig_axis){&simrig_tilt_ops, s};
    rig->clock = (ptcal_rig_clock){&simrig_clock_ops, s};
}

#endif
