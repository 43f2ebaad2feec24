/* SPDX-License-Identifier: MIT */
/* Strict line input (see lines.h). */
#include "lines.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

int read_line(FILE *f, char *buf, size_t cap, int *lineno, const char *path)
{
    size_t n = 0;
    int c, over = 0, nul = 0;
    while ((c = getc(f)) != EOF && c != '\n') {
        if (c == 0)
            nul = 1;
        if (n + 1 < cap)
            buf[n++] = (char)c;
        else
            over = 1;
    }
    if (ferror(f)) {
        fprintf(stderr, "ptcal: %s: read error: %s\n", path, strerror(errno));
        return -1;
    }
    if (c == EOF && n == 0 && !over && !nul)
        return 0;
    (*lineno)++;
    buf[n] = 0;
    if (n > 0 && buf[n - 1] == '\r')
        buf[n - 1] = 0; /* CRLF files */
    if (over) {
        fprintf(stderr, "ptcal: %s:%d: line longer than %zu bytes\n", path, *lineno, cap - 1);
        return -1;
    }
    if (nul) {
        fprintf(stderr, "ptcal: %s:%d: a NUL byte in the line\n", path, *lineno);
        return -1;
    }
    return 1;
}

static int blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

int split_tokens(char *line, char **tok, int max)
{
    char *h = strchr(line, '#');
    if (h)
        *h = 0;
    int n = 0;
    for (char *p = line;;) {
        while (blank(*p))
            p++;
        if (!*p)
            return n;
        if (n == max)
            return max + 1;
        tok[n++] = p;
        while (*p && !blank(*p))
            p++;
        if (*p)
            *p++ = 0;
    }
}

int parse_finite(const char *s, double *v)
{
    char *end;
    errno = 0;
    const double d = strtod(s, &end);
    if (end == s || *end || !isfinite(d))
        return 0;
    *v = d;
    return 1;
}
