/* SPDX-License-Identifier: MIT */
/*
 * ptcal/linalg.h - fixed-size linear algebra the calibration is built on.
 *
 * Conventions: a 3x3 matrix is 9 ptcal_real in row-major order (a[3*r + c]);
 * a 3-vector is 3 ptcal_real.  Outputs may not alias inputs unless stated.
 * Nothing here allocates, and nothing keeps state between calls.
 */
#ifndef PTCAL_LINALG_H
#define PTCAL_LINALG_H

#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- 3x3 real matrices and vectors (cannot fail) ---- */

void ptcal_mat3_identity(ptcal_real out[9]);
/* out = a b.  out may alias neither a nor b. */
void ptcal_mat3_mul(const ptcal_real a[9], const ptcal_real b[9], ptcal_real out[9]);
/* out = a^T.  out may not alias a. */
void ptcal_mat3_transpose(const ptcal_real a[9], ptcal_real out[9]);
ptcal_real ptcal_mat3_det(const ptcal_real a[9]);
ptcal_real ptcal_mat3_trace(const ptcal_real a[9]);
/* Frobenius norm. */
ptcal_real ptcal_mat3_norm(const ptcal_real a[9]);
/* out = a^{-1}.  PTCAL_ERR_SINGULAR when |det a| <= 1e-300 (double) /
 * 1e-37 (float) or relative to the entries' scale cubed below epsilon^2;
 * PTCAL_ERR_ARG for NULL. out untouched on error. */
ptcal_status ptcal_mat3_inverse(const ptcal_real a[9], ptcal_real out[9]);
/* 1 when all 9 entries are finite, else 0. */
int ptcal_mat3_isfinite(const ptcal_real a[9]);

ptcal_real ptcal_vec3_dot(const ptcal_real a[3], const ptcal_real b[3]);
ptcal_real ptcal_vec3_norm(const ptcal_real a[3]);

/* ---- complex scalars and 3-vectors ---- */

ptcal_complex ptcal_c_mul(ptcal_complex a, ptcal_complex b);
ptcal_complex ptcal_c_conj(ptcal_complex a);
ptcal_real ptcal_c_abs(ptcal_complex a);
/* Hermitian norm sqrt(sum |a_i|^2). */
ptcal_real ptcal_cvec3_norm(const ptcal_complex a[3]);

/* ---- eigen-decomposition of a real 3x3 matrix ---- */

typedef struct ptcal_eigen3 {
    /* Eigenvalues.  With a complex-conjugate pair (n_real == 1), value[0] is
     * the real one and value[1], value[2] the pair with value[1].im < 0
     * (e^{-i theta} for a rotation-induced P) and value[2] = conj(value[1]).
     * With three real eigenvalues (n_real == 3) they are sorted descending. */
    ptcal_complex value[3];
    /* Unit eigenvectors (Hermitian norm 1), vector[k] for value[k]; the
     * largest-magnitude component of each is real and positive.  For a
     * conjugate pair, vector[2] = conj(vector[1]). */
    ptcal_complex vector[3][3];
    int n_real; /* 1 or 3 */
} ptcal_eigen3;

/*
 * Eigenvalues and eigenvectors of a real 3x3 matrix a.
 * The matrix is shifted by its mean eigenvalue before the characteristic
 * cubic is solved, so a homography P = K R K^{-1} at small angles (whose
 * eigenvalues cluster at 1) keeps its relative accuracy; eigenvectors come
 * from the best-conditioned pair of rows of (a - lambda I) and are polished
 * by one step of inverse iteration.
 * Returns PTCAL_OK, PTCAL_ERR_ARG (NULL), PTCAL_ERR_NONFINITE (a has NaN/inf),
 * PTCAL_ERR_DEGENERATE (a repeated eigenvalue whose eigenvectors are not
 * unique, e.g. a multiple of the identity).  out untouched on error.
 */
ptcal_status ptcal_eig3(const ptcal_real a[9], ptcal_eigen3 *out);

/* ---- decompositions ---- */

/*
 * RQ decomposition a = r q with r upper triangular with positive diagonal and
 * q orthogonal (det q = sign(det a)).  r and/or q may be NULL.
 * PTCAL_ERR_SINGULAR when a is singular; PTCAL_ERR_NONFINITE; PTCAL_ERR_ARG.
 */
ptcal_status ptcal_rq3(const ptcal_real a[9], ptcal_real r[9], ptcal_real q[9]);

/*
 * "Reverse" Cholesky factor: the upper-triangular k with positive diagonal
 * and c = k k^T, for symmetric positive definite c (only the upper triangle
 * of c is read).  This is the factor a DIAC C = K K^T needs (a plain Cholesky
 * L L^T gives a lower-triangular L, whose transpose is not K).
 * PTCAL_ERR_NOT_POSDEF when c is not positive definite.
 */
ptcal_status ptcal_chol_upper3(const ptcal_real c[9], ptcal_real k[9]);

/* ---- small least squares ---- */

#define PTCAL_LSQ_MAX 6

/*
 * A streaming linear least-squares problem  min || A x - b ||  in up to
 * PTCAL_LSQ_MAX unknowns.  Rows are folded one at a time by Givens rotations
 * into the upper-triangular factor of [A | b], so any number of rows costs
 * the same fixed memory and the problem is never squared (no normal
 * equations).  Caller-owned; initialise with ptcal_lsq_init.
 */
typedef struct ptcal_lsq {
    int n;                                                   /* unknowns */
    long rows;                                               /* rows added */
    ptcal_real r[(PTCAL_LSQ_MAX + 1) * (PTCAL_LSQ_MAX + 1)]; /* triangular */
} ptcal_lsq;

/* PTCAL_ERR_ARG unless 1 <= n <= PTCAL_LSQ_MAX. */
ptcal_status ptcal_lsq_init(ptcal_lsq *ls, int n);
/* Add the row  a . x = b  with weight w (the row is multiplied by w).
 * PTCAL_ERR_NONFINITE for a non-finite entry (the problem is unchanged). */
ptcal_status ptcal_lsq_add(ptcal_lsq *ls, const ptcal_real *a, ptcal_real b, ptcal_real w);

/*
 * Solve min ||A x - b|| subject to x[j] >= lower[j] for every j whose bit is
 * set in `bounded` (bit j = unknown j).  Exact for these small problems: every
 * face of the feasible box is tried and the best feasible minimiser kept.
 * x receives the solution; *resid (may be NULL) the residual norm.
 * *active (may be NULL) receives the bitmask of bounds the solution lies on.
 * PTCAL_ERR_DEGENERATE when A is rank-deficient: its smallest singular value
 * is below rcond times its largest (rcond <= 0 selects 1e-9 for double,
 * 1e-4 for float).  PTCAL_ERR_NOT_POSDEF... is not returned here: a solution
 * on a bound is reported through *active.  PTCAL_ERR_ARG for bad arguments.
 */
ptcal_status ptcal_lsq_solve(const ptcal_lsq *ls, unsigned bounded, const ptcal_real *lower, ptcal_real rcond,
                             ptcal_real *x, ptcal_real *resid, unsigned *active);

/*
 * Homogeneous problem: the unit x minimising ||A x|| for a symmetric positive
 * semi-definite normal matrix m = A^T A (n x n, n <= 9, row-major,
 * both triangles), by inverse iteration on its L D L^T factors.  gap (may be
 * NULL) receives an (upper) estimate of m's second-smallest eigenvalue
 * divided by its trace: near 0 when the null space is not one-dimensional.
 * PTCAL_ERR_ARG, PTCAL_ERR_NONFINITE, PTCAL_ERR_DEGENERATE (m = 0).
 */
ptcal_status ptcal_psd_null(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *gap);

#ifdef __cplusplus
}
#endif

#endif /* PTCAL_LINALG_H */
