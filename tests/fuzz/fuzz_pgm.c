/* SPDX-License-Identifier: MIT */
/* libFuzzer: the PGM parser (host/io/pgm.c).  Invariants: a parsed image
 * has sizes within the limits and its pixels were all read; the output
 * struct is untouched on error. */
#include <stdlib.h>
#include <string.h>

#include "pgm.h"

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    pgm_image img, keep;
    memset(&img, 0x5a, sizeof img);
    keep = img;
    char err[128];
    if (pgm_parse(d, n, &img, err, sizeof err) != 0) {
        if (memcmp(&img, &keep, sizeof img) != 0 || !err[0])
            __builtin_trap();
        return 0;
    }
    if (img.width < 1 || img.height < 1 || img.width > 32768 || img.height > 32768 || !img.gray8)
        __builtin_trap();
    unsigned sum = 0; /* every pixel readable (ASan checks the bounds) */
    for (size_t i = 0; i < (size_t)img.width * (size_t)img.height; i++)
        sum += img.gray8[i];
    (void)sum;
    pgm_free(&img);
    return 0;
}
