/* SPDX-License-Identifier: MIT */
/* A recorded sequence's manifest (DIR/manifest.txt), for ptcal frames and
 * the replay rig: "ptcal-sequence 1", then "frame NAME [pan P tilt T]
 * [gain G bias B] [roll R] [centre X Y Z] [tone G S]" lines, and the
 * rendered truth ("K fx fy skew cx cy", "distortion k1 k2").  Whole lines
 * (lines.h), every number finite, nothing unknown.  Host code. */
#ifndef PTCAL_HOST_MANIFEST_H
#define PTCAL_HOST_MANIFEST_H

#include "ptcal/ptcal.h"

#define MAXF (PTCAL_MAX_HOMOGRAPHIES + 1)

typedef struct manifest {
    int n;
    char path[MAXF][4096];
    char name[MAXF][256];
    double pan[MAXF], tilt[MAXF];
    int has_cmd;
    int has_truth;
    double truth[5];
    int has_dist;
    double dist[2];
} manifest;

/* Read DIR/manifest.txt into s: 0, or -1 after printing an error that
 * names the line. */
int manifest_read(const char *dir, manifest *s);

/* The last component of a path. */
const char *manifest_base_name(const char *p);

#endif
