/* SPDX-License-Identifier: MIT */
/* The core's base layer: math-function selection for the real type, the
 * build's shape (speed or size), and the fast scalar helpers every subsystem
 * may use.  Not installed.  Who may include whom: the one layer map,
 * host/tools/layers.txt (make check holds every include to it). */
#ifndef PTCAL_BASE_REAL_H
#define PTCAL_BASE_REAL_H

#include <math.h>
#include <stdint.h>
#include "ptcal/ptcal.h"

#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
#define R_(x) (x##f)
#define RSQRT sqrtf
#define RFABS fabsf
#define RATAN2 atan2f
#define RCOS cosf
#define RSIN sinf
#define RCBRT cbrtf
#define RHYPOT hypotf
#define RACOS acosf
#define RTINY 1e-30f
#define RLOG1P log1pf
#else
#define R_(x) (x)
#define RSQRT sqrt
#define RFABS fabs
#define RATAN2 atan2
#define RCOS cos
#define RSIN sin
#define RCBRT cbrt
#define RHYPOT hypot
#define RACOS acos
#define RTINY 1e-290
#define RLOG1P log1p
#endif

#define RPI R_(3.14159265358979323846)

/* Keep a helper's frame out of its caller's (stack depth on small MCUs). */
#if defined(__GNUC__)
#define PTCAL_NOINLINE __attribute__((noinline))
#else
#define PTCAL_NOINLINE
#endif

/* The build's shape.  Speed (PTCAL_SPEED 1) fully unrolls the small
 * fixed-size loops of the hot path and specialises helpers for the common
 * sizes; size (PTCAL_SPEED 0: the Cortex-M build) keeps one compact copy of
 * each step.  The Makefile's SHAPE=speed|size sets it; a compile that does
 * not say follows the optimisation goal (-Os: size).  Only code paths
 * differ between the shapes, never a struct's layout. */
#ifndef PTCAL_SPEED
#if defined(__GNUC__) && !defined(__OPTIMIZE_SIZE__)
#define PTCAL_SPEED 1
#else
#define PTCAL_SPEED 0
#endif
#endif
#if PTCAL_SPEED && defined(__GNUC__)
#define PTCAL_UNROLL _Pragma("GCC unroll 9")
#else
#define PTCAL_UNROLL
#endif
/* A shaped helper (one called with constant sizes or lane counts): the
 * speed shape inlines it into each caller so the constants fold; the size
 * shape keeps one out-of-line copy shared by all callers. */
#if PTCAL_SPEED && defined(__GNUC__)
#define PTCAL_SHAPED_FN static inline __attribute__((always_inline))
#elif PTCAL_SPEED
#define PTCAL_SHAPED_FN static inline
#else
#define PTCAL_SHAPED_FN static PTCAL_NOINLINE
#endif

/* Homographies a speed build processes side by side (their dependency
 * chains interleave); size builds take them one at a time. */
#define PTCAL_LANES (PTCAL_SPEED ? 2 : 1)

static inline int ptcal_isfinite_r(ptcal_real x)
{
    /* x - x is NaN for inf and NaN; comparison with itself is false for NaN. */
    ptcal_real d = x - x;
    return d == d;
}

static inline ptcal_real ptcal_sq(ptcal_real x) { return x * x; }

/* Named constants shared by the subsystems. */
/* A frame's side in pixels: the aligner, the tracker and the rig accept
 * PTCAL_FRAME_SIDE_MIN..PTCAL_FRAME_SIDE_MAX (include/ptcal/types.h). */
static inline int ptcal__frame_size_ok(int width, int height)
{
    return width >= PTCAL_FRAME_SIDE_MIN && height >= PTCAL_FRAME_SIDE_MIN && width <= PTCAL_FRAME_SIDE_MAX &&
           height <= PTCAL_FRAME_SIDE_MAX;
}
/* "No value yet" or "out of reach": larger than any cost, distance or sigma
 * the core computes, and finite in both real types. */
#define PTCAL__BIG R_(1e30)
/* Lowe's ratio test: a match is kept when its distance is under this share
 * of the second-best one. */
#define PTCAL__RATIO_TEST 0.85f

/* The core's one pseudo-random generator (Numerical Recipes' 32-bit LCG):
 * fixed sequences for the BRIEF pattern, RANSAC's draws and the rig's
 * perturbations, the same on every target.  The high bits are the good
 * ones: take bits from the top. */
static inline uint32_t ptcal__rand_next(uint32_t *state)
{
    *state = *state * 1664525u + 1013904223u;
    return *state;
}

/* A compile-time check (C99 has no _Static_assert): a negative array size
 * when cond is false. */
#define PTCAL__STATIC_ASSERT(cond, name) typedef char ptcal__static_assert_##name[(cond) ? 1 : -1]

/* Workspace arithmetic that cannot wrap (size_t is 32 bits on a Cortex-M):
 * SIZE_MAX stands for "too large" and stays so; the size queries turn it
 * into 0, their "invalid" answer. */
static inline size_t ptcal__sz_add(size_t a, size_t b) { return a > SIZE_MAX - b ? SIZE_MAX : a + b; }
static inline size_t ptcal__sz_mul(size_t a, size_t b) { return b && a > SIZE_MAX / b ? SIZE_MAX : a * b; }
static inline size_t ptcal__sz_al8(size_t n) { return n > SIZE_MAX - 7u ? SIZE_MAX : (n + 7u) & ~(size_t)7u; }
static inline size_t ptcal__sz_done(size_t n) { return n == SIZE_MAX ? 0 : n; }

/* 1 when every entry is finite (x - x is NaN for inf and NaN). */
static inline int ptcal__finite9(const ptcal_real a[9])
{
    ptcal_real z = 0;
    for (int i = 0; i < 9; i++)
        z += a[i] - a[i];
    return z == z;
}

/* 1 when each of the n entries is finite (any length; ptcal__finite9 is
 * the fixed-size form the hot paths unroll). */
static inline int ptcal__finite_n(const ptcal_real *a, int n)
{
    ptcal_real z = 0;
    for (int i = 0; i < n; i++)
        z += a[i] - a[i];
    return z == z;
}

#if PTCAL_SPEED
/* Speed builds: 1 / cbrt(x) for x > 0: an exponent-halving bit estimate (within ~3 %),
 * then division-free Newton steps on y^-3 = x (error e -> 2 e^2), the last
 * written as a correction so it keeps the final bits: 2.5 ulp worst over
 * the double range, under 1 ulp in float.  Values outside the normal range
 * (and non-finite ones) go to libm.  Size builds use libm's cbrt. */
#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
#define PTCAL__RCBRT_MAGIC 0x54a2fa8cu
#define PTCAL__RCBRT_STEPS 2
#define PTCAL__REAL_MIN_NORMAL R_(1.17549435e-38)
#define PTCAL__REAL_MAX R_(3.40282347e38)
typedef uint32_t ptcal__rbits;
#else
#define PTCAL__RCBRT_MAGIC 0x553f09fc49d9b000ull
#define PTCAL__RCBRT_STEPS 3
#define PTCAL__REAL_MIN_NORMAL R_(2.2250738585072014e-308)
#define PTCAL__REAL_MAX R_(1.7976931348623157e308)
typedef uint64_t ptcal__rbits;
#endif

static inline ptcal_real ptcal__rcbrt(ptcal_real x)
{
    if (!(x >= PTCAL__REAL_MIN_NORMAL && x <= PTCAL__REAL_MAX))
        return R_(1.0) / RCBRT(x);
    union {
        ptcal_real r;
        ptcal__rbits u;
    } v;
    v.r = x;
    v.u = (ptcal__rbits)(PTCAL__RCBRT_MAGIC - v.u / 3);
    ptcal_real y = v.r;
    for (int i = 0; i < PTCAL__RCBRT_STEPS; i++)
        y = y * (R_(4.0) / R_(3.0) - (R_(1.0) / R_(3.0)) * x * (y * y * y));
    const ptcal_real e = R_(1.0) - x * (y * y * y);
    return y + y * e * (R_(1.0) / R_(3.0));
}

/* cbrt(x) for any finite x (odd; 0 -> 0). */
static inline ptcal_real ptcal__cbrt(ptcal_real x)
{
    const ptcal_real a = RFABS(x);
    if (!(a >= PTCAL__REAL_MIN_NORMAL && a <= PTCAL__REAL_MAX))
        return RCBRT(x);
    const ptcal_real y = ptcal__rcbrt(a), c = a * y * y;
    return x < 0 ? -c : c;
}
#else
static inline ptcal_real ptcal__rcbrt(ptcal_real x) { return R_(1.0) / RCBRT(x); }
static inline ptcal_real ptcal__cbrt(ptcal_real x) { return RCBRT(x); }
#endif

#if PTCAL_SPEED
/* Speed builds: atan2(y, x) for y >= 0 (the diagnostics' sine is a norm) in
 * a few dozen instructions: reduce to z = min/max in [0, 1], then to
 * w = (z - c) / (1 + z c) about the nearest c = k / 8 (|w| <= 1/16), and
 * atan(c) from a table plus an odd series in w to w^13 (next term below
 * 1e-18 relative).  Within 2 ulp of libm for finite input; NaN in (or
 * both infinite), NaN out. */
static inline ptcal_real ptcal__atan2_pos(ptcal_real y, ptcal_real x)
{
    static const ptcal_real atan_k8[9] = {
        R_(0.0),
        R_(0.12435499454676144),
        R_(0.24497866312686414),
        R_(0.35877067027057225),
        R_(0.46364760900080609),
        R_(0.55859931534356244),
        R_(0.64350110879328437),
        R_(0.71882999962162453),
        R_(0.78539816339744828),
    };
    const ptcal_real ax = RFABS(x);
    const int swap = y > ax;
    const ptcal_real num = swap ? ax : y, den = swap ? y : ax;
    if (!(den > 0))
        return den == 0 ? (x < 0 ? RPI : R_(0.0)) : den; /* 0 / 0; NaN */
    const ptcal_real z = num / den;
    if (!(z <= R_(1.0)))
        return z; /* NaN (a NaN input, or inf / inf) */
    const int k = (int)(R_(8.0) * z + R_(0.5));
    const ptcal_real c = R_(0.125) * (ptcal_real)k;
    const ptcal_real w = (z - c) / (R_(1.0) + z * c), u = w * w;
    const ptcal_real p =
        R_(1.0) +
        u * (R_(-1.0) / R_(3.0) +
             u * (R_(0.2) + u * (R_(-1.0) / R_(7.0) +
                                 u * (R_(1.0) / R_(9.0) + u * (R_(-1.0) / R_(11.0) + u * (R_(1.0) / R_(13.0)))))));
    ptcal_real r = atan_k8[k] + w * p;
    if (swap)
        r = R_(1.5707963267948966) - r;
    return x < 0 ? RPI - r : r;
}
#else
#define ptcal__atan2_pos(y, x) RATAN2(y, x)
#endif

#endif
