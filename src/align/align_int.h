/* SPDX-License-Identifier: MIT */
/* Internals of the alignment subsystem (the feature path the direct
 * aligner falls back on).  Not installed. */
#ifndef PTCAL_ALIGN_INT_H
#define PTCAL_ALIGN_INT_H

#include "linalg/linalg_int.h"

/* Feature path (features.c): up to FEAT_MAX corners per image. */
#define PTCAL_FEAT_MAX 512
size_t ptcal__feature_bytes(void);
/* H (x_b ~ H x_a, the given images' pixels) from features; *n_inliers and
 * *n_matches report the support.  work: ptcal__feature_bytes(), 8-aligned.
 * PTCAL_ERR_NO_TEXTURE (too few corners), PTCAL_ERR_NO_CONVERGENCE (too
 * few matches or inliers). */
/* The best Shi-Tomasi corner of the cell x cell cell at (x0, y0), every
 * second pixel tried: its response (0: none; the structure tensor of the
 * window of radius r sampled every step pixels, central differences), its
 * position in *bx, *by.  The window must lie inside the image. */
float ptcal__cell_corner(const unsigned char *img, int st, int x0, int y0, int cell, int r, int step, int *bx,
                         int *by);
int ptcal__feature_h(const unsigned char *a, int sa, const unsigned char *b, int sb, int w, int h, void *work,
                     ptcal_real hout[9], int *n_inliers, int *n_matches);

#endif
