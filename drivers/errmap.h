/* SPDX-License-Identifier: MIT */
/*
 * The drivers' one errno -> ptcal status mapping (host code):
 *   ENOENT, ENODEV, ENXIO  PTCAL_ERR_NO_DEVICE  (no such device, unplugged)
 *   ETIMEDOUT              PTCAL_ERR_TIMEOUT
 *   anything else (EIO)    PTCAL_ERR_DEVICE     (an I/O error of a device that is there)
 * A hang-up a driver sees itself (POLLHUP, end of file on a tty) is an
 * unplug: PTCAL_ERR_NO_DEVICE, decided by the driver, not by errno.
 */
#ifndef PTCAL_DRIVERS_ERRMAP_H
#define PTCAL_DRIVERS_ERRMAP_H

#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

ptcal_status ptcal_status_from_errno(int err);

#ifdef __cplusplus
}
#endif

#endif
