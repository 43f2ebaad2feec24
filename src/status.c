/* Status strings, version and build facts. */
#include "internal.h"

const char *ptcal_strerror(int status)
{
    switch (status) {
    case PTCAL_OK: return "ok";
    case PTCAL_ERR_ARG: return "invalid argument";
    case PTCAL_ERR_NONFINITE: return "input is not finite (NaN or infinity)";
    case PTCAL_ERR_SINGULAR: return "singular matrix";
    case PTCAL_ERR_NOT_ROTATION: return "homography is not induced by a rotation (eigenvalues off the unit circle)";
    case PTCAL_ERR_STATIONARY: return "rotation too small: the camera did not move enough";
    case PTCAL_ERR_ONE_AXIS: return "all rotations are about one axis: K is not observable with these constraints";
    case PTCAL_ERR_DEGENERATE: return "degenerate configuration: no unique solution";
    case PTCAL_ERR_NOT_POSDEF: return "solution is not a camera (K K^T not positive definite)";
    case PTCAL_ERR_NO_CONVERGENCE: return "iteration did not converge";
    case PTCAL_ERR_AXIS: return "homography is not a rotation about the stated camera axis";
    case PTCAL_ERR_CAPACITY: return "too many homographies (PTCAL_MAX_HOMOGRAPHIES)";
    default: return "unknown status";
    }
}

size_t ptcal_real_size(void) { return sizeof(ptcal_real); }

#define PTCAL_STR2(x) #x
#define PTCAL_STR(x) PTCAL_STR2(x)
const char *ptcal_version(void)
{
    return PTCAL_STR(PTCAL_VERSION_MAJOR) "." PTCAL_STR(PTCAL_VERSION_MINOR) "." PTCAL_STR(
        PTCAL_VERSION_PATCH);
}
