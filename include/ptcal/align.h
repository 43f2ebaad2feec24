/* SPDX-License-Identifier: MIT */
/*
 * ptcal/align.h - homography between two grey frames by direct alignment.
 *
 * ptcal_align estimates H with x_B ~ H x_A (pixel coordinates, OpenCV
 * convention: the origin is the centre of the top-left pixel) between frame
 * A (the reference) and frame B by inverse-compositional Gauss-Newton on an
 * image pyramid, coarse to fine, on A's best-textured pixels only.  It
 * models a per-frame gain and bias (B ~ gain * A + bias, for auto-exposure)
 * and weights residuals robustly (Huber, then Tukey), so that a person
 * walking through the scene does not bend the result.  It needs no K: the
 * start is a coarse translation search at the top pyramid level, or the
 * caller's guess (e.g. K0 R_commanded K0^-1 from the commanded rotation).
 *
 * Memory: everything lives in a caller workspace whose size
 * ptcal_align_workspace_size() (or, for a static buffer,
 * PTCAL_ALIGN_WORKSPACE_SIZE) gives; nothing is allocated, nothing global.
 *
 * For large motion without a guess, a feature path (grid-spread corners,
 * 256-bit BRIEF descriptors, mutual matching, RANSAC, normalised DLT) gives
 * the direct path its start; it can also cross-check a direct result.
 */
#ifndef PTCAL_ALIGN_H
#define PTCAL_ALIGN_H

#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* An 8-bit grey image view; wraps caller memory (a V4L2 buffer's Y plane,
 * say) in place.  stride is in bytes, >= width. */
typedef struct ptcal_image {
    int width, height, stride;
    const unsigned char *data;
} ptcal_image;

#define PTCAL_ALIGN_MAX_LEVELS 8
/* ptcal_align_options.search: choose by whether there is a guess. */
#define PTCAL_ALIGN_SEARCH_AUTO (-1)
/* Template points per level when ptcal_align_options.max_points is 0. */
#define PTCAL_ALIGN_DEFAULT_POINTS 10000

/* ptcal_align_options.photometric: how B's grey levels follow A's.  The
 * last member keeps the type int-sized where enums are short
 * (-fshort-enums, arm-none-eabi's default): the field's size and values
 * are those of the int it was. */
typedef enum ptcal_photometric {
    /* none: B ~ A */
    PTCAL_PHOTOMETRIC_NONE = 0,
    /* gain, bias, a cubic tone curve and a smooth gain across the frame */
    PTCAL_PHOTOMETRIC_FULL = 1,
    /* gain and bias only (an exposure locked for the run) */
    PTCAL_PHOTOMETRIC_EXPOSURE = 2,
    PTCAL__PHOTOMETRIC_INT = 0x7fffffff
} ptcal_photometric;

/* ptcal_align_quality.path: how the result was reached (int-sized as
 * ptcal_photometric). */
typedef enum ptcal_align_path {
    PTCAL_ALIGN_PATH_DIRECT = 0,   /* direct from the start (or the caller's guess) */
    PTCAL_ALIGN_PATH_FEATURES = 1, /* from a feature-based H, then direct */
    PTCAL__ALIGN_PATH_INT = 0x7fffffff
} ptcal_align_path;

typedef struct ptcal_align_options {
    /* Pyramid levels; 0 = automatic (halve until the short side is below
     * 64 px, at most PTCAL_ALIGN_MAX_LEVELS). */
    int levels;
    /* Gauss-Newton iterations per level (default 40). */
    int max_iterations;
    /* Stop a level when the update moves no image corner by more than this
     * many pixels of that level (default 0.002). */
    ptcal_real tol;
    /* Optional initial H (row-major, A -> B, pixels); NULL for none. */
    const ptcal_real *initial;
    /* Radius (top-level pixels) of the coarse translation search around
     * the start, 0 = no search; default PTCAL_ALIGN_SEARCH_AUTO: 12 without
     * an initial H, 6 with one (a commanded rotation through a nominal K is
     * off by a few top-level pixels, not by a frame). */
    int search;
    /* Template pixels at the finest level, the best-textured ones (0 or
     * default: PTCAL_ALIGN_DEFAULT_POINTS); each coarser level uses half as
     * many.  Bounds the workspace (24 bytes a point). */
    int max_points;
    /* The photometric model: PTCAL_PHOTOMETRIC_FULL (1, default) gain,
     * bias, a cubic tone curve (auto exposure, phone tone mapping) and a
     * smooth gain across the frame (linear and radial: the two frames'
     * vignetting); PTCAL_PHOTOMETRIC_EXPOSURE (2) gain and bias only (an
     * exposure locked for the run: fewer unknowns, less work);
     * PTCAL_PHOTOMETRIC_NONE (0) none.  Any other value is taken as 1. */
    ptcal_photometric photometric;
    /* When the direct path fails (no convergence, no overlap: large motion
     * without a guess), start it again from a feature-based H (corners,
     * binary descriptors, RANSAC, DLT).  Default 1. */
    int fallback;
    /* Also compute the feature-based H after a direct success and report
     * their disagreement (quality.feature_agreement).  Default 0. */
    int cross_check;
    /* Polled at each pyramid level and every 8 iterations (NULL: never);
     * nonzero stops the alignment with PTCAL_ERR_CANCELLED, outputs
     * untouched.  For a watchdog or a user's cancel inside a long call. */
    int (*cancel)(void *user);
    void *cancel_user;
} ptcal_align_options;

typedef struct ptcal_align_quality {
    ptcal_real rms;        /* weighted photometric RMS at level 0, grey levels */
    ptcal_real overlap;    /* fraction of template points inside B at the end */
    int points;            /* template points at level 0 */
    int inliers;           /* of those, residual within 2.5 robust sigmas */
    int iterations;        /* Gauss-Newton iterations, all levels */
    int levels;            /* pyramid levels used */
    ptcal_real gain, bias; /* B ~ gain * A + bias */
    ptcal_align_path path; /* PTCAL_ALIGN_PATH_DIRECT (0) or _FEATURES (1) */
    int feature_matches;   /* feature path: mutual matches (0 if not run) */
    int feature_inliers;   /* feature path: RANSAC inliers */
    /* cross_check: mean corner distance (px) between the feature H and the
     * result; -1 when not computed. */
    ptcal_real feature_agreement;
    /* 1-sigma uncertainty (pixels) of the image corners' positions under H,
     * RMS over the four corners, from the Gauss-Newton covariance. */
    ptcal_real corner_sigma;
    /* Covariance of the 8 parameters p of the last update H <- H (I + dP)^-1,
     * dP = [[p0 p1 p2] [p3 p4 p5] [p6 p7 0]] in level-0 coordinates centred
     * on the image and scaled by max(width, height) / 2. */
    ptcal_real cov[64];
    /* Photometric verification: the correlation of A's template values with
     * B's under H over the overlap (a region that moved otherwise, weighted
     * down as in the fit).  A result is returned only when it is at least
     * PTCAL_ALIGN_MIN_NCC, 0.7 when it started from features. */
    ptcal_real ncc;
} ptcal_align_quality;

/* The verification bound on quality.ncc: correct alignments of rendered
 * hand-held frames (tone curves, parallax, JPEG, moving objects) score 0.77
 * and more (109 pairs), wrong ones 0.15-0.63.  A result that started from
 * features needs 0.7 (RANSAC can lock onto a near object's plane, which
 * its inliers then support: 0.53-0.63).  Below 0.9 (with the fallback on),
 * and whenever the result started from features, it must also keep half
 * of the feature path's RANSAC inliers within 1.5 px of the feature level,
 * when the frames have features. */
#define PTCAL_ALIGN_MIN_NCC 0.5

/* Defaults as documented above. */
void ptcal_align_options_default(ptcal_align_options *opt);

/* Bytes of workspace ptcal_align needs for width x height frames with
 * max_points template points (0: the default); 0 for invalid sizes. */
size_t ptcal_align_workspace_size(int width, int height, int max_points);

/* The same as a constant expression, for static buffers (an upper bound). */
#define PTCAL_ALIGN_WORKSPACE_SIZE(width, height, max_points)                                                          \
    (2u * ((size_t)(width) * (size_t)(height) / 3u + 2u * (size_t)(width) + 2u * (size_t)(height) +                    \
           16u * PTCAL_ALIGN_MAX_LEVELS) +                                                                             \
     (size_t)(max_points)*6u * sizeof(float) +                                                                         \
     144u * ((size_t)(width) * (size_t)(height) / 100u + 1u < 1024u ? (size_t)(width) * (size_t)(height) / 100u + 1u   \
                                                                    : 1024u) +                                         \
     600u * sizeof(double) + 2048u + 64u)

/*
 * Estimate h (row-major 3x3, h[8] = 1) with x_B ~ h x_A.  opt may be NULL
 * (defaults); q may be NULL.  work must be aligned to 8 bytes.
 * Returns PTCAL_OK, or:
 *   PTCAL_ERR_ARG         NULL image/data/h/work, width or height < 16,
 *                         stride < width, bad option values, non-finite guess;
 *   PTCAL_ERR_SIZE        a and b differ in size;
 *   PTCAL_ERR_WORKSPACE   work_size < ptcal_align_workspace_size(...);
 *   PTCAL_ERR_NO_TEXTURE  too few textured pixels in a or in b;
 *   PTCAL_ERR_NO_OVERLAP  too few template points land inside b;
 *   PTCAL_ERR_NO_CONVERGENCE  the iteration diverged or did not settle, the
 *                         fitted gain left [0.25, 4] (B does not show A), the
 *                         warp is none a camera rotation makes, or the result
 *                         failed its photometric verification (quality.ncc);
 *   PTCAL_ERR_SINGULAR    the normal equations are singular;
 *   PTCAL_ERR_CANCELLED   opt->cancel asked to stop.
 * On error h and q are left untouched.
 *
 * Work, at most (L levels, I = max_iterations, P = max_points, S the
 * search radius): the pyramids and the point selection, about 3 w h pixel
 * visits; one coarse search at the top level, (S + 1)^2 + 8 shifts of at
 * most 400 points; per level l, 2 I + 2 sweeps of max(P >> l, 96) points,
 * P at most (a sweep: a residual each, or a residual and its 8-12
 * normal-equation terms).
 * With fallback (the default) and a doubtful or failed direct fit, add one
 * feature pass (at most 1024 corners a level, 4000 RANSAC samples) and a
 * second direct run from the feature level.  opt->cancel is polled at each
 * level and every 8 iterations.  (On a Cortex-M4F at -Os: about 600
 * instructions a point and iteration.)
 */
ptcal_status ptcal_align(const ptcal_image *a, const ptcal_image *b, const ptcal_align_options *opt, void *work,
                         size_t work_size, ptcal_real h[9], ptcal_align_quality *q);

/* ---- point correspondences: patches tracked from A into B ----
 *
 * ptcal_track picks well-textured patches of A, spread over a grid, and
 * finds each in B sub-pixel, started from an aligned H: Lucas-Kanade on the
 * patch's translation with a gain and bias (inverse compositional), the
 * patch warped by H's local affine map, coarse to fine on a two-level
 * pyramid, then once more under the local map the tracked points measure
 * (field_pass).  Where one homography is not exact (lens distortion, a
 * little parallax) the patches still are, which is what the refinement
 * needs.  A
 * patch is kept only when it converged, stayed inside B, moved at most
 * max_shift pixels from H's prediction, and correlates with A (NCC >=
 * min_ncc).  Memory: a caller workspace (ptcal_track_workspace_size). */

typedef struct ptcal_track_options {
    int max_points;       /* patches at most (300); the grid cell follows */
    int radius;           /* patch half size, pixels (7: 15 x 15) */
    int max_iterations;   /* per level (30) */
    ptcal_real max_shift; /* from H's prediction, level-0 pixels (12) */
    ptcal_real min_ncc;   /* normalised cross-correlation to keep a patch (0.95) */
    /* 1 (default): a second pass at level 0 with each patch warped by H's
     * local map corrected by the points' own deviation from H (a cubic
     * field over the frame), which carries what H cannot: a lens's
     * distortion changes the magnification between A and B, and a patch
     * fitted under the wrong magnification is biased (the refinement then
     * reads a weaker lens and a longer focal length).  0: off. */
    int field_pass;
    /* Polled at each row of patches (NULL: never); nonzero stops with
     * PTCAL_ERR_CANCELLED: *n untouched, pts may hold the rows done. */
    int (*cancel)(void *user);
    void *cancel_user;
} ptcal_track_options;

void ptcal_track_options_default(ptcal_track_options *opt);
/* Workspace bytes for width x height frames and radius (0: the default);
 * 0 for an invalid size. */
size_t ptcal_track_workspace_size(int width, int height, int radius);

/*
 * Track from a into b under h (x_b ~ h x_a, pixels).  pts receives up to
 * cap points, 4 reals each (xa, ya, xb, yb); *n their number.  opt may be
 * NULL.  Returns PTCAL_OK (n may be 0 for a textureless A), or
 * PTCAL_ERR_ARG (NULL, bad sizes or options, non-finite or singular h),
 * PTCAL_ERR_SIZE (a and b differ), PTCAL_ERR_WORKSPACE, PTCAL_ERR_CANCELLED
 * (opt->cancel).  pts and n are untouched on error (but pts on a cancel).
 *
 * Work, at most: two half-size images (w h pixel visits); per grid cell
 * (about max_points of them over the overlap, at most w h / (2 r + 3)^2),
 * 36 candidate scores of (r + 1)^2 gradients, then two Lucas-Kanade runs
 * (level 1, level 0) of at most max_iterations steps of (2 r + 1)^2
 * samples each, a template of (2 r + 3)^2 and a correlation.  With
 * field_pass, two least-squares passes of 10 x 10 over the points found,
 * then per point one more level-0 run and correlation.  opt->cancel is
 * polled at each row of cells and every 16 points of the second pass.
 */
ptcal_status ptcal_track(const ptcal_image *a, const ptcal_image *b, const ptcal_real h[9],
                         const ptcal_track_options *opt, void *work, size_t work_size, ptcal_real *pts, int cap,
                         int *n);

/* ---- a homography from point correspondences ---- */

#define PTCAL_FIT_MAX_POINTS 100000

/* Workspace bytes for n correspondences; 0 out of range. */
size_t ptcal_fit_homography_workspace_size(int n);

/*
 * h (x_b ~ h x_a, h[8] = 1) from n correspondences pts (xa, ya, xb, yb
 * each) by RANSAC on 4-point homographies with a transfer tolerance of tol
 * pixels, then a normalised DLT over the inliers.  inlier (may be NULL)
 * receives n flags, *n_inliers (may be NULL) their count.  Returns PTCAL_OK,
 * PTCAL_ERR_ARG, PTCAL_ERR_NONFINITE, PTCAL_ERR_WORKSPACE,
 * PTCAL_ERR_TOO_FEW_POINTS (n < 12: ptcal_fit_homography_dlt fits 4..11,
 * without outlier rejection), PTCAL_ERR_NO_CONVERGENCE (fewer than 12, or
 * a quarter, agree).  Outputs untouched on error.
 */
ptcal_status ptcal_fit_homography(const ptcal_real *pts, int n, ptcal_real tol, void *work, size_t work_size,
                                  ptcal_real h[9], unsigned char *inlier, int *n_inliers);

/*
 * h (x_b ~ h x_a, h[8] = 1) from n >= 4 correspondences pts (xa, ya, xb, yb
 * each) by one normalised DLT over all of them, without RANSAC: the fit
 * for 4..11 points, where ptcal_fit_homography refuses.  No outlier can
 * be rejected: every point is used and one mismatch biases h (from 4
 * points h maps each onto its match, a mismatch too, and nothing shows
 * it).  No workspace; work O(n).  Returns PTCAL_OK,
 * PTCAL_ERR_ARG (NULL, n out of 1..PTCAL_FIT_MAX_POINTS, |coordinate| >=
 * 1e7), PTCAL_ERR_NONFINITE, PTCAL_ERR_TOO_FEW_POINTS (n < 4),
 * PTCAL_ERR_DEGENERATE (h not determined: e.g. 3 of 4 points on a line,
 * all points on one line or coincident).  h untouched on error.
 */
ptcal_status ptcal_fit_homography_dlt(const ptcal_real *pts, int n, ptcal_real h[9]);

#ifdef __cplusplus
}
#endif

#endif /* PTCAL_ALIGN_H */
