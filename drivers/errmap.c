/* SPDX-License-Identifier: MIT */
/* errno -> ptcal status, for every driver (see errmap.h). */
#include "errmap.h"

#include <errno.h>

ptcal_status ptcal_status_from_errno(int err)
{
    switch (err) {
    case ENOENT:
    case ENODEV:
    case ENXIO: return PTCAL_ERR_NO_DEVICE;
    case ETIMEDOUT: return PTCAL_ERR_TIMEOUT;
    default: return PTCAL_ERR_DEVICE;
    }
}
