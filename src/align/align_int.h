/* SPDX-License-Identifier: MIT */
/* Internals of the alignment subsystem (the feature path the direct
 * aligner falls back on).  Not installed. */
#ifndef PTCAL_ALIGN_INT_H
#define PTCAL_ALIGN_INT_H

#include "linalg/linalg_int.h"
#include "ptcal/align.h"

/* Feature path (features.c): up to FEAT_MAX corners per image over up
 * to FEAT_LEVELS pyramid levels. */
#define PTCAL_FEAT_MAX 1024
#define PTCAL_FEAT_LEVELS 3
/* One pyramid level of both images. */
typedef struct ptcal__fimg {
    const unsigned char *a, *b;
    int sa, sb, w, h;
} ptcal__fimg;
/* Corner budget for a finest feature level of w x h, and the workspace
 * bytes of a budget. */
int ptcal__feature_cap(int w, int h);
size_t ptcal__feature_bytes(int cap);
/* H (x_b ~ H x_a, pixels of lv[0]) from at most cap corners an image on
 * lv[0..nlv) (each the 2x2 box average of the one before); *n_inliers and
 * *n_matches report the support.  work: ptcal__feature_bytes(cap), 8-aligned.
 * PTCAL_ERR_NO_TEXTURE (too few corners), PTCAL_ERR_NO_CONVERGENCE (too
 * few matches or inliers). */
ptcal_status ptcal__feature_h(const ptcal__fimg *lv, int nlv, int cap, void *work, ptcal_real hout[9], int *n_inliers,
                              int *n_matches);
/* After ptcal__feature_h on work (cap): the corners matched again under h
 * (feature-level pixels), each of a's against b's within reach of where h
 * puts it (nearest, ratio test, one a a b), RANSAC over those at a tighter
 * bound, and in hout the camera rotation's H through its inliers (the
 * principal point at the centre of the w x hgt level, square pixels, the
 * focal length searched), or their DLT when no rotation carries them.  A
 * start for the direct fit when the first consensus mixed a near object
 * with the background.  *n_inliers and *n_matches: the new support, which
 * ptcal__feature_support then reads.  PTCAL_ERR_NO_CONVERGENCE when too
 * few match or agree. */
ptcal_status ptcal__feature_again(void *work, int cap, const ptcal_real h[9], int w, int hgt, ptcal_real hout[9],
                                  int *n_inliers, int *n_matches);
/* After ptcal__feature_h on work (its nm matches, cap): how many of its
 * RANSAC inliers h (level-0-of-lv pixels) carries within tol; *n_in, how
 * many inliers there are.  Independent support for a direct result. */
int ptcal__feature_support(const void *work, int cap, int nm, const ptcal_real h[9], ptcal_real tol, int *n_in);
/* homography.c: the squared transfer error of the match m (xa, ya, xb, yb)
 * under h (PTCAL__BIG behind the camera); the normalised DLT over the
 * flagged matches (0 when they do not determine one); RANSAC over nm
 * matches with the squared tolerance thr2, at most max_iters samples, use
 * receiving the inlier flags: PTCAL_ERR_NO_CONVERGENCE when fewer than 12
 * (or 1/min_den of them) agree. */
ptcal_real ptcal__transfer2(const ptcal_real h[9], const float *m);
int ptcal__dlt(const float (*pm)[4], const unsigned char *use, int n, ptcal_real h[9]);
ptcal_status ptcal__ransac(const float (*pm)[4], int nm, ptcal_real thr2, int max_iters, int min_den,
                           unsigned char *use, ptcal_real bh[9], int *n_inliers);
/* The best Shi-Tomasi corner of the cell x cell cell at (x0, y0), tried
 * every stride pixels: its response (0: none; the structure tensor of the
 * window of radius r sampled every step pixels, central differences), its
 * position in *bx, *by.  The window must lie inside the image. */
float ptcal__cell_corner(const unsigned char *img, int st, int x0, int y0, int cell, int stride, int r, int step,
                         int *bx, int *by);

/* ---- the direct path: pyramid.c, select.c, search.c, gn.c, align.c ---- */

/* The per-point helpers of the hot loops, inlined in every build: a call
 * per point and iteration is a fifth of those loops on a Cortex-M at -Os
 * (the aligner has no .text budget; the refinement does). */
#if defined(__GNUC__)
#define ALIGN_HOT static inline __attribute__((always_inline))
#else
#define ALIGN_HOT static inline
#endif

/* A template point: u, v (normalised), its grey value, its gradient
 * (dx, dy, normalised units) and the current residual.  The warp's
 * Jacobian is formed from these when the normal equations are (a few
 * multiplies, where storing it took 8 more floats a point). */
#define PT_STRIDE 6
#define PT_RES 5
/* Template point records are stored as float whatever the real type: half
 * the workspace of double, and ample precision for coordinates, grey
 * values and gradients; all sums are accumulated in ptcal_real. */
typedef float pt_t;

/* The unknowns' slots: the warp's 8 (dP's entries, row-major), then gain
 * and bias, the tone curve's two and the spatial gain's three.  The
 * photometric option keeps the first NP_WARP, NP_EXPOSURE or NP_MAX. */
enum {
    P_GAIN = 8,
    P_BIAS = 9,
    P_TONE2 = 10,
    P_TONE3 = 11,
    P_SPATIAL_U = 12,
    P_SPATIAL_V = 13,
    P_SPATIAL_R = 14,
    NP_WARP = 8,
    NP_EXPOSURE = 10,
    NP_MAX = 15
};

#define HIST_BINS 64
#define MIN_POINTS_L0 64
#define MIN_POINTS_TOP 24
#define MIN_GRADIENT 12 /* |dx| + |dy| of the central differences, grey levels x 2 */
/* A point whose warp leaves B carries this residual instead of a sample. */
#define OUTSIDE_RESIDUAL 1e31f
#define IS_OUTSIDE(r) ((r) >= PTCAL__BIG)
/* Spatial robustness (gn.c): weights per block of a BLOCKS x BLOCKS grid. */
#define BLOCKS 8

/* One pyramid level of both images. */
typedef struct ptcal__level {
    int w, h, sa, sb; /* size, strides of a and b */
    const unsigned char *a, *b;
    ptcal_real c[2], s; /* normalisation: u = (x - c) / s */
} ptcal__level;

/* The Gauss-Newton state: the warp (normalised coordinates of its level)
 * and the photometric model. */
typedef struct ptcal__gn_state {
    ptcal_real hn[9];
    ptcal_real gain, bias;
    ptcal_real c2, c3;     /* tone curve: grey levels at t^2 and t^3, t = (A - 128) / 128 */
    ptcal_real su, sv, sr; /* spatial gain: A (su u + sv v + sr (u^2 + v^2)) */
    int spatial;           /* whether it is estimated (not: no work on it) */
} ptcal__gn_state;

/* Everything the direct path leaves for the quality report; first in the
 * workspace (the solver's state off the stack, which a microcontroller
 * keeps small). */
typedef struct ptcal__direct_out {
    ptcal__gn_state st;
    ptcal_real hp[9]; /* level-0 pixels */
    int n, inside, total_it;
    ptcal_real m[NP_MAX * NP_MAX], rhs[NP_MAX], cost, wsum, scale, ncc;
    ptcal_real mm[NP_MAX * NP_MAX]; /* the solver's factor */
    ptcal_real bw[BLOCKS * BLOCKS]; /* the block weights of the result */
} ptcal__direct_out;

/* Unknowns for the photometric option: the warp's 8, then gain and bias
 * (2: a locked exposure), then the tone curve's two and the spatial gain's
 * three (1, the default). */
static inline int ptcal__n_params(const ptcal_align_options *o)
{
    return o->photometric == PTCAL_PHOTOMETRIC_EXPOSURE ? NP_EXPOSURE
           : o->photometric != PTCAL_PHOTOMETRIC_NONE   ? NP_MAX
                                                        : NP_WARP;
}

/* Warp a normalised point by hn into level pixel coordinates; 0 if outside. */
ALIGN_HOT int warp_point(const ptcal__level *lv, const ptcal_real hn[9], ptcal_real u, ptcal_real v, ptcal_real *x,
                         ptcal_real *y)
{
    ptcal_real z = hn[6] * u + hn[7] * v + hn[8];
    if (!(z > 0))
        return 0;
    ptcal_real iz = R_(1.0) / z;
    *x = (hn[0] * u + hn[1] * v + hn[2]) * iz * lv->s + lv->c[0];
    *y = (hn[3] * u + hn[4] * v + hn[5]) * iz * lv->s + lv->c[1];
    return *x >= 0 && *y >= 0 && *x < (ptcal_real)(lv->w - 1) && *y < (ptcal_real)(lv->h - 1);
}

/* pyramid.c: levels while the short side allows; both pyramids, level l
 * of A in lvl[2 l] and of B in lvl[2 l + 1] (level 0 is the caller's
 * images); pixel homographies one level down (H_l = D H_{l-1} D^-1) or
 * up; pixel <-> normalised homographies of a level. */
int ptcal__auto_levels(int w, int h);
void ptcal__build_pyramids(const ptcal_image *a, const ptcal_image *b, int nl, unsigned char *const *lvl,
                           ptcal__level *lv);
void ptcal__level_down(ptcal_real h[9], int up);
void ptcal__renormalise(const ptcal__level *lv, const ptcal_real in[9], ptcal_real out[9], int to_pixels);

/* select.c: up to max textured pixels of lv->a that land inside B under
 * hn into pts (*masked: the textured ones outside); an image's textured
 * pixels, up to cap. */
int ptcal__select_points(const ptcal__level *lv, const ptcal_real hn[9], int max, pt_t *pts, int *masked);
int ptcal__count_textured(const unsigned char *img, int w, int h, int st, int cap);

/* search.c: the coarse translation search at the top level, into st->hn. */
void ptcal__coarse_search(const ptcal__level *lv, ptcal__gn_state *st, const pt_t *pts, int n, int radius,
                          pt_t *scratch, size_t nscratch);

/* gn.c: the direct coarse-to-fine alignment from h0 (level-0 pixels, NULL
 * for identity) from level top down, with a coarse search of the given
 * radius at the first level it starts on; the covariance of the 8 warp
 * parameters; the corners' RMS 1-sigma under it. */
ptcal_status ptcal__direct_align(const ptcal__level *lv, int top, const ptcal_align_options *o, const ptcal_real *h0,
                                 int search, pt_t *pts, int maxp, ptcal__direct_out *d);
ptcal_status ptcal__warp_cov(const ptcal_real *m, int np, ptcal_real cost, ptcal_real wsum, ptcal_real *cov,
                             ptcal_real *mm);
ptcal_real ptcal__corners_sigma(const ptcal__level *l0, const ptcal_real *cov);

#endif
