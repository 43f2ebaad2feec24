/* SPDX-License-Identifier: MIT */
/*
 * The capture session: begin (open, lock the exposure, start), home,
 * capture (move, wait, check, settle, flush, average), end, and the
 * deadline every step checks; also the frame size before streaming.
 */
#include "rig/rig_int.h"

/* The ops the routine cannot do without. */
static int has_mandatory_ops(const ptcal_rig *rig)
{
    const ptcal_camera_ops *c = rig ? rig->camera.ops : 0;
    const ptcal_axis_ops *p = rig ? rig->pan.ops : 0, *t = rig ? rig->tilt.ops : 0;
    return c && c->start && c->grab && c->stop && p && p->move && p->wait && p->home && t && t->move && t->wait &&
           t->home;
}

static long now(const ptcal_rig_session *s)
{
    const ptcal_rig_clock *c = &s->rig->clock;
    return c->ops && c->ops->now_ms ? c->ops->now_ms(c->ctx) : 0;
}

ptcal_status ptcal__rig_deadline(const ptcal_rig_session *s)
{
    if (s->plan.deadline_ms > 0 && now(s) - s->t0 > s->plan.deadline_ms)
        return PTCAL_ERR_TIMEOUT;
    return PTCAL_OK;
}

/* A wait inside the routine gets at most what is left of the deadline,
 * so that a servo that never settles or a camera that never delivers ends
 * the routine at its deadline, not a step timeout later.  -1: none left. */
static int budget(const ptcal_rig_session *s, int timeout_ms)
{
    if (s->plan.deadline_ms <= 0)
        return timeout_ms;
    const long left = s->plan.deadline_ms - (now(s) - s->t0);
    if (left <= 0)
        return -1;
    return left < (long)timeout_ms ? (int)left : timeout_ms;
}

ptcal_status ptcal_rig_begin(ptcal_rig_session *s, const ptcal_rig *rig, const ptcal_rig_plan *plan)
{
    if (!s)
        return PTCAL_ERR_ARG;
    s->open = 0;
    if (plan)
        s->plan = *plan;
    else
        ptcal_rig_plan_default(&s->plan);
    if (!has_mandatory_ops(rig) || !ptcal__rig_is_plan_valid(&s->plan))
        return PTCAL_ERR_ARG;
    s->rig = rig;
    s->t0 = now(s);
    const ptcal_camera_ops *c = rig->camera.ops;
    void *ctx = rig->camera.ctx;
    int w = 0, h = 0;
    ptcal_status st = c->open ? c->open(ctx) : PTCAL_OK;
    if (st == PTCAL_OK && c->lock_exposure)
        st = c->lock_exposure(ctx);
    if (st == PTCAL_OK) {
        st = c->start(ctx, &w, &h);
        if (st == PTCAL_OK && !ptcal__rig_is_size_ok(w, h)) {
            c->stop(ctx);
            st = PTCAL_ERR_DEVICE;
        }
    }
    if (st != PTCAL_OK) {
        if (c->close)
            c->close(ctx);
        return st;
    }
    s->width = w;
    s->height = h;
    s->open = 1;
    return PTCAL_OK;
}

ptcal_status ptcal_rig_end(ptcal_rig_session *s)
{
    if (!s || !s->open)
        return PTCAL_OK;
    s->open = 0;
    const ptcal_camera_ops *c = s->rig->camera.ops;
    ptcal_status st = c->stop(s->rig->camera.ctx);
    if (c->close) {
        const ptcal_status sc = c->close(s->rig->camera.ctx);
        if (st == PTCAL_OK)
            st = sc;
    }
    return st;
}

/* A settled axis must read back (when it can) what it was told. */
static ptcal_status check_position(const ptcal_rig_session *s, const ptcal_rig_axis *ax, ptcal_real want)
{
    if (!ax->ops->position)
        return PTCAL_OK;
    ptcal_real got;
    const ptcal_status st = ax->ops->position(ax->ctx, &got);
    if (st != PTCAL_OK)
        return st;
    return ptcal_isfinite_r(got) && RFABS(got - want) <= s->plan.max_position_error ? PTCAL_OK : PTCAL_ERR_DEVICE;
}

ptcal_status ptcal__rig_move(ptcal_rig_session *s, ptcal_real p, ptcal_real t)
{
    const ptcal_rig_axis *pan = &s->rig->pan, *tilt = &s->rig->tilt;
    const ptcal_rig_clock *clock = &s->rig->clock;
    ptcal_status st = pan->ops->move(pan->ctx, p);
    if (st == PTCAL_OK)
        st = tilt->ops->move(tilt->ctx, t);
    int b = 0;
    if (st == PTCAL_OK)
        st = (b = budget(s, s->plan.move_timeout_ms)) < 0 ? PTCAL_ERR_TIMEOUT : pan->ops->wait(pan->ctx, b);
    if (st == PTCAL_OK)
        st = (b = budget(s, s->plan.move_timeout_ms)) < 0 ? PTCAL_ERR_TIMEOUT : tilt->ops->wait(tilt->ctx, b);
    if (st == PTCAL_ERR_TIMEOUT && ptcal__rig_deadline(s) != PTCAL_OK)
        return PTCAL_ERR_TIMEOUT; /* the deadline's, whichever wait ran out */
    if (st == PTCAL_OK)
        st = check_position(s, pan, p);
    if (st == PTCAL_OK)
        st = check_position(s, tilt, t);
    if (st == PTCAL_OK && clock->ops && clock->ops->sleep_ms && s->plan.settle_ms > 0) {
        if ((b = budget(s, s->plan.settle_ms)) < 0)
            return PTCAL_ERR_TIMEOUT;
        clock->ops->sleep_ms(clock->ctx, b);
    }
    return st == PTCAL_OK ? ptcal__rig_deadline(s) : st;
}

ptcal_status ptcal_rig_home(ptcal_rig_session *s)
{
    if (!s || !s->open)
        return PTCAL_ERR_ARG;
    const ptcal_rig_axis *pan = &s->rig->pan, *tilt = &s->rig->tilt;
    ptcal_status st = pan->ops->home(pan->ctx);
    if (st == PTCAL_OK)
        st = tilt->ops->home(tilt->ctx);
    return st == PTCAL_OK ? ptcal__rig_move(s, 0, 0) : st;
}

ptcal_status ptcal_rig_capture(ptcal_rig_session *s, ptcal_real pan_deg, ptcal_real tilt_deg, void *scratch,
                               size_t scratch_size, unsigned char *out)
{
    if (!s || !s->open || !out || ((size_t)scratch & 1u) || !ptcal_isfinite_r(pan_deg) || !ptcal_isfinite_r(tilt_deg))
        return PTCAL_ERR_ARG;
    const int w = s->width, h = s->height;
    if (s->plan.frames_per_pose > 2 && (!scratch || scratch_size < ptcal_rig_capture_size(w, h)))
        return scratch ? PTCAL_ERR_WORKSPACE : PTCAL_ERR_ARG;
    ptcal_status st = ptcal__rig_move(s, pan_deg, tilt_deg);
    if (st != PTCAL_OK)
        return st;
    const ptcal_rig_camera *cam = &s->rig->camera;
    ptcal_image f;
    const size_t px = (size_t)w * (size_t)h;
    unsigned short *sum = (unsigned short *)scratch;
    const int nf = s->plan.frames_per_pose;
    /* up to two frames are averaged in out itself (exactly: (a + b + 1) / 2,
     * what the sums give); more need the 16-bit sums */
    const int in_place = nf <= 2;
    if (!in_place)
        for (size_t i = 0; i < px; i++)
            sum[i] = 0;
    /* k = 0 flushes what was buffered during the move */
    for (int k = 0; k <= nf; k++) {
        const int b = budget(s, s->plan.grab_timeout_ms);
        if (b < 0)
            return PTCAL_ERR_TIMEOUT;
        if ((st = cam->ops->grab(cam->ctx, &f, b)) != PTCAL_OK)
            return st == PTCAL_ERR_TIMEOUT && ptcal__rig_deadline(s) != PTCAL_OK ? PTCAL_ERR_TIMEOUT : st;
        if (f.width != w || f.height != h || !f.data || f.stride < w)
            return PTCAL_ERR_DEVICE;
        if (k == 0)
            continue;
        for (int y = 0; y < h; y++) {
            const unsigned char *src = f.data + (size_t)y * (size_t)f.stride;
            if (in_place) {
                unsigned char *o = out + (size_t)y * (size_t)w;
                if (k == 1)
                    for (int x = 0; x < w; x++)
                        o[x] = src[x];
                else
                    for (int x = 0; x < w; x++)
                        o[x] = (unsigned char)(((unsigned)o[x] + src[x] + 1u) >> 1);
                continue;
            }
            unsigned short *d = sum + (size_t)y * (size_t)w;
            for (int x = 0; x < w; x++)
                d[x] = (unsigned short)(d[x] + src[x]);
        }
    }
    if (!in_place)
        for (size_t i = 0; i < px; i++)
            out[i] = (unsigned char)((sum[i] + (unsigned)nf / 2) / (unsigned)nf);
    return ptcal__rig_deadline(s);
}

ptcal_status ptcal_rig_frame_size(const ptcal_rig *rig, int *width, int *height)
{
    if (!rig || !width || !height || !rig->camera.ops || !rig->camera.ops->size)
        return PTCAL_ERR_ARG;
    int w = 0, h = 0;
    const ptcal_status st = rig->camera.ops->size(rig->camera.ctx, &w, &h);
    if (st != PTCAL_OK)
        return st;
    if (!ptcal__rig_is_size_ok(w, h))
        return PTCAL_ERR_DEVICE;
    *width = w;
    *height = h;
    return PTCAL_OK;
}
