/* SPDX-License-Identifier: MIT */
/*
 * The routine: drive the axes through the plan's poses, capture and
 * average frames, align the reference to every pose (seeded by the
 * commanded rotation), track patches, calibrate, refine, and refit the
 * models the plan switched off for the gate.
 */
#include "rig/rig_int.h"

/* Draws of the linear K's spread (see linear_spread). */
#define LINEAR_DRAWS 8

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

/* The plan's constraints with a free aspect (zero skew kept): the check of
 * a square-pixel declaration. */
static unsigned free_aspect(unsigned constraints) { return (constraints & ~PTCAL_SQUARE_PIXEL) | PTCAL_ZERO_SKEW; }

static ptcal_status tick(ptcal__rig_run *r, const char *what)
{
    r->what = what;
    if (r->progress && r->progress(r->user, ++r->step, r->total, what) != 0)
        return PTCAL_ERR_CANCELLED;
    return ptcal__rig_deadline(&r->s);
}

/* The polls inside a long step: the same step again; 1 when the progress
 * callback asks to cancel. */
static int is_cancelled(void *user)
{
    const ptcal__rig_run *r = user;
    return r->progress && r->progress(r->user, r->step, r->total, r->what) != 0;
}

/* The alignment's independent check when the routine tracks: at least 12
 * patches, and half of them within 2 px of where H sends them (each patch
 * found by its own correlation, at full resolution, within max_shift of
 * H's prediction: a wrong H leaves them scattered or lost).  Distortion
 * bends the view from H by up to a pixel or two at the edges. */
static int is_verified(const ptcal_real h[9], const ptcal_real *pts, int n)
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

/* Pose i's patches tracked from the reference under its H, checked
 * against it, and appended to the matches (frame a = 0, b = i + 1). */
static ptcal_status track_pose(ptcal__rig_run *r, int i, const ptcal_image *ia, const ptcal_image *ib, size_t shared)
{
    const ptcal_rig_plan *pl = &r->s.plan;
    ptcal__rig_scratch *x = r->x;
    ptcal_track_options to;
    ptcal_track_options_default(&to);
    to.max_points = pl->track_points;
    to.cancel = is_cancelled;
    to.cancel_user = r;
    if (ptcal__rig_track_radius(ia->width, ia->height))
        to.radius = ptcal__rig_track_radius(ia->width, ia->height);
    int n = 0;
    const ptcal_status st = ptcal_track(ia, ib, x->hs[i], &to, r->shared, shared, r->pts, pl->track_points, &n);
    if (st != PTCAL_OK)
        return st;
    x->unverified[i] = !is_verified(x->hs[i], r->pts, n);
    for (int k = 0; k < n; k++) {
        const ptcal_real *p = r->pts + 4 * k;
        r->m[r->nmatch++] = (ptcal_match){0, i + 1, p[0], p[1], p[2], p[3]};
    }
    return PTCAL_OK;
}

/* Pose i: capture, align the reference to it seeded by the commanded
 * rotation (f0: the nominal focal length), track.  Not inlined: the
 * alignment is the routine's deepest path, and the pose loop's frame
 * should not add the calibration's options to it. */
static PTCAL_NOINLINE ptcal_status pose_step(ptcal__rig_run *r, int i, ptcal_real f0, size_t shared)
{
    ptcal_rig_session *s = &r->s;
    const ptcal_rig_plan *pl = &s->plan;
    const ptcal__rig_pose q = ptcal__rig_pose_at(pl, i);
    const int w = s->width, h = s->height;
    ptcal_status st;
    if ((st = tick(r, q.axis == PTCAL_AXIS_Y ? "panning" : "tilting")) != PTCAL_OK)
        return st;
    if ((st = ptcal_rig_capture(s, q.pan, q.tilt, r->shared, shared, r->cur)) != PTCAL_OK)
        return st;
    if ((st = tick(r, "aligning and tracking")) != PTCAL_OK)
        return st;
    ptcal_real g[9];
    ptcal_rig_commanded_h(f0, w, h, q.pan, q.tilt, g);
    ptcal_align_options ao;
    ptcal_align_options_default(&ao);
    ao.initial = g;
    ao.max_points = ptcal_rig_align_points(pl, w, h);
    ao.search = pl->align_search;
    ao.levels = pl->align_levels;
    /* the routine locks the exposure: gain and bias cover what drift is
     * left, without the tone curve's two unknowns */
    ao.photometric = 2;
    ao.cancel = is_cancelled;
    ao.cancel_user = r;
    /* with tracking, the tracked patches check the alignment (below): the
     * feature path's own check, and its work, are not needed */
    if (pl->track_points > 0) {
        ao.fallback = 0;
        /* and they, not H, carry the accuracy to the refinement: H to a
         * hundredth of a pixel is enough to seed them */
        ao.tol = R_(0.01);
    }
    const ptcal_image ia = {w, h, w, r->ref}, ib = {w, h, w, r->cur};
    if ((st = ptcal_align(&ia, &ib, &ao, r->shared, shared, r->x->hs[i], &r->x->aq[i])) != PTCAL_OK)
        return st;
    return pl->track_points > 0 ? track_pose(r, i, &ia, &ib, shared) : PTCAL_OK;
}

/* One draw of the spread: each pose's H moved by a random +-a on each of
 * its 8 parameters in normalised coordinates, into x->hd. */
static void perturb(ptcal__rig_scratch *x, int nposes, int w, int h, uint32_t *seed)
{
    const ptcal_real cx = R_(0.5) * (ptcal_real)(w - 1), cy = R_(0.5) * (ptcal_real)(h - 1);
    const ptcal_real sc = R_(0.5) * (ptcal_real)(w > h ? w : h);
    for (int i = 0; i < nposes; i++) {
        /* H' = T^-1 (I + E) T H, T: x -> (x - c) / sc (the perturbation in
         * normalised coordinates, B's side) */
        const ptcal_real ti[9] = {sc, 0, cx, 0, sc, cy, 0, 0, 1},
                         tn[9] = {1 / sc, 0, -cx / sc, 0, 1 / sc, -cy / sc, 0, 0, 1};
        const ptcal_real a = x->aq[i].corner_sigma / (R_(3.0) * sc);
        ptcal_real e[9], t[9], pt[9];
        for (int j = 0; j < 9; j++) {
            const uint32_t bit = ptcal__rand_next(seed) >> 31;
            e[j] = (j % 4 == 0 ? R_(1.0) : 0) + (j < 8 ? (bit ? a : -a) : 0);
        }
        ptcal_mat3_mul(ti, e, t);
        ptcal_mat3_mul(t, tn, pt);
        ptcal_mat3_mul(pt, x->hs[i], x->hd[i]);
    }
}

/* Without a refinement the gate has no covariance, so the linear K's
 * spread is measured: each pose's H moved by its alignment's corner sigma
 * (a random +-a on each of the 8 parameters in normalised coordinates,
 * which moves the corners by about 3a), K solved again under co,
 * LINEAR_DRAWS times; the RMS relative change of fx and fy, and (fa, the
 * free-aspect options, when square pixels are declared; else NULL) of the
 * free-aspect fit's fx / fy.  A small noisy frame's linear K can be off by
 * several per cent with nothing else to say so (fuzz_rig: 92 x 76, noise
 * 2.8, a free-aspect fy 4 % off let a 6 % non-square camera pass as
 * square). */
static PTCAL_NOINLINE void linear_spread(const ptcal__rig_run *r, const ptcal_options *co, const ptcal_options *fa)
{
    ptcal__rig_scratch *x = r->x;
    const ptcal_real f0[2] = {x->cal.K[0], x->cal.K[4]};
    ptcal_real acc[3] = {0, 0, 0};
    uint32_t seed = 2463534242u;
    int ok = 0;
    for (int k = 0; k < LINEAR_DRAWS; k++) {
        perturb(x, r->nposes, r->s.width, r->s.height, &seed);
        if (ptcal_calibrate(x->hd[0], r->nposes, co, &x->draw) != PTCAL_OK)
            continue;
        const ptcal_real dx = x->draw.K[0] / f0[0] - 1, dy = x->draw.K[4] / f0[1] - 1;
        ptcal_real da = 0;
        if (fa) {
            if (ptcal_calibrate(x->hd[0], r->nposes, fa, &x->draw) != PTCAL_OK)
                continue;
            da = x->draw.K[0] / x->draw.K[4] - x->aspect_free;
        }
        acc[0] += dx * dx;
        acc[1] += dy * dy;
        acc[2] += da * da;
        ok++;
    }
    /* draws that fail to solve say the K is not determined: no spread */
    for (int j = 0; j < 2; j++)
        x->lin_sigma[j] = ok == LINEAR_DRAWS ? RSQRT(acc[j] / (ptcal_real)ok) : PTCAL__BIG;
    x->aspect_sigma = ok == LINEAR_DRAWS ? RSQRT(acc[2] / (ptcal_real)ok) : PTCAL__BIG;
}

/* The linear calibration from the poses' homographies into x->cal, with
 * (nothing refined, square pixels declared) a free-aspect fit's fx / fy
 * and (nothing refined) the spread. */
static PTCAL_NOINLINE ptcal_status linear(const ptcal__rig_run *r)
{
    const ptcal_rig_plan *pl = &r->s.plan;
    ptcal__rig_scratch *x = r->x;
    ptcal_options co, fa;
    ptcal_options_default(&co);
    co.width = (ptcal_real)r->s.width;
    co.height = (ptcal_real)r->s.height;
    co.constraints = pl->constraints;
    co.method = pl->method;
    /* the known-axis methods: each pose's commanded axis */
    ptcal_axis axes[PTCAL_RIG_MAX_POSES];
    for (int i = 0; i < r->nposes; i++)
        axes[i] = ptcal__rig_pose_at(pl, i).axis;
    if (pl->method == PTCAL_METHOD_FORMULA || pl->method == PTCAL_METHOD_ALG1)
        co.axes = axes;
    const int square_check = (pl->constraints & PTCAL_SQUARE_PIXEL) && pl->track_points == 0;
    fa = co;
    fa.constraints = free_aspect(pl->constraints);
    if (square_check) {
        /* square pixels declared and nothing refined: does a free aspect
         * say otherwise?  (the refined path asks the refinement) */
        if (ptcal_calibrate(x->hs[0], r->nposes, &fa, &x->cal) == PTCAL_OK)
            x->aspect_free = x->cal.K[0] / x->cal.K[4];
    }
    const ptcal_status st = ptcal_calibrate(x->hs[0], r->nposes, &co, &x->cal);
    if (st == PTCAL_OK && pl->track_points == 0)
        linear_spread(r, &co, square_check ? &fa : NULL);
    return st;
}

/* A check of the plan's model: the same matches refitted with what the
 * plan switched off (ro), into x->check; *lr is the likelihood-ratio
 * statistic of that fit against the plan's, *moved the larger relative
 * change of fx and fy (both 0 when the refit fails, which leaves the plan's
 * result standing).  Only a cancel is an error.  Not inlined: its frame
 * would add to the routine's deepest path, the alignment. */
static PTCAL_NOINLINE ptcal_status refit(const ptcal__rig_run *r, size_t shared, const ptcal_refine_options *ro,
                                         ptcal_real *lr, ptcal_real *moved)
{
    ptcal__rig_scratch *x = r->x;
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

/* The refinement from the linear K over the tracked matches into x->rr,
 * then the refits of what the plan switched off. */
static PTCAL_NOINLINE ptcal_status refine(ptcal__rig_run *r, size_t shared)
{
    const ptcal_rig_plan *pl = &r->s.plan;
    ptcal__rig_scratch *x = r->x;
    ptcal_refine_options ro;
    ptcal_refine_options_default(&ro);
    ro.distortion = pl->distortion;
    ro.constraints = pl->constraints;
    ro.width = (ptcal_real)r->s.width;
    ro.height = (ptcal_real)r->s.height;
    ro.cancel = is_cancelled;
    ro.cancel_user = r;
    ptcal_status st =
        ptcal_refine(r->m, r->nmatch, r->nposes + 1, x->cal.K, x->hs[0], &ro, r->shared, shared, 0, &x->rr);
    if (st != PTCAL_OK)
        return st;
    if (pl->distortion == PTCAL_DISTORTION_NONE) {
        /* would a lens model fit significantly better?  Then the plan's
         * "no distortion" is wrong, and so is the K it gives */
        ptcal_refine_options lens = ro;
        lens.distortion = PTCAL_DISTORTION_K1K2;
        if ((st = refit(r, shared, &lens, &x->model_lr, &x->model_moved)) != PTCAL_OK)
            return st;
    }
    if (pl->constraints & PTCAL_SQUARE_PIXEL) {
        /* square pixels declared: would a free aspect fit significantly
         * better?  fx = fy forced on a camera whose pixels are not square
         * passes the aspect check by construction */
        ptcal_refine_options aspect = ro;
        aspect.constraints = free_aspect(pl->constraints);
        if ((st = refit(r, shared, &aspect, &x->aspect_lr, &x->aspect_moved)) != PTCAL_OK)
            return st;
        if (x->aspect_lr > 0)
            x->aspect_free = x->check.fx / x->check.fy;
    }
    return PTCAL_OK;
}

ptcal_status ptcal__rig_routine(ptcal__rig_run *r)
{
    ptcal_rig_session *s = &r->s;
    const ptcal_rig_plan *pl = &s->plan;
    const size_t shared = ptcal__rig_shared_size(pl, s->width, s->height);
    ptcal_status st;
    if ((st = tick(r, "homing the axes")) != PTCAL_OK || (st = ptcal_rig_home(s)) != PTCAL_OK)
        return st;
    if ((st = tick(r, "capturing the reference")) != PTCAL_OK ||
        (st = ptcal_rig_capture(s, 0, 0, r->shared, shared, r->ref)) != PTCAL_OK)
        return st;
    const ptcal_real half = pl->nominal_hfov_deg * RPI / R_(360.0);
    const ptcal_real f0 = R_(0.5) * (ptcal_real)s->width / RSIN(half) * RCOS(half);
    r->nmatch = 0;
    for (int i = 0; i < r->nposes; i++)
        if ((st = pose_step(r, i, f0, shared)) != PTCAL_OK)
            return st;
    if ((st = tick(r, "returning home")) != PTCAL_OK || (st = ptcal__rig_move(s, 0, 0)) != PTCAL_OK)
        return st;
    if ((st = tick(r, "calibrating")) != PTCAL_OK || (st = linear(r)) != PTCAL_OK)
        return st;
    return pl->track_points == 0 ? PTCAL_OK : refine(r, shared);
}

/* The model checks: not measured (the square-pixel ones are read only
 * when they ran). */
static void init_records(ptcal__rig_scratch *x)
{
    x->model_lr = 0;
    x->model_moved = 0;
    x->aspect_free = 1;
    x->lin_sigma[0] = x->lin_sigma[1] = x->aspect_sigma = 0;
}

/* Steps 1 and 2 into r, the camera stopped after: on PTCAL_OK the records
 * are ready for the report. */
static ptcal_status run(const ptcal_rig *rig, const ptcal_rig_plan *plan, void *work, size_t work_size,
                        ptcal__rig_run *r)
{
    /* Step 1: arguments, then the session (camera started) and its size */
    if (!work || ((size_t)work & 7u))
        return PTCAL_ERR_ARG;
    r->step = 0;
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
    ptcal_status st = ptcal_rig_begin(&r->s, rig, plan);
    if (st != PTCAL_OK)
        return st;
    if (pw && (r->s.width != pw || r->s.height != ph)) {
        ptcal_rig_end(&r->s);
        return PTCAL_ERR_DEVICE; /* started at another size than it said */
    }
    r->nposes = ptcal__rig_pose_count(&r->s.plan);
    r->total = 4 + 2 * r->nposes;
    const int w = r->s.width, h = r->s.height;
    /* the frame-size defaults, now that the size is known (the workspace
     * size of the resolved plan is that of the caller's) */
    r->s.plan.track_points = ptcal_rig_track_points(&r->s.plan, w, h);
    if (work_size < ptcal_rig_workspace_size(&r->s.plan, w, h) ||
        ptcal__rig_carve(&r->s.plan, w, h, work, work_size, r) != PTCAL_OK) {
        ptcal_rig_end(&r->s);
        return PTCAL_ERR_WORKSPACE;
    }
    init_records(r->x);
    st = ptcal__rig_routine(r);
    if (st != PTCAL_OK) {
        if (st == PTCAL_ERR_CANCELLED)
            (void)ptcal_rig_home(&r->s); /* a cancel leaves the rig at home (best effort) */
        ptcal_rig_end(&r->s);
        return st;
    }
    return ptcal_rig_end(&r->s);
}

/* The routine once, then one of the two reports (each fills only its own
 * result, and only on success). */
static ptcal_status run_and_report(const ptcal_rig *rig, const ptcal_rig_plan *plan, ptcal_progress_fn progress,
                                   void *user, void *work, size_t work_size, ptcal_rig_result *full,
                                   ptcal_rig_summary *summary)
{
    if (!full && !summary)
        return PTCAL_ERR_ARG;
    ptcal__rig_run r;
    r.progress = progress;
    r.user = user;
    const ptcal_status st = run(rig, plan, work, work_size, &r);
    if (st == PTCAL_OK && full)
        ptcal__rig_report(&r, full);
    if (st == PTCAL_OK && summary)
        ptcal__rig_summary(&r, summary);
    return st;
}

ptcal_status ptcal_rig_calibrate(const ptcal_rig *rig, const ptcal_rig_plan *plan, ptcal_progress_fn progress,
                                 void *user, void *work, size_t work_size, ptcal_rig_result *res)
{
    return run_and_report(rig, plan, progress, user, work, work_size, res, NULL);
}

ptcal_status ptcal_rig_calibrate_summary(const ptcal_rig *rig, const ptcal_rig_plan *plan, ptcal_progress_fn progress,
                                         void *user, void *work, size_t work_size, ptcal_rig_summary *res)
{
    return run_and_report(rig, plan, progress, user, work, work_size, NULL, res);
}
