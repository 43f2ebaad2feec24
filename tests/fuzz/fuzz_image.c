/* SPDX-License-Identifier: MIT */
/* libFuzzer: the frame readers (host/io/image.c: PNG through libpng,
 * JPEG through libjpeg-turbo with its EXIF orientation, PGM), chosen by the
 * input's magic bytes as for a file.  Invariants: on error the image is
 * untouched and there is a message; on success the size is within the
 * limits and every pixel is readable. */
#define _GNU_SOURCE /* fmemopen */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "image.h"

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    if (n == 0)
        return 0;
    FILE *f = fmemopen((void *)d, n, "rb");
    if (!f)
        return 0;
    pgm_image img, keep;
    memset(&img, 0x5a, sizeof img);
    keep = img;
    char err[256] = "";
    const int rc = image_read_stream(f, &img, err, sizeof err);
    fclose(f);
    if (rc != 0) {
        if (memcmp(&img, &keep, sizeof img) != 0 || !err[0])
            __builtin_trap();
        return 0;
    }
    if (img.width < 1 || img.height < 1 || img.width > IMAGE_MAX_SIDE || img.height > IMAGE_MAX_SIDE || !img.gray8)
        __builtin_trap();
    unsigned sum = 0;
    for (size_t i = 0; i < (size_t)img.width * (size_t)img.height; i++)
        sum += img.gray8[i];
    (void)sum;
    pgm_free(&img);
    return 0;
}
