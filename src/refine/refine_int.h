/* SPDX-License-Identifier: MIT */
/* Internals of the refinement: the camera model with its Jacobians, and
 * the block Cholesky of the reduced system.  Not installed. */
#ifndef PTCAL_REFINE_INT_H
#define PTCAL_REFINE_INT_H

#include "calib/calib_int.h"

/* Raw intrinsics in normalised pixel units (u~ = (u - c0) / s0):
 * fx, fy, skew, cx, cy, then k1, k2 (PTCAL_P_* order). */
typedef struct ptcal__cam {
    ptcal_real q[PTCAL_P_COUNT];
} ptcal__cam;

/* One observation of ray d through rotation r (NULL: the reference) at
 * normalised pixel (u, v): the residual e (prediction - observation) and,
 * when jd is not NULL, its Jacobians: jd (2 x 2) on the ray's tangent
 * update along t (3 x 2, columns), jw (2 x 3) on the rotation update
 * R <- exp([w]x) R (left alone for the reference), jq (2 x 7) on the raw
 * intrinsics.  0 when the ray points behind the camera. */
int ptcal__observe(const ptcal__cam *c, const ptcal_real *r, const ptcal_real d[3], const ptcal_real t[6], ptcal_real u,
                   ptcal_real v, ptcal_real e[2], ptcal_real *jd, ptcal_real *jw, ptcal_real *jq);

/* An orthonormal tangent basis (columns t[0..2], t[3..5]) of unit d. */
void ptcal__tangent(const ptcal_real d[3], ptcal_real t[6]);

/* r <- E(w) r, E a rotation with E(w) = I + [w]x + O(|w|^2) (Cayley). */
void ptcal__rotate(const ptcal_real w[3], ptcal_real r[9]);


/* The reduced system: nb blocks, every one of size 3 but the last (of
 * size n - 3 (nb - 1)), stored dense (n x n lower triangle, row-major) with
 * a block mask nz (nb x nb, lower). */
typedef struct ptcal__bsys {
    int n, nb;
    ptcal_real *a;
    unsigned char *nz;
} ptcal__bsys;

/* In-place Cholesky of a's lower triangle, skipping structurally zero
 * blocks (the mask gains the fill-in).  PTCAL_OK, or PTCAL_ERR_NOT_POSDEF
 * (a pivot not positive or not finite; a is then partly overwritten). */
ptcal_status ptcal__bchol(ptcal__bsys *s);
/* x <- L^-T L^-1 x with the factor of ptcal__bchol. */
void ptcal__bsolve(const ptcal__bsys *s, ptcal_real *x);
/* diag of (L_kk L_kk^T)^-1 for the last block (its covariance). */
void ptcal__blast_inverse_diag(const ptcal__bsys *s, ptcal_real *diag);

#endif
