/* SPDX-License-Identifier: MIT */
/*
 * The rig's plan: its defaults and limits, the pose table every step reads,
 * the point budgets by frame size, and the workspace (its size, its carve
 * and the view of it after a run).
 */
#include "rig/rig_int.h"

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

/* The pose table: each pose turns one axis by the plan's angle for it, in
 * the sign given; the opposite ones only when the plan asks for both
 * directions.  Poses alternate pan then tilt, and the taken ones are a
 * prefix of the table.  A new pattern is a new table (PTCAL_RIG_MAX_POSES
 * and the static-size macro bound its length). */
static const struct {
    signed char pan, tilt;  /* +1, -1: the plan's angle, signed; 0: none */
    unsigned char opposite; /* 1: only with both_directions */
    ptcal_axis axis;
} pose_table[] = {
    {1, 0, 0, PTCAL_AXIS_Y},
    {0, 1, 0, PTCAL_AXIS_X},
    {-1, 0, 1, PTCAL_AXIS_Y},
    {0, -1, 1, PTCAL_AXIS_X},
};
#define POSE_TABLE_N ((int)(sizeof pose_table / sizeof pose_table[0]))
PTCAL__STATIC_ASSERT(sizeof pose_table / sizeof pose_table[0] <= PTCAL_RIG_MAX_POSES, pose_table_fits);

int ptcal__rig_pose_count(const ptcal_rig_plan *p)
{
    int n = 0;
    while (n < POSE_TABLE_N && (!pose_table[n].opposite || p->both_directions))
        n++;
    return n;
}

/* The plan's angle with the table's sign (a plain 0 where the pose does
 * not turn that axis). */
static ptcal_real signed_deg(int sign, ptcal_real deg) { return sign > 0 ? deg : sign < 0 ? -deg : 0; }

ptcal__rig_pose ptcal__rig_pose_at(const ptcal_rig_plan *p, int i)
{
    ptcal__rig_pose q;
    q.pan = signed_deg(pose_table[i].pan, p->pan_deg);
    q.tilt = signed_deg(pose_table[i].tilt, p->tilt_deg);
    q.axis = pose_table[i].axis;
    return q;
}

ptcal_real ptcal__rig_pose_deg(const ptcal__rig_pose *q) { return q->axis == PTCAL_AXIS_Y ? q->pan : q->tilt; }

int ptcal_rig_align_points(const ptcal_rig_plan *plan, int width, int height)
{
    if (!ptcal__frame_size_ok(width, height))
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
    if (!ptcal__frame_size_ok(width, height))
        return 0;
    if (plan && plan->track_points >= 0)
        return plan->track_points;
    /* the refinement's statistics want a few hundred matches over the
     * poses, its memory grows with them: w h / 1536 per pose within
     * [100, 200] (100 up to 320x240, 200 from 640x480) */
    const long n = (long)width * (long)height / 1536;
    return n < 100 ? 100 : n > 200 ? 200 : (int)n;
}

/* The tracker's patch half-size: its default 7 (15 x 15) keeps a border
 * and a grid that leave only about 28 cells in a 160 x 120 frame; below
 * 240 x 180, 4 (9 x 9) gives the patches the plan asks for. */
int ptcal__rig_track_radius(int w, int h) { return w < 240 || h < 180 ? 4 : 0; }

int ptcal__rig_is_size_ok(int w, int h) { return ptcal_align_workspace_size(w, h, 0) != 0; }

size_t ptcal_rig_capture_size(int width, int height)
{
    return ptcal__rig_is_size_ok(width, height)
               ? ptcal__sz_done(ptcal__sz_mul(2, ptcal__sz_mul((size_t)width, (size_t)height)))
               : 0;
}

int ptcal__rig_is_plan_valid(const ptcal_rig_plan *p)
{
    return ptcal_isfinite_r(p->pan_deg) && ptcal_isfinite_r(p->tilt_deg) && RFABS(p->pan_deg) >= R_(0.5) &&
           RFABS(p->tilt_deg) >= R_(0.5) && RFABS(p->pan_deg) <= 45 && RFABS(p->tilt_deg) <= 45 &&
           p->frames_per_pose >= 1 && p->frames_per_pose <= 16 && p->settle_ms >= 0 && p->settle_ms <= 10000 &&
           p->grab_timeout_ms > 0 && p->grab_timeout_ms <= 60000 && p->move_timeout_ms > 0 &&
           p->move_timeout_ms <= 60000 && p->deadline_ms >= 0 && p->deadline_ms <= 3600000 && p->nominal_hfov_deg > 5 &&
           p->nominal_hfov_deg < 170 && p->max_rotation_error > 0 && p->max_corner_sigma > 0 && p->min_servo_gain > 0 &&
           p->max_servo_gain > p->min_servo_gain && p->max_aspect_error > 0 && p->max_position_error > 0 &&
           (p->track_points >= 0 || p->track_points == PTCAL_RIG_TRACK_AUTO) &&
           p->track_points <= PTCAL_RIG_MAX_TRACK && (unsigned)p->distortion <= (unsigned)PTCAL_DISTORTION_K1K2 &&
           p->max_rms_px > 0 && p->max_focal_sigma > 0 && p->align_points >= 0 && p->align_points <= 1000000 &&
           p->align_levels >= 0 && p->align_levels <= PTCAL_ALIGN_MAX_LEVELS &&
           p->align_search >= PTCAL_ALIGN_SEARCH_AUTO && p->align_search <= 64 &&
           (unsigned)p->method <= (unsigned)PTCAL_METHOD_ALG2;
}

/* The largest of what runs in the shared area one after the other: a
 * pose's capture (the averaging sums), its alignment and tracking, then
 * the refinement. */
size_t ptcal__rig_shared_size(const ptcal_rig_plan *p, int w, int h)
{
    const int tn = ptcal_rig_track_points(p, w, h);
    const int np = ptcal__rig_pose_count(p), nm = np * tn;
    const size_t a = ptcal_align_workspace_size(w, h, ptcal_rig_align_points(p, w, h));
    const size_t t = tn ? ptcal_track_workspace_size(w, h, ptcal__rig_track_radius(w, h)) : 1;
    const size_t r = tn ? ptcal_refine_workspace_size(np + 1, nm) : 1;
    /* the sums only for more than two frames a pose (see ptcal_rig_capture) */
    const size_t c = p->frames_per_pose > 2 ? ptcal_rig_capture_size(w, h) : 1;
    if (!a || !t || !r || !c) /* one of them too large: 0 for the whole */
        return 0;
    size_t m = a > t ? a : t;
    m = m > r ? m : r;
    return m > c ? m : c;
}

/* The workspace, described once: the sizing pass totals it (the size
 * query), the carving pass lays it out in the caller's buffer (the run),
 * and the offsets alone give the view.  ref and cur: the reference and the
 * current frame; x: the records; m: the matches; pts: one pose's tracked
 * points; shared: the capture's sums, then the aligner, tracker and
 * refinement, one after the other (shared_size bytes). */
static size_t slice(ptcal__arena *a, size_t n)
{
    (void)ptcal__take(a, n, 8);
    return a->used - n; /* where it starts (meaningless once saturated, when the size is 0) */
}

static void layout(ptcal__arena *a, const ptcal_rig_plan *p, int w, int h, size_t shared, ptcal__rig_slices *s)
{
    const size_t px = ptcal__sz_mul((size_t)w, (size_t)h);
    const size_t np = (size_t)ptcal__rig_pose_count(p), tn = (size_t)ptcal_rig_track_points(p, w, h);
    s->ref = slice(a, px);
    s->cur = slice(a, px);
    s->x = slice(a, sizeof(ptcal__rig_scratch));
    s->m = slice(a, ptcal__sz_mul(np * tn, sizeof(ptcal_match)));
    s->pts = slice(a, ptcal__sz_mul(tn * 4u, sizeof(ptcal_real)));
    s->shared = slice(a, shared);
    /* 8 bytes of slack after the shared area, as the layout always had:
     * the published sizes (README, PTCAL_RIG_WORKSPACE_SIZE's margin)
     * stand */
    (void)ptcal__take(a, 8, 1);
}

size_t ptcal_rig_workspace_size(const ptcal_rig_plan *plan, int width, int height)
{
    ptcal_rig_plan def;
    if (!plan) {
        ptcal_rig_plan_default(&def);
        plan = &def;
    }
    if (!ptcal__rig_is_size_ok(width, height) || !ptcal__rig_is_plan_valid(plan))
        return 0;
    const size_t sh = ptcal__rig_shared_size(plan, width, height);
    if (!sh)
        return 0;
    ptcal__arena a = ptcal__arena_sizing();
    ptcal__rig_slices s;
    layout(&a, plan, width, height, sh, &s);
    return ptcal__arena_size(&a);
}

ptcal_status ptcal__rig_carve(const ptcal_rig_plan *pl, int w, int h, void *work, size_t work_size, ptcal__rig_run *r)
{
    const size_t sh = ptcal__rig_shared_size(pl, w, h);
    ptcal__arena a = ptcal__arena_carving(work, work_size);
    ptcal__rig_slices s;
    layout(&a, pl, w, h, sh, &s);
    if (!sh || !ptcal__arena_fits(&a))
        return PTCAL_ERR_WORKSPACE;
    unsigned char *base = (unsigned char *)work;
    r->ref = base + s.ref;
    r->cur = base + s.cur;
    r->x = (ptcal__rig_scratch *)(void *)(base + s.x);
    r->m = (ptcal_match *)(void *)(base + s.m);
    r->pts = (ptcal_real *)(void *)(base + s.pts);
    r->shared = base + s.shared; /* also the capture's sums: a pose's capture is done before its alignment */
    return PTCAL_OK;
}

/* The view of the run's workspace for a w x h run under plan (NULL: the
 * defaults): the offsets of its layout, from the sizing pass, so nothing
 * is written to the workspace. */
static ptcal_status view_of(const ptcal_rig_plan *plan, int w, int h, const void *work, ptcal_rig_view *view)
{
    ptcal_rig_plan def;
    if (!plan) {
        ptcal_rig_plan_default(&def);
        plan = &def;
    }
    if (!work || !view || ((size_t)work & 7u) || !ptcal__rig_is_plan_valid(plan) || !ptcal__rig_is_size_ok(w, h))
        return PTCAL_ERR_ARG;
    ptcal__arena a = ptcal__arena_sizing();
    ptcal__rig_slices s;
    layout(&a, plan, w, h, ptcal__rig_shared_size(plan, w, h), &s);
    const unsigned char *base = (const unsigned char *)work;
    const ptcal__rig_scratch *x = (const ptcal__rig_scratch *)(const void *)(base + s.x);
    const int refined = ptcal_rig_track_points(plan, w, h) > 0;
    view->reference = base + s.ref;
    view->width = w;
    view->height = h;
    view->matches = (const ptcal_match *)(const void *)(base + s.m);
    view->n = refined ? x->rr.n : 0;
    view->poses = ptcal__rig_pose_count(plan);
    view->commanded_deg = x->commanded_deg;
    view->measured_deg = x->measured_deg;
    view->align = x->aq;
    view->calib = &x->cal;
    view->refine = refined ? &x->rr : NULL;
    return PTCAL_OK;
}

ptcal_status ptcal_rig_workspace_view(const ptcal_rig_plan *plan, const ptcal_rig_result *res, const void *work,
                                      ptcal_rig_view *view)
{
    return res ? view_of(plan, res->width, res->height, work, view) : PTCAL_ERR_ARG;
}

ptcal_status ptcal_rig_summary_view(const ptcal_rig_plan *plan, const ptcal_rig_summary *res, const void *work,
                                    ptcal_rig_view *view)
{
    return res ? view_of(plan, res->width, res->height, work, view) : PTCAL_ERR_ARG;
}
