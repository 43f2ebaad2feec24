/* SPDX-License-Identifier: MIT */
/* Status strings, version and build facts. */
#include "base/real.h"

const char *ptcal_strerror(ptcal_status status)
{
    switch (status) {
    case PTCAL_OK: return "ok";
    case PTCAL_ERR_ARG: return "invalid argument";
    case PTCAL_ERR_NONFINITE: return "not finite (NaN or inf)";
    case PTCAL_ERR_SINGULAR: return "singular matrix";
    case PTCAL_ERR_NOT_ROTATION: return "not a rotation: eigenvalues off the unit circle";
    case PTCAL_ERR_STATIONARY: return "rotation too small (stationary)";
    case PTCAL_ERR_ONE_AXIS: return "all rotations about one axis";
    case PTCAL_ERR_DEGENERATE: return "degenerate: no unique solution";
    case PTCAL_ERR_NOT_POSDEF: return "not a camera (not positive definite)";
    case PTCAL_ERR_NO_CONVERGENCE: return "iteration did not converge";
    case PTCAL_ERR_AXIS: return "not about the stated camera axis";
    case PTCAL_ERR_CAPACITY: return "over capacity";
    case PTCAL_ERR_NO_TEXTURE: return "no texture";
    case PTCAL_ERR_NO_OVERLAP: return "frames do not overlap";
    case PTCAL_ERR_SIZE: return "image sizes differ";
    case PTCAL_ERR_WORKSPACE: return "workspace too small";
    case PTCAL_ERR_TIMEOUT: return "timed out";
    case PTCAL_ERR_DEVICE: return "device error";
    case PTCAL_ERR_NO_DEVICE: return "no such device (unplugged?)";
    case PTCAL_ERR_FRAMES: return "too few frames (two rotation axes needed)";
    case PTCAL_ERR_TOO_FEW_POINTS: return "too few correspondences";
    case PTCAL_ERR_DISTORTION: return "distortion not observable (points too central)";
    case PTCAL_ERR_INCONSISTENT: return "inconsistent with the other homographies";
    case PTCAL_ERR_CANCELLED: return "cancelled by the caller";
    case PTCAL_ERR_UNREACHABLE: return "out of reach of the axes, or out of view";
    default: return "unknown status";
    }
}

size_t ptcal_real_size(void) { return sizeof(ptcal_real); }

/* the real type this library was built for (types.h: the link-time check) */
const int PTCAL_ABI_REAL = (int)sizeof(ptcal_real);

#define PTCAL_STR2(x) #x
#define PTCAL_STR(x) PTCAL_STR2(x)
const char *ptcal_version(void) { return ptcal_build_info()->version; }

const ptcal_build *ptcal_build_info(void)
{
    static const ptcal_build info = {
        PTCAL_STR(PTCAL_VERSION_MAJOR) "." PTCAL_STR(PTCAL_VERSION_MINOR) "." PTCAL_STR(PTCAL_VERSION_PATCH),
        sizeof(ptcal_real) == 4 ? "float" : "double",
        sizeof(ptcal_real),
        PTCAL_SPEED ? "speed" : "size",
        PTCAL_MAX_HOMOGRAPHIES,
        PTCAL_RIG_MAX_POSES,
        PTCAL_ALIGN_MAX_LEVELS,
    };
    return &info;
}
