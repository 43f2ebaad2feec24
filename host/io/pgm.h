/* SPDX-License-Identifier: MIT */
/* PGM (P5) reading and writing for the host tools (host code: allocates). */
#ifndef PTCAL_HOST_PGM_H
#define PTCAL_HOST_PGM_H

#include <stddef.h>
#include <stdio.h>

typedef struct pgm_image {
    int width, height;
    int maxval;           /* 1..65535 as read; written images use 255 or 65535 */
    unsigned char *gray8; /* width * height bytes, 0..255 (16-bit input scaled) */
} pgm_image;

/* Read a binary PGM (P5, 8- or 16-bit).  Returns 0, or -1 with a message in
 * err (size errlen) and *img untouched: not a P5 file, malformed header,
 * maxval out of range, sizes out of range, truncated data. */
int pgm_read(const char *path, pgm_image *img, char *err, size_t errlen);
/* Open path for reading if it is a regular file of a frame's size at most,
 * without blocking on a FIFO; NULL with a message in err otherwise. */
FILE *pgm_open_regular(const char *path, char *err, size_t errlen);
/* The same from an open file (from its current position to the end). */
int pgm_read_file(FILE *f, pgm_image *img, char *err, size_t errlen);
/* The same from memory. */
int pgm_parse(const unsigned char *buf, size_t len, pgm_image *img, char *err, size_t errlen);
/* Write 8-bit P5; returns 0 or -1 (errno set). */
int pgm_write(const char *path, const unsigned char *gray, int width, int height, int stride);
/* Write 16-bit P5 (big-endian samples, maxval 1..65535); stride in
 * samples.  Returns 0 or -1. */
int pgm_write16(const char *path, const unsigned short *gray, int width, int height, int stride, int maxval);
void pgm_free(pgm_image *img);

#endif
