/* SPDX-License-Identifier: MIT */
/*
 * ptcal/refine.h - maximum-likelihood refinement of K, lens distortion and
 * the rotations from point correspondences between frames.
 *
 * Model.  Frame 0 is the reference (rotation I); frame j is rotated by R_j,
 * so a ray d in the reference camera's coordinates is seen in frame j at
 *     x_j = K distort(proj(R_j d)),  proj(X) = (X0 / X2, X1 / X2),
 *     distort(p) = p (1 + k1 r^2 + k2 r^4),  r^2 = |p|^2
 * (OpenCV's radial model in normalised camera coordinates; pixels follow
 * OpenCV: origin at the centre of the top-left pixel).  Every match is one
 * scene point seen in two frames a < b; the refinement estimates the point's
 * ray with the rest, so the cost is the reprojection error in both frames:
 * the maximum-likelihood estimate under Gaussian pixel noise.
 *
 * Method.  Levenberg-Marquardt on K (under the constraints), k1, k2, one
 * rotation per frame (a local rotation-vector update) and two tangent
 * parameters per ray.  Each point's 2 x 2 block is eliminated (Schur
 * complement), and the reduced system [rotations | intrinsics] is solved by
 * a block Cholesky that skips structurally zero blocks: with matches to the
 * reference only it is block-arrow shaped and the cost grows linearly with
 * the frames; matches between frames i and j add only their own blocks.
 * Robustness: Huber-weighted iterations from the start, then every match
 * whose error exceeds outlier_sigmas robust sigmas is an outlier, and a
 * plain least-squares pass on the inliers gives the estimate and its
 * covariance sigma^2 (J^T J)^-1 (the reduced system's intrinsics block),
 * with sigma^2 from the inlier residuals.
 *
 * Memory: a caller workspace (ptcal_refine_workspace_size, or the macro
 * for a static buffer); nothing is allocated, nothing global.
 */
#ifndef PTCAL_REFINE_H
#define PTCAL_REFINE_H

#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Frames (the reference included) one refinement takes; fixed in the ABI. */
#define PTCAL_REFINE_MAX_FRAMES 33
/* Matches one refinement takes. */
#define PTCAL_REFINE_MAX_MATCHES 200000

typedef enum ptcal_distortion {
    PTCAL_DISTORTION_NONE = 0, /* k1 = k2 = 0 */
    PTCAL_DISTORTION_K1 = 1,   /* k1, k2 = 0 */
    PTCAL_DISTORTION_K1K2 = 2  /* k1 and k2 */
} ptcal_distortion;

/* One scene point seen in frames a < b (0 = the reference). */
typedef struct ptcal_match {
    int a, b;
    ptcal_real xa, ya; /* in frame a, pixels */
    ptcal_real xb, yb; /* in frame b */
} ptcal_match;

typedef struct ptcal_refine_options {
    ptcal_distortion distortion; /* model (K1K2) */
    /* PTCAL_ZERO_SKEW, PTCAL_SQUARE_PIXEL, PTCAL_KNOWN_PP as for
     * ptcal_calibrate; the known principal point is (cx, cy). */
    unsigned constraints;
    ptcal_real cx, cy;
    /* The image size in pixels (required: the parameters are normalised by
     * it, and it decides whether the points reach far enough from the
     * centre to observe the distortion). */
    ptcal_real width, height;
    int max_iterations;        /* Levenberg-Marquardt iterations, all stages (300) */
    ptcal_real outlier_sigmas; /* a match beyond this many robust sigmas is an outlier (3) */
    /* Rotations whose axes are all within this angle (radians) of each
     * other count as one axis (1 degree), as in ptcal_options. */
    ptcal_real min_axis_angle;
    /* Polled before every iteration (NULL: never); nonzero stops with
     * PTCAL_ERR_CANCELLED, the result untouched. */
    int (*cancel)(void *user);
    void *cancel_user;
} ptcal_refine_options;

/* Parameters in the order of ptcal_refine_result.sigma. */
enum { PTCAL_P_FX, PTCAL_P_FY, PTCAL_P_SKEW, PTCAL_P_CX, PTCAL_P_CY, PTCAL_P_K1, PTCAL_P_K2, PTCAL_P_COUNT };

typedef struct ptcal_refine_result {
    ptcal_real fx, fy, skew, cx, cy;
    ptcal_real K[9];   /* row-major, K[8] = 1 */
    ptcal_real k1, k2; /* radial distortion (0 where not estimated) */
    /* 1-sigma of fx, fy, skew, cx, cy, k1, k2 (PTCAL_P_*); 0 for what was
     * fixed by the constraints or the model. */
    ptcal_real sigma[PTCAL_P_COUNT];
    ptcal_real rms_px; /* RMS reprojection error of the inliers, pixels */
    int frames;        /* the reference included */
    /* Per frame: rotation (row-major, R[0] = I), RMS error and number of
     * inlier observations; zero past the last frame. */
    ptcal_real R[PTCAL_REFINE_MAX_FRAMES][9];
    ptcal_real frame_rms_px[PTCAL_REFINE_MAX_FRAMES];
    int frame_points[PTCAL_REFINE_MAX_FRAMES];
    int n;          /* matches given */
    int inliers;    /* matches kept */
    int iterations; /* Levenberg-Marquardt iterations */
} ptcal_refine_result;

/* Defaults as documented above (width and height 0: the caller sets them). */
void ptcal_refine_options_default(ptcal_refine_options *opt);

/* Workspace bytes for a refinement of `frames` frames (the reference
 * included) and n matches; 0 for counts out of range: 39 reals a match
 * (8, and 31 that keep each match's ray block between the two halves of
 * an iteration), plus the reduced system.  The macro, for static buffers,
 * is at least the query. */
size_t ptcal_refine_workspace_size(int frames, int n);
#define PTCAL_REFINE_WORKSPACE_SIZE(frames, n)                                                                         \
    ((size_t)(n)*39u * sizeof(ptcal_real) +                                                                            \
     ((size_t)(frames)*3u + 7u) * ((size_t)(frames)*3u + 7u) * sizeof(ptcal_real) +                                    \
     (size_t)(frames) * (size_t)(frames) + (size_t)(frames)*40u * sizeof(ptcal_real) + 64u)

/*
 * Refine from n matches m between `frames` frames, started from K0 (3 x 3
 * pixels, upper triangular; e.g. the linear methods' K) with zero
 * distortion and from h0: frames - 1 homographies (row-major, 9 each,
 * x_j ~ H_j x_0) whose rotations K0^-1 H_j K0 start the frames' rotations.
 * work: ptcal_refine_workspace_size() bytes, 8-aligned.  opt may not be
 * NULL (the image size is needed).  inlier (may be NULL) receives n flags.
 * Returns PTCAL_OK with *res filled, or (res and inlier untouched):
 *   PTCAL_ERR_ARG        NULL pointers, bad options or frames, a match whose
 *                        frames are out of range or not a < b;
 *   PTCAL_ERR_CAPACITY   frames > PTCAL_REFINE_MAX_FRAMES or
 *                        n > PTCAL_REFINE_MAX_MATCHES;
 *   PTCAL_ERR_NONFINITE  a non-finite coordinate, K0 or h0 entry, or
 *                        options cx, cy (read whatever the constraints);
 *   PTCAL_ERR_WORKSPACE  work_size too small;
 *   PTCAL_ERR_FRAMES     only the reference and one frame (two rotations
 *                        about different axes are needed; one will do with
 *                        square pixels);
 *   PTCAL_ERR_ONE_AXIS   all rotations about one axis (not square pixels);
 *   PTCAL_ERR_TOO_FEW_POINTS  fewer than 4 matches on some frame, or fewer
 *                        observations than unknowns, before or after
 *                        outlier rejection;
 *   PTCAL_ERR_DISTORTION a distortion model was asked for but no point
 *                        lies farther than 30 % of the half-diagonal from
 *                        the image centre: it cannot be observed;
 *   PTCAL_ERR_SINGULAR   h0 or K0 singular;
 *   PTCAL_ERR_NOT_POSDEF the normal equations lost positive definiteness,
 *                        or the result is not a camera (a focal length <= 0,
 *                        a distortion whose radius function folds back
 *                        inside the image);
 *   PTCAL_ERR_CANCELLED  opt->cancel asked to stop.
 *
 * Work, at most (I = opt->max_iterations): with a distortion model, up to
 * five probe fits of 8 iterations on a subset of max(32, 8 (frames - 1))
 * matches (twice that at most); then the robust fit, at most I iterations
 * in all over at most 12 reweighting rounds; every fit spends at most 12
 * damping retries between two accepted steps, and each iteration or retry
 * is at most two passes over the n matches (the reduced system's build,
 * then the trial).  Per round, and per probe, one error sweep (33 passes of
 * compares over n).  So at most 2 (13 I + 12) passes of n plus the probes;
 * in practice 10-20 iterations.  opt->cancel is polled before each
 * iteration and retry, probes included (on a Cortex-M4F at -Os, an
 * iteration is about 6,000 instructions a match: two passes).
 */
ptcal_status ptcal_refine(const ptcal_match *m, int n, int frames, const ptcal_real k0[9], const ptcal_real *h0,
                          const ptcal_refine_options *opt, void *work, size_t work_size, unsigned char *inlier,
                          ptcal_refine_result *res);

/* The lens model on its own (src/lens): OpenCV's radial model in
 * normalised coordinates: p_d = p (1 + k1 r^2 +
 * k2 r^4).  Cannot fail. */
void ptcal_distort(ptcal_real k1, ptcal_real k2, const ptcal_real p[2], ptcal_real pd[2]);
/* Its inverse by Newton's method.  PTCAL_ERR_NO_CONVERGENCE when pd lies
 * beyond where the model folds back. */
ptcal_status ptcal_undistort(ptcal_real k1, ptcal_real k2, const ptcal_real pd[2], ptcal_real p[2]);

#ifdef __cplusplus
}
#endif

#endif /* PTCAL_REFINE_H */
