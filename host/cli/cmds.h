/* SPDX-License-Identifier: MIT */
/* Subcommands of the ptcal CLI. */
#ifndef PTCAL_HOST_CMDS_H
#define PTCAL_HOST_CMDS_H

/* Each: 0, 1 after an error, 2 after a usage error (printed); argv[0]
 * is the command's name. */
int cmd_solve(int argc, char **argv);
int cmd_align(int argc, char **argv);
int cmd_frames(int argc, char **argv);
int cmd_rig(int argc, char **argv);
int cmd_record(int argc, char **argv);
int cmd_point(int argc, char **argv); /* point_cmd.c: aim at a pixel */
int cmd_fov(int argc, char **argv);
/* ptcal solve --matches (matches.c): 0, 1 after an error, 2 for a usage error. */
#include <stdio.h>
#include "ptcal/ptcal.h"
int solve_matches(FILE *in, const char *name, const ptcal_options *o, ptcal_distortion dist);

#endif
