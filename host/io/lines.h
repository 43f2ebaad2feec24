/* SPDX-License-Identifier: MIT */
/* Strict line input for the host's text formats (config, manifest): whole
 * lines or an error that names the line; never a silent split or cut. */
#ifndef PTCAL_HOST_LINES_H
#define PTCAL_HOST_LINES_H

#include <stdio.h>

/* The most lines read_line takes from one file: above the biggest
 * legitimate input (200,000 matches, with room for comments), and a bound
 * on an endless stream of empty lines. */
#define READ_LINE_MAX_LINES 4000000

/* Read the next line of f (without its newline) into buf (cap bytes),
 * counting *lineno.  Returns 1 for a line, 0 at the end, -1 after printing
 * "ptcal: PATH:LINE: ..." for a line longer than cap - 1 bytes, a NUL byte,
 * more than READ_LINE_MAX_LINES lines or a read error.  It stops reading at
 * the first bad byte, so /dev/zero ends at once. */
int read_line(FILE *f, char *buf, size_t cap, int *lineno, const char *path);

/* Open path for reading only if it is a regular file: opened non-blocking
 * and checked with fstat before any read, so a FIFO, a device or a
 * directory is refused at once instead of blocking.  NULL with errno set
 * when it cannot be opened, or with *not_regular = 1 when it is not a
 * regular file. */
FILE *open_regular(const char *path, int *not_regular);

/* Cut line at '#', then split it at blanks into at most max tokens (the
 * line is modified).  Returns the number of tokens, or max + 1 when there
 * are more. */
int split_tokens(char *line, char **tok, int max);

/* A strict finite double: the whole of s, nothing after.  1 or 0. */
int parse_finite(const char *s, double *v);

#endif
