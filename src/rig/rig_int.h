/* SPDX-License-Identifier: MIT */
/*
 * The startup routine's private header: the pose table, the routine's
 * records in the workspace, and what plan.c, session.c, routine.c and
 * gate.c give each other.  Not installed.
 *
 * Conventions.  A positive pan turns the camera about its +y axis (the rig
 * axis pan_axis, nearly y), a positive tilt about its +x axis; with the
 * camera rotated by R the reference maps to the new frame by
 * H = K R^T K^{-1} (x_new ~ H x_ref), which is what the seed uses.
 */
#ifndef PTCAL_RIG_INT_H
#define PTCAL_RIG_INT_H

#include "base/arena.h"
#include "base/real.h"
#include "ptcal/rig.h"

/* ---- plan.c: the plan, its poses and its budgets ---- */

/* One pose: the commanded pan and tilt (degrees) and the rig axis it turns
 * (PTCAL_AXIS_Y for a pan, PTCAL_AXIS_X for a tilt). */
typedef struct ptcal__rig_pose {
    ptcal_real pan, tilt;
    ptcal_axis axis;
} ptcal__rig_pose;

/* Poses the plan visits (the pose table's entries it takes). */
int ptcal__rig_pose_count(const ptcal_rig_plan *p);
/* Pose i (0 <= i < ptcal__rig_pose_count) of the plan. */
ptcal__rig_pose ptcal__rig_pose_at(const ptcal_rig_plan *p, int i);
/* The angle pose i commands on its own axis. */
ptcal_real ptcal__rig_pose_deg(const ptcal__rig_pose *q);

int ptcal__rig_is_plan_valid(const ptcal_rig_plan *p);
/* Frame sizes the routine takes: the aligner's own limits. */
int ptcal__rig_is_size_ok(int w, int h);
/* The tracker's patch half-size for w x h frames (0: its default). */
int ptcal__rig_track_radius(int w, int h);
/* The shared area's bytes (0: too large). */
size_t ptcal__rig_shared_size(const ptcal_rig_plan *p, int w, int h);

/* ---- the routine's records (in the workspace) ---- */

/* The routine's scratch that does not fit a small stack: the homographies,
 * alignment reports, the linear and refined results, and the matches. */
typedef struct ptcal__rig_scratch {
    /* per pose, for the report: the commanded angle on the pose's axis and
     * the measured one (signed, from the camera) */
    ptcal_real commanded_deg[PTCAL_RIG_MAX_POSES];
    ptcal_real measured_deg[PTCAL_RIG_MAX_POSES];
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
} ptcal__rig_scratch;

/* One run of the routine: the session, the progress, the records. */
typedef struct ptcal__rig_run {
    ptcal_rig_session s;
    ptcal_progress_fn progress;
    void *user;
    int step, total, nposes, nmatch;
    const char *what;         /* the step under way, for the polls inside it */
    unsigned char *ref, *cur; /* the reference and the current frame */
    ptcal__rig_scratch *x;
    ptcal_match *m;
    ptcal_real *pts;
    void *shared;
} ptcal__rig_run;

/* Where each part of the workspace starts (plan.c's layout). */
typedef struct ptcal__rig_slices {
    size_t ref, cur, x, m, pts, shared;
} ptcal__rig_slices;

/* The run's parts in work (work_size bytes, 8-aligned), by the layout the
 * size query totals: PTCAL_OK, or PTCAL_ERR_WORKSPACE when they do not
 * fit.  Writes nothing into work. */
ptcal_status ptcal__rig_carve(const ptcal_rig_plan *pl, int w, int h, void *work, size_t work_size, ptcal__rig_run *r);

/* ---- session.c ---- */

/* PTCAL_ERR_TIMEOUT once the session's deadline has passed. */
ptcal_status ptcal__rig_deadline(const ptcal_rig_session *s);
/* Move both axes, wait, check the read-back positions and settle. */
ptcal_status ptcal__rig_move(ptcal_rig_session *s, ptcal_real pan, ptcal_real tilt);

/* ---- routine.c ---- */

/* Step 2: home, reference, poses, linear calibration, refinement. */
ptcal_status ptcal__rig_routine(ptcal__rig_run *r);

/* ---- gate.c ---- */

/* Step 3: the result from the run's records, the gate included (the
 * per-pose commanded and measured angles also go into the records, where
 * the view finds them). */
void ptcal__rig_report(const ptcal__rig_run *r, ptcal_rig_result *out);
/* The same into the compact result. */
void ptcal__rig_summary(const ptcal__rig_run *r, ptcal_rig_summary *out);

#endif
