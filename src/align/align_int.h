/* SPDX-License-Identifier: MIT */
/* Internals of the alignment subsystem (the feature path the direct
 * aligner falls back on).  Not installed. */
#ifndef PTCAL_ALIGN_INT_H
#define PTCAL_ALIGN_INT_H

#include "linalg/linalg_int.h"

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
int ptcal__feature_h(const ptcal__fimg *lv, int nlv, int cap, void *work, ptcal_real hout[9], int *n_inliers,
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
int ptcal__feature_again(void *work, int cap, const ptcal_real h[9], int w, int hgt, ptcal_real hout[9],
                         int *n_inliers, int *n_matches);
/* After ptcal__feature_h on work (its nm matches, cap): how many of its
 * RANSAC inliers h (level-0-of-lv pixels) carries within tol; *n_in, how
 * many inliers there are.  Independent support for a direct result. */
int ptcal__feature_support(const void *work, int cap, int nm, const ptcal_real h[9], ptcal_real tol, int *n_in);
/* The best Shi-Tomasi corner of the cell x cell cell at (x0, y0), tried
 * every stride pixels: its response (0: none; the structure tensor of the
 * window of radius r sampled every step pixels, central differences), its
 * position in *bx, *by.  The window must lie inside the image. */
float ptcal__cell_corner(const unsigned char *img, int st, int x0, int y0, int cell, int stride, int r, int step,
                         int *bx, int *by);
/* Cholesky of the n x n symmetric a (row-major; its lower triangle read and
 * overwritten by the factor L): 0 when a pivot is not above floor; then
 * b = (L L^T)^-1 b in place.  The aligner's and the tracker's solves. */
int ptcal__spd_factor(int n, ptcal_real *a, ptcal_real floor);
void ptcal__spd_subst(int n, const ptcal_real *l, ptcal_real *b);

#endif
