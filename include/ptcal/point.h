/* SPDX-License-Identifier: MIT */
/*
 * ptcal/point.h - aim the camera: the calibrated rig model, pixel <-> pan
 * and tilt commands, the field of view through the lens.
 *
 * Conventions.
 *   - Angles are degrees, in the servos' commanded units: what
 *     ptcal_axis_ops.move takes.  Pixels have their centres at integers,
 *     (0, 0) the top-left pixel, x right, y down.
 *   - The camera frame: x right, y down, z forward (the optical axis).  The
 *     "home camera" is the camera at the command (pan_zero, tilt_zero),
 *     normally (0, 0): the rig axes are unit vectors in its frame, nearly
 *     +y for pan and +x for tilt.
 *   - A positive rotation about an axis is right-handed.  With pan about
 *     +y and tilt about +x (the routine's convention), a positive pan turns
 *     the view to the right (what was right of centre moves to the centre)
 *     and a positive tilt turns it up.
 *   - A command (p, t) rotates the camera from home by
 *       PTCAL_TILT_ON_PAN (the default; the tilt stage rides on the pan
 *       stage):  R = Rot(pan_axis, a_p) Rot(tilt_axis, a_t)
 *       PTCAL_PAN_ON_TILT (the pan stage rides on the tilt stage):
 *                R = Rot(tilt_axis, a_t) Rot(pan_axis, a_p)
 *     with the real angles a_p = pan_gain (p - pan_zero), a_t = tilt_gain
 *     (t - tilt_zero) (the gain is the servo's real degrees per commanded
 *     degree).  A ray d of the home camera then appears at the pixel
 *     K distort(proj(R^T d)), proj(X) = (X0 / X2, X1 / X2), distort as
 *     OpenCV's radial model with k1, k2 (ptcal_distort).
 *   - "Current pose": the command (pan_now, tilt_now) the rig is at when
 *     the pixel was seen.  ptcal_point and ptcal_project take it, and their
 *     commands are relative to it (the new command is pan_now + dp,
 *     tilt_now + dt).
 *
 * Everything here is allocation-free and takes a few hundred bytes of
 * stack at most; no call keeps state.
 */
#ifndef PTCAL_POINT_H
#define PTCAL_POINT_H

#include "ptcal/rig.h"
#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Which stage rides on which (ptcal_rig_model.stacking). */
#define PTCAL_TILT_ON_PAN 0
#define PTCAL_PAN_ON_TILT 1

typedef struct ptcal_rig_model {
    /* the camera: K row-major (fx skew cx, 0 fy cy, 0 0 1), the radial
     * distortion, the frame size (for ptcal_fov only) */
    ptcal_real K[9];
    ptcal_real k1, k2;
    int width, height;
    /* the rig: axes (any length but zero, not parallel: normalised on use)
     * in the home camera frame, gains (nonzero), the commands of home */
    ptcal_real pan_axis[3], tilt_axis[3];
    ptcal_real pan_gain, tilt_gain;
    ptcal_real pan_zero, tilt_zero;
    int stacking; /* PTCAL_TILT_ON_PAN or PTCAL_PAN_ON_TILT */
    /* The commands each axis can take (degrees); min >= max: no limit.
     * ptcal_point refuses a solution outside them. */
    ptcal_real pan_min, pan_max, tilt_min, tilt_max;
} ptcal_rig_model;

/* A model by hand: the pinhole fx, fy, cx, cy (no skew, no distortion),
 * width x height frames, pan about +y and tilt about +x with gain 1, zeros
 * 0, tilt on pan, no limits.  Set any other field afterwards.  Cannot fail
 * (a NULL model is ignored). */
void ptcal_rig_model_init(ptcal_rig_model *m, ptcal_real fx, ptcal_real fy, ptcal_real cx, ptcal_real cy, int width,
                          int height);

/* A model from the startup routine's result: its K, distortion, frame
 * size, axes and gains, zeros 0 (the routine measures from its home),
 * tilt on pan, no limits.  PTCAL_ERR_ARG for a NULL pointer or a result
 * that is no model (no rotation measured, a non-positive focal, a zero or
 * parallel axis, a zero gain), PTCAL_ERR_NONFINITE for a NaN or inf in it;
 * m untouched on error. */
ptcal_status ptcal_rig_model_from_result(ptcal_rig_model *m, const ptcal_rig_result *r);

/* Is m a model every call below accepts?  PTCAL_OK, PTCAL_ERR_ARG (NULL,
 * fx or fy <= 0, K's last row not 0 0 1, a zero or parallel axis, a zero
 * gain, an unknown stacking, a lens that folds back before r = 0.1) or
 * PTCAL_ERR_NONFINITE. */
ptcal_status ptcal_rig_model_check(const ptcal_rig_model *m);

/*
 * The command, relative to the current pose (pan_now, tilt_now), that
 * brings what pixel (x, y) shows now to pixel (u, v) (the principal point
 * K[2], K[5] centres it).  Both pixels go through the lens; the two-axis
 * kinematics are solved exactly, in closed form (the inner stage's angle
 * from the component along the outer axis, which the outer rotation keeps,
 * then the outer angle), non-orthogonal axes and gains included.  Of the
 * two solutions, the one nearer the current pose, unless it breaks the
 * limits and the other does not; angles wrap to the nearest of the current
 * ones (a move never exceeds half a turn of real angle on either axis).
 * When the ray lies along the outer axis, whose angle is then free, the
 * outer axis stays.  Writes *dpan, *dtilt (degrees).
 *
 * PTCAL_ERR_UNREACHABLE: no rotation of the two axes brings the ray there
 * (its angle to the outer axis differs from every angle the inner stage
 * can give it), or the solutions break the limits, or a pixel lies beyond
 * where the lens model folds back.  PTCAL_ERR_ARG: NULL, or a model
 * ptcal_rig_model_check refuses.  PTCAL_ERR_NONFINITE: a NaN or inf input.
 */
ptcal_status ptcal_point(const ptcal_rig_model *m, ptcal_real pan_now, ptcal_real tilt_now, ptcal_real x, ptcal_real y,
                         ptcal_real u, ptcal_real v, ptcal_real *dpan, ptcal_real *dtilt);

/*
 * The inverse: where what pixel (x, y) shows at the current pose (pan_now,
 * tilt_now) appears after the relative command (dpan, dtilt).  Writes *u,
 * *v.  PTCAL_ERR_UNREACHABLE: the ray ends behind the camera, or beyond
 * where the lens model folds back (out of view), or (x, y) is.  Ignores
 * the limits.  PTCAL_ERR_ARG, PTCAL_ERR_NONFINITE as ptcal_point.
 */
ptcal_status ptcal_project(const ptcal_rig_model *m, ptcal_real pan_now, ptcal_real tilt_now, ptcal_real dpan,
                           ptcal_real dtilt, ptcal_real x, ptcal_real y, ptcal_real *u, ptcal_real *v);

/*
 * The field of view in degrees through the lens: horizontal, the angle
 * between the rays of the frame's left and right edges (x = 0 and x =
 * width) on the principal point's row; vertical, of the top and bottom
 * edges on its column; diagonal, of the corners (0, 0) and (width,
 * height).  (For a pinhole, OpenCV's calibrationMatrixValues.)  Any output
 * may be NULL.  PTCAL_ERR_ARG: NULL model, a model check refuses, width
 * or height <= 0.  PTCAL_ERR_UNREACHABLE: an edge beyond where the lens
 * model folds back.
 */
ptcal_status ptcal_fov(const ptcal_rig_model *m, ptcal_real *h_deg, ptcal_real *v_deg, ptcal_real *d_deg);

#ifdef __cplusplus
}
#endif

#endif /* PTCAL_POINT_H */
