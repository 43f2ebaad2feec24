/* SPDX-License-Identifier: MIT */
/* PGM, PNG and JPEG frames as 8-bit grey (see image.h). */
#include "image.h"

#include <errno.h>
#include <setjmp.h>
#include <stdio.h> /* before jpeglib.h, which needs FILE */
#include <stdlib.h>
#include <string.h>

#include <jpeglib.h>
#include <png.h>

/* ---- PNG (libpng's simplified API) ---- */

static int read_png(FILE *f, pgm_image *img, char *err, size_t errlen)
{
    png_image im;
    memset(&im, 0, sizeof im);
    im.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_stdio(&im, f)) {
        snprintf(err, errlen, "not a readable PNG: %s", im.message);
        return -1;
    }
    if (im.width < 1 || im.height < 1 || im.width > IMAGE_MAX_SIDE || im.height > IMAGE_MAX_SIDE) {
        snprintf(err, errlen, "PNG of %ux%u: outside 1..%d pixels a side", im.width, im.height, IMAGE_MAX_SIDE);
        png_image_free(&im);
        return -1;
    }
    /* libpng converts any colour type and depth to 8-bit grey (its
     * luminance, back in sRGB: the frame's own tone) */
    im.format = PNG_FORMAT_GRAY;
    const size_t n = (size_t)im.width * im.height;
    unsigned char *px = malloc(n);
    if (!px) {
        png_image_free(&im);
        snprintf(err, errlen, "out of memory for %ux%u", im.width, im.height);
        return -1;
    }
    if (!png_image_finish_read(&im, NULL, px, (png_int_32)im.width, NULL)) {
        snprintf(err, errlen, "truncated or corrupt PNG: %s", im.message);
        free(px);
        png_image_free(&im);
        return -1;
    }
    img->width = (int)im.width;
    img->height = (int)im.height;
    img->maxval = 255;
    img->gray8 = px;
    return 0;
}

/* ---- JPEG (libjpeg-turbo), with errors as returns, not exits ---- */

typedef struct jerr {
    struct jpeg_error_mgr mgr;
    jmp_buf jb;
    char msg[JMSG_LENGTH_MAX];
} jerr;

static void jpeg_fail(j_common_ptr c)
{
    jerr *e = (jerr *)c->err;
    (*c->err->format_message)(c, e->msg);
    longjmp(e->jb, 1);
}

/* A warning is corrupt data (a truncated file, a lost marker): libjpeg
 * would go on and fill the rest of the frame with grey, a success with a
 * made-up image.  Trace messages (level > 0) are ignored. */
static void jpeg_warn(j_common_ptr c, int level)
{
    if (level < 0)
        jpeg_fail(c);
}

/* The EXIF orientation in an APP1 marker (1 when there is none). */
static int exif_orientation(const jpeg_saved_marker_ptr m0)
{
    for (jpeg_saved_marker_ptr m = m0; m; m = m->next) {
        const unsigned char *d = m->data;
        const unsigned len = m->data_length;
        if (m->marker != JPEG_APP0 + 1 || len < 14 || memcmp(d, "Exif\0\0", 6) != 0)
            continue;
        const unsigned char *t = d + 6;
        const unsigned tl = len - 6;
        const int le = t[0] == 'I';
        if (!(le || t[0] == 'M'))
            continue;
#define U16(p) (le ? (unsigned)(p)[0] | ((unsigned)(p)[1] << 8) : ((unsigned)(p)[0] << 8) | (unsigned)(p)[1])
#define U32(p) (le ? U16(p) | (U16((p) + 2) << 16) : (U16(p) << 16) | U16((p) + 2))
        const unsigned ifd = U32(t + 4);
        if (ifd > tl || tl - ifd < 2) /* no wrap: ifd is the file's to choose */
            continue;
        const unsigned cnt = U16(t + ifd);
        for (unsigned i = 0; i < cnt && i < (tl - ifd - 2) / 12; i++) {
            const unsigned char *e = t + ifd + 2 + 12 * i;
            if (U16(e) == 0x0112)
                return (int)U16(e + 8);
        }
#undef U16
#undef U32
    }
    return 1;
}

static int read_jpeg(FILE *f, pgm_image *img, char *err, size_t errlen)
{
    struct jpeg_decompress_struct c;
    jerr e;
    unsigned char *volatile px = NULL;
    c.err = jpeg_std_error(&e.mgr);
    e.mgr.error_exit = jpeg_fail;
    e.mgr.emit_message = jpeg_warn;
    if (setjmp(e.jb)) {
        snprintf(err, errlen, "corrupt JPEG: %s", e.msg);
        jpeg_destroy_decompress(&c);
        free(px);
        return -1;
    }
    jpeg_create_decompress(&c);
    jpeg_stdio_src(&c, f);
    jpeg_save_markers(&c, JPEG_APP0 + 1, 0xFFFF);
    jpeg_read_header(&c, TRUE);
    const int orient = exif_orientation(c.marker_list);
    int rc = -1;
    if (orient != 1) {
        snprintf(err, errlen, "EXIF orientation %d: the frame is stored rotated or mirrored; save it upright", orient);
    } else if (c.image_width < 1 || c.image_height < 1 || c.image_width > IMAGE_MAX_SIDE ||
               c.image_height > IMAGE_MAX_SIDE) {
        snprintf(err, errlen, "JPEG of %ux%u: outside 1..%d pixels a side", c.image_width, c.image_height,
                 IMAGE_MAX_SIDE);
    } else if (c.jpeg_color_space == JCS_CMYK || c.jpeg_color_space == JCS_YCCK) {
        snprintf(err, errlen, "CMYK JPEG: not a camera frame");
    } else {
        c.out_color_space = JCS_GRAYSCALE; /* the Y channel: luma as the camera encoded it */
        jpeg_start_decompress(&c);
        const size_t w = c.output_width, h = c.output_height;
        px = malloc(w * h);
        if (!px) {
            snprintf(err, errlen, "out of memory for %zux%zu", w, h);
            jpeg_abort_decompress(&c);
        } else {
            while (c.output_scanline < c.output_height) {
                JSAMPROW row = px + (size_t)c.output_scanline * w;
                jpeg_read_scanlines(&c, &row, 1);
            }
            jpeg_finish_decompress(&c);
            img->width = (int)w;
            img->height = (int)h;
            img->maxval = 255;
            img->gray8 = px;
            px = NULL;
            rc = 0;
        }
    }
    jpeg_destroy_decompress(&c);
    free(px);
    return rc;
}

int image_read(const char *path, pgm_image *img, char *err, size_t errlen)
{
    /* opened once: a regular file of a frame's size, checked first */
    FILE *f = pgm_open_regular(path, err, errlen);
    if (!f)
        return -1;
    const int rc = image_read_stream(f, img, err, errlen);
    fclose(f);
    return rc;
}

int image_read_stream(FILE *f, pgm_image *img, char *err, size_t errlen)
{
    /* read by the reader the first bytes name */
    unsigned char magic[8] = {0};
    const size_t got = fread(magic, 1, sizeof magic, f);
    int rc;
    if (fseek(f, 0, SEEK_SET) != 0) {
        snprintf(err, errlen, "cannot read: %s", strerror(errno));
        rc = -1;
    } else if (got >= 8 && !memcmp(magic, "\x89PNG\r\n\x1a\n", 8)) {
        rc = read_png(f, img, err, errlen);
    } else if (got >= 3 && magic[0] == 0xFF && magic[1] == 0xD8 && magic[2] == 0xFF) {
        rc = read_jpeg(f, img, err, errlen);
    } else {
        rc = pgm_read_file(f, img, err, errlen);
    }
    return rc;
}
