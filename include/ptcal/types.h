/* SPDX-License-Identifier: MIT */
/*
 * ptcal/types.h - the scalar type, status codes and small value types.
 *
 * The core is built for one real type: `double` by default, `float` when the
 * library and everything that includes this header is compiled with
 * -DPTCAL_REAL_FLOAT=1 (the Makefile's `REAL=float`).  Mixing the two in one
 * program is an ABI error; ptcal_real_size() lets a program check at run time.
 */
#ifndef PTCAL_TYPES_H
#define PTCAL_TYPES_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
typedef float ptcal_real;
#define PTCAL_REAL_EPSILON 1.1920929e-7f
#else
typedef double ptcal_real;
#define PTCAL_REAL_EPSILON 2.220446049250313e-16
#endif

/* Link-time check of the real type: every object that includes this header
 * refers to ptcal_abi_real_float or ptcal_abi_real_double, and the library
 * defines only its own, so a program built for one real type fails to link
 * against a library built for the other instead of misreading every struct. */
#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
#define PTCAL_ABI_REAL ptcal_abi_real_float
#else
#define PTCAL_ABI_REAL ptcal_abi_real_double
#endif
extern const int PTCAL_ABI_REAL;
#if defined(__GNUC__)
__attribute__((used)) static const int *const ptcal__abi_check = &PTCAL_ABI_REAL;
#endif

/* The frame sizes every image call accepts (ptcal_align, ptcal_track, the
 * startup routine): width and height in PTCAL_FRAME_SIDE_MIN..MAX pixels. */
#define PTCAL_FRAME_SIDE_MIN 16
#define PTCAL_FRAME_SIDE_MAX 32768

/* A complex number of the real type (no <complex.h>: not every embedded
 * libc ships it, and the layout is fixed here). */
typedef struct ptcal_complex {
    ptcal_real re;
    ptcal_real im;
} ptcal_complex;

/*
 * Status codes.  Every function of the library that can fail returns one;
 * PTCAL_OK is 0 and every error is negative.  When a function returns an
 * error it has written nothing to its output arguments unless its
 * documentation says otherwise.
 */
typedef enum ptcal_status {
    PTCAL_OK = 0,
    /* A pointer was NULL, a count or option was out of range. */
    PTCAL_ERR_ARG = -1,
    /* An input number was NaN or infinite. */
    PTCAL_ERR_NONFINITE = -2,
    /* A matrix that must be invertible is singular (for a homography:
     * det H = 0, or so close to it that H carries no rotation). */
    PTCAL_ERR_SINGULAR = -3,
    /* A homography is not conjugate to a rotation: after scaling to
     * det = 1 its eigenvalues are not {1, e^{+-i theta}} within tolerance. */
    PTCAL_ERR_NOT_ROTATION = -4,
    /* A homography's rotation angle is below the minimum angle: the camera
     * did not move (enough) and the homography fixes nothing. */
    PTCAL_ERR_STATIONARY = -5,
    /* All rotations are about one axis, and the chosen constraints do not
     * make K observable from that motion. */
    PTCAL_ERR_ONE_AXIS = -6,
    /* The equations have no unique solution (a null space of dimension > 1,
     * or a rank-deficient least-squares problem). */
    PTCAL_ERR_DEGENERATE = -7,
    /* The solution is not a camera: C = K K^T is not positive definite, or a
     * focal length came out non-positive. */
    PTCAL_ERR_NOT_POSDEF = -8,
    /* An iterative routine did not converge within its iteration limit. */
    PTCAL_ERR_NO_CONVERGENCE = -9,
    /* A known-axis method (formula, Algorithm I) was given a homography
     * whose rotation is not about the stated camera axis. */
    PTCAL_ERR_AXIS = -10,
    /* More homographies than PTCAL_MAX_HOMOGRAPHIES. */
    PTCAL_ERR_CAPACITY = -11,
    /* Image alignment: too few textured pixels (a blank wall). */
    PTCAL_ERR_NO_TEXTURE = -12,
    /* Image alignment: the frames do not overlap under the estimate. */
    PTCAL_ERR_NO_OVERLAP = -13,
    /* Image alignment: the two images differ in size. */
    PTCAL_ERR_SIZE = -14,
    /* The caller's workspace is smaller than the size query asked for. */
    PTCAL_ERR_WORKSPACE = -15,
    /* A device did not answer in time, or the routine's deadline passed. */
    PTCAL_ERR_TIMEOUT = -16,
    /* A device reported an I/O error or answered garbage. */
    PTCAL_ERR_DEVICE = -17,
    /* The device is not there (unplugged, no such path). */
    PTCAL_ERR_NO_DEVICE = -18,
    /* Refinement: too few frames (the reference and one frame: two
     * rotations about different axes are needed). */
    PTCAL_ERR_FRAMES = -19,
    /* Refinement: too few correspondences for the unknowns, or on a frame. */
    PTCAL_ERR_TOO_FEW_POINTS = -20,
    /* Refinement: the points do not reach far enough from the image centre
     * to observe the distortion model asked for. */
    PTCAL_ERR_DISTORTION = -21,
    /* Robust calibration: a homography that is a rotation, but not under the
     * camera the others agree on (a bad alignment, a moving scene). */
    PTCAL_ERR_INCONSISTENT = -22,
    /* The caller's progress or cancel callback asked to stop. */
    PTCAL_ERR_CANCELLED = -23,
    /* Aiming (ptcal/point.h): the axes cannot bring the ray to the target,
     * or a ray leaves the view (behind the camera, past the lens's fold). */
    PTCAL_ERR_UNREACHABLE = -24
} ptcal_status;

/* The last status, for tables and tests. */
#define PTCAL_STATUS_LAST PTCAL_ERR_UNREACHABLE

/* A short English description of a status ("ok", "invalid argument", ...).
 * Never NULL; unknown codes give "unknown status". */
const char *ptcal_strerror(ptcal_status status);

/* sizeof(ptcal_real) the library was built with (4 or 8). */
size_t ptcal_real_size(void);

/* The library's version, "MAJOR.MINOR.PATCH". */
const char *ptcal_version(void);

/* What the library was built as: a program can check it against its own
 * view (sizeof(ptcal_real), PTCAL_MAX_HOMOGRAPHIES) at start-up. */
typedef struct ptcal_build {
    const char *version;   /* ptcal_version() */
    const char *real_type; /* "float" or "double" */
    size_t real_size;      /* 4 or 8 */
    /* "speed" (the hot path unrolled and specialised) or "size" (one
     * compact copy of each step, the Cortex-M build) */
    const char *shape;
    int max_homographies; /* capacity of a ptcal_result */
    int max_poses;        /* capacity of a ptcal_rig_result */
    int align_max_levels; /* pyramid levels the aligner can use */
} ptcal_build;

/* Never NULL; a static const record. */
const ptcal_build *ptcal_build_info(void);

#define PTCAL_VERSION_MAJOR 0
#define PTCAL_VERSION_MINOR 1
#define PTCAL_VERSION_PATCH 0

#ifdef __cplusplus
}
#endif

#endif /* PTCAL_TYPES_H */
