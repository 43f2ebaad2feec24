/* SPDX-License-Identifier: MIT */
/*
 * The result and its gate: the measured angles, servo gains and rig axes
 * from the run's records, and one check per PTCAL_GATE_* bit.  Q = K^-1 H
 * K = R^T (the refinement's rotation of the pose), so the camera turned by
 * the motion's angle about minus its axis.  Nothing here can fail.
 */
#include "rig/rig_int.h"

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

/* What the gate judges: the run's records and the result's K and gains. */
typedef struct judged {
    const ptcal_rig_plan *plan;
    const ptcal__rig_scratch *x;
    int nposes, refined;
    ptcal_real fx, fy, pan_gain, tilt_gain;
} judged;

/* Angle and unit axis of Q (Q = K^-1 H K, or a refined rotation). */
static void angle_axis(const ptcal_real q[9], ptcal_real *angle, ptcal_real axis[3])
{
    const ptcal_real v[3] = {q[7] - q[5], q[2] - q[6], q[3] - q[1]}, l = ptcal_vec3_norm(v);
    *angle = RATAN2(R_(0.5) * l, R_(0.5) * (q[0] + q[4] + q[8] - 1));
    for (int k = 0; k < 3; k++)
        axis[k] = l > 0 ? v[k] / l : 0;
}

/* PTCAL_GATE_ROTATION: a homography that is no rotation under the linear
 * K.  Distortion bends it: with a refinement the reprojection error judges
 * instead. */
static int is_rotation_bad(const judged *j)
{
    int bad = 0;
    for (int i = 0; i < j->nposes; i++)
        bad |= j->x->cal.motion[i].rotation_error > j->plan->max_rotation_error;
    return bad && !j->refined;
}

/* PTCAL_GATE_ALIGN: an alignment too uncertain to trust, or (tracking) one
 * its own tracked patches do not confirm. */
static int is_align_bad(const judged *j)
{
    int bad = 0;
    for (int i = 0; i < j->nposes; i++)
        bad |= j->x->aq[i].corner_sigma > j->plan->max_corner_sigma || (j->refined && j->x->unverified[i]);
    return bad;
}

/* PTCAL_GATE_SERVO: a servo that turns much more or less than commanded
 * (a wrong mapping, a slipping gear, a wrong axis). */
static int is_servo_bad(const judged *j)
{
    const ptcal_rig_plan *p = j->plan;
    return !(j->pan_gain >= p->min_servo_gain && j->pan_gain <= p->max_servo_gain &&
             j->tilt_gain >= p->min_servo_gain && j->tilt_gain <= p->max_servo_gain);
}

/* Square pixels declared: the aspect a free fit measures must not differ
 * from 1 significantly (refined) by more than the focal tolerance, nor the
 * free fit's focal lengths from the plan's by more than it (weak data that
 * cannot test the declaration, but on which K depends); without a
 * refinement, the free-aspect linear K, three spreads included, within
 * LINEAR_ASPECT_LIMIT. */
static int is_square_declaration_bad(const judged *j)
{
    const ptcal__rig_scratch *x = j->x;
    const ptcal_real tol = j->plan->max_focal_sigma, d = RFABS(x->aspect_free - 1);
    if (j->refined)
        return (x->aspect_lr > ASPECT_LR_LIMIT && d > tol) || x->aspect_moved > tol;
    return !(d + R_(3.0) * x->aspect_sigma <= LINEAR_ASPECT_LIMIT);
}

/* PTCAL_GATE_ASPECT: fx / fy implausible for a camera, or a square-pixel
 * declaration the data contradict or cannot confirm. */
static int is_aspect_bad(const judged *j)
{
    if (!(RFABS(j->fx / j->fy - 1) <= j->plan->max_aspect_error))
        return 1;
    return (j->plan->constraints & PTCAL_SQUARE_PIXEL) && is_square_declaration_bad(j);
}

/* PTCAL_GATE_RMS: refined, reprojection errors above what a rotation
 * explains (unmodelled distortion, parallax, a moving scene). */
static int is_rms_bad(const judged *j) { return j->refined && !(j->x->rr.rms_px <= j->plan->max_rms_px); }

/* PTCAL_GATE_MODEL: the lens.  A k1 k2 model fits better than the plan's
 * none, or gives focal lengths farther than the focal tolerance from it (a
 * mild lens on a small frame: k1 = -0.03 at 127 x 84 moved f by 5.7 %
 * without fitting significantly better); or nothing measured it (no
 * tracking) while the plan allows a distorting lens, whose bias the linear
 * K carries unseen (+10 % at k1 = -0.07). */
static int is_model_bad(const judged *j)
{
    if (!j->refined)
        return j->plan->distortion != PTCAL_DISTORTION_NONE;
    return j->x->model_lr > MODEL_LR_LIMIT || j->x->model_moved > j->plan->max_focal_sigma;
}

/* PTCAL_GATE_SIGMA: a focal length too uncertain: refined, the
 * refinement's sigma; linear only, the linear K's spread under the
 * alignments' uncertainty (relative). */
static int is_sigma_bad(const judged *j)
{
    const ptcal_real tol = j->plan->max_focal_sigma;
    if (j->refined)
        return !(j->x->rr.sigma[PTCAL_P_FX] <= tol * j->fx && j->x->rr.sigma[PTCAL_P_FY] <= tol * j->fy);
    return !(j->x->lin_sigma[0] <= tol && j->x->lin_sigma[1] <= tol);
}

static unsigned gate(const judged *j)
{
    return (is_rotation_bad(j) ? PTCAL_GATE_ROTATION : 0u) | (is_align_bad(j) ? PTCAL_GATE_ALIGN : 0u) |
           (is_servo_bad(j) ? PTCAL_GATE_SERVO : 0u) | (is_aspect_bad(j) ? PTCAL_GATE_ASPECT : 0u) |
           (is_rms_bad(j) ? PTCAL_GATE_RMS : 0u) | (is_model_bad(j) ? PTCAL_GATE_MODEL : 0u) |
           (is_sigma_bad(j) ? PTCAL_GATE_SIGMA : 0u);
}

/* Per pose the measured angle (signed like the command) into x, and over
 * the poses the servo gains (least squares through 0) and the rig axes. */
static void measure(const ptcal__rig_run *r, int refined, ptcal_real gains[2], ptcal_real pan_axis[3],
                    ptcal_real tilt_axis[3])
{
    ptcal__rig_scratch *x = r->x;
    ptcal_real pa[3] = {0, 0, 0}, ta[3] = {0, 0, 0}, pn = 0, pd = 0, tn = 0, td = 0;
    for (int i = 0; i < r->nposes; i++) {
        const ptcal__rig_pose q = ptcal__rig_pose_at(&r->s.plan, i);
        const int is_pan = q.axis == PTCAL_AXIS_Y;
        const ptcal_real c = ptcal__rig_pose_deg(&q);
        ptcal_real ang, ax[3];
        if (refined) {
            angle_axis(x->rr.R[i + 1], &ang, ax);
        } else {
            ang = x->cal.motion[i].angle;
            for (int k = 0; k < 3; k++)
                ax[k] = x->cal.motion[i].axis[k];
        }
        /* orient the axis like the commanded one (+y for pan, +x for tilt)
         * and sign the angle */
        for (int k = 0; k < 3; k++)
            ax[k] = -ax[k];
        const ptcal_real sgn = (is_pan ? ax[1] : ax[0]) >= 0 ? R_(1.0) : R_(-1.0);
        const ptcal_real meas = sgn * ang * R_(180.0) / RPI;
        x->commanded_deg[i] = c;
        x->measured_deg[i] = meas;
        ptcal_real *acc = is_pan ? pa : ta;
        for (int k = 0; k < 3; k++)
            acc[k] += sgn * ax[k];
        *(is_pan ? &pn : &tn) += meas * c;
        *(is_pan ? &pd : &td) += c * c;
    }
    gains[0] = pd > 0 ? pn / pd : 0;
    gains[1] = td > 0 ? tn / td : 0;
    const ptcal_real pl = ptcal_vec3_norm(pa), tl = ptcal_vec3_norm(ta);
    for (int k = 0; k < 3; k++) {
        pan_axis[k] = pl > 0 ? pa[k] / pl : 0;
        tilt_axis[k] = tl > 0 ? ta[k] / tl : 0;
    }
}

/* The figures both results share into sm (the gate included), the rig
 * axes into pan_axis and tilt_axis. */
static void summarise(const ptcal__rig_run *r, ptcal_rig_summary *sm, ptcal_real pan_axis[3], ptcal_real tilt_axis[3])
{
    const ptcal__rig_scratch *x = r->x;
    const int refined = r->s.plan.track_points > 0; /* resolved by ptcal_rig_calibrate */
    const ptcal_real *k = refined ? x->rr.K : x->cal.K;
    for (int i = 0; i < 9; i++)
        sm->K[i] = k[i];
    sm->k1 = refined ? x->rr.k1 : 0;
    sm->k2 = refined ? x->rr.k2 : 0;
    ptcal_real gains[2];
    measure(r, refined, gains, pan_axis, tilt_axis);
    sm->pan_gain = gains[0];
    sm->tilt_gain = gains[1];
    for (int i = 0; i < PTCAL_P_COUNT; i++)
        sm->sigma[i] = refined ? x->rr.sigma[i] : 0;
    if (!refined) {
        sm->sigma[PTCAL_P_FX] = x->lin_sigma[0] * k[0];
        sm->sigma[PTCAL_P_FY] = x->lin_sigma[1] * k[4];
    }
    sm->rms_px = refined ? x->rr.rms_px : 0;
    sm->width = r->s.width;
    sm->height = r->s.height;
    sm->n = r->nposes;
    sm->refined = refined;
    const judged j = {&r->s.plan, x, r->nposes, refined, k[0], k[4], gains[0], gains[1]};
    sm->gate = gate(&j);
    sm->pass = sm->gate == 0;
}

void ptcal__rig_summary(const ptcal__rig_run *r, ptcal_rig_summary *out)
{
    ptcal_real pan_axis[3], tilt_axis[3];
    summarise(r, out, pan_axis, tilt_axis);
}

void ptcal__rig_report(const ptcal__rig_run *r, ptcal_rig_result *out)
{
    const ptcal__rig_scratch *x = r->x;
    ptcal_rig_summary sm;
    summarise(r, &sm, out->pan_axis, out->tilt_axis);
    for (int i = 0; i < 9; i++)
        out->K[i] = sm.K[i];
    out->fx = sm.K[0];
    out->fy = sm.K[4];
    out->skew = sm.K[1];
    out->cx = sm.K[2];
    out->cy = sm.K[5];
    out->k1 = sm.k1;
    out->k2 = sm.k2;
    out->refined = sm.refined;
    if (sm.refined)
        out->refine = x->rr;
    out->calib = x->cal;
    out->n = r->nposes;
    out->width = r->s.width;
    out->height = r->s.height;
    out->pan_gain = sm.pan_gain;
    out->tilt_gain = sm.tilt_gain;
    for (int i = 0; i < r->nposes; i++) {
        out->commanded_deg[i] = x->commanded_deg[i];
        out->measured_deg[i] = x->measured_deg[i];
        out->align[i] = x->aq[i];
    }
    out->gate = sm.gate;
    out->pass = sm.pass;
}
