/* SPDX-License-Identifier: MIT */
/*
 * ptcal/ptcal.h - the whole public API of the ptcal core.
 *
 * ptcal calibrates a pan-tilt camera's intrinsics (fx, fy, skew, cx, cy)
 * from the homographies its own rotations induce.  The core is C99, uses no
 * heap, no I/O and no OS header, and links only libm.
 */
#ifndef PTCAL_PTCAL_H
#define PTCAL_PTCAL_H

#include "ptcal/types.h"
#include "ptcal/linalg.h"
#include "ptcal/calib.h"
#include "ptcal/align.h"
#include "ptcal/refine.h"
#include "ptcal/rig.h"
#include "ptcal/point.h"

#endif /* PTCAL_PTCAL_H */
