/* SPDX-License-Identifier: MIT */
/* The SVG calibration report (see report.h). */
#include "report.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "atomic.h"

typedef struct buf {
    char *p;
    size_t len, cap;
    int bad;
} buf;

static void out(buf *b, const char *fmt, ...)
{
    if (b->bad)
        return;
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        const int k = vsnprintf(b->p + b->len, b->cap - b->len, fmt, ap);
        va_end(ap);
        if (k < 0) {
            b->bad = 1;
            return;
        }
        if ((size_t)k < b->cap - b->len) {
            b->len += (size_t)k;
            return;
        }
        const size_t nc = b->cap * 2 + (size_t)k + 1;
        char *np = realloc(b->p, nc);
        if (!np) {
            b->bad = 1;
            return;
        }
        b->p = np;
        b->cap = nc;
    }
}

/* XML-escaped text */
static void text(buf *b, const char *s)
{
    for (; *s; s++) {
        const unsigned char c = (unsigned char)*s;
        if (c == '<')
            out(b, "&lt;");
        else if (c == '>')
            out(b, "&gt;");
        else if (c == '&')
            out(b, "&amp;");
        else if (c == '"')
            out(b, "&quot;");
        else if (c < 0x20 || c == 0x7f)
            out(b, "?");
        else
            out(b, "%c", c);
    }
}

/* Where the refined camera sends reference pixel (x, y) in frame f. */
static int transfer(const ptcal_refine_result *r, int f, double x, double y, double *u, double *v)
{
    const double yd = (y - r->cy) / r->fy, xd = (x - r->cx - r->skew * yd) / r->fx;
    ptcal_real pd[2] = {(ptcal_real)xd, (ptcal_real)yd}, p[2];
    if (ptcal_undistort(r->k1, r->k2, pd, p) != PTCAL_OK)
        return 0;
    const double d[3] = {p[0], p[1], 1};
    double X[3];
    for (int i = 0; i < 3; i++)
        X[i] = r->R[f][3 * i] * d[0] + r->R[f][3 * i + 1] * d[1] + r->R[f][3 * i + 2] * d[2];
    if (X[2] <= 0)
        return 0;
    ptcal_real q[2] = {(ptcal_real)(X[0] / X[2]), (ptcal_real)(X[1] / X[2])}, qd[2];
    ptcal_distort(r->k1, r->k2, q, qd);
    *u = r->fx * qd[0] + r->skew * qd[1] + r->cx;
    *v = r->fy * qd[1] + r->cy;
    return 1;
}

static const char *const colours[] = {"#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4",
                                      "#42d4f4", "#f032e6", "#bfef45", "#469990", "#9a6324"};

int report_svg(const char *path, const char *title, const ptcal_image *ref, const ptcal_refine_result *r,
               const ptcal_match *m, int n, char *err, size_t errlen)
{
    buf b = {malloc(65536), 0, 65536, 0};
    if (!b.p) {
        errno = ENOMEM;
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(errno));
        return -1;
    }
    const int w = ref->width, h = ref->height, pw = 420, ph = 260, left = w > 420 ? w : 420, W = left + pw + 60;
    const int H = (h + 40 > ph + 300 ? h + 40 : ph + 300) + 60;
    const double mag = 50; /* residual magnification */
    out(&b, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    out(&b,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\" "
        "font-family=\"sans-serif\" font-size=\"13\">\n",
        W, H, W, H);
    out(&b, "<rect width=\"%d\" height=\"%d\" fill=\"white\"/>\n<text x=\"20\" y=\"24\" font-size=\"16\">", W, H);
    text(&b, title);
    out(&b, "</text>\n<g transform=\"translate(20,40)\">\n");
    /* the reference frame as a coarse grey mosaic */
    const int cell = (w > h ? w : h) / 80 > 4 ? (w > h ? w : h) / 80 : 4;
    for (int y = 0; y + cell <= h; y += cell)
        for (int x = 0; x + cell <= w; x += cell) {
            unsigned s = 0;
            for (int dy = 0; dy < cell; dy++)
                for (int dx = 0; dx < cell; dx++)
                    s += ref->data[(size_t)(y + dy) * (size_t)ref->stride + (size_t)(x + dx)];
            const unsigned g = s / (unsigned)(cell * cell);
            out(&b, "<rect x=\"%d\" y=\"%d\" width=\"%d\" height=\"%d\" fill=\"rgb(%u,%u,%u)\"/>\n", x, y, cell, cell,
                g, g, g);
        }
    out(&b, "<rect width=\"%d\" height=\"%d\" fill=\"white\" fill-opacity=\"0.45\" stroke=\"black\"/>\n", w, h);
    /* the correspondences from the reference: a dot where each lies, and
     * its transfer error into its frame, magnified */
    int shown = 0, far = 0;
    for (int i = 0; i < n; i++) {
        if (m[i].a != 0 || m[i].b >= r->frames)
            continue;
        double u, v;
        if (!transfer(r, m[i].b, m[i].xa, m[i].ya, &u, &v))
            continue;
        const double ex = m[i].xb - u, ey = m[i].yb - v, e = hypot(ex, ey);
        const char *c = colours[(m[i].b - 1) % 10];
        const int outlier = e > 5 * r->rms_px + 1.0;
        far += outlier;
        if (outlier) {
            out(&b, "<path d=\"M%.1f %.1fl4 4m0 -4l-4 4\" transform=\"translate(-2,-2)\" stroke=\"black\"/>\n",
                (double)m[i].xa, (double)m[i].ya);
            continue;
        }
        out(&b, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"1.6\" fill=\"%s\"/>", (double)m[i].xa, (double)m[i].ya, c);
        out(&b, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" stroke-width=\"1\"/>\n",
            (double)m[i].xa, (double)m[i].ya, m[i].xa + mag * ex, m[i].ya + mag * ey, c);
        shown++;
    }
    out(&b, "<text x=\"0\" y=\"%d\">reference frame: %d correspondences, error vectors x%.0f,</text>\n", h + 18, shown,
        mag);
    out(&b, "<text x=\"0\" y=\"%d\">coloured by frame; crosses: %d beyond 5 RMS</text>\n</g>\n", h + 36, far);
    /* the distortion curve: radial displacement against radius */
    const int gx = left + 40, gy = 40;
    const double rmax = 0.5 * hypot(w, h), fm = 0.5 * (r->fx + r->fy);
    double dmax = 1;
    for (int i = 0; i <= 100; i++) {
        const double rr = rmax * i / 100 / fm, d = fabs(fm * rr * (r->k1 * rr * rr + r->k2 * rr * rr * rr * rr));
        dmax = d > dmax ? d : dmax;
    }
    out(&b, "<g transform=\"translate(%d,%d)\">\n<rect width=\"%d\" height=\"%d\" fill=\"none\" stroke=\"black\"/>\n",
        gx, gy, pw, ph);
    out(&b, "<line x1=\"0\" y1=\"%d\" x2=\"%d\" y2=\"%d\" stroke=\"#999\"/>\n", ph / 2, pw, ph / 2);
    out(&b, "<polyline fill=\"none\" stroke=\"#4363d8\" stroke-width=\"2\" points=\"");
    for (int i = 0; i <= 100; i++) {
        const double rr = rmax * i / 100 / fm, d = fm * rr * (r->k1 * rr * rr + r->k2 * rr * rr * rr * rr);
        out(&b, "%.1f,%.1f ", pw * i / 100.0, ph / 2 - d / dmax * (ph / 2 - 10));
    }
    out(&b, "\"/>\n<text x=\"4\" y=\"-6\">radial displacement (px) against radius (0..%.0f px)</text>\n", rmax);
    out(&b, "<text x=\"4\" y=\"16\">+%.1f px</text><text x=\"4\" y=\"%d\">-%.1f px</text>\n</g>\n", dmax, ph - 6, dmax);
    /* K +- sigma, distortion, RMS */
    const int ty = gy + ph + 30;
    static const char *const pn[PTCAL_P_COUNT] = {"fx", "fy", "skew", "cx", "cy", "k1", "k2"};
    const double val[PTCAL_P_COUNT] = {r->fx, r->fy, r->skew, r->cx, r->cy, r->k1, r->k2};
    for (int p = 0; p < PTCAL_P_COUNT; p++)
        out(&b, "<text x=\"%d\" y=\"%d\">%s = %.6g &#177; %.3g</text>\n", gx, ty + 18 * p, pn[p], val[p],
            (double)r->sigma[p]);
    out(&b, "<text x=\"%d\" y=\"%d\">RMS reprojection error %.3f px (%d of %d correspondences kept)</text>\n", gx,
        ty + 18 * PTCAL_P_COUNT, (double)r->rms_px, r->inliers, r->n);
    for (int f = 1; f < r->frames && f < 11; f++)
        out(&b, "<text x=\"%d\" y=\"%d\" fill=\"%s\">frame %d: RMS %.3f px, %d observations</text>\n", gx,
            ty + 18 * (PTCAL_P_COUNT + 1 + f), colours[(f - 1) % 10], f, (double)r->frame_rms_px[f],
            r->frame_points[f]);
    out(&b, "</svg>\n");
    if (b.bad) {
        free(b.p);
        errno = ENOMEM;
        snprintf(err, errlen, "cannot write %s: %s", path, strerror(errno));
        return -1;
    }
    const int rc = atomic_write_text(path, b.p, err, errlen);
    free(b.p);
    return rc;
}
