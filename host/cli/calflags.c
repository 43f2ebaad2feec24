/* SPDX-License-Identifier: MIT */
/* The shared calibration flags: see calflags.h. */
#include "calflags.h"

#include <stdio.h>
#include <string.h>

#include "refine_host.h"

calflag_result calflags_option(calflags *f, const char *name, const char *value)
{
    if (!strcmp(name, "--method")) {
        const int m = value ? ptcal_method_from_name(value) : -1;
        if (m < 0)
            return CALFLAG_BAD;
        f->method = (ptcal_method)m;
    } else if (!strcmp(name, "--zero-skew")) {
        f->constraints |= PTCAL_ZERO_SKEW;
    } else if (!strcmp(name, "--free-skew")) {
        f->constraints &= ~PTCAL_ZERO_SKEW;
    } else if (!strcmp(name, "--square")) {
        /* square pixels imply zero skew (calib.h): said in the flags, so
         * that what a command reports of them needs no second rule */
        f->constraints |= PTCAL_SQUARE_PIXEL | PTCAL_ZERO_SKEW;
    } else if (!strcmp(name, "--distortion")) {
        if (!value || parse_distortion(value, &f->distortion) != 0)
            return CALFLAG_BAD;
        f->distortion_given = 1;
    } else {
        return CALFLAG_OTHER;
    }
    return CALFLAG_OK;
}

void calflags_complain(const char *name, const char *value)
{
    if (!strcmp(name, "--method"))
        fprintf(stderr, "ptcal: --method: unknown method '%s'\n", value ? value : "");
    else
        fprintf(stderr, "ptcal: %s: expected none, k1 or k1k2\n", name);
}
