/* SPDX-License-Identifier: MIT */
/* The routine's clock on a POSIX host: CLOCK_MONOTONIC milliseconds and a
 * sleep that resumes after signals.  Stateless: use it with a NULL ctx,
 * (ptcal_rig_clock){&ptcal_posix_clock_ops, NULL}. */
#ifndef PTCAL_POSIX_CLOCK_H
#define PTCAL_POSIX_CLOCK_H

#include "ptcal/rig.h"

#ifdef __cplusplus
extern "C" {
#endif

extern const ptcal_clock_ops ptcal_posix_clock_ops;

#ifdef __cplusplus
}
#endif

#endif
