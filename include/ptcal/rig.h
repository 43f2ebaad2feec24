/*
 * ptcal/rig.h - the startup calibration routine of a pan-tilt rig.
 *
 * Power on, and the rig pans and tilts by itself: home the axes, lock the
 * exposure, capture a reference, pan, capture, come back, tilt, capture,
 * (optionally the opposite directions too), estimate the homographies with
 * the aligner seeded by the commanded rotation, calibrate, validate.
 *
 * The core knows the hardware only through these small ops tables; drivers
 * (V4L2, serial servo controllers, GPIO steppers) and simulators implement
 * them.  Every op returns 0 or a negative ptcal status (PTCAL_ERR_DEVICE,
 * PTCAL_ERR_TIMEOUT, PTCAL_ERR_NO_DEVICE, ...), which the routine returns.
 */
#ifndef PTCAL_RIG_H
#define PTCAL_RIG_H

#include "ptcal/align.h"
#include "ptcal/calib.h"
#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct ptcal_camera_ops {
    void *ctx;
    /* Open the device (may be NULL when start opens it). */
    int (*open)(void *ctx);
    /* Start streaming; report the frame size. */
    int (*start)(void *ctx, int *width, int *height);
    /* Fix exposure, gain and white balance for the run (may be NULL). */
    int (*lock_exposure)(void *ctx);
    /* The next grey frame; *frame stays valid until the next grab or stop. */
    int (*grab)(void *ctx, ptcal_image *frame, int timeout_ms);
    /* Stop streaming and restore the exposure settings. */
    int (*stop)(void *ctx);
    /* Close the device (may be NULL when stop closes it). */
    int (*close)(void *ctx);
} ptcal_camera_ops;

typedef struct ptcal_axis_ops {
    void *ctx;
    int (*home)(void *ctx);
    /* Command an angle in degrees (the axis's own mapping to pulses or
     * steps refuses angles outside its limits with PTCAL_ERR_ARG). */
    int (*move)(void *ctx, ptcal_real degrees);
    /* Until the axis has settled, or timeout. */
    int (*wait)(void *ctx, int timeout_ms);
    /* Read back the axis's position in degrees (may be NULL: no feedback).
     * After each settled move the routine checks it against the command. */
    int (*position)(void *ctx, ptcal_real *degrees);
} ptcal_axis_ops;

/* Time for the deadline and the settle delay (may be NULL: no deadline, no
 * delay). */
typedef struct ptcal_clock_ops {
    void *ctx;
    long (*now_ms)(void *ctx);
    void (*sleep_ms)(void *ctx, int ms);
} ptcal_clock_ops;

/* Progress: step k of n, and what is being done. */
typedef void (*ptcal_progress_fn)(void *user, int step, int total, const char *what);

#define PTCAL_RIG_MAX_POSES 4

typedef struct ptcal_rig_plan {
    ptcal_real pan_deg, tilt_deg; /* commanded rotations (8, 6) */
    int both_directions;          /* also -pan and -tilt (1) */
    int settle_ms;                /* after each move (300) */
    int frames_per_pose;          /* averaged, 1..16 (2) */
    int grab_timeout_ms;          /* (1000) */
    int move_timeout_ms;          /* (3000) */
    long deadline_ms;             /* whole routine, 0 = none (60000) */
    ptcal_real nominal_hfov_deg;  /* lens guess for the alignment seed (60) */
    unsigned constraints;         /* calibration constraints (0) */
    /* gate */
    ptcal_real max_rotation_error; /* per homography, ||Q^T Q - I|| (0.02) */
    ptcal_real max_corner_sigma;   /* alignment uncertainty, px (0.25) */
    ptcal_real min_servo_gain, max_servo_gain; /* measured / commanded (0.7, 1.3) */
    ptcal_real max_aspect_error;   /* |fx / fy - 1| (0.1) */
    ptcal_real max_position_error; /* read-back vs command, degrees (0.5) */
} ptcal_rig_plan;

/* Gate checks that failed (bits of ptcal_rig_result.gate). */
#define PTCAL_GATE_ROTATION 1u /* a homography is not a rotation under K */
#define PTCAL_GATE_ALIGN    2u /* an alignment is too uncertain */
#define PTCAL_GATE_SERVO    4u /* a servo moved far from its commanded angle */
#define PTCAL_GATE_ASPECT   8u /* fx / fy implausible */

typedef struct ptcal_rig_result {
    ptcal_result calib;                         /* K and per-rotation motion */
    int n;                                      /* rotations measured */
    ptcal_real commanded_deg[PTCAL_RIG_MAX_POSES];
    ptcal_real measured_deg[PTCAL_RIG_MAX_POSES];  /* signed, from the camera */
    ptcal_align_quality align[PTCAL_RIG_MAX_POSES];
    ptcal_real pan_gain, tilt_gain;             /* servo's real degrees per commanded degree */
    ptcal_real pan_axis[3], tilt_axis[3];       /* rig axes in the camera frame */
    int width, height;
    int pass;                                   /* 1 when every gate check held */
    unsigned gate;                              /* PTCAL_GATE_* that failed */
} ptcal_rig_result;

void ptcal_rig_plan_default(ptcal_rig_plan *plan);

/* Workspace bytes for width x height frames (reference, current frame,
 * averaging sums, the aligner's workspace). */
size_t ptcal_rig_workspace_size(int width, int height);

/*
 * Run the routine.  plan, clock, progress may be NULL.  On PTCAL_OK *res is
 * filled, including res->pass; the axes are left at home.  On error *res is
 * untouched, the camera is stopped, and the return says why: an op's own
 * status, PTCAL_ERR_TIMEOUT (deadline), PTCAL_ERR_WORKSPACE, PTCAL_ERR_ARG,
 * or the aligner's or calibration's status for the step that failed.
 */
ptcal_status ptcal_rig_calibrate(const ptcal_camera_ops *cam, const ptcal_axis_ops *pan, const ptcal_axis_ops *tilt,
                        const ptcal_clock_ops *clock, const ptcal_rig_plan *plan, ptcal_progress_fn progress,
                        void *user, void *work, size_t work_size, ptcal_rig_result *res);

#ifdef __cplusplus
}
#endif

#endif /* PTCAL_RIG_H */
