/* SPDX-License-Identifier: MIT */
/* Parse "a,b,c" into exactly n finite doubles (host helper). */
#ifndef PTCAL_HOST_NUMLIST_H
#define PTCAL_HOST_NUMLIST_H

/* 1 when s holds exactly n comma-separated finite numbers, else 0. */
int parse_doubles(const char *s, double *v, int n);

#endif
