/* SPDX-License-Identifier: MIT */
/*
 * ptcal/rig.h - the startup calibration routine of a pan-tilt rig.
 *
 * Power on, and the rig pans and tilts by itself: home the axes, lock the
 * exposure, capture a reference, pan, capture, come back, tilt, capture,
 * (optionally the opposite directions too), estimate the homographies with
 * the aligner seeded by the commanded rotation, calibrate, validate.
 *
 * The core knows the hardware only through these small ops tables; drivers
 * (V4L2, serial servo controllers, GPIO steppers) and ports (a simulated
 * rig, a recorded sequence) implement them.  Every op returns PTCAL_OK or a
 * negative status (PTCAL_ERR_DEVICE, PTCAL_ERR_TIMEOUT,
 * PTCAL_ERR_NO_DEVICE, ...), which the routine returns.
 *
 * The capture sequence has one owner, the session below, which
 * ptcal_rig_calibrate and any recorder (ptcal record) share:
 *   ptcal_rig_begin    open, lock the exposure, start streaming (in that
 *                      order: exposure is locked before streaming starts);
 *   ptcal_rig_home     home both axes and settle at (0, 0);
 *   ptcal_rig_capture  move to a pose, wait, check the read-back position,
 *                      settle, flush one frame, average frames_per_pose;
 *   ptcal_rig_end      stop streaming and close.
 * Each step checks the plan's deadline.
 */
#ifndef PTCAL_RIG_H
#define PTCAL_RIG_H

#include "ptcal/align.h"
#include "ptcal/calib.h"
#include "ptcal/refine.h"
#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Ports.  Each device is a const ops table (it can sit in flash, shared by
 * every instance) and the instance's own context, passed to every op.  An op
 * returns PTCAL_OK or a negative status, which the routine passes on.
 */
typedef struct ptcal_camera_ops {
    /* Open the device (may be NULL: the driver's own open did it). */
    ptcal_status (*open)(void *ctx);
    /* Fix exposure, gain and white balance for the run (may be NULL).
     * Always called before start: V4L2 and most UVC cameras take these
     * controls only while not streaming. */
    ptcal_status (*lock_exposure)(void *ctx);
    /* Start streaming; report the frame size. */
    ptcal_status (*start)(void *ctx, int *width, int *height);
    /* The next grey frame; *frame stays valid until the next grab or stop. */
    ptcal_status (*grab)(void *ctx, ptcal_image *frame, int timeout_ms);
    /* Stop streaming and restore the exposure settings. */
    ptcal_status (*stop)(void *ctx);
    /* Close the device (may be NULL: the driver's own close does it). */
    ptcal_status (*close)(void *ctx);
    /* The frame size start will report, known before streaming (may be
     * NULL: known only from start).  With it the routine checks its
     * workspace before it opens, starts or moves anything. */
    ptcal_status (*size)(void *ctx, int *width, int *height);
} ptcal_camera_ops;

typedef struct ptcal_axis_ops {
    ptcal_status (*home)(void *ctx);
    /* Command an angle in degrees (the axis's own mapping to pulses or
     * steps refuses angles outside its limits with PTCAL_ERR_ARG). */
    ptcal_status (*move)(void *ctx, ptcal_real degrees);
    /* Until the axis has settled, or timeout. */
    ptcal_status (*wait)(void *ctx, int timeout_ms);
    /* Read back the axis's position in degrees (may be NULL: no feedback).
     * After each settled move the routine checks it against the command. */
    ptcal_status (*position)(void *ctx, ptcal_real *degrees);
} ptcal_axis_ops;

/* Time for the deadline and the settle delay. */
typedef struct ptcal_clock_ops {
    long (*now_ms)(void *ctx);
    void (*sleep_ms)(void *ctx, int ms);
} ptcal_clock_ops;

typedef struct ptcal_rig_camera {
    const ptcal_camera_ops *ops;
    void *ctx;
} ptcal_rig_camera;

typedef struct ptcal_rig_axis {
    const ptcal_axis_ops *ops;
    void *ctx;
} ptcal_rig_axis;

typedef struct ptcal_rig_clock {
    const ptcal_clock_ops *ops; /* NULL: no deadline, no settle delay */
    void *ctx;
} ptcal_rig_clock;

/* The rig: a camera, a pan and a tilt axis, and a clock. */
typedef struct ptcal_rig {
    ptcal_rig_camera camera;
    ptcal_rig_axis pan, tilt;
    ptcal_rig_clock clock;
} ptcal_rig;

/* Progress: step k of n, and what is being done.  Return 0 to go on;
 * anything else cancels the routine: it homes the axes, stops the camera
 * and returns PTCAL_ERR_CANCELLED with the result untouched.  Called at
 * each step and, inside the long ones, again with the same step (each
 * pyramid level and every 8 iterations of an alignment, each row of
 * patches of the tracking; the refinement, about 0.4 s on a 168 MHz M4F at
 * 160 x 120, only between steps), so that it can feed a watchdog. */
typedef int (*ptcal_progress_fn)(void *user, int step, int total, const char *what);

#define PTCAL_RIG_MAX_POSES 4

typedef struct ptcal_rig_plan {
    ptcal_real pan_deg, tilt_deg; /* commanded rotations (8, 6) */
    int both_directions;          /* also -pan and -tilt (1) */
    int settle_ms;                /* after each move, at most 10000 (300) */
    int frames_per_pose;          /* averaged, 1..16 (2) */
    int grab_timeout_ms;          /* at most 60000 (1000) */
    int move_timeout_ms;          /* at most 60000 (3000) */
    /* The whole routine, 0 = none, at most 3600000 (60000).  Enforced
     * inside the waits too: a wait, grab or settle gets at most what is
     * left of it, so the routine ends at its deadline. */
    long deadline_ms;
    ptcal_real nominal_hfov_deg; /* lens guess for the alignment seed (60) */
    /* calibration constraints (PTCAL_ZERO_SKEW: what OpenCV and ROS users
     * expect, and what OpenCV's projectPoints can represent) */
    unsigned constraints;
    /* The refinement: patches tracked from the reference into each pose
     * (0: no tracking and no refinement, the linear K alone;
     * PTCAL_RIG_TRACK_AUTO, the default: by frame size, w h / 1536 within
     * [100, 200], so 100 up to 320x240 and 200 from 640x480), and the lens
     * model (PTCAL_DISTORTION_K1K2). */
    int track_points;
    ptcal_distortion distortion;
    /* gate */
    ptcal_real max_rotation_error;             /* per homography, ||Q^T Q - I|| (0.02) */
    ptcal_real max_corner_sigma;               /* alignment uncertainty, px (0.25) */
    ptcal_real min_servo_gain, max_servo_gain; /* measured / commanded (0.7, 1.3) */
    ptcal_real max_aspect_error;               /* |fx / fy - 1| (0.1) */
    /* refined results: the reprojection RMS (unmodelled distortion,
     * parallax, a moving scene) and the focal length's relative 1-sigma */
    ptcal_real max_rms_px;      /* (0.5) */
    ptcal_real max_focal_sigma; /* sigma(fx) / fx and sigma(fy) / fy (0.01) */
    /* Not a gate but a hard check: an axis whose read-back position is
     * farther than this from its command (degrees) stops the routine with
     * PTCAL_ERR_DEVICE (0.5). */
    ptcal_real max_position_error;
    /* The aligner's budget, which sizes the workspace and the time.
     * align_points: template points at the finest level (each coarser
     * level half); 0 = by frame size, w h / 96 within [500, 10000] (500 up
     * to 240x200, 800 at 320x240, 3200 at 640x480, 10000 from 1280x768).  align_search: the
     * coarse search radius around the commanded rotation, top-level pixels
     * (PTCAL_ALIGN_SEARCH_AUTO: 6).  align_levels: pyramid levels (0 =
     * automatic). */
    int align_points;
    int align_search;
    int align_levels;
    /* The linear method the refinement starts from (PTCAL_METHOD_AUTO;
     * the known-axis ones take each pose's commanded axis: pan = Y, tilt =
     * X). */
    ptcal_method method;
} ptcal_rig_plan;

/* The template points a plan gives the aligner for width x height frames
 * (its align_points, or the frame-size default); 0 for an invalid size. */
int ptcal_rig_align_points(const ptcal_rig_plan *plan, int width, int height);

/* Gate checks that failed (bits of ptcal_rig_result.gate). */
#define PTCAL_GATE_ROTATION 1u /* a homography is not a rotation under K (linear K only) */
/* an alignment is too uncertain, or (when tracking) fewer than half of its
 * tracked patches confirm it */
#define PTCAL_GATE_ALIGN 2u
/* a servo gain (measured / commanded angle) is outside [min_servo_gain,
 * max_servo_gain] */
#define PTCAL_GATE_SERVO 4u
/* fx / fy implausible (beyond max_aspect_error); or square pixels declared
 * while a free aspect (zero skew kept) fits significantly better, with its
 * fx / fy more than max_focal_sigma from 1, or gives an fx or fy more than
 * max_focal_sigma from the plan's (refined: likelihood ratio; linear only:
 * a free-aspect linear K whose fx / fy, plus three times its spread, is
 * more than 4 % from 1) */
#define PTCAL_GATE_ASPECT 8u
#define PTCAL_GATE_RMS 16u /* refined: reprojection RMS above max_rms_px */
/* focal length too uncertain (max_focal_sigma): refined, the refinement's
 * sigma; linear only, the linear K's spread when each alignment's H is
 * moved by its corner sigma */
#define PTCAL_GATE_SIGMA 32u
/* refined without a distortion model: a k1 k2 model fits the same matches
 * significantly better (likelihood ratio), so the lens does distort, or
 * gives an fx or fy more than max_focal_sigma from the plan's (the data
 * cannot test "no distortion", and K depends on it); or
 * not refined (track_points 0) with a lens model other than none: nothing
 * measured the distortion, and the linear K would carry its bias unseen
 * (a linear-only plan passes only for a lens declared distortion-free) */
#define PTCAL_GATE_MODEL 64u

/* The full result: 3,944 bytes with float reals on a 64-bit host (3,932 on
 * a Cortex-M), 7,344 with double, most of it the linear and refined results
 * with their per-frame rotations and the per-pose alignment reports: as
 * large as the routine's whole stack budget, so keep it static (or in the
 * heap on a host), never on a small stack.  Firmware that wants only the
 * calibration takes the compact ptcal_rig_summary below and finds the rest
 * in the workspace (ptcal_rig_summary_view). */
typedef struct ptcal_rig_result {
    /* The calibration: the refined K and distortion when the plan tracks
     * points (refined = 1), else the linear K with zero distortion. */
    ptcal_real fx, fy, skew, cx, cy;
    ptcal_real K[9];
    ptcal_real k1, k2;
    int refined;
    ptcal_refine_result refine; /* when refined: sigma, RMS, rotations */
    ptcal_result calib;         /* the linear start: K and per-rotation motion */
    int n;                      /* rotations measured */
    ptcal_real commanded_deg[PTCAL_RIG_MAX_POSES];
    ptcal_real measured_deg[PTCAL_RIG_MAX_POSES]; /* signed, from the camera */
    ptcal_align_quality align[PTCAL_RIG_MAX_POSES];
    ptcal_real pan_gain, tilt_gain;       /* servo's real degrees per commanded degree */
    ptcal_real pan_axis[3], tilt_axis[3]; /* rig axes in the camera frame */
    int width, height;
    int pass;      /* 1 when every gate check held */
    unsigned gate; /* PTCAL_GATE_* that failed */
} ptcal_rig_result;

/* The compact result for firmware (108 bytes with float reals): what a
 * device stores and uses.  The per-pose reports, the linear and refined
 * results (rotations, per-frame errors) stay in the workspace, reachable
 * through ptcal_rig_summary_view until the workspace is reused. */
typedef struct ptcal_rig_summary {
    /* The calibration: the refined K and distortion when the plan tracks
     * points (refined = 1), else the linear K with zero distortion.  K is
     * row-major: fx skew cx, 0 fy cy, 0 0 1. */
    ptcal_real K[9];
    ptcal_real k1, k2;
    ptcal_real pan_gain, tilt_gain; /* servo's real degrees per commanded degree */
    /* 1-sigma of fx, fy, skew, cx, cy, k1, k2 (PTCAL_P_*): refined, the
     * refinement's; linear only, fx and fy from the linear K's spread under
     * the alignments' uncertainty (what PTCAL_GATE_SIGMA judges), the rest 0 */
    ptcal_real sigma[PTCAL_P_COUNT];
    ptcal_real rms_px; /* refined: reprojection RMS, pixels (0 when linear) */
    int width, height;
    int n; /* rotations measured */
    int refined;
    int pass;      /* 1 when every gate check held */
    unsigned gate; /* PTCAL_GATE_* that failed */
} ptcal_rig_summary;

void ptcal_rig_plan_default(ptcal_rig_plan *plan);

/* Patches a plan may track per pose; track_points' frame-size default. */
#define PTCAL_RIG_MAX_TRACK 2000
#define PTCAL_RIG_TRACK_AUTO (-1)

/* The patches a plan tracks per pose for width x height frames (its
 * track_points, or the frame-size default); 0 for an invalid size. */
int ptcal_rig_track_points(const ptcal_rig_plan *plan, int width, int height);

/* Workspace bytes the routine needs under plan (NULL: the defaults) for
 * width x height frames: reference, current frame, averaging sums, the
 * routine's records, the matches, and the largest of the aligner's, the
 * tracker's and the refinement's workspaces; 0 for an invalid size. */
size_t ptcal_rig_workspace_size(const ptcal_rig_plan *plan, int width, int height);

/* For a static buffer: a constant expression at least
 * ptcal_rig_workspace_size(plan, width, height) for the default plan and
 * any plan that keeps the frame-size default of template points, tracks at
 * most the default patches and averages at most two frames a pose (more
 * add the capture's sums, 2 w h bytes), either real type, either shape:
 * an upper bound, the query the exact figure (tests/test_rig.c checks the
 * one against the other over sizes and plans).  It adds the two frames,
 * the records, the matches and tracked points of the default patches a
 * pose, and the largest of the aligner (its frame-size default of points),
 * the tracker (15 x 15 patches) and the refinement (5 frames, 4 poses of
 * patches). */
#define PTCAL__MAX(a, b) ((a) > (b) ? (a) : (b))
#define PTCAL__RIG_POINTS(w, h)                                                                                        \
    ((size_t)(w) * (size_t)(h) / 96u < 500u     ? 500u                                                                 \
     : (size_t)(w) * (size_t)(h) / 96u > 10000u ? 10000u                                                               \
                                                : (size_t)(w) * (size_t)(h) / 96u)
#define PTCAL__RIG_TRACK(w, h)                                                                                         \
    ((size_t)(w) * (size_t)(h) / 1536u < 100u   ? 100u                                                                 \
     : (size_t)(w) * (size_t)(h) / 1536u > 200u ? 200u                                                                 \
                                                : (size_t)(w) * (size_t)(h) / 1536u)
#define PTCAL_RIG_WORKSPACE_SIZE(w, h)                                                                                 \
    (2u * ((size_t)(w) * (size_t)(h) + 8u) + 2u * sizeof(ptcal_result) + 2u * sizeof(ptcal_refine_result) +            \
     PTCAL_RIG_MAX_POSES * (sizeof(ptcal_align_quality) + 33u * sizeof(ptcal_real)) + 288u +                           \
     PTCAL__RIG_TRACK(w, h) * (PTCAL_RIG_MAX_POSES * sizeof(ptcal_match) + 4u * sizeof(ptcal_real)) +                  \
     PTCAL__MAX(PTCAL__MAX(PTCAL_ALIGN_WORKSPACE_SIZE(w, h, PTCAL__RIG_POINTS(w, h)),                                  \
                           2u * ((size_t)(w) / 2u * ((size_t)(h) / 2u) + 8u) + 4096u),                                 \
                PTCAL_REFINE_WORKSPACE_SIZE(PTCAL_RIG_MAX_POSES + 1, PTCAL_RIG_MAX_POSES * PTCAL__RIG_TRACK(w, h))))

/* The frame size the rig's camera will deliver, before streaming (its
 * size op): PTCAL_OK, PTCAL_ERR_ARG (NULL pointers, a camera without the
 * size op), PTCAL_ERR_DEVICE (a size the aligner cannot take), or the op's
 * own status; *width and *height are untouched on error (preset them to a
 * fallback).  For sizing the workspace before anything runs:
 * ptcal_rig_workspace_size(plan, *width, *height). */
ptcal_status ptcal_rig_frame_size(const ptcal_rig *rig, int *width, int *height);

/*
 * Run the routine on rig (its clock.ops may be NULL).  plan, progress may
 * be NULL.  When the camera has a size op the workspace is checked first,
 * before anything is opened or moved (PTCAL_ERR_WORKSPACE; a camera that
 * then starts at another size is PTCAL_ERR_DEVICE).  On PTCAL_OK *res is
 * filled, including res->pass; the axes are left at home.  On error *res is untouched, the camera is stopped, and the
 * return says why: an op's own status, PTCAL_ERR_TIMEOUT (deadline),
 * PTCAL_ERR_WORKSPACE, PTCAL_ERR_ARG, PTCAL_ERR_DEVICE (a frame of the wrong
 * size, an axis that does not reach its command), or the aligner's or
 * calibration's status for the step that failed.
 *
 * Work: per pose, frames_per_pose grabs (each a pass over the frame), one
 * ptcal_align (search align_search, the fallback off when tracking), one
 * ptcal_track; then ptcal_calibrate (microseconds) and ptcal_refine
 * (max_iterations 300), each bounded as its header says.  progress runs
 * between steps and, through the aligner's, tracker's and refinement's
 * cancel polls, inside them (per pyramid level and every 8 iterations, per
 * row of patches, per refinement iteration).  Measured on the
 * emulated Cortex-M4F (README): 63 M instructions at 160 x 120, 122 M at
 * 320 x 240, a fifth to a third of it in the refinement.
 */
ptcal_status ptcal_rig_calibrate(const ptcal_rig *rig, const ptcal_rig_plan *plan, ptcal_progress_fn progress,
                                 void *user, void *work, size_t work_size, ptcal_rig_result *res);

/* The same routine with the compact result: *res as ptcal_rig_calibrate
 * would fill the matching fields of a ptcal_rig_result (the same bits), the
 * rest left in the workspace for ptcal_rig_summary_view.  The same
 * statuses, work and workspace; *res untouched on error. */
ptcal_status ptcal_rig_calibrate_summary(const ptcal_rig *rig, const ptcal_rig_plan *plan, ptcal_progress_fn progress,
                                         void *user, void *work, size_t work_size, ptcal_rig_summary *res);

/* What the workspace of a successful ptcal_rig_calibrate (or
 * ptcal_rig_calibrate_summary) still holds, until it is reused: the
 * reference frame (stride width) and the tracked matches (frame a = 0,
 * b = pose + 1), for reports; and the records the summary leaves out. */
typedef struct ptcal_rig_view {
    const unsigned char *reference;
    int width, height;
    const ptcal_match *matches;
    int n; /* 0 when the routine did not refine */
    /* per pose (poses of them, as ptcal_rig_result's n): the commanded and
     * measured angles (degrees, signed) and the alignment's report */
    int poses;
    const ptcal_real *commanded_deg, *measured_deg;
    const ptcal_align_quality *align;
    const ptcal_result *calib;         /* the linear start: K and per-rotation motion */
    const ptcal_refine_result *refine; /* sigmas, RMS, rotations; NULL when not refined */
} ptcal_rig_view;

/* plan as given to ptcal_rig_calibrate (NULL: the defaults), res its
 * result.  PTCAL_ERR_ARG for NULL pointers, a bad plan or result size.
 * Reads the workspace only. */
ptcal_status ptcal_rig_workspace_view(const ptcal_rig_plan *plan, const ptcal_rig_result *res, const void *work,
                                      ptcal_rig_view *view);
/* The same after ptcal_rig_calibrate_summary (res its result). */
ptcal_status ptcal_rig_summary_view(const ptcal_rig_plan *plan, const ptcal_rig_summary *res, const void *work,
                                    ptcal_rig_view *view);

/* ---- the capture session (the routine's own steps, for recorders) ---- */

typedef struct ptcal_rig_session {
    const ptcal_rig *rig;
    ptcal_rig_plan plan;
    long t0;           /* clock at begin */
    int width, height; /* the camera's frame size, from start */
    int open;          /* 1 between a successful begin and end */
} ptcal_rig_session;

/* Open (when the camera has an open op), lock the exposure, start.  plan
 * may be NULL (defaults).  PTCAL_ERR_ARG for a rig without the mandatory
 * ops or a bad plan; PTCAL_ERR_DEVICE when the camera reports a size below
 * 16 x 16; an op's status.  On error the camera is closed again. */
ptcal_status ptcal_rig_begin(ptcal_rig_session *s, const ptcal_rig *rig, const ptcal_rig_plan *plan);

/* Home both axes, then move to (0, 0), wait, check and settle. */
ptcal_status ptcal_rig_home(ptcal_rig_session *s);

/* Scratch bytes ptcal_rig_capture needs (the averaging sums) when the
 * plan averages more than two frames a pose; 0 for an invalid size. */
size_t ptcal_rig_capture_size(int width, int height);

/* Move to (pan_deg, tilt_deg), wait for both axes, check their read-back
 * positions, settle, grab one frame to flush what was buffered during the
 * move, and average the next frames_per_pose frames into out (width x
 * height bytes, stride width).  scratch: ptcal_rig_capture_size() bytes,
 * 2-byte aligned, for more than two frames a pose (up to two are averaged
 * in out itself, exactly, and scratch may be NULL).  PTCAL_ERR_DEVICE for a frame whose size differs from
 * the session's, PTCAL_ERR_TIMEOUT past the deadline, PTCAL_ERR_WORKSPACE,
 * an op's status. */
ptcal_status ptcal_rig_capture(ptcal_rig_session *s, ptcal_real pan_deg, ptcal_real tilt_deg, void *scratch,
                               size_t scratch_size, unsigned char *out);

/* Stop streaming and close; the first error of the two.  Safe to call
 * after a failed begin (does nothing). */
ptcal_status ptcal_rig_end(ptcal_rig_session *s);

/* H = K0 R^T K0^-1 (x_new ~ H x_ref) for a camera with focal f and the
 * principal point at the image centre, rotated by R = Ry(pan) Rx(tilt)
 * (degrees): what a commanded rotation should look like, the aligner's
 * seed. */
void ptcal_rig_commanded_h(ptcal_real f, int width, int height, ptcal_real pan_deg, ptcal_real tilt_deg,
                           ptcal_real h[9]);

#ifdef __cplusplus
}
#endif

#endif /* PTCAL_RIG_H */
