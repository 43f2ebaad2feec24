/* SPDX-License-Identifier: MIT */
/* The refinement's run: its state and the Levenberg-Marquardt fit (fit.c)
 * that refine.c's start, robust rounds and report drive.  Not installed. */
#ifndef PTCAL_REFINE_STATE_H
#define PTCAL_REFINE_STATE_H

#include "refine/refine_int.h"

#include <stddef.h>

/* Each match's ray block (U^-1, g_d and E on the columns that reach the
 * reduced system) is kept from the build for the step's back substitution,
 * instead of evaluating the Jacobian again: a third of an iteration's work
 * for 31 reals a match, in both shapes (on a microcontroller the time is
 * scarcer than the 124 bytes a match). */
#define LC_CACHE (5 + 2 * (6 + PTCAL_P_COUNT))
/* Levenberg-Marquardt's damping: where every fit starts, the factors after
 * an accepted and after a failed step (the floor lets it leave 0), and the
 * failed steps in a row that end a fit. */
#define LAMBDA_START R_(1e-3)
#define LAMBDA_DOWN R_(0.2)
#define LAMBDA_UP R_(10.0)
#define LAMBDA_FLOOR R_(1e-6)
#define MAX_DAMPS 12
/* A step whose largest component is below this changes nothing to working
 * precision: the fit has converged. */
#define STEP_TINY (R_(64.0) * PTCAL_REAL_EPSILON)
/* A match's |e|^2 below this: seen in both frames (ptcal__refine_errors gives the
 * others PTCAL__BIG). */
#define SEEN_BELOW R_(1e29)

/* A match's frames (a b) and coordinates (xa ya xb yb) are read as runs. */
PTCAL__STATIC_ASSERT(offsetof(ptcal_match, b) == offsetof(ptcal_match, a) + sizeof(int) &&
                         offsetof(ptcal_match, yb) == offsetof(ptcal_match, xa) + 3 * sizeof(ptcal_real),
                     refine_match_runs);

/* Everything one run works on. */
typedef struct ptcal__rstate {
    const ptcal_match *m;
    int n, nf, na;           /* matches, frames, active intrinsics */
    int act[PTCAL_P_COUNT];  /* raw -> active index, -1 fixed */
    ptcal_real c0x, c0y, s0; /* normalisation */
    ptcal__cam cam, tcam;    /* current and trial intrinsics */
    ptcal_real reach;        /* the farthest point from the centre, over the half-diagonal */
    ptcal_real *rot, *trot;  /* nf x 9 (frame 0 unused) */
    ptcal_real *ray, *tray;  /* n x 3 */
    ptcal_real *w, *err;     /* n: weight, |e|^2 of the match (both frames) */
    ptcal_real *lcc;         /* n x LC_CACHE: the ray blocks of the last build */
    ptcal__bsys sys;
    ptcal_real *rhs; /* nt */
    ptcal_real lambda;
    int iterations, max_iterations;
    ptcal_real tol; /* relative cost decrease that ends a ptcal__refine_lm */
    const ptcal_refine_options *opt;
} ptcal__rstate;

/* Normalised pixel coordinates. */
static inline ptcal_real ptcal__nu(const ptcal__rstate *s, ptcal_real x) { return (x - s->c0x) / s->s0; }
static inline ptcal_real ptcal__nv(const ptcal__rstate *s, ptcal_real y) { return (y - s->c0y) / s->s0; }

/* Is match i's ray d seen by both its cameras under (cam, rot)?  If so, e
 * gets its four residuals. */
int ptcal__refine_seen(const ptcal__rstate *s, const ptcal__cam *cam, const ptcal_real *rot, const ptcal_real *d, int i,
                       ptcal_real e[4]);
/* One pass over the matches: without dt the reduced system at the current
 * parameters (damped by lambda) and the weighted cost; with dt (the
 * reduced system's step) the trial parameters and their weighted cost.
 * -1 when a ray is behind a camera or a point's block is singular. */
ptcal_real ptcal__refine_pass(ptcal__rstate *s, const ptcal_real *dt);
/* Levenberg-Marquardt with the weights fixed, until the cost settles (tol)
 * or max_iterations.  PTCAL_OK, PTCAL_ERR_CANCELLED, or
 * PTCAL_ERR_NOT_POSDEF when no step can be taken at all. */
ptcal_status ptcal__refine_lm(ptcal__rstate *s);
/* Every match's |e|^2 into err (PTCAL__BIG when a ray is behind a camera
 * or the match is out of a probe's subset) and the robust scale of the
 * errors (normalised units). */
ptcal_real ptcal__refine_errors(ptcal__rstate *s);

#endif
