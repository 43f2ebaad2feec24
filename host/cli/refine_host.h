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
/* A pair with fewer patches tracked is tracked again, with patches that
 * correlate at least this much (default 0.95) and twice the shift. */
#define TRACK_FEW 20
#define TRACK_RELAXED_NCC 0.9

/* "none" | "k1" | "k1k2": 0, or -1 for anything else. */
int parse_distortion(const char *s, ptcal_distortion *d);
const char *distortion_name(ptcal_distortion d);

/* One pair of the refinement's frames a < b with x_b ~ h x_a. */
typedef struct track_edge {
    int a, b;
    ptcal_real h[9];
} track_edge;

/* Track patches over every edge (frame a -> b under its h) into *m
 * (allocated here; the caller frees it), *nm the matches.  An edge whose
 * tracking fails adds nothing; its status goes to edge_st[k] (may be
 * NULL), PTCAL_OK otherwise.  PTCAL_OK, or PTCAL_ERR_ARG when memory is
 * short (printed). */
ptcal_status track_edges(const frame_view *f, const track_edge *e, int ne, ptcal_match **m, int *nm,
                         ptcal_status *edge_st);

/* Refine from the nm matches m over n frames, started from k0 and the
 * frames' homographies hs (n - 1, x_k ~ H x_0), under ro; then (report
 * not NULL) write the SVG report (report.h).  Prints nothing on a
 * refinement error (the caller may retry); prints a report's error.
 * Returns the status. */
ptcal_status refine_matches(const frame_view *f, int n, const ptcal_match *m, int nm, const ptcal_real *hs,
                            const ptcal_real k0[9], const ptcal_refine_options *ro, ptcal_refine_result *rr,
                            const char *title, const char *report);

#endif
