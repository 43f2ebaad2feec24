/* SPDX-License-Identifier: MIT */
/*
 * The calibration flags that ptcal frames, rig (and record) and solve share:
 *   --method M        the linear method (ptcal_method_from_name's names)
 *   --zero-skew       skew = 0
 *   --free-skew       skew estimated (clears --zero-skew; not offered by solve)
 *   --square          fx = fy, which implies skew = 0 (calib.h)
 *   --distortion D    none | k1 | k1k2
 * Each command keeps its own getopt table (the order there decides how
 * getopt resolves an abbreviation) and its own defaults; this parses the
 * values once.  Host code.
 */
#ifndef PTCAL_HOST_CALFLAGS_H
#define PTCAL_HOST_CALFLAGS_H

#include "ptcal/ptcal.h"

typedef struct calflags {
    ptcal_method method;
    unsigned constraints; /* PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL | ... */
    ptcal_distortion distortion;
    int distortion_given; /* --distortion appeared */
} calflags;

typedef enum calflag_result {
    CALFLAG_BAD = -1,  /* a calibration flag with a bad value: nothing changed */
    CALFLAG_OTHER = 0, /* not a calibration flag */
    CALFLAG_OK = 1,    /* applied to the flags */
} calflag_result;

/* One option: name is its full "--name" (as cli_opts_next gives it), value
 * its argument or NULL. */
calflag_result calflags_option(calflags *f, const char *name, const char *value);

/* The one-line usage error of frames and solve for a CALFLAG_BAD option
 * ("ptcal: --method: unknown method 'x'"); rig words its own, with the
 * config file's line. */
void calflags_complain(const char *name, const char *value);

#endif
