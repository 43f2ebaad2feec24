/* SPDX-License-Identifier: MIT */
/* Strict line input for the host's text formats (config, manifest): whole
 * lines or an error that names the line; never a silent split or cut. */
#ifndef PTCAL_HOST_LINES_H
#define PTCAL_HOST_LINES_H

#include <stdio.h>

/* Read the next line of f (without its newline) into buf (cap bytes),
 * counting *lineno.  Returns 1 for a line, 0 at the end, -1 after printing
 * "ptcal: PATH:LINE: ..." for a line longer than cap - 1 bytes, a NUL byte
 * or a read error. */
int read_line(FILE *f, char *buf, size_t cap, int *lineno, const char *path);

/* Cut line at '#', then split it at blanks into at most max tokens (the
 * line is modified).  Returns the number of tokens, or max + 1 when there
 * are more. */
int split_tokens(char *line, char **tok, int max);

/* A strict finite double: the whole of s, nothing after.  1 or 0. */
int parse_finite(const char *s, double *v);

#endif
