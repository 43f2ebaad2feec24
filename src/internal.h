/* Internal helpers of the ptcal core: math-function selection for the real
 * type and small constants.  Not installed. */
#ifndef PTCAL_INTERNAL_H
#define PTCAL_INTERNAL_H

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

/* Speed-built cores (not -Os) fully unroll the small fixed-size loops of the
 * hot path and specialise helpers for the common sizes; size-built ones
 * (the Cortex-M build) keep one compact copy. */
#if defined(__GNUC__) && !defined(__OPTIMIZE_SIZE__)
#define PTCAL_SPEED 1
#define PTCAL_UNROLL _Pragma("GCC unroll 9")
#define PTCAL_INLINE static inline __attribute__((always_inline))
#else
#define PTCAL_SPEED 0
#define PTCAL_UNROLL
#if defined(__GNUC__)
#define PTCAL_INLINE static __attribute__((noinline))
#else
#define PTCAL_INLINE static
#endif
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

/* Feature path (features.c): up to FEAT_MAX corners per image. */
#define FEAT_MAX 512
size_t ptcal__feature_bytes(void);
/* H (x_b ~ H x_a, the given images' pixels) from features; *n_inliers and
 * *n_matches report the support.  work: ptcal__feature_bytes(), 8-aligned.
 * PTCAL_ERR_NO_TEXTURE (too few corners), PTCAL_ERR_NO_CONVERGENCE (too
 * few matches or inliers). */
int ptcal__feature_h(const unsigned char *a, int sa, const unsigned char *b, int sb, int w, int h, void *work,
                     ptcal_real hout[9], int *n_inliers, int *n_matches);

/* Product of the row norms: the largest |det| a matrix with these rows can
 * have (Hadamard), the scale a determinant is judged against. */
ptcal_real ptcal__hadamard(const ptcal_real a[9]);

/* ---- internal calibration plumbing shared by the method files ---- */

/* Normalising similarity N = [[1/s,0,-cx/s],[0,1/s,-cy/s],[0,0,1]]. */
typedef struct ptcal_norm {
    ptcal_real cx, cy, s;
} ptcal_norm;

/* 1 when every entry is finite (x - x is NaN for inf and NaN). */
static inline int ptcal__finite9(const ptcal_real a[9])
{
    ptcal_real z = 0;
    for (int i = 0; i < 9; i++)
        z += a[i] - a[i];
    return z == z;
}

/* One homography prepared for the solvers: normalised (N H N^-1), scaled to
 * det 1, with its eigen-structure. */
typedef struct ptcal_prep {
    ptcal_real p[9];     /* N H N^{-1} / cbrt(det) */
    ptcal_real ik;       /* 1 / cbrt(det H) */
    ptcal_real co, si;   /* cos and sin (>= 0) of the rotation angle */
    ptcal_real t3[3];    /* unit real eigenvector (fixed axis, image of K n) */
    ptcal_complex f[3];  /* unit eigenvector for e^{-i theta} */
} ptcal_prep;

/* Which symmetric unknown the linear methods solve for and its basis.
 * Basis matrix j is the sum of one or two symmetric unit matrices E_ab + E_ba
 * (a = b: the single entry), named by upper-triangle index 0..5 =
 * (00, 01, 02, 11, 12, 22); term2[j] = 255 when there is one. */
typedef struct ptcal_symbasis {
    int use_omega;       /* 0: C = K K^T (DIAC); 1: omega = C^{-1} (IAC) */
    int m;               /* number of basis matrices */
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

int ptcal__prepare(const ptcal_real h[9], const ptcal_norm *nm, const ptcal_options *opt,
                   ptcal_prep *out);
/* What a solver needs of a prepared homography (need_f below): the
 * classification, p and the fixed axis to the accuracy of the thresholds
 * (speed builds may take a shortcut around eig3: Hartley), co / si / t3 to
 * rounding (the known-axis methods), or the complex eigenvector as well. */
enum { PTCAL_NEED_CLASS = 0, PTCAL_NEED_F = 1, PTCAL_NEED_ANGLE = 2 };
/* The same; need_f (a PTCAL_NEED_*) other than PTCAL_NEED_F leaves out->f
 * zero. */
int ptcal__prepare_ex(const ptcal_real h[9], const ptcal_norm *nm, const ptcal_options *opt, int need_f,
                      ptcal_prep *out);
/* ptcal_eig3; pair_vectors = 0 leaves the complex pair's vectors zero. */
int ptcal__eig3(const ptcal_real a[9], ptcal_eigen3 *out, int pair_vectors);

/* The homographies as the solvers see them: prepared one at a time, on
 * demand, so no method keeps an array of N prepared homographies (stack use
 * does not grow with N). */
typedef struct ptcal_src {
    const ptcal_real (*h)[9];
    int n;
    ptcal_norm nm;
    const ptcal_options *opt;
    /* Filled as homographies are prepared: sum of t3 t3^T (the spread of
     * the rotation axes) and a bitmask-free count of the ones seen. */
    ptcal_real scatter[9];
    int seen;
    int need_f; /* PTCAL_NEED_*: what the solver uses */
#if PTCAL_SPEED
    /* Speed builds keep each prepared homography's 1 / cbrt(det H) for the
     * diagnostics (computed early, it leaves their dependency chain). */
    ptcal_real ik[PTCAL_MAX_HOMOGRAPHIES];
#endif
} ptcal_src;

/* Prepare homography i and record it in src (scatter, seen, scale). */
int ptcal__get(ptcal_src *src, int i, ptcal_prep *out);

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
#if PTCAL_SPEED
    for (int i = 0; i < src->n; i++)
        src->ik[i] = 0; /* 0: not prepared (the diagnostics then compute it) */
#endif
}

/* Centre 0 and a scale ~ f from the homographies themselves. */
void ptcal__scale_guess(const ptcal_real (*h)[9], int n, ptcal_norm *nm);
void ptcal__symbasis(unsigned constraints, ptcal_symbasis *sb);
int ptcal__k_from_sym(const ptcal_symbasis *sb, const ptcal_real *x, unsigned constraints,
                      ptcal_real k[9]);
/* The unit null vector of the normal matrix nrm (sb->m square), checked for
 * a one-dimensional null space, then K from it. */
int ptcal__solve_sym(const ptcal_symbasis *sb, const ptcal_real *nrm, unsigned constraints, ptcal_real k[9]);
/* Prepare one raw homography with a scale guessed from it (the public
 * single-homography functions). */
int ptcal__prepare_single(const ptcal_real h[9], const ptcal_options *opt, ptcal_norm *nm, ptcal_prep *pp);
int ptcal__hartley(ptcal_src *src, unsigned constraints, ptcal_real k[9]);
int ptcal__alg2(ptcal_src *src, unsigned constraints, ptcal_real k[9]);
int ptcal__known_axis(ptcal_src *src, int use_alg1, unsigned constraints, ptcal_real k[9]);
ptcal_axis ptcal__nearest_axis(const ptcal_real t3[3]);
int ptcal__axis_family(const ptcal_real p[9], ptcal_real co, ptcal_real si, ptcal_axis axis, int use_alg1,
                       ptcal_real k1[9], ptcal_real *theta);
/* ptcal_psd_null for a normal matrix the core accumulated itself as a sum
 * of outer products (a finite trace then bounds every entry). */
int ptcal__psd_null_ata(const ptcal_real *m, int n, ptcal_real *x, ptcal_real *ratio);
/* Smallest (second-smallest eigenvalue / trace) of a normal matrix for a
 * null space accepted as one-dimensional. */
ptcal_real ptcal__gap_tol(void);

#endif
