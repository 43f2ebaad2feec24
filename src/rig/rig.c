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

size_t ptcal_rig_workspace_size(int width, int height)
{
    size_t a = ptcal_align_workspace_size(width, height, 0);
    if (a == 0)
        return 0;
    const size_t px = (size_t)width * (size_t)height;
    return 2 * al8(px) + al8(2 * px) + a + 8;
}

typedef struct run {
    const ptcal_camera_ops *cam;
    const ptcal_clock_ops *clock;
    const ptcal_rig_plan *plan;
    ptcal_progress_fn progress;
    void *user;
    long t0;
    int step, total;
} run;

static int tick(run *r, const char *what)
{
    if (r->progress)
        r->progress(r->user, ++r->step, r->total, what);
    if (r->clock && r->clock->now_ms && r->plan->deadline_ms > 0 &&
        r->clock->now_ms(r->clock->ctx) - r->t0 > r->plan->deadline_ms)
        return PTCAL_ERR_TIMEOUT;
    return PTCAL_OK;
}

/* A settled axis must read back (when it can) what it was told. */
static int check_position(const run *r, const ptcal_axis_ops *ax, ptcal_real want)
{
    if (!ax->position)
        return PTCAL_OK;
    ptcal_real got;
    int st = ax->position(ax->ctx, &got);
    if (st != PTCAL_OK)
        return st;
    return ptcal_isfinite_r(got) && RFABS(got - want) <= r->plan->max_position_error ? PTCAL_OK : PTCAL_ERR_DEVICE;
}

static int move_both(run *r, const ptcal_axis_ops *pan, const ptcal_axis_ops *tilt, ptcal_real p, ptcal_real t)
{
    int st = pan->move(pan->ctx, p);
    if (st == PTCAL_OK)
        st = tilt->move(tilt->ctx, t);
    if (st == PTCAL_OK)
        st = pan->wait(pan->ctx, r->plan->move_timeout_ms);
    if (st == PTCAL_OK)
        st = tilt->wait(tilt->ctx, r->plan->move_timeout_ms);
    if (st == PTCAL_OK)
        st = check_position(r, pan, p);
    if (st == PTCAL_OK)
        st = check_position(r, tilt, t);
    if (st == PTCAL_OK && r->clock && r->clock->sleep_ms && r->plan->settle_ms > 0)
        r->clock->sleep_ms(r->clock->ctx, r->plan->settle_ms);
    return st;
}

/* Grab one frame to flush what was buffered during the move, then average
 * frames_per_pose frames into out. */
static int capture(run *r, int w, int h, unsigned short *sum, unsigned char *out)
{
    ptcal_image f;
    int st = r->cam->grab(r->cam->ctx, &f, r->plan->grab_timeout_ms);
    if (st != PTCAL_OK)
        return st;
    const int nf = r->plan->frames_per_pose;
    for (size_t i = 0; i < (size_t)w * (size_t)h; i++)
        sum[i] = 0;
    for (int k = 0; k < nf; k++) {
        st = r->cam->grab(r->cam->ctx, &f, r->plan->grab_timeout_ms);
        if (st != PTCAL_OK)
            return st;
        if (f.width != w || f.height != h || !f.data || f.stride < w)
            return PTCAL_ERR_DEVICE;
        for (int y = 0; y < h; y++) {
            const unsigned char *src = f.data + (size_t)y * (size_t)f.stride;
            unsigned short *d = sum + (size_t)y * (size_t)w;
            for (int x = 0; x < w; x++)
                d[x] = (unsigned short)(d[x] + src[x]);
        }
    }
    for (size_t i = 0; i < (size_t)w * (size_t)h; i++)
        out[i] = (unsigned char)((sum[i] + (unsigned)nf / 2) / (unsigned)nf);
    return PTCAL_OK;
}

/* K0 R^T K0^-1 for the commanded rotation, R = Ry(pan) Rx(tilt). */
static void seed(ptcal_real f, int w, int h, ptcal_real pan_deg, ptcal_real tilt_deg, ptcal_real out[9])
{
    const ptcal_real a = pan_deg * RPI / R_(180.0), b = tilt_deg * RPI / R_(180.0);
    const ptcal_real ca = RCOS(a), sa = RSIN(a), cb = RCOS(b), sb = RSIN(b);
    /* R = Ry(a) Rx(b); R^T */
    const ptcal_real r[9] = {ca, sa * sb, sa * cb, 0, cb, -sb, -sa, ca * sb, ca * cb};
    ptcal_real rt[9], k[9], ki[9], t[9];
    ptcal_mat3_transpose(r, rt);
    const ptcal_real cx = R_(0.5) * (ptcal_real)(w - 1), cy = R_(0.5) * (ptcal_real)(h - 1);
    const ptcal_real km[9] = {f, 0, cx, 0, f, cy, 0, 0, 1}, kim[9] = {1 / f, 0, -cx / f, 0, 1 / f, -cy / f, 0, 0, 1};
    for (int i = 0; i < 9; i++) {
        k[i] = km[i];
        ki[i] = kim[i];
    }
    ptcal_mat3_mul(k, rt, t);
    ptcal_mat3_mul(t, ki, out);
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

ptcal_status ptcal_rig_calibrate(const ptcal_camera_ops *cam, const ptcal_axis_ops *pan, const ptcal_axis_ops *tilt,
                        const ptcal_clock_ops *clock, const ptcal_rig_plan *plan_in, ptcal_progress_fn progress,
                        void *user, void *work, size_t work_size, ptcal_rig_result *res)
{
    ptcal_rig_plan plan;
    if (plan_in)
        plan = *plan_in;
    else
        ptcal_rig_plan_default(&plan);
    if (!cam || !cam->start || !cam->grab || !cam->stop || !pan || !pan->move || !pan->wait || !pan->home ||
        !tilt || !tilt->move || !tilt->wait || !tilt->home || !work || !res || ((size_t)work & 7u) || !plan_ok(&plan))
        return PTCAL_ERR_ARG;
    const int nposes = plan.both_directions ? 4 : 2;
    run r = {cam, clock, &plan, progress, user, 0, 0, 5 + 2 * nposes};
    if (clock && clock->now_ms)
        r.t0 = clock->now_ms(clock->ctx);
    int w = 0, h = 0;
    /* with an open op, exposure is locked before streaming starts (V4L2
     * wants the controls set before STREAMON); without one, after start */
    int st = cam->open ? cam->open(cam->ctx) : PTCAL_OK;
    if (st == PTCAL_OK && cam->open && cam->lock_exposure)
        st = cam->lock_exposure(cam->ctx);
    if (st == PTCAL_OK)
        st = cam->start(cam->ctx, &w, &h);
    if (st != PTCAL_OK) {
        if (cam->close)
            cam->close(cam->ctx);
        return st;
    }
    /* from here every failure stops the camera */
    const size_t px = (size_t)w * (size_t)h, need = ptcal_rig_workspace_size(w, h);
    ptcal_real hs[PTCAL_RIG_MAX_POSES][9];
    ptcal_real cmd[PTCAL_RIG_MAX_POSES][2];
    ptcal_align_quality aq[PTCAL_RIG_MAX_POSES];
    ptcal_result cal;
    if (w < 16 || h < 16 || need == 0) {
        st = PTCAL_ERR_DEVICE;
        goto fail;
    }
    if (work_size < need) {
        st = PTCAL_ERR_WORKSPACE;
        goto fail;
    }
    unsigned char *ref = (unsigned char *)work, *cur = ref + al8(px);
    unsigned short *sum = (unsigned short *)(void *)(cur + al8(px));
    void *awork = (unsigned char *)sum + al8(2 * px);
    const size_t asize = ptcal_align_workspace_size(w, h, 0);

    if ((st = tick(&r, "homing the axes")) != PTCAL_OK)
        goto fail;
    if ((st = pan->home(pan->ctx)) != PTCAL_OK || (st = tilt->home(tilt->ctx)) != PTCAL_OK ||
        (st = move_both(&r, pan, tilt, 0, 0)) != PTCAL_OK)
        goto fail;
    if ((st = tick(&r, "locking exposure")) != PTCAL_OK)
        goto fail;
    if (!cam->open && cam->lock_exposure && (st = cam->lock_exposure(cam->ctx)) != PTCAL_OK)
        goto fail;
    if ((st = tick(&r, "capturing the reference")) != PTCAL_OK || (st = capture(&r, w, h, sum, ref)) != PTCAL_OK)
        goto fail;
    const ptcal_real f0 = R_(0.5) * (ptcal_real)w / (ptcal_real)RSIN(plan.nominal_hfov_deg * RPI / R_(360.0)) *
                          (ptcal_real)RCOS(plan.nominal_hfov_deg * RPI / R_(360.0));
    const ptcal_real poses[4][2] = {{plan.pan_deg, 0}, {0, plan.tilt_deg}, {-plan.pan_deg, 0}, {0, -plan.tilt_deg}};
    for (int i = 0; i < nposes; i++) {
        if ((st = tick(&r, poses[i][0] != 0 ? "panning" : "tilting")) != PTCAL_OK)
            goto fail;
        if ((st = move_both(&r, pan, tilt, poses[i][0], poses[i][1])) != PTCAL_OK)
            goto fail;
        if ((st = tick(&r, "capturing and aligning")) != PTCAL_OK || (st = capture(&r, w, h, sum, cur)) != PTCAL_OK)
            goto fail;
        ptcal_real g[9];
        seed(f0, w, h, poses[i][0], poses[i][1], g);
        ptcal_align_options ao;
        ptcal_align_options_default(&ao);
        ao.initial = g;
        ptcal_image ia = {w, h, w, ref}, ib = {w, h, w, cur};
        if ((st = ptcal_align(&ia, &ib, &ao, awork, asize, hs[i], &aq[i])) != PTCAL_OK)
            goto fail;
        cmd[i][0] = poses[i][0];
        cmd[i][1] = poses[i][1];
    }
    if ((st = tick(&r, "returning home")) != PTCAL_OK || (st = move_both(&r, pan, tilt, 0, 0)) != PTCAL_OK)
        goto fail;
    if ((st = tick(&r, "calibrating")) != PTCAL_OK)
        goto fail;
    ptcal_options co;
    ptcal_options_default(&co);
    co.width = (ptcal_real)w;
    co.height = (ptcal_real)h;
    co.constraints = plan.constraints;
    if ((st = ptcal_calibrate(&hs[0][0], nposes, &co, &cal)) != PTCAL_OK)
        goto fail;
    st = cam->stop(cam->ctx);
    if (cam->close) {
        int sc = cam->close(cam->ctx);
        if (st == PTCAL_OK)
            st = sc;
    }
    if (st != PTCAL_OK)
        return st;

    /* measured angles and the rig axes: Q = K^-1 H K = R^T, so the camera
     * turned by the motion's angle about minus its axis */
    /* nothing can fail from here: fill the caller's result directly */
    ptcal_rig_result *out = res;
    out->calib = cal;
    out->n = nposes;
    out->width = w;
    out->height = h;
    ptcal_real pa[3] = {0, 0, 0}, ta[3] = {0, 0, 0}, pn = 0, pd = 0, tn = 0, td = 0;
    int worst_rot = 0, worst_sigma = 0;
    for (int i = 0; i < nposes; i++) {
        const ptcal_motion *m = &cal.motion[i];
        const int is_pan = cmd[i][0] != 0;
        const ptcal_real c = is_pan ? cmd[i][0] : cmd[i][1];
        /* the camera turned by m->angle about -m->axis; orient that axis
         * like the commanded one (+y for pan, +x for tilt) and sign the angle */
        const ptcal_real ax[3] = {-m->axis[0], -m->axis[1], -m->axis[2]};
        const ptcal_real sgn = (is_pan ? ax[1] : ax[0]) >= 0 ? R_(1.0) : R_(-1.0);
        const ptcal_real meas = sgn * m->angle * R_(180.0) / RPI;
        out->commanded_deg[i] = c;
        out->measured_deg[i] = meas;
        out->align[i] = aq[i];
        for (int k = 0; k < 3; k++) {
            if (is_pan)
                pa[k] += sgn * ax[k];
            else
                ta[k] += sgn * ax[k];
        }
        if (is_pan) {
            pn += meas * c;
            pd += c * c;
        } else {
            tn += meas * c;
            td += c * c;
        }
        worst_rot |= m->rotation_error > plan.max_rotation_error;
        worst_sigma |= aq[i].corner_sigma > plan.max_corner_sigma;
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
    if (!(out->pan_gain >= plan.min_servo_gain && out->pan_gain <= plan.max_servo_gain &&
          out->tilt_gain >= plan.min_servo_gain && out->tilt_gain <= plan.max_servo_gain))
        out->gate |= PTCAL_GATE_SERVO;
    if (!(RFABS(cal.fx / cal.fy - 1) <= plan.max_aspect_error))
        out->gate |= PTCAL_GATE_ASPECT;
    out->pass = out->gate == 0;
    return PTCAL_OK;
fail:
    cam->stop(cam->ctx);
    if (cam->close)
        cam->close(cam->ctx);
    return st;
}
