/* SPDX-License-Identifier: MIT */
/* libFuzzer: the host's strict text input (host/io/lines.c, numlist.c):
 * line reading, tokens and numbers.  Invariants: a line read is whole and
 * NUL-free, tokens lie inside it, numbers are finite. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "lines.h"
#include "numlist.h"

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    FILE *f = fmemopen((void *)d, n, "rb");
    if (!f)
        return 0;
    char line[64];
    int lineno = 0, got;
    FILE *null = fopen("/dev/null", "w");
    FILE *saved = stderr;
    if (null)
        stderr = null; /* the messages are the point of failure paths, not of this run */
    while ((got = read_line(f, line, sizeof line, &lineno, "fuzz")) > 0) {
        const size_t len = strlen(line);
        if (len >= sizeof line)
            __builtin_trap();
        char *tok[4];
        const int nt = split_tokens(line, tok, 4);
        if (nt < 0 || nt > 5)
            __builtin_trap();
        for (int i = 0; i < nt && i < 4; i++) {
            if (tok[i] < line || tok[i] >= line + len || !*tok[i])
                __builtin_trap();
            double v;
            if (parse_finite(tok[i], &v) && !isfinite(v))
                __builtin_trap();
            double vs[3];
            if (parse_doubles(tok[i], vs, 3) && (!isfinite(vs[0]) || !isfinite(vs[1]) || !isfinite(vs[2])))
                __builtin_trap();
        }
    }
    stderr = saved;
    if (null)
        fclose(null);
    fclose(f);
    return 0;
}
