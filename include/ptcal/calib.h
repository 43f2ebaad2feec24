/* SPDX-License-Identifier: MIT */
/*
 * ptcal/calib.h - intrinsics of a rotating camera from its homographies.
 *
 * Model.  K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]].  A camera rotating by
 * R about its optical centre maps the reference frame's pixels to frame i's
 * by the homography H_i = K R_i K^{-1} (x_i ~ H_i x_0), up to scale.  Pixel
 * coordinates follow OpenCV: the origin is the centre of the top-left pixel,
 * x to the right, y down.  K is returned in the same coordinates.
 *
 * Every method works in normalised coordinates (centred and scaled; see
 * ptcal_options.width/height) and maps K back to pixels.  The input
 * homographies are not modified and may have any non-zero scale or sign.
 *
 * Nothing here allocates; ptcal_result is a plain struct the caller owns.
 */
#ifndef PTCAL_CALIB_H
#define PTCAL_CALIB_H

#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Capacity of one ptcal_result: fixed in the ABI (the library and every
 * program agree on the struct's size; ptcal_build_info reports it). */
#define PTCAL_MAX_HOMOGRAPHIES 32

typedef enum ptcal_method {
    /* The library's most accurate method: currently Hartley's linear method
     * in normalised coordinates (measured against the others by host/bench
     * on the seed's section 5.1 simulation; see README). */
    PTCAL_METHOD_AUTO = 0,
    /* Hartley's linear method (seed section 2): H C H^T = C for C = K K^T. */
    PTCAL_METHOD_HARTLEY = 1,
    /* Closed forms for rotations about the camera's X/Y/Z axes (Props 1-3,
     * corrected), combined over the axes (section 3.4). Needs known axes. */
    PTCAL_METHOD_FORMULA = 2,
    /* Algorithm I (section 3.5): constrained least squares per axis, then
     * the (lambda, alpha, beta) combination.  Needs known axes. */
    PTCAL_METHOD_ALG1 = 3,
    /* Algorithm II (Props 4-6), generalised to N >= 2 unknown axes:
     * the intersection of the one-parameter families from the complex
     * eigenvectors of each homography. */
    PTCAL_METHOD_ALG2 = 4
} ptcal_method;

/* The camera axis a homography's rotation is about (known-axis methods). */
typedef enum ptcal_axis {
    PTCAL_AXIS_AUTO = 0, /* pick X, Y or Z from the homography's fixed axis */
    PTCAL_AXIS_X = 1,    /* tilt: rotation about the camera's x axis */
    PTCAL_AXIS_Y = 2,    /* pan: rotation about the camera's y axis */
    PTCAL_AXIS_Z = 3     /* roll: rotation about the optical axis */
} ptcal_axis;

/* Constraints the user knows (bit flags). */
#define PTCAL_ZERO_SKEW 1u    /* skew = 0 */
#define PTCAL_SQUARE_PIXEL 2u /* fx = fy (implies zero skew) */
#define PTCAL_KNOWN_PP 4u     /* principal point = (options.cx, options.cy) */

typedef struct ptcal_options {
    ptcal_method method;
    unsigned constraints; /* PTCAL_ZERO_SKEW | ... */
    ptcal_real cx, cy;    /* the known principal point (PTCAL_KNOWN_PP) */
    /* Image size in pixels for the normalisation, each 2 .. 1e6.  0 x 0:
     * the library estimates centre and scale from the homographies (a
     * first solve). */
    ptcal_real width, height;
    /* Known-axis methods: the axis of homography i (NULL: all AUTO). */
    const ptcal_axis *axes;
    /* Rotations below this angle (radians) are PTCAL_ERR_STATIONARY. */
    ptcal_real min_angle;
    /* Eigenvalues farther than this from {1, e^{+-i theta}} (after
     * det = 1 scaling) make PTCAL_ERR_NOT_ROTATION. */
    ptcal_real rotation_tol;
    /* Rotation axes all within this angle (radians, measured in normalised
     * coordinates) of each other count as one axis.  For two homographies
     * it is the angle between their fixed axes; for more, asin(2 sqrt(c2) /
     * tr S) of the axes' scatter S = sum t3 t3^T (c2: S's principal minors). */
    ptcal_real min_axis_angle;
    /* Known-axis methods: the homography's unit fixed direction (normalised
     * coordinates) may leave the stated axis's structure by this much
     * (e.g. |t3_z| for a pan) before PTCAL_ERR_AXIS. */
    ptcal_real axis_tol;
} ptcal_options;

/* Per-homography diagnostics. */
typedef struct ptcal_motion {
    ptcal_real angle;   /* rotation angle, radians, >= 0 */
    ptcal_real axis[3]; /* unit axis in the camera frame (K^{-1} t3) */
    /* || Q^T Q - I ||_F for Q = K^{-1} H K scaled to det 1: 0 for a rotation. */
    ptcal_real rotation_error;
    ptcal_axis camera_axis; /* nearest camera axis (X, Y or Z) */
    /* PTCAL_OK, or why this homography was bad.  Laid out as the int it
     * was (NEWS): where the compiler packs enums (arm-none-eabi GCC's
     * default) it stays an int holding a ptcal_status. */
#if defined(__ARM_SIZEOF_MINIMAL_ENUM) && __ARM_SIZEOF_MINIMAL_ENUM != 4
    int status;
#else
    ptcal_status status;
#endif
} ptcal_motion;

typedef struct ptcal_result {
    ptcal_real fx, fy, skew, cx, cy;
    ptcal_real K[9];     /* row-major, K[8] = 1 */
    ptcal_method method; /* the method that produced K (never AUTO) */
    int n;               /* homographies, = motion entries filled */
    ptcal_motion motion[PTCAL_MAX_HOMOGRAPHIES];
    /* RMS of rotation_error over the homographies. */
    ptcal_real rms_rotation_error;
    /* ptcal_calibrate_robust: bit i set when homography i was excluded
     * (its motion entry's status says why); 0 from ptcal_calibrate. */
    unsigned long excluded;
} ptcal_result;

/* Defaults: AUTO, no constraints, size unknown, min_angle 0.2 deg,
 * rotation_tol 0.05, min_axis_angle 1 deg, axis_tol 0.2. */
void ptcal_options_default(ptcal_options *opt);

/*
 * Calibrate from n homographies: h holds n x 9 reals, homography i row-major
 * at h + 9 i.
 * opt may be NULL (defaults).  On PTCAL_OK, *res holds K and diagnostics.
 * On error *res is left untouched, and the return says why:
 *   PTCAL_ERR_ARG        h or res NULL, n < 1, a bad option value, a known
 *                        principal point that is not finite;
 *   PTCAL_ERR_CAPACITY   n > PTCAL_MAX_HOMOGRAPHIES;
 *   PTCAL_ERR_NONFINITE  a homography entry is NaN or infinite;
 *   PTCAL_ERR_SINGULAR   a homography is singular;
 *   PTCAL_ERR_NOT_ROTATION, PTCAL_ERR_STATIONARY  a homography is not a
 *                        rotation / does not rotate enough (see
 *                        ptcal_analyze for which one);
 *   PTCAL_ERR_ONE_AXIS   all rotations share one axis and the constraints
 *                        do not make K observable;
 *   PTCAL_ERR_AXIS       known-axis method: homography not about that axis;
 *   PTCAL_ERR_DEGENERATE the equations have no unique solution;
 *   PTCAL_ERR_NOT_POSDEF the solution is not a camera (noise too large).
 */
ptcal_status ptcal_calibrate(const ptcal_real *h, int n, const ptcal_options *opt, ptcal_result *res);

/*
 * The same, robust to bad homographies (for n >= 3; fewer: as
 * ptcal_calibrate).  K is solved from every pair of homographies; the pair
 * whose K makes the most homographies rotations (||Q^T Q - I|| within
 * three times the median under that K, and at least 0.02) gives the
 * consensus, K is solved again from all of it, and the consensus is taken
 * again under that K, until it settles.  The rest are excluded: res->
 * excluded has their bits, res->motion[i].status says why
 * (PTCAL_ERR_NOT_ROTATION and the other single-homography errors, or
 * PTCAL_ERR_INCONSISTENT: a rotation, but not under the others' K), and
 * their motion entries are otherwise zero; res->n is still n.  Returns the
 * statuses of ptcal_calibrate (PTCAL_OK with excluded homographies too), or
 * the best pair's error when no two homographies agree.
 */
ptcal_status ptcal_calibrate_robust(const ptcal_real *h, int n, const ptcal_options *opt, ptcal_result *res);

/*
 * Analyse one homography without K: det-normalised eigen-structure.
 * angle: the rotation angle from the eigenvalues (atan2(|Im|, Re));
 * t3: the real fixed direction (unit); f: the complex eigenvector for
 * e^{-i theta} (unit).  Returns PTCAL_OK or the homography's own error
 * (NONFINITE, SINGULAR, NOT_ROTATION, STATIONARY) with the same tolerances
 * as ptcal_calibrate.  Outputs may be NULL.
 */
ptcal_status ptcal_analyze(const ptcal_real h[9], const ptcal_options *opt, ptcal_real *angle, ptcal_real t3[3],
                           ptcal_complex f[3]);

/*
 * One homography's family of cameras (Props 4-5): C(a) = T diag(a, a, 1) T^T
 * with T = (Re f, Im f, t3); K(a) is the reverse Cholesky factor of C(a)
 * normalised to K33 = 1.  Writes K(a) for the given a > 0.
 * PTCAL_ERR_ARG for a <= 0; the errors of ptcal_analyze; PTCAL_ERR_NOT_POSDEF.
 */
ptcal_status ptcal_family_k(const ptcal_real h[9], ptcal_real a, ptcal_real k[9]);

/*
 * Closed forms for a rotation about a known camera axis (Props 1-3 as
 * corrected in the errata), on h as given (no normalisation).  Writes the
 * family's representative K1 (ku = 1 for Z and X, kv = 1 for Y) and the
 * signed angle.  PTCAL_ERR_AXIS when h's structure does not match the axis
 * (the consistency conditions fail by more than opt->rotation_tol),
 * PTCAL_ERR_NONFINITE when K1 would not be finite (extreme entries), plus
 * the errors of ptcal_analyze.  theta may be NULL; k1 and theta are
 * untouched on error.
 */
ptcal_status ptcal_formula_family(const ptcal_real h[9], ptcal_axis axis, const ptcal_options *opt, ptcal_real k1[9],
                                  ptcal_real *theta);

/*
 * The focal length from one homography x_b ~ H x_a between two frames of a
 * camera with square pixels, zero skew and the principal point (cx, cy)
 * (Szeliski and Shum 1997): from the orthonormal rows of R (frame a's f)
 * and its columns (frame b's), their geometric mean when both are defined.
 * One rotation about any axis but the optical one is enough, so it serves
 * a panorama's one-axis motion, where the linear methods cannot separate
 * the intrinsics.  scale: the image's size in pixels (e.g. (width +
 * height) / 2), for conditioning.  Returns PTCAL_OK with *f, or (*f
 * untouched) PTCAL_ERR_ARG (NULL, scale <= 0), PTCAL_ERR_NONFINITE,
 * PTCAL_ERR_SINGULAR (H = 0), PTCAL_ERR_DEGENERATE (no focal information:
 * no rotation, a roll about the optical axis, or no positive estimate).
 */
ptcal_status ptcal_focal_from_homography(const ptcal_real h[9], ptcal_real cx, ptcal_real cy, ptcal_real scale,
                                         ptcal_real *f);

/*
 * The median of the estimates of n homographies (9 reals each, row-major),
 * leaving out those without one and those outside 0.005 .. 1000 scale (a
 * field of view from about 179 to 0.1 degrees): robust to a minority of
 * wrong homographies.  scratch: n reals of the caller's.  *used (may be
 * NULL) receives the estimates counted.  Returns PTCAL_OK with *f, or (*f,
 * *used untouched) PTCAL_ERR_ARG (NULL, n < 1, scale <= 0),
 * PTCAL_ERR_NONFINITE (a non-finite entry, cx, cy or scale),
 * PTCAL_ERR_DEGENERATE (no homography gave an estimate).  Work: n
 * estimates and a heap sort of them.
 */
ptcal_status ptcal_focal_median(const ptcal_real *h, int n, ptcal_real cx, ptcal_real cy, ptcal_real scale,
                                ptcal_real *scratch, ptcal_real *f, int *used);

/* Name <-> method ("auto", "hartley", "formula", "alg1", "alg2").
 * ptcal_method_from_name returns -1 for an unknown name. */
const char *ptcal_method_name(ptcal_method m);
int ptcal_method_from_name(const char *name);

#ifdef __cplusplus
}
#endif

#endif /* PTCAL_CALIB_H */
