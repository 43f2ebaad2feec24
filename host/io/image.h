/* SPDX-License-Identifier: MIT */
/* Frames from the files people have: PGM (P5, 8/16-bit), PNG (grey, grey +
 * alpha, RGB, RGBA; 8/16-bit; palette) and JPEG (grey, YCbCr, CMYK
 * refused), by their magic bytes; colour becomes grey (libpng's
 * luminance; a JPEG's own Y channel).  A
 * JPEG whose EXIF orientation is not 1 (the camera stored it rotated or
 * mirrored) is refused with a clear error: a frame turned by 90 degrees is
 * not the same camera's view.  Host code (allocates). */
#ifndef PTCAL_HOST_IMAGE_H
#define PTCAL_HOST_IMAGE_H

#include <stddef.h>
#include <stdio.h>

#include "pgm.h"

/* Side limit of any frame read (pixels). */
#define IMAGE_MAX_SIDE 16384

/* 0, or -1 with a message in err and *img untouched.  A truncated or
 * corrupt file is an error, never a partly made-up frame. */
int image_read(const char *path, pgm_image *img, char *err, size_t errlen);

/* The same from an open, seekable stream (the reader of the fuzz harness;
 * image_read checks the file's kind and size before it). */
int image_read_stream(FILE *f, pgm_image *img, char *err, size_t errlen);

#endif
