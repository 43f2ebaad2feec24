/* SPDX-License-Identifier: MIT */
/* Strict line input (see lines.h). */
#include "lines.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int read_line(FILE *f, char *buf, size_t cap, int *lineno, const char *path)
{
    size_t n = 0;
    int c = 0, over = 0, nul = 0;
    /* stop at the first bad byte: /dev/zero or an endless line must end
     * at once, not after reading it all */
    while (!over && !nul && (c = getc(f)) != EOF && c != '\n') {
        if (c == 0)
            nul = 1;
        else if (n + 1 < cap)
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
    if (*lineno >= READ_LINE_MAX_LINES) {
        fprintf(stderr, "ptcal: %s:%d: more than %d lines\n", path, *lineno + 1, READ_LINE_MAX_LINES);
        return -1;
    }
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

FILE *open_regular(const char *path, int *not_regular)
{
    *not_regular = 0;
    /* non-blocking open: a FIFO without a writer must not hang us before
     * the check below refuses it */
    const int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0)
        return NULL;
    struct stat sb;
    if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        close(fd);
        *not_regular = 1;
        return NULL;
    }
    const int fl = fcntl(fd, F_GETFL);
    if (fl >= 0)
        (void)fcntl(fd, F_SETFL, fl & ~O_NONBLOCK);
    FILE *f = fdopen(fd, "r");
    if (!f) {
        const int e = errno;
        close(fd);
        errno = e;
    }
    return f;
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
