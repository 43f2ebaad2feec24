/* SPDX-License-Identifier: MIT */
/* Comma-separated number lists for the host tools. */
#include "numlist.h"

#include <math.h>
#include <stdlib.h>

int parse_doubles(const char *s, double *v, int n)
{
    char *end;
    for (int i = 0; i < n; i++) {
        if (!s)
            return 0;
        v[i] = strtod(s, &end);
        if (end == s || !isfinite(v[i]))
            return 0;
        if (i + 1 < n) {
            if (*end != ',')
                return 0;
            s = end + 1;
        } else if (*end) {
            return 0;
        }
    }
    return 1;
}
