/* SPDX-License-Identifier: MIT */
/* Internals of the calibration subsystem: the prepared homographies, the
 * symmetric parametrisations and the method entry points.  Not installed. */
#ifndef PTCAL_CALIB_INT_H
#define PTCAL_CALIB_INT_H

#include "linalg/linalg_int.h"

/* A step of a longer function, split out to be read apart: always inlined,
 * so the code is the same as written in place (and the speed shape's
 * constant lane counts still fold into it). */
#if defined(__GNUC__)
#define PTCAL__STEP static inline __attribute__((always_inline))
#else
#define PTCAL__STEP static inline
#endif

/* Normalising similarity N = [[1/s,0,-cx/s],[0,1/s,-cy/s],[0,0,1]]. */
typedef struct ptcal_norm {
    ptcal_real cx, cy, s;
} ptcal_norm;

/* One homography prepared for the solvers: normalised (N H N^-1), scaled to
 * det 1, with its eigen-structure. */
typedef struct ptcal_prep {
    ptcal_real p[9];    /* N H N^{-1} / cbrt(det) */
    ptcal_real ik;      /* 1 / cbrt(det H) */
    ptcal_real co, si;  /* cos and sin (>= 0) of the rotation angle */
    ptcal_real t3[3];   /* unit real eigenvector (fixed axis, image of K n) */
    ptcal_complex f[3]; /* unit eigenvector for e^{-i theta} */
} ptcal_prep;

/* Which symmetric unknown the linear methods solve for and its basis.
 * Basis matrix j is the sum of one or two symmetric unit matrices E_ab + E_ba
 * (a = b: the single entry), named by upper-triangle index 0..5 =
 * (00, 01, 02, 11, 12, 22); term2[j] = 255 when there is one. */
typedef struct ptcal_symbasis {
    int use_omega; /* 0: C = K K^T (DIAC); 1: omega = C^{-1} (IAC) */
    int m;         /* number of basis matrices */
    unsigned char term1[6], term2[6];
} ptcal_symbasis;

extern const unsigned char ptcal__ut_r[6], ptcal__ut_c[6];

/* Entry (r, c) of basis matrix j. */
static inline ptcal_real ptcal__basis_at(const ptcal_symbasis *sb, int j, int r, int c)
{
    ptcal_real v = 0;
    for (int t = 0; t < 2; t++) {
        unsigned char u = t ? sb->term2[j] : sb->term1[j];
        if (u > 5)
            continue;
        int a = ptcal__ut_r[u], b = ptcal__ut_c[u];
        if ((a == r && b == c) || (a == c && b == r))
            v += 1;
    }
    return v;
}

ptcal_status ptcal__prepare(const ptcal_real h[9], const ptcal_norm *nm, const ptcal_options *opt, ptcal_prep *out);
/* What a solver needs of a prepared homography (need_f below): the
 * classification, p and the fixed axis to the accuracy of the thresholds
 * (speed builds may take a shortcut around eig3: Hartley), co / si / t3 to
 * rounding (the known-axis methods), or the complex eigenvector as well. */
enum { PTCAL_NEED_CLASS = 0, PTCAL_NEED_F = 1, PTCAL_NEED_ANGLE = 2 };
/* The same; need_f (a PTCAL_NEED_*) other than PTCAL_NEED_F leaves out->f
 * zero. */
ptcal_status ptcal__prepare_ex(const ptcal_real h[9], const ptcal_norm *nm, const ptcal_options *opt, int need_f,
                               ptcal_prep *out);

/* The homographies as the solvers see them: prepared one at a time, on
 * demand, so no method keeps an array of N prepared homographies (stack use
 * does not grow with N). */
typedef struct ptcal_src {
    const ptcal_real *h; /* n x 9, row-major */
    int n;
    ptcal_norm nm;
    const ptcal_options *opt;
    /* Filled as homographies are prepared: sum of t3 t3^T (the spread of
     * the rotation axes) and a bitmask-free count of the ones seen. */
    ptcal_real scatter[9];
    int seen;
    int need_f; /* PTCAL_NEED_*: what the solver uses */
    /* Speed builds keep each prepared homography's 1 / cbrt(det H) here
     * for the diagnostics (computed early, it leaves their dependency
     * chain): n entries owned by ptcal_calibrate; NULL in size builds. */
    ptcal_real *ik;
} ptcal_src;

/* Prepare homography i and record it in src (scatter, seen, scale). */
ptcal_status ptcal__get(ptcal_src *src, int i, ptcal_prep *out);

#if PTCAL_SPEED
/* Homographies i and i + 1 prepared side by side for a method that needs no
 * complex eigenvector: 0 to take them one by one with ptcal__get instead;
 * 1 with both normalised and scaled (out[].p, ik usable) and recorded as
 * ptcal__get does, *clear = 1 when both are also clear rotations.  With
 * *clear = 0 the rest of out and what was recorded are not to be trusted:
 * the caller starts over with ptcal__get. */
int ptcal__get_pair(ptcal_src *src, int i, ptcal_prep out[2], int *clear);
#endif

static inline void ptcal__src_reset(ptcal_src *src)
{
    for (int i = 0; i < 9; i++)
        src->scatter[i] = 0;
    src->seen = 0;
    if (PTCAL_SPEED && src->ik)
        for (int i = 0; i < src->n; i++)
            src->ik[i] = 0; /* 0: not prepared (the diagnostics then compute it) */
}

/* Do the unit axes whose scatter S = sum t t^T is s spread less than
 * min_axis_angle (calib.c; the refinement's test too)? */
int ptcal__is_one_axis(const ptcal_real s[9], ptcal_real min_axis_angle);
/* Is every option in range (options.c)? */
int ptcal__are_options_valid(const ptcal_options *o);
/* Centre 0 and a scale ~ f from the homographies themselves. */
void ptcal__scale_guess(const ptcal_real *h, int n, ptcal_norm *nm);
void ptcal__symbasis(unsigned constraints, ptcal_symbasis *sb);
ptcal_status ptcal__k_from_sym(const ptcal_symbasis *sb, const ptcal_real *x, unsigned constraints, ptcal_real k[9]);
/* The unit null vector of the normal matrix nrm (sb->m square), checked for
 * a one-dimensional null space, then K from it. */
ptcal_status ptcal__solve_sym(const ptcal_symbasis *sb, const ptcal_real *nrm, unsigned constraints, ptcal_real k[9]);
/* Prepare one raw homography with a scale guessed from it (the public
 * single-homography functions). */
ptcal_status ptcal__prepare_single(const ptcal_real h[9], const ptcal_options *opt, ptcal_norm *nm, ptcal_prep *pp);
ptcal_status ptcal__hartley(ptcal_src *src, unsigned constraints, ptcal_real k[9]);
ptcal_status ptcal__alg2(ptcal_src *src, unsigned constraints, ptcal_real k[9]);
ptcal_status ptcal__known_axis(ptcal_src *src, int use_alg1, unsigned constraints, ptcal_real k[9]);
ptcal_axis ptcal__nearest_axis(const ptcal_real t3[3]);
ptcal_status ptcal__axis_family(const ptcal_real p[9], ptcal_real co, ptcal_real sa, ptcal_axis axis, int use_alg1,
                                ptcal_real k1[9], ptcal_real *theta);
/* Smallest (second-smallest eigenvalue / trace) of a normal matrix for a
 * null space accepted as one-dimensional. */
ptcal_real ptcal__gap_tol(void);

#endif
