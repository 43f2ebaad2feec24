/* SPDX-License-Identifier: MIT */
/* Frames -> correspondences -> refinement, for the commands that calibrate
 * from frames (ptcal frames), and the distortion-model names.  Host code
 * (allocates). */
#ifndef PTCAL_HOST_REFINE_HOST_H
#define PTCAL_HOST_REFINE_HOST_H

#include "ptcal/ptcal.h"

typedef ptcal_image frame_view;

/* Patches tracked per frame pair. */
#define TRACK_PER_PAIR 300

/* "none" | "k1" | "k1k2": 0, or -1 for anything else. */
int parse_distortion(const char *s, ptcal_distortion *d);
const char *distortion_name(ptcal_distortion d);

/* Track patches from frame 0 into every frame i (under hs[i - 1], x_i ~ H
 * x_0) and from each frame into the next (under H_{i+1} H_i^-1), then
 * refine from k0.  *nmatch receives the number of correspondences; report
 * (may be NULL) is an SVG report to write (report.h).  On
 * error prints one line naming the step (frame names from names) and
 * returns the status. */
ptcal_status track_and_refine(const frame_view *f, int n, const ptcal_real *hs, const ptcal_real k0[9],
                              const ptcal_refine_options *ro, ptcal_refine_result *rr, int *nmatch,
                              const char (*names)[256], const char *report);

#endif
