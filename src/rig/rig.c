/*
 * The startup calibration routine: drive the axes through the plan, capture
 * and average frames, align the reference to every pose (seeded by the
 * commanded rotation), calibrate, and judge the result.
 *
 * Conventions.  A positive pan turns the camera about its +y axis (the rig
 * axis pan_axis, nearly y), a positive tilt about its +x axis; with the
 * camera rotated by R the reference maps to the new frame by
 * H = K R^T K^{-1} (x_new ~ H x_ref), which is what the seed uses.
 */
#include "base/real.h"
#include "ptcal/rig.h"

void ptcal_rig_plan_default(ptcal_rig_plan *p)
{
    if (!p)
        return;
    p->pan_deg = 8;
    p->tilt_deg = 6;
    p->both_directions = 1;
    p->settle_ms = 300;
    p->frames_per_pose = 2;
    p->grab_timeout_ms = 1000;
    p->move_timeout_ms = 3000;
    p->deadline_ms = 60000;
    p->nominal_hfov_deg = 60;
    p->constraints = 0;
    p->max_rotation_error = R_(0.02);
    p->max_corner_sigma = R_(0.25);
    p->min_servo_gain = R_(0.7);
    p->max_servo_gain = R_(1.3);
    p->max_aspect_error = R_(0.1);
    p->max_position_error = R_(0.5);
}

static size_t al8(size_t n) { return (n + 7u) & ~(size_t)7u; }

/* Frame sizes the routine takes: the aligner's own limits. */
static int size_ok(int w, int h) { return ptcal_align_workspace_size(w, h, 0) != 0; }

size_t ptcal_rig_capture_size(int width, int height)
{
    return size_ok(width, height) ? 2 * (size_t)width * (size_t)height : 0;
}

size_t ptcal_rig_workspace_size(int width, int height)
{
    if (!size_ok(width, height))
        return 0;
    const size_t px = (size_t)width * (size_t)height;
    return 2 * al8(px) + al8(ptcal_rig_capture_size(width, height)) + ptcal_align_workspace_size(width, height, 0) +
           8;
}

static int plan_ok(const ptcal_rig_plan *p)
{
    return ptcal_isfinite_r(p->pan_deg) && ptcal_isfinite_r(p->tilt_deg) && RFABS(p->pan_deg) >= R_(0.5) &&
           RFABS(p->tilt_deg) >= R_(0.5) && RFABS(p->pan_deg) <= 45 && RFABS(p->tilt_deg) <= 45 &&
           p->frames_per_pose >= 1 && p->frames_per_pose <= 16 && p->settle_ms >= 0 && p->grab_timeout_ms > 0 &&
           p->move_timeout_ms > 0 && p->deadline_ms >= 0 && p->nominal_hfov_deg > 5 && p->nominal_hfov_deg < 170 &&
           p->max_rotation_error > 0 && p->max_corner_sigma > 0 && p->min_servo_gain > 0 &&
           p->max_servo_gain > p->min_servo_gain && p->max_aspect_error > 0 && p->max_position_error > 0;
}

static int rig_ok(const ptcal_rig *rig)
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

static ptcal_status deadline(const ptcal_rig_session *s)
{
    if (s->plan.deadline_ms > 0 && now(s) - s->t0 > s->plan.deadline_ms)
        return PTCAL_ERR_TIMEOUT;
    return PTCAL_OK;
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
    if (!rig_ok(rig) || !plan_ok(&s->plan))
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
        if (st == PTCAL_OK && !size_ok(w, h)) {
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

static ptcal_status move_both(ptcal_rig_session *s, ptcal_real p, ptcal_real t)
{
    const ptcal_rig_axis *pan = &s->rig->pan, *tilt = &s->rig->tilt;
    const ptcal_rig_clock *clock = &s->rig->clock;
    ptcal_status st = pan->ops->move(pan->ctx, p);
    if (st == PTCAL_OK)
        st = tilt->ops->move(tilt->ctx, t);
    if (st == PTCAL_OK)
        st = pan->ops->wait(pan->ctx, s->plan.move_timeout_ms);
    if (st == PTCAL_OK)
        st = tilt->ops->wait(tilt->ctx, s->plan.move_timeout_ms);
    if (st == PTCAL_OK)
        st = check_position(s, pan, p);
    if (st == PTCAL_OK)
        st = check_position(s, tilt, t);
    if (st == PTCAL_OK && clock->ops && clock->ops->sleep_ms && s->plan.settle_ms > 0)
        clock->ops->sleep_ms(clock->ctx, s->plan.settle_ms);
    return st == PTCAL_OK ? deadline(s) : st;
}

ptcal_status ptcal_rig_home(ptcal_rig_session *s)
{
    if (!s || !s->open)
        return PTCAL_ERR_ARG;
    const ptcal_rig_axis *pan = &s->rig->pan, *tilt = &s->rig->tilt;
    ptcal_status st = pan->ops->home(pan->ctx);
    if (st == PTCAL_OK)
        st = tilt->ops->home(tilt->ctx);
    return st == PTCAL_OK ? move_both(s, 0, 0) : st;
}

ptcal_status ptcal_rig_capture(ptcal_rig_session *s, ptcal_real pan_deg, ptcal_real tilt_deg, void *scratch,
                               size_t scratch_size, unsigned char *out)
{
    if (!s || !s->open || !scratch || !out || ((size_t)scratch & 1u) || !ptcal_isfinite_r(pan_deg) ||
        !ptcal_isfinite_r(tilt_deg))
        return PTCAL_ERR_ARG;
    const int w = s->width, h = s->height;
    if (scratch_size < ptcal_rig_capture_size(w, h))
        return PTCAL_ERR_WORKSPACE;
    ptcal_status st = move_both(s, pan_deg, tilt_deg);
    if (st != PTCAL_OK)
        return st;
    const ptcal_rig_camera *cam = &s->rig->camera;
    ptcal_image f;
    const size_t px = (size_t)w * (size_t)h;
    unsigned short *sum = (unsigned short *)scratch;
    const int nf = s->plan.frames_per_pose;
    for (size_t i = 0; i < px; i++)
        sum[i] = 0;
    /* k = 0 flushes what was buffered during the move */
    for (int k = 0; k <= nf; k++) {
        if ((st = cam->ops->grab(cam->ctx, &f, s->plan.grab_timeout_ms)) != PTCAL_OK)
            return st;
        if (f.width != w || f.height != h || !f.data || f.stride < w)
            return PTCAL_ERR_DEVICE;
        if (k == 0)
            continue;
        for (int y = 0; y < h; y++) {
            const unsigned char *src = f.data + (size_t)y * (size_t)f.stride;
            unsigned short *d = sum + (size_t)y * (size_t)w;
            for (int x = 0; x < w; x++)
                d[x] = (unsigned short)(d[x] + src[x]);
        }
    }
    for (size_t i = 0; i < px; i++)
        out[i] = (unsigned char)((sum[i] + (unsigned)nf / 2) / (unsigned)nf);
    return deadline(s);
}

void ptcal_rig_commanded_h(ptcal_real f, int w, int h, ptcal_real pan_deg, ptcal_real tilt_deg, ptcal_real out[9])
{
    const ptcal_real a = pan_deg * RPI / R_(180.0), b = tilt_deg * RPI / R_(180.0);
    const ptcal_real ca = RCOS(a), sa = RSIN(a), cb = RCOS(b), sb = RSIN(b);
    /* R^T for R = Ry(a) Rx(b) */
    const ptcal_real rt[9] = {ca, 0, -sa, sa * sb, cb, ca * sb, sa * cb, -sb, ca * cb};
    const ptcal_real cx = R_(0.5) * (ptcal_real)(w - 1), cy = R_(0.5) * (ptcal_real)(h - 1);
    const ptcal_real k[9] = {f, 0, cx, 0, f, cy, 0, 0, 1};
    const ptcal_real ki[9] = {R_(1.0) / f, 0, -cx / f, 0, R_(1.0) / f, -cy / f, 0, 0, 1};
    ptcal_real t[9];
    ptcal_mat3_mul(k, rt, t);
    ptcal_mat3_mul(t, ki, out);
    for (int i = 0; i < 9; i++)
        out[i] /= out[8];
}

/* ---- the routine ---- */

typedef struct run {
    ptcal_rig_session s;
    ptcal_progress_fn progress;
    void *user;
    int step, total, nposes;
    ptcal_real cmd[PTCAL_RIG_MAX_POSES][2];
    ptcal_real hs[PTCAL_RIG_MAX_POSES][9];
    ptcal_align_quality aq[PTCAL_RIG_MAX_POSES];
} run;

static ptcal_status tick(run *r, const char *what)
{
    if (r->progress)
        r->progress(r->user, ++r->step, r->total, what);
    return deadline(&r->s);
}

/* Step 2: reference, poses, alignment seeded by the command, calibration. */
static ptcal_status rig_run(run *r, void *work, ptcal_result *cal)
{
    ptcal_rig_session *s = &r->s;
    const int w = s->width, h = s->height;
    const size_t px = (size_t)w * (size_t)h;
    unsigned char *ref = (unsigned char *)work, *cur = ref + al8(px);
    void *sum = cur + al8(px);
    const size_t ssize = ptcal_rig_capture_size(w, h);
    void *awork = (unsigned char *)sum + al8(ssize);
    const size_t asize = ptcal_align_workspace_size(w, h, 0);
    ptcal_status st;
    if ((st = tick(r, "homing the axes")) != PTCAL_OK || (st = ptcal_rig_home(s)) != PTCAL_OK)
        return st;
    if ((st = tick(r, "capturing the reference")) != PTCAL_OK ||
        (st = ptcal_rig_capture(s, 0, 0, sum, ssize, ref)) != PTCAL_OK)
        return st;
    const ptcal_real half = s->plan.nominal_hfov_deg * RPI / R_(360.0);
    const ptcal_real f0 = R_(0.5) * (ptcal_real)w / RSIN(half) * RCOS(half);
    const ptcal_real poses[4][2] = {
        {s->plan.pan_deg, 0}, {0, s->plan.tilt_deg}, {-s->plan.pan_deg, 0}, {0, -s->plan.tilt_deg}};
    for (int i = 0; i < r->nposes; i++) {
        if ((st = tick(r, poses[i][0] != 0 ? "panning" : "tilting")) != PTCAL_OK)
            return st;
        if ((st = ptcal_rig_capture(s, poses[i][0], poses[i][1], sum, ssize, cur)) != PTCAL_OK)
            return st;
        if ((st = tick(r, "aligning")) != PTCAL_OK)
            return st;
        ptcal_real g[9];
        ptcal_rig_commanded_h(f0, w, h, poses[i][0], poses[i][1], g);
        ptcal_align_options ao;
        ptcal_align_options_default(&ao);
        ao.initial = g;
        const ptcal_image ia = {w, h, w, ref}, ib = {w, h, w, cur};
        if ((st = ptcal_align(&ia, &ib, &ao, awork, asize, r->hs[i], &r->aq[i])) != PTCAL_OK)
            return st;
        r->cmd[i][0] = poses[i][0];
        r->cmd[i][1] = poses[i][1];
    }
    if ((st = tick(r, "returning home")) != PTCAL_OK || (st = move_both(s, 0, 0)) != PTCAL_OK)
        return st;
    if ((st = tick(r, "calibrating")) != PTCAL_OK)
        return st;
    ptcal_options co;
    ptcal_options_default(&co);
    co.width = (ptcal_real)w;
    co.height = (ptcal_real)h;
    co.constraints = s->plan.constraints;
    return ptcal_calibrate(r->hs[0], r->nposes, &co, cal);
}

/* Step 3: measured angles, servo gains, rig axes and the gate.  Q = K^-1 H K
 * = R^T, so the camera turned by the motion's angle about minus its axis.
 * Nothing can fail here: it fills the caller's result directly. */
static void rig_report(const run *r, const ptcal_result *cal, ptcal_rig_result *out)
{
    const ptcal_rig_plan *plan = &r->s.plan;
    out->calib = *cal;
    out->n = r->nposes;
    out->width = r->s.width;
    out->height = r->s.height;
    ptcal_real pa[3] = {0, 0, 0}, ta[3] = {0, 0, 0}, pn = 0, pd = 0, tn = 0, td = 0;
    int worst_rot = 0, worst_sigma = 0;
    for (int i = 0; i < r->nposes; i++) {
        const ptcal_motion *m = &cal->motion[i];
        const int is_pan = r->cmd[i][0] != 0;
        const ptcal_real c = is_pan ? r->cmd[i][0] : r->cmd[i][1];
        /* orient the axis like the commanded one (+y for pan, +x for tilt)
         * and sign the angle */
        const ptcal_real ax[3] = {-m->axis[0], -m->axis[1], -m->axis[2]};
        const ptcal_real sgn = (is_pan ? ax[1] : ax[0]) >= 0 ? R_(1.0) : R_(-1.0);
        const ptcal_real meas = sgn * m->angle * R_(180.0) / RPI;
        out->commanded_deg[i] = c;
        out->measured_deg[i] = meas;
        out->align[i] = r->aq[i];
        ptcal_real *acc = is_pan ? pa : ta;
        for (int k = 0; k < 3; k++)
            acc[k] += sgn * ax[k];
        if (is_pan) {
            pn += meas * c;
            pd += c * c;
        } else {
            tn += meas * c;
            td += c * c;
        }
        worst_rot |= m->rotation_error > plan->max_rotation_error;
        worst_sigma |= r->aq[i].corner_sigma > plan->max_corner_sigma;
    }
    out->pan_gain = pd > 0 ? pn / pd : 0;
    out->tilt_gain = td > 0 ? tn / td : 0;
    const ptcal_real pl = ptcal_vec3_norm(pa), tl = ptcal_vec3_norm(ta);
    for (int k = 0; k < 3; k++) {
        out->pan_axis[k] = pl > 0 ? pa[k] / pl : 0;
        out->tilt_axis[k] = tl > 0 ? ta[k] / tl : 0;
    }
    out->gate = 0;
    if (worst_rot)
        out->gate |= PTCAL_GATE_ROTATION;
    if (worst_sigma)
        out->gate |= PTCAL_GATE_ALIGN;
    if (!(out->pan_gain >= plan->min_servo_gain && out->pan_gain <= plan->max_servo_gain &&
          out->tilt_gain >= plan->min_servo_gain && out->tilt_gain <= plan->max_servo_gain))
        out->gate |= PTCAL_GATE_SERVO;
    if (!(RFABS(cal->fx / cal->fy - 1) <= plan->max_aspect_error))
        out->gate |= PTCAL_GATE_ASPECT;
    out->pass = out->gate == 0;
}

ptcal_status ptcal_rig_calibrate(const ptcal_rig *rig, const ptcal_rig_plan *plan, ptcal_progress_fn progress,
                                 void *user, void *work, size_t work_size, ptcal_rig_result *res)
{
    /* Step 1: arguments, then the session (camera started) and its size */
    if (!work || !res || ((size_t)work & 7u))
        return PTCAL_ERR_ARG;
    run r;
    r.progress = progress;
    r.user = user;
    r.step = 0;
    ptcal_status st = ptcal_rig_begin(&r.s, rig, plan);
    if (st != PTCAL_OK)
        return st;
    r.nposes = r.s.plan.both_directions ? 4 : 2;
    r.total = 4 + 2 * r.nposes;
    ptcal_result cal;
    if (work_size < ptcal_rig_workspace_size(r.s.width, r.s.height)) {
        ptcal_rig_end(&r.s);
        return PTCAL_ERR_WORKSPACE;
    }
    st = rig_run(&r, work, &cal);
    if (st != PTCAL_OK) {
        ptcal_rig_end(&r.s);
        return st;
    }
    if ((st = ptcal_rig_end(&r.s)) != PTCAL_OK)
        return st;
    rig_report(&r, &cal, res);
    return PTCAL_OK;
}
