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
int ptcal__feature_h(const unsigned char *a, int sa, const unsigned char *b, int sb, int w, int h, void *work,
                     ptcal_real hout[9], int *n_inliers, int *n_matches);

#endif
