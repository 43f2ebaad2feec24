/* SPDX-License-Identifier: MIT */
/* The lens model's helpers for the other layers (not public). */
#ifndef PTCAL_LENS_INT_H
#define PTCAL_LENS_INT_H

#include "base/real.h"

/* Does the radius function r (1 + k1 r^2 + k2 r^4) keep rising up to
 * r^2 = tmax, i.e. 1 + 3 k1 t + 5 k2 t^2 > 0 on [0, tmax]?  A lens model
 * that folds back is not a lens. */
int ptcal__is_lens_monotonic(ptcal_real k1, ptcal_real k2, ptcal_real tmax);

#endif
