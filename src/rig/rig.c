/* SPDX-License-Identifier: MIT */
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
    p->constraints = PTCAL_ZERO_SKEW;
    p->track_points = PTCAL_RIG_TRACK_AUTO;
    p->distortion = PTCAL_DISTORTION_K1K2;
    p->max_rms_px = R_(0.5);
    p->max_focal_sigma = R_(0.01);
    p->max_rotation_error = R_(0.02);
    p->max_corner_sigma = R_(0.25);
    p->min_servo_gain = R_(0.7);
    p->max_servo_gain = R_(1.3);
    p->max_aspect_error = R_(0.1);
    p->max_position_error = R_(0.5);
    p->align_points = 0;
    p->align_search = PTCAL_ALIGN_SEARCH_AUTO;
    p->align_levels = 0;
    p->method = PTCAL_METHOD_AUTO;
}

int ptcal_rig_align_points(const ptcal_rig_plan *plan, int width, int height)
{
    if (width < 16 || height < 16 || width > 32768 || height > 32768)
        return 0;
    if (plan && plan->align_points > 0)
        return plan->align_points;
    /* enough texture for a rotation's 8 parameters at every size, within
     * a microcontroller's SRAM at QVGA and below (the tracked patches and
     * the refinement then give the accuracy): w h / 96 within [500, 10000]
     * (500 up to 240x200, 800 at 320x240, 3200 at 640x480) */
    const long n = (long)width * (long)height / 96;
    return n < 500 ? 500 : n > 10000 ? 10000 : (int)n;
}

int ptcal_rig_track_points(const ptcal_rig_plan *plan, int width, int height)
{
    if (width < 16 || height < 16 || width > 32768 || height > 32768)
        return 0;
    if (plan && plan->track_points >= 0)
        return plan->track_points;
    /* the refinement's statistics want a few hundred matches over the
     * poses, its memory grows with them: w h / 1536 per pose within
     * [100, 200] (100 up to 320x240, 200 from 640x480) */
    const long n = (long)width * (long)height / 1536;
    return n < 100 ? 100 : n > 200 ? 200 : (int)n;
}

static size_t al8(size_t n) { return (n + 7u) & ~(size_t)7u; }

/* The tracker's patch half-size: its default 7 (15 x 15) keeps a border
 * and a grid that leave only about 28 cells in a 160 x 120 frame; below
 * 240 x 180, 4 (9 x 9) gives the patches the plan asks for. */
static int track_radius(int w, int h) { return w < 240 || h < 180 ? 4 : 0; }

/* Frame sizes the routine takes: the aligner's own limits. */
static int size_ok(int w, int h) { return ptcal_align_workspace_size(w, h, 0) != 0; }

size_t ptcal_rig_capture_size(int width, int height)
{
    return size_ok(width, height) ? ptcal__sz_done(ptcal__sz_mul(2, ptcal__sz_mul((size_t)width, (size_t)height)))
                                  : 0;
}

/* The routine's scratch that does not fit a small stack: the homographies,
 * alignment reports, the linear and refined results, and the matches. */
typedef struct scratch {
    ptcal_real cmd[PTCAL_RIG_MAX_POSES][2];
    ptcal_real hs[PTCAL_RIG_MAX_POSES][9];
    ptcal_align_quality aq[PTCAL_RIG_MAX_POSES];
    ptcal_result cal;
    ptcal_refine_result rr;
    /* with the distortion model switched off: the likelihood-ratio
     * statistic of a k1 k2 model against none, on the same matches */
    ptcal_refine_result check;
    ptcal_real model_lr;
    /* with square pixels declared: the same statistic for a free aspect
     * (zero skew kept) against fx = fy, and that fit's fx / fy (1 when
     * not measured) */
    ptcal_real aspect_lr, aspect_free;
    /* how far each check's fx or fy is from the plan's (relative): a
     * declaration the data cannot test, but on which K depends */
    ptcal_real model_moved, aspect_moved;
    /* per pose: the tracked patches did not confirm the alignment */
    int unverified[PTCAL_RIG_MAX_POSES];
    /* without a refinement: the linear K's spread under the alignments'
     * uncertainty (relative, fx and fy; the free-aspect fit's fx / fy),
     * and the draws' homographies and results */
    ptcal_real lin_sigma[2], aspect_sigma;
    ptcal_real hd[PTCAL_RIG_MAX_POSES][9];
    ptcal_result draw;
} scratch;

/* The alignment's independent check when the routine tracks: at least 12
 * patches, and half of them within 2 px of where H sends them (each patch
 * found by its own correlation, at full resolution, within max_shift of
 * H's prediction: a wrong H leaves them scattered or lost).  Distortion
 * bends the view from H by up to a pixel or two at the edges. */
static int verified(const ptcal_real h[9], const ptcal_real *pts, int n)
{
    int near = 0;
    for (int k = 0; k < n; k++) {
        const ptcal_real *p = pts + 4 * k;
        const ptcal_real z = h[6] * p[0] + h[7] * p[1] + h[8];
        if (!(z > 0))
            continue;
        const ptcal_real dx = (h[0] * p[0] + h[1] * p[1] + h[2]) / z - p[2];
        const ptcal_real dy = (h[3] * p[0] + h[4] * p[1] + h[5]) / z - p[3];
        near += dx * dx + dy * dy <= 4;
    }
    return n >= 12 && 2 * near >= n;
}

static int plan_ok(const ptcal_rig_plan *p);

/* The largest of what runs in the shared area one after the other: a
 * pose's capture (the averaging sums), its alignment and tracking, then
 * the refinement. */
static size_t shared_size(const ptcal_rig_plan *p, int w, int h)
{
    const int tn = ptcal_rig_track_points(p, w, h);
    const int np = p->both_directions ? 4 : 2, nm = np * tn;
    const size_t a = ptcal_align_workspace_size(w, h, ptcal_rig_align_points(p, w, h));
    const size_t t = tn ? ptcal_track_workspace_size(w, h, track_radius(w, h)) : 1;
    const size_t r = tn ? ptcal_refine_workspace_size(np + 1, nm) : 1;
    /* the sums only for more than two frames a pose (see ptcal_rig_capture) */
    const size_t c = p->frames_per_pose > 2 ? ptcal_rig_capture_size(w, h) : 1;
    if (!a || !t || !r || !c) /* one of them too large: 0 for the whole */
        return 0;
    size_t m = a > t ? a : t;
    m = m > r ? m : r;
    return m > c ? m : c;
}

size_t ptcal_rig_workspace_size(const ptcal_rig_plan *plan, int width, int height)
{
    ptcal_rig_plan def;
    if (!plan) {
        ptcal_rig_plan_default(&def);
        plan = &def;
    }
    if (!size_ok(width, height) || !plan_ok(plan))
        return 0;
    const size_t px = ptcal__sz_mul((size_t)width, (size_t)height);
    const size_t sh = shared_size(plan, width, height);
    const int np = plan->both_directions ? 4 : 2, tn = ptcal_rig_track_points(plan, width, height);
    if (!sh)
        return 0;
    size_t n = ptcal__sz_mul(2, ptcal__sz_al8(px));
    n = ptcal__sz_add(n, al8(sizeof(scratch)));
    n = ptcal__sz_add(n, al8((size_t)np * (size_t)tn * sizeof(ptcal_match)));
    n = ptcal__sz_add(n, al8((size_t)tn * 4u * sizeof(ptcal_real)));
    return ptcal__sz_done(ptcal__sz_add(n, ptcal__sz_add(sh, 8)));
}

static int plan_ok(const ptcal_rig_plan *p)
{
    return ptcal_isfinite_r(p->pan_deg) && ptcal_isfinite_r(p->tilt_deg) && RFABS(p->pan_deg) >= R_(0.5) &&
           RFABS(p->tilt_deg) >= R_(0.5) && RFABS(p->pan_deg) <= 45 && RFABS(p->tilt_deg) <= 45 &&
           p->frames_per_pose >= 1 && p->frames_per_pose <= 16 && p->settle_ms >= 0 && p->settle_ms <= 10000 &&
           p->grab_timeout_ms > 0 && p->grab_timeout_ms <= 60000 && p->move_timeout_ms > 0 &&
           p->move_timeout_ms <= 60000 && p->deadline_ms >= 0 && p->deadline_ms <= 3600000 &&
           p->nominal_hfov_deg > 5 && p->nominal_hfov_deg < 170 &&
           p->max_rotation_error > 0 && p->max_corner_sigma > 0 && p->min_servo_gain > 0 &&
           p->max_servo_gain > p->min_servo_gain && p->max_aspect_error > 0 && p->max_position_error > 0 &&
           (p->track_points >= 0 || p->track_points == PTCAL_RIG_TRACK_AUTO) &&
           p->track_points <= PTCAL_RIG_MAX_TRACK &&
           (unsigned)p->distortion <= (unsigned)PTCAL_DISTORTION_K1K2 && p->max_rms_px > 0 && p->max_focal_sigma > 0 &&
           p->align_points >= 0 && p->align_points <= 1000000 && p->align_levels >= 0 &&
           p->align_levels <= PTCAL_ALIGN_MAX_LEVELS && p->align_search >= PTCAL_ALIGN_SEARCH_AUTO &&
           p->align_search <= 64 && (unsigned)p->method <= (unsigned)PTCAL_METHOD_ALG2;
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
    int b = 0;
    if (st == PTCAL_OK)
        st = (b = budget(s, s->plan.move_timeout_ms)) < 0 ? PTCAL_ERR_TIMEOUT : pan->ops->wait(pan->ctx, b);
    if (st == PTCAL_OK)
        st = (b = budget(s, s->plan.move_timeout_ms)) < 0 ? PTCAL_ERR_TIMEOUT : tilt->ops->wait(tilt->ctx, b);
    if (st == PTCAL_ERR_TIMEOUT && deadline(s) != PTCAL_OK)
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
    if (!s || !s->open || !out || ((size_t)scratch & 1u) || !ptcal_isfinite_r(pan_deg) ||
        !ptcal_isfinite_r(tilt_deg))
        return PTCAL_ERR_ARG;
    const int w = s->width, h = s->height;
    if (s->plan.frames_per_pose > 2 && (!scratch || scratch_size < ptcal_rig_capture_size(w, h)))
        return scratch ? PTCAL_ERR_WORKSPACE : PTCAL_ERR_ARG;
    ptcal_status st = move_both(s, pan_deg, tilt_deg);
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
            return st == PTCAL_ERR_TIMEOUT && deadline(s) != PTCAL_OK ? PTCAL_ERR_TIMEOUT : st;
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

/* The likelihood-ratio statistic above which the model the plan switched
 * off fits significantly better (chi-square, 2 degrees of freedom: p ~ 5e-5). */
#define MODEL_LR_LIMIT R_(20.0)
/* The same for one degree of freedom (the aspect): p ~ 5e-5. */
#define ASPECT_LR_LIMIT R_(16.5)
/* Without a refinement there is no likelihood: a free-aspect linear K
 * whose fx / fy is this far from 1, three times its spread included,
 * contradicts square pixels or cannot confirm them (the constrained K is
 * then off by up to that much in fx or fy). */
#define LINEAR_ASPECT_LIMIT R_(0.04)

/* Draws of the linear K's spread (see linear_spread). */
#define LINEAR_DRAWS 8

/* The plan's constraints with a free aspect (zero skew kept): the check of
 * a square-pixel declaration. */
static unsigned free_aspect(unsigned constraints) { return (constraints & ~PTCAL_SQUARE_PIXEL) | PTCAL_ZERO_SKEW; }

typedef struct run {
    ptcal_rig_session s;
    ptcal_progress_fn progress;
    void *user;
    int step, total, nposes, nmatch;
    const char *what; /* the step under way, for the polls inside it */
    scratch *x;
    ptcal_match *m;
    ptcal_real *pts;
    void *shared;
} run;

static ptcal_status tick(run *r, const char *what)
{
    r->what = what;
    if (r->progress && r->progress(r->user, ++r->step, r->total, what) != 0)
        return PTCAL_ERR_CANCELLED;
    return deadline(&r->s);
}

/* The polls inside a long step: the same step again. */
static int poll(void *user)
{
    const run *r = user;
    return r->progress && r->progress(r->user, r->step, r->total, r->what) != 0;
}

/* Without a refinement the gate has no covariance, so the linear K's
 * spread is measured: each pose's H moved by its alignment's corner sigma
 * (a random +-a on each of the 8 parameters in normalised coordinates,
 * which moves the corners by about 3a), K solved again, LINEAR_DRAWS
 * times; the RMS relative change of fx and fy, and (square pixels
 * declared) of the free-aspect fit's fx / fy.  A small noisy frame's
 * linear K can be off by several per cent with nothing else to say so
 * (fuzz_rig: 92 x 76, noise 2.8, a free-aspect fy 4 % off let a 6 %
 * non-square camera pass as square). */
static PTCAL_NOINLINE void linear_spread(run *r, scratch *x, ptcal_options *co, int w, int h, int square)
{
    const ptcal_real cx = R_(0.5) * (ptcal_real)(w - 1), cy = R_(0.5) * (ptcal_real)(h - 1);
    const ptcal_real sc = R_(0.5) * (ptcal_real)(w > h ? w : h);
    const ptcal_real f0[2] = {x->cal.K[0], x->cal.K[4]};
    ptcal_real acc[3] = {0, 0, 0};
    unsigned seed = 2463534242u;
    int ok = 0;
    const unsigned keep = co->constraints;
    for (int k = 0; k < LINEAR_DRAWS; k++) {
        for (int i = 0; i < r->nposes; i++) {
            /* H' = T^-1 (I + E) T H, T: x -> (x - c) / sc (the perturbation
             * in normalised coordinates, B's side) */
            const ptcal_real ti[9] = {sc, 0, cx, 0, sc, cy, 0, 0, 1}, tn[9] = {1 / sc, 0, -cx / sc, 0, 1 / sc, -cy / sc, 0, 0, 1};
            const ptcal_real a = x->aq[i].corner_sigma / (R_(3.0) * sc);
            ptcal_real e[9], t[9], pt[9];
            for (int j = 0; j < 9; j++) {
                seed ^= seed << 13;
                seed ^= seed >> 17;
                seed ^= seed << 5;
                e[j] = (j % 4 == 0 ? R_(1.0) : 0) + (j < 8 ? ((seed >> 31) ? a : -a) : 0);
            }
            ptcal_mat3_mul(ti, e, t);
            ptcal_mat3_mul(t, tn, pt);
            ptcal_mat3_mul(pt, x->hs[i], x->hd[i]);
        }
        co->constraints = keep;
        if (ptcal_calibrate(x->hd[0], r->nposes, co, &x->draw) != PTCAL_OK)
            continue;
        const ptcal_real dx = x->draw.K[0] / f0[0] - 1, dy = x->draw.K[4] / f0[1] - 1;
        ptcal_real da = 0;
        if (square) {
            co->constraints = free_aspect(keep);
            if (ptcal_calibrate(x->hd[0], r->nposes, co, &x->draw) != PTCAL_OK)
                continue;
            da = x->draw.K[0] / x->draw.K[4] - x->aspect_free;
        }
        acc[0] += dx * dx;
        acc[1] += dy * dy;
        acc[2] += da * da;
        ok++;
    }
    co->constraints = keep;
    /* draws that fail to solve say the K is not determined: no spread */
    for (int j = 0; j < 2; j++)
        x->lin_sigma[j] = ok == LINEAR_DRAWS ? RSQRT(acc[j] / (ptcal_real)ok) : R_(1e30);
    x->aspect_sigma = ok == LINEAR_DRAWS ? RSQRT(acc[2] / (ptcal_real)ok) : R_(1e30);
}

/* A check of the plan's model: the same matches refitted with what the
 * plan switched off (ro), into x->check; *lr is the likelihood-ratio
 * statistic of that fit against the plan's, *moved the larger relative
 * change of fx and fy (both 0 when the refit fails, which leaves the plan's
 * result standing).  Only a cancel is an error.  Not inlined: its frame
 * would add to the routine's deepest path, the alignment. */
static PTCAL_NOINLINE ptcal_status refit(run *r, scratch *x, size_t shared, const ptcal_refine_options *ro,
                                         ptcal_real *lr, ptcal_real *moved)
{
    *lr = 0;
    *moved = 0;
    const ptcal_status cs =
        ptcal_refine(r->m, r->nmatch, r->nposes + 1, x->cal.K, x->hs[0], ro, r->shared, shared, 0, &x->check);
    if (cs == PTCAL_OK && x->check.rms_px > 0) {
        const ptcal_real a = RFABS(x->check.fx / x->rr.fx - 1), b = RFABS(x->check.fy / x->rr.fy - 1);
        *lr = (ptcal_real)(2 * x->check.inliers) * R_(2.0) * RLOG1P(x->rr.rms_px / x->check.rms_px - 1);
        *moved = a > b ? a : b;
    }
    return cs == PTCAL_ERR_CANCELLED ? cs : PTCAL_OK;
}

/* Step 2: reference, poses, alignment seeded by the command, tracking,
 * the linear calibration, the refinement. */
static ptcal_status rig_run(run *r, unsigned char *ref, unsigned char *cur, void *sum)
{
    ptcal_rig_session *s = &r->s;
    const ptcal_rig_plan *pl = &s->plan;
    scratch *x = r->x;
    const int w = s->width, h = s->height;
    const size_t shared = shared_size(pl, w, h), ssize = shared;
    ptcal_status st;
    if ((st = tick(r, "homing the axes")) != PTCAL_OK || (st = ptcal_rig_home(s)) != PTCAL_OK)
        return st;
    if ((st = tick(r, "capturing the reference")) != PTCAL_OK ||
        (st = ptcal_rig_capture(s, 0, 0, sum, ssize, ref)) != PTCAL_OK)
        return st;
    const ptcal_real half = pl->nominal_hfov_deg * RPI / R_(360.0);
    const ptcal_real f0 = R_(0.5) * (ptcal_real)w / RSIN(half) * RCOS(half);
    const ptcal_real poses[4][2] = {{pl->pan_deg, 0}, {0, pl->tilt_deg}, {-pl->pan_deg, 0}, {0, -pl->tilt_deg}};
    r->nmatch = 0;
    for (int i = 0; i < r->nposes; i++) {
        if ((st = tick(r, poses[i][0] != 0 ? "panning" : "tilting")) != PTCAL_OK)
            return st;
        if ((st = ptcal_rig_capture(s, poses[i][0], poses[i][1], sum, ssize, cur)) != PTCAL_OK)
            return st;
        if ((st = tick(r, "aligning and tracking")) != PTCAL_OK)
            return st;
        ptcal_real g[9];
        ptcal_rig_commanded_h(f0, w, h, poses[i][0], poses[i][1], g);
        ptcal_align_options ao;
        ptcal_align_options_default(&ao);
        ao.initial = g;
        ao.max_points = ptcal_rig_align_points(pl, w, h);
        ao.search = pl->align_search;
        ao.levels = pl->align_levels;
        /* the routine locks the exposure: gain and bias cover what drift
         * is left, without the tone curve's two unknowns */
        ao.photometric = 2;
        ao.cancel = poll;
        ao.cancel_user = r;
        /* with tracking, the tracked patches check the alignment (below):
         * the feature path's own check, and its work, are not needed */
        if (pl->track_points > 0) {
            ao.fallback = 0;
            /* and they, not H, carry the accuracy to the refinement: H
             * to a hundredth of a pixel is enough to seed them */
            ao.tol = R_(0.01);
        }
        const ptcal_image ia = {w, h, w, ref}, ib = {w, h, w, cur};
        if ((st = ptcal_align(&ia, &ib, &ao, r->shared, shared, x->hs[i], &x->aq[i])) != PTCAL_OK)
            return st;
        x->cmd[i][0] = poses[i][0];
        x->cmd[i][1] = poses[i][1];
        if (pl->track_points > 0) {
            ptcal_track_options to;
            ptcal_track_options_default(&to);
            to.max_points = pl->track_points;
            to.cancel = poll;
            to.cancel_user = r;
            if (track_radius(w, h))
                to.radius = track_radius(w, h);
            int n = 0;
            if ((st = ptcal_track(&ia, &ib, x->hs[i], &to, r->shared, shared, r->pts, pl->track_points, &n)) !=
                PTCAL_OK)
                return st;
            x->unverified[i] = !verified(x->hs[i], r->pts, n);
            for (int k = 0; k < n; k++) {
                const ptcal_real *p = r->pts + 4 * k;
                r->m[r->nmatch++] = (ptcal_match){0, i + 1, p[0], p[1], p[2], p[3]};
            }
        }
    }
    if ((st = tick(r, "returning home")) != PTCAL_OK || (st = move_both(s, 0, 0)) != PTCAL_OK)
        return st;
    if ((st = tick(r, "calibrating")) != PTCAL_OK)
        return st;
    ptcal_options co;
    ptcal_options_default(&co);
    co.width = (ptcal_real)w;
    co.height = (ptcal_real)h;
    co.constraints = pl->constraints;
    co.method = pl->method;
    /* the known-axis methods: each pose's commanded axis (poses alternate
     * pan then tilt, see the pose table above) */
    ptcal_axis axes[PTCAL_RIG_MAX_POSES];
    for (int i = 0; i < r->nposes; i++)
        axes[i] = x->cmd[i][0] != 0 ? PTCAL_AXIS_Y : PTCAL_AXIS_X;
    if (pl->method == PTCAL_METHOD_FORMULA || pl->method == PTCAL_METHOD_ALG1)
        co.axes = axes;
    if ((pl->constraints & PTCAL_SQUARE_PIXEL) && pl->track_points == 0) {
        /* square pixels declared and nothing refined: does a free aspect
         * say otherwise?  (the refined path asks the refinement, below) */
        co.constraints = free_aspect(pl->constraints);
        if (ptcal_calibrate(x->hs[0], r->nposes, &co, &x->cal) == PTCAL_OK)
            x->aspect_free = x->cal.K[0] / x->cal.K[4];
        co.constraints = pl->constraints;
    }
    if ((st = ptcal_calibrate(x->hs[0], r->nposes, &co, &x->cal)) != PTCAL_OK)
        return st;
    if (pl->track_points == 0) {
        linear_spread(r, x, &co, w, h, (pl->constraints & PTCAL_SQUARE_PIXEL) != 0);
        return st;
    }
    ptcal_refine_options ro;
    ptcal_refine_options_default(&ro);
    ro.distortion = pl->distortion;
    ro.constraints = pl->constraints;
    ro.width = co.width;
    ro.height = co.height;
    ro.cancel = poll;
    ro.cancel_user = r;
    if ((st = ptcal_refine(r->m, r->nmatch, r->nposes + 1, x->cal.K, x->hs[0], &ro, r->shared, shared, 0, &x->rr)) !=
        PTCAL_OK)
        return st;
    if (pl->distortion == PTCAL_DISTORTION_NONE) {
        /* would a lens model fit significantly better?  Then the plan's
         * "no distortion" is wrong, and so is the K it gives */
        ro.distortion = PTCAL_DISTORTION_K1K2;
        if ((st = refit(r, x, shared, &ro, &x->model_lr, &x->model_moved)) != PTCAL_OK)
            return st;
        ro.distortion = pl->distortion;
    }
    if (pl->constraints & PTCAL_SQUARE_PIXEL) {
        /* square pixels declared: would a free aspect fit significantly
         * better?  fx = fy forced on a camera whose pixels are not square
         * passes the aspect check by construction */
        ro.constraints = free_aspect(pl->constraints);
        if ((st = refit(r, x, shared, &ro, &x->aspect_lr, &x->aspect_moved)) != PTCAL_OK)
            return st;
        if (x->aspect_lr > 0)
            x->aspect_free = x->check.fx / x->check.fy;
    }
    return PTCAL_OK;
}

/* Angle and unit axis of Q (Q = K^-1 H K, or a refined rotation). */
static void angle_axis(const ptcal_real q[9], ptcal_real *angle, ptcal_real axis[3])
{
    const ptcal_real v[3] = {q[7] - q[5], q[2] - q[6], q[3] - q[1]}, l = ptcal_vec3_norm(v);
    *angle = RATAN2(R_(0.5) * l, R_(0.5) * (q[0] + q[4] + q[8] - 1));
    for (int k = 0; k < 3; k++)
        axis[k] = l > 0 ? v[k] / l : 0;
}

/* The workspace: ref, cur, records, matches, track points, shared (the
 * capture's sums, then the aligner, tracker and refinement);
 * ptcal_rig_workspace_size adds the same up. */
static void carve(const ptcal_rig_plan *pl, int w, int h, void *work, unsigned char **ref, unsigned char **cur,
                  void **sum, run *r)
{
    const size_t px = (size_t)w * (size_t)h;
    const int np = pl->both_directions ? 4 : 2, tn = ptcal_rig_track_points(pl, w, h);
    unsigned char *p = (unsigned char *)work;
    *ref = p;
    *cur = p + al8(px);
    p += 2 * al8(px);
    r->x = (scratch *)(void *)p;
    /* the model checks: not measured (the square-pixel ones are read
     * only when they ran) */
    r->x->model_lr = 0;
    r->x->model_moved = 0;
    r->x->aspect_free = 1;
    r->x->lin_sigma[0] = r->x->lin_sigma[1] = r->x->aspect_sigma = 0;
    p += al8(sizeof(scratch));
    r->m = (ptcal_match *)(void *)p;
    p += al8((size_t)np * (size_t)tn * sizeof(ptcal_match));
    r->pts = (ptcal_real *)(void *)p;
    p += al8((size_t)tn * 4u * sizeof(ptcal_real));
    r->shared = p;
    *sum = p; /* a pose's capture is done before its alignment starts */
}

ptcal_status ptcal_rig_workspace_view(const ptcal_rig_plan *plan, const ptcal_rig_result *res, const void *work,
                                      ptcal_rig_view *view)
{
    ptcal_rig_plan def;
    if (!plan) {
        ptcal_rig_plan_default(&def);
        plan = &def;
    }
    if (!res || !work || !view || ((size_t)work & 7u) || !plan_ok(plan) || !size_ok(res->width, res->height))
        return PTCAL_ERR_ARG;
    run r;
    unsigned char *ref, *cur;
    void *sum;
    carve(plan, res->width, res->height, (void *)(size_t)work, &ref, &cur, &sum, &r);
    view->reference = ref;
    view->width = res->width;
    view->height = res->height;
    view->matches = r.m;
    view->n = res->refined ? res->refine.n : 0;
    return PTCAL_OK;
}

/* Step 3: measured angles, servo gains, rig axes and the gate.  Q = K^-1 H
 * K = R^T (the refinement's rotation of the pose), so the camera turned by
 * the motion's angle about minus its axis.  Nothing can fail here: it
 * fills the caller's result directly. */
static void rig_report(const run *r, ptcal_rig_result *out)
{
    const ptcal_rig_plan *plan = &r->s.plan;
    const scratch *x = r->x;
    const ptcal_result *cal = &x->cal;
    const int refined = plan->track_points > 0; /* resolved by ptcal_rig_calibrate */
    const ptcal_real *k = refined ? x->rr.K : cal->K;
    for (int i = 0; i < 9; i++)
        out->K[i] = k[i];
    out->fx = k[0];
    out->fy = k[4];
    out->skew = k[1];
    out->cx = k[2];
    out->cy = k[5];
    out->k1 = refined ? x->rr.k1 : 0;
    out->k2 = refined ? x->rr.k2 : 0;
    out->refined = refined;
    if (refined)
        out->refine = x->rr;
    out->calib = *cal;
    out->n = r->nposes;
    out->width = r->s.width;
    out->height = r->s.height;
    ptcal_real pa[3] = {0, 0, 0}, ta[3] = {0, 0, 0}, pn = 0, pd = 0, tn = 0, td = 0;
    int worst_rot = 0, worst_sigma = 0;
    for (int i = 0; i < r->nposes; i++) {
        const int is_pan = x->cmd[i][0] != 0;
        const ptcal_real c = is_pan ? x->cmd[i][0] : x->cmd[i][1];
        ptcal_real ang, ax[3];
        if (refined) {
            angle_axis(x->rr.R[i + 1], &ang, ax);
        } else {
            ang = cal->motion[i].angle;
            for (int j = 0; j < 3; j++)
                ax[j] = cal->motion[i].axis[j];
        }
        /* orient the axis like the commanded one (+y for pan, +x for tilt)
         * and sign the angle */
        for (int j = 0; j < 3; j++)
            ax[j] = -ax[j];
        const ptcal_real sgn = (is_pan ? ax[1] : ax[0]) >= 0 ? R_(1.0) : R_(-1.0);
        const ptcal_real meas = sgn * ang * R_(180.0) / RPI;
        out->commanded_deg[i] = c;
        out->measured_deg[i] = meas;
        out->align[i] = x->aq[i];
        ptcal_real *acc = is_pan ? pa : ta;
        for (int j = 0; j < 3; j++)
            acc[j] += sgn * ax[j];
        if (is_pan) {
            pn += meas * c;
            pd += c * c;
        } else {
            tn += meas * c;
            td += c * c;
        }
        worst_rot |= cal->motion[i].rotation_error > plan->max_rotation_error;
        worst_sigma |= x->aq[i].corner_sigma > plan->max_corner_sigma || (refined && x->unverified[i]);
    }
    out->pan_gain = pd > 0 ? pn / pd : 0;
    out->tilt_gain = td > 0 ? tn / td : 0;
    const ptcal_real pl = ptcal_vec3_norm(pa), tl = ptcal_vec3_norm(ta);
    for (int j = 0; j < 3; j++) {
        out->pan_axis[j] = pl > 0 ? pa[j] / pl : 0;
        out->tilt_axis[j] = tl > 0 ? ta[j] / tl : 0;
    }
    out->gate = 0;
    /* a homography bent by distortion is no rotation under the linear K:
     * with a refinement the reprojection error judges instead */
    if (worst_rot && !refined)
        out->gate |= PTCAL_GATE_ROTATION;
    if (worst_sigma)
        out->gate |= PTCAL_GATE_ALIGN;
    if (!(out->pan_gain >= plan->min_servo_gain && out->pan_gain <= plan->max_servo_gain &&
          out->tilt_gain >= plan->min_servo_gain && out->tilt_gain <= plan->max_servo_gain))
        out->gate |= PTCAL_GATE_SERVO;
    if (!(RFABS(out->fx / out->fy - 1) <= plan->max_aspect_error))
        out->gate |= PTCAL_GATE_ASPECT;
    /* square pixels declared: the aspect a free fit measures must not
     * differ from 1 significantly (refined) by more than the focal
     * tolerance, nor the free fit's focal lengths from the plan's by more
     * than it (weak data that cannot test the declaration, but on which K
     * depends) */
    if (plan->constraints & PTCAL_SQUARE_PIXEL) {
        const ptcal_real d = RFABS(x->aspect_free - 1);
        if (refined ? (x->aspect_lr > ASPECT_LR_LIMIT && d > plan->max_focal_sigma) ||
                          x->aspect_moved > plan->max_focal_sigma
                    : !(d + R_(3.0) * x->aspect_sigma <= LINEAR_ASPECT_LIMIT))
            out->gate |= PTCAL_GATE_ASPECT;
    }
    if (refined && !(x->rr.rms_px <= plan->max_rms_px))
        out->gate |= PTCAL_GATE_RMS;
    /* the lens: a k1 k2 model fits better than the plan's none, or gives
     * focal lengths farther than the focal tolerance from it (a mild lens
     * on a small frame: k1 = -0.03 at 127 x 84 moved f by 5.7 % without
     * fitting significantly better); or nothing measured it (no tracking)
     * while the plan allows a distorting lens, whose bias the linear K
     * carries unseen (+10 % at k1 = -0.07) */
    if ((refined && (x->model_lr > MODEL_LR_LIMIT || x->model_moved > plan->max_focal_sigma)) ||
        (!refined && plan->distortion != PTCAL_DISTORTION_NONE))
        out->gate |= PTCAL_GATE_MODEL;
    if (refined ? !(x->rr.sigma[PTCAL_P_FX] <= plan->max_focal_sigma * out->fx &&
                    x->rr.sigma[PTCAL_P_FY] <= plan->max_focal_sigma * out->fy)
                : !(x->lin_sigma[0] <= plan->max_focal_sigma && x->lin_sigma[1] <= plan->max_focal_sigma))
        out->gate |= PTCAL_GATE_SIGMA;
    out->pass = out->gate == 0;
}

ptcal_status ptcal_rig_frame_size(const ptcal_rig *rig, int *width, int *height)
{
    if (!rig || !width || !height || !rig->camera.ops || !rig->camera.ops->size)
        return PTCAL_ERR_ARG;
    int w = 0, h = 0;
    const ptcal_status st = rig->camera.ops->size(rig->camera.ctx, &w, &h);
    if (st != PTCAL_OK)
        return st;
    if (!size_ok(w, h))
        return PTCAL_ERR_DEVICE;
    *width = w;
    *height = h;
    return PTCAL_OK;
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
    /* the size first, where the camera knows it: a workspace too small is
     * refused before the camera streams or an axis moves */
    int pw = 0, ph = 0;
    if (rig && rig->camera.ops && rig->camera.ops->size) {
        const ptcal_status sst = ptcal_rig_frame_size(rig, &pw, &ph);
        if (sst != PTCAL_OK)
            return sst;
        const size_t pneed = ptcal_rig_workspace_size(plan, pw, ph);
        if (pneed == 0)
            return PTCAL_ERR_ARG;
        if (work_size < pneed)
            return PTCAL_ERR_WORKSPACE;
    }
    ptcal_status st = ptcal_rig_begin(&r.s, rig, plan);
    if (st != PTCAL_OK)
        return st;
    if (pw && (r.s.width != pw || r.s.height != ph)) {
        ptcal_rig_end(&r.s);
        return PTCAL_ERR_DEVICE; /* started at another size than it said */
    }
    r.nposes = r.s.plan.both_directions ? 4 : 2;
    r.total = 4 + 2 * r.nposes;
    const int w = r.s.width, h = r.s.height;
    /* the frame-size defaults, now that the size is known (the workspace
     * size of the resolved plan is that of the caller's) */
    r.s.plan.track_points = ptcal_rig_track_points(&r.s.plan, w, h);
    if (work_size < ptcal_rig_workspace_size(&r.s.plan, w, h)) {
        ptcal_rig_end(&r.s);
        return PTCAL_ERR_WORKSPACE;
    }
    unsigned char *ref, *cur;
    void *sum;
    carve(&r.s.plan, w, h, work, &ref, &cur, &sum, &r);
    st = rig_run(&r, ref, cur, sum);
    if (st != PTCAL_OK) {
        if (st == PTCAL_ERR_CANCELLED)
            (void)ptcal_rig_home(&r.s); /* a cancel leaves the rig at home (best effort) */
        ptcal_rig_end(&r.s);
        return st;
    }
    if ((st = ptcal_rig_end(&r.s)) != PTCAL_OK)
        return st;
    rig_report(&r, res);
    return PTCAL_OK;
}
