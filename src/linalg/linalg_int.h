/* SPDX-License-Identifier: MIT */
/* Internals of the linear-algebra layer shared with the layers above.  Not
 * installed. */
#ifndef PTCAL_LINALG_INT_H
#define PTCAL_LINALG_INT_H

#include "base/real.h"

/* Product of the row norms: the largest |det| a matrix with these rows can
 * have (Hadamard), the scale a determinant is judged against. */
ptcal_real ptcal__hadamard(const ptcal_real a[9]);

/* ptcal_eig3; pair_vectors = 0 leaves the complex pair's vectors zero. */
ptcal_status ptcal__eig3(const ptcal_real a[9], ptcal_eigen3 *out, int pair_vectors);

/* ptcal_psd_null for a normal matrix the core accumulated itself as a sum
 * of outer products (a finite trace then bounds every entry). */
ptcal_status ptcal__psd_null_ata(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *ratio);

/* The nearest rotation to a (scaled to det 1 first): the orthogonal
 * polar factor, by Bjorck's iteration where it converges from a, else by
 * scaled Newton steps finished by Bjorck, from any nonsingular a.
 * PTCAL_OK, or PTCAL_ERR_SINGULAR when det a <= 0 (singular, or
 * orientation-reversing: the polar factor is then a reflection, not a
 * rotation), a is numerically singular or has a non-finite entry (as the
 * refinement has always reported these).  r untouched on error. */
ptcal_status ptcal__nearest_rotation(const ptcal_real a[9], ptcal_real r[9]);

/* Cholesky of the n x n symmetric a (row-major; its lower triangle read and
 * overwritten by the factor L): PTCAL_ERR_SINGULAR when a pivot is not
 * above pivot_min (a then part overwritten).  ptcal__spd_subst then solves
 * b = (L L^T)^-1 b in place.  The aligner's and the tracker's solves. */
ptcal_status ptcal__spd_factor(int n, ptcal_real *a, ptcal_real pivot_min);
void ptcal__spd_subst(int n, const ptcal_real *l, ptcal_real *b);

#endif
