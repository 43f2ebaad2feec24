/* SPDX-License-Identifier: MIT */
/* PGM (P5) reading and writing. */
#include "pgm.h"

#include <errno.h>
#include <limits.h>
#include <unistd.h>
#include <sys/stat.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PGM_MAX_SIDE 32768
#define PGM_MAX_PIXELS (1u << 26) /* 8192 x 8192: a frame, not a panorama */

static void set_err(char *err, size_t n, const char *msg)
{
    if (err && n) {
        strncpy(err, msg, n - 1);
        err[n - 1] = '\0';
    }
}

/* Next header integer: skips whitespace and '#' comments. */
static int header_int(const unsigned char *b, size_t len, size_t *pos, long *out)
{
    size_t p = *pos;
    for (;;) {
        while (p < len && (b[p] == ' ' || b[p] == '\t' || b[p] == '\r' || b[p] == '\n'))
            p++;
        if (p < len && b[p] == '#') {
            while (p < len && b[p] != '\n')
                p++;
            continue;
        }
        break;
    }
    if (p >= len || b[p] < '0' || b[p] > '9')
        return -1;
    long v = 0;
    while (p < len && b[p] >= '0' && b[p] <= '9') {
        v = v * 10 + (b[p] - '0');
        if (v > 1000000)
            return -1;
        p++;
    }
    *out = v;
    *pos = p;
    return 0;
}

int pgm_parse(const unsigned char *b, size_t len, pgm_image *img, char *err, size_t errlen)
{
    if (len < 2 || b[0] != 'P' || b[1] != '5') {
        set_err(err, errlen, "not a binary PGM (P5) file");
        return -1;
    }
    size_t p = 2;
    long w, h, mv;
    if (header_int(b, len, &p, &w) || header_int(b, len, &p, &h) || header_int(b, len, &p, &mv)) {
        set_err(err, errlen, "malformed PGM header");
        return -1;
    }
    if (p >= len || !(b[p] == ' ' || b[p] == '\t' || b[p] == '\r' || b[p] == '\n')) {
        set_err(err, errlen, "malformed PGM header");
        return -1;
    }
    p++; /* exactly one whitespace byte before the raster */
    if (w < 1 || h < 1 || w > PGM_MAX_SIDE || h > PGM_MAX_SIDE ||
        (unsigned long)w * (unsigned long)h > PGM_MAX_PIXELS) {
        set_err(err, errlen, "PGM size out of range");
        return -1;
    }
    if (mv < 1 || mv > 65535) {
        set_err(err, errlen, "PGM maxval out of range (1..65535)");
        return -1;
    }
    const size_t bps = mv > 255 ? 2 : 1, n = (size_t)w * (size_t)h;
    if (len - p < n * bps) {
        set_err(err, errlen, "PGM data truncated");
        return -1;
    }
    unsigned char *g = malloc(n);
    if (!g) {
        set_err(err, errlen, "out of memory");
        return -1;
    }
    const unsigned char *d = b + p;
    for (size_t i = 0; i < n; i++) {
        unsigned v = bps == 2 ? ((unsigned)d[2 * i] << 8) | d[2 * i + 1] : d[i];
        if (v > (unsigned)mv)
            v = (unsigned)mv;
        g[i] = (unsigned char)((v * 255u + (unsigned)mv / 2) / (unsigned)mv);
    }
    img->width = (int)w;
    img->height = (int)h;
    img->maxval = (int)mv;
    img->gray8 = g;
    return 0;
}

FILE *pgm_open_regular(const char *path, char *err, size_t errlen)
{
    /* non-blocking open: a FIFO without a writer must not hang us */
    const int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        char m[256];
        snprintf(m, sizeof m, "cannot open: %s", strerror(errno));
        set_err(err, errlen, m);
        return NULL;
    }
    struct stat sb;
    if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        close(fd);
        set_err(err, errlen, "not a regular file (a device, FIFO or directory)");
        return NULL;
    }
    if (sb.st_size > (off_t)(2 * (size_t)PGM_MAX_PIXELS + 4096)) {
        close(fd);
        set_err(err, errlen, "file too large for a frame");
        return NULL;
    }
    const int fl = fcntl(fd, F_GETFL);
    if (fl >= 0)
        (void)fcntl(fd, F_SETFL, fl & ~O_NONBLOCK);
    FILE *f = fdopen(fd, "rb");
    if (!f) {
        close(fd);
        set_err(err, errlen, "cannot open");
    }
    return f;
}

int pgm_read_file(FILE *f, pgm_image *img, char *err, size_t errlen)
{
    size_t cap = 1 << 16, len = 0;
    unsigned char *buf = malloc(cap);
    for (;;) {
        if (!buf) {
            set_err(err, errlen, "out of memory");
            return -1;
        }
        size_t got = fread(buf + len, 1, cap - len, f);
        len += got;
        if (len < cap)
            break;
        if (cap > (size_t)2 * PGM_MAX_PIXELS + 4096) {
            free(buf);
            set_err(err, errlen, "file too large");
            return -1;
        }
        cap *= 2;
        unsigned char *nb = realloc(buf, cap);
        if (!nb)
            free(buf);
        buf = nb;
    }
    if (ferror(f)) {
        free(buf);
        set_err(err, errlen, "read error");
        return -1;
    }
    int r = pgm_parse(buf, len, img, err, errlen);
    free(buf);
    return r;
}

int pgm_read(const char *path, pgm_image *img, char *err, size_t errlen)
{
    FILE *f = pgm_open_regular(path, err, errlen);
    if (!f)
        return -1;
    const int r = pgm_read_file(f, img, err, errlen);
    fclose(f);
    return r;
}

int pgm_write(const char *path, const unsigned char *gray, int width, int height, int stride)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    int ok = fprintf(f, "P5\n%d %d\n255\n", width, height) > 0;
    for (int y = 0; y < height && ok; y++)
        ok = fwrite(gray + (size_t)y * (size_t)stride, 1, (size_t)width, f) == (size_t)width;
    if (fclose(f) != 0)
        ok = 0;
    return ok ? 0 : -1;
}

int pgm_write16(const char *path, const unsigned short *gray, int width, int height, int stride, int maxval)
{
    if (maxval < 1 || maxval > 65535)
        return -1;
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    int ok = fprintf(f, "P5\n%d %d\n%d\n", width, height, maxval) > 0;
    for (int y = 0; y < height && ok; y++)
        for (int x = 0; x < width && ok; x++) {
            unsigned v = gray[(size_t)y * (size_t)stride + x];
            if (v > (unsigned)maxval)
                v = (unsigned)maxval;
            ok = fputc((int)(v >> 8), f) != EOF && fputc((int)(v & 0xff), f) != EOF;
        }
    if (fclose(f) != 0)
        ok = 0;
    return ok ? 0 : -1;
}

void pgm_free(pgm_image *img)
{
    if (img) {
        free(img->gray8);
        img->gray8 = NULL;
    }
}
