/* SPDX-License-Identifier: MIT */
/* Test helpers: ground truth built independently of the library, in double.
 * K, rotations and H = K R K^{-1} are formed here from their definitions, so
 * a test compares the library against the model, never against itself. */
#ifndef PTCAL_TESTUTIL_H
#define PTCAL_TESTUTIL_H

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <cmocka.h>

#include "ptcal/ptcal.h"
#include "util/m3.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
#define IS_FLOAT 1
#else
#define IS_FLOAT 0
#endif
/* Relative tolerance for exact-data recovery of K, per real type. */
#define TOL_K (IS_FLOAT ? 2e-3 : 1e-8)

#define DEG (M_PI / 180.0)

typedef struct tcam {
    double fx, fy, s, cx, cy;
} tcam;

static inline void t_kmat(tcam c, double k[9])
{
    double m[9] = {c.fx, c.s, c.cx, 0, c.fy, c.cy, 0, 0, 1};
    for (int i = 0; i < 9; i++)
        k[i] = m[i];
}

static inline void t_kinv(tcam c, double ki[9])
{
    /* inverse of an upper-triangular K with K33 = 1 */
    double m[9] = {1 / c.fx, -c.s / (c.fx * c.fy), (c.s * c.cy - c.cx * c.fy) / (c.fx * c.fy),
                   0,        1 / c.fy,             -c.cy / c.fy,
                   0,        0,                    1};
    for (int i = 0; i < 9; i++)
        ki[i] = m[i];
}

static inline void t_mul(const double a[9], const double b[9], double o[9]) { m3_mul(a, b, o); }

/* Rodrigues: rotation by angle (radians) about the unit-normalised axis. */
static inline void t_rot(double ax, double ay, double az, double angle, double r[9])
{
    const double axis[3] = {ax, ay, az};
    m3_rot(axis, angle, r);
}

/* h = scale * K R K^{-1}, rounded to ptcal_real. */
static inline void t_homog(tcam c, const double r[9], double scale, ptcal_real h[9])
{
    double k[9], ki[9], t[9], o[9];
    t_kmat(c, k);
    t_kinv(c, ki);
    t_mul(k, r, t);
    t_mul(t, ki, o);
    for (int i = 0; i < 9; i++)
        h[i] = (ptcal_real)(scale * o[i]);
}

static inline void t_homog_axis(tcam c, double ax, double ay, double az, double deg, ptcal_real h[9])
{
    double r[9];
    t_rot(ax, ay, az, deg * DEG, r);
    t_homog(c, r, 1.0, h);
}

static inline double t_relerr(double got, double want, double scale)
{
    return fabs(got - want) / scale;
}

/* Assert that a result's K matches the camera to relative tolerance tol
 * (focal-relative for every entry). */
#define ASSERT_K(res, cam, tol)                                                           \
    do {                                                                                  \
        double sc_ = (cam).fx;                                                            \
        double e_[5] = {t_relerr((res).fx, (cam).fx, sc_), t_relerr((res).fy, (cam).fy, sc_), \
                        t_relerr((res).skew, (cam).s, sc_), t_relerr((res).cx, (cam).cx, sc_), \
                        t_relerr((res).cy, (cam).cy, sc_)};                               \
        for (int i_ = 0; i_ < 5; i_++) {                                                  \
            if (!(e_[i_] <= (tol)))                                                       \
                fail_msg("K entry %d off: rel err %g > %g (got fx %g fy %g s %g cx %g cy %g)", \
                         i_, e_[i_], (double)(tol), (double)(res).fx, (double)(res).fy,    \
                         (double)(res).skew, (double)(res).cx, (double)(res).cy);          \
        }                                                                                 \
    } while (0)

#endif
