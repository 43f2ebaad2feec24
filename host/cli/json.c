/* SPDX-License-Identifier: MIT */
/* The CLI's JSON writer: see json.h. */
#include "json.h"

#include <math.h>

#include "ptcal/ptcal.h"

void json_begin(json_out *j, FILE *f)
{
    j->f = f;
    j->depth = 0;
    j->skip = 0;
    j->members[0] = 0;
    j->inl[0] = 0;
}

/* Length of the valid UTF-8 sequence at s (1-4), or 0 when s does not
 * start one (stray continuation byte, overlong form, surrogate, > U+10FFFF,
 * truncated). */
static int utf8_len(const unsigned char *s)
{
    const unsigned c = s[0];
    int n;
    unsigned min, cp;
    if (c < 0x80)
        return 1;
    if (c >= 0xc2 && c <= 0xdf)
        n = 2, min = 0x80, cp = c & 0x1f;
    else if (c >= 0xe0 && c <= 0xef)
        n = 3, min = 0x800, cp = c & 0x0f;
    else if (c >= 0xf0 && c <= 0xf4)
        n = 4, min = 0x10000, cp = c & 0x07;
    else
        return 0;
    for (int k = 1; k < n; k++) {
        if ((s[k] & 0xc0) != 0x80) /* also stops at the terminating NUL */
            return 0;
        cp = (cp << 6) | (s[k] & 0x3f);
    }
    if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff))
        return 0;
    return n;
}

void json_string(FILE *f, const char *str)
{
    const unsigned char *s = (const unsigned char *)str;
    fputc('"', f);
    while (*s) {
        const unsigned char c = *s;
        if (c == '"' || c == '\\') {
            fputc('\\', f);
            fputc(c, f);
            s++;
        } else if (c == '\n') {
            fputs("\\n", f);
            s++;
        } else if (c == '\t') {
            fputs("\\t", f);
            s++;
        } else if (c < 0x20 || c == 0x7f) {
            fprintf(f, "\\u%04x", c);
            s++;
        } else {
            const int n = utf8_len(s);
            if (n == 0) {
                fputs("\\ufffd", f);
                s++;
            } else {
                fwrite(s, 1, (size_t)n, f);
                s += n;
            }
        }
    }
    fputc('"', f);
}

/* The separator and the key before a member; 0 inside a subtree that is
 * left out (too deep), where nothing is printed. */
static int member(json_out *j, const char *key)
{
    if (j->skip)
        return 0;
    const int d = j->depth;
    if (d > 0) {
        if (j->members[d])
            fputc(',', j->f);
        if (j->inl[d]) {
            if (j->members[d])
                fputc(' ', j->f);
        } else {
            fputc('\n', j->f);
            for (int k = 0; k < d; k++)
                fputs("  ", j->f);
        }
        j->members[d] = 1;
    }
    if (key) {
        json_string(j->f, key);
        fputs(": ", j->f);
    }
    return 1;
}

static void container(json_out *j, const char *key, char c, int inl)
{
    if (j->skip || j->depth + 1 >= JSON_MAX_DEPTH) {
        j->skip++; /* the whole subtree, key included, is left out */
        return;
    }
    member(j, key);
    fputc(c, j->f);
    const int outer = j->depth > 0 && j->inl[j->depth];
    j->depth++;
    j->members[j->depth] = 0;
    j->inl[j->depth] = (unsigned char)(inl || outer);
    j->close[j->depth] = c == '{' ? '}' : ']';
}

void json_object(json_out *j, const char *key) { container(j, key, '{', 0); }
void json_object_inline(json_out *j, const char *key) { container(j, key, '{', 1); }
void json_array(json_out *j, const char *key) { container(j, key, '[', 0); }
void json_array_inline(json_out *j, const char *key) { container(j, key, '[', 1); }

void json_end(json_out *j)
{
    if (j->skip) {
        j->skip--;
        return;
    }
    if (j->depth == 0)
        return;
    const int d = j->depth;
    if (!j->inl[d] && j->members[d]) {
        fputc('\n', j->f);
        for (int k = 0; k < d - 1; k++)
            fputs("  ", j->f);
    }
    fputc(j->close[d], j->f);
    j->depth--;
    if (j->depth == 0)
        fputc('\n', j->f);
}

void json_num_p(json_out *j, const char *key, double v, int prec)
{
    if (!member(j, key))
        return;
    if (isfinite(v))
        fprintf(j->f, "%.*g", prec, v == 0 ? 0.0 : v); /* no "-0" */
    else
        fputs("null", j->f);
}

void json_num(json_out *j, const char *key, double v) { json_num_p(j, key, v, 10); }

void json_int(json_out *j, const char *key, long long v)
{
    if (member(j, key))
        fprintf(j->f, "%lld", v);
}

void json_bool(json_out *j, const char *key, int v)
{
    if (member(j, key))
        fputs(v ? "true" : "false", j->f);
}

void json_null(json_out *j, const char *key)
{
    if (member(j, key))
        fputs("null", j->f);
}

void json_str(json_out *j, const char *key, const char *s)
{
    if (member(j, key))
        json_string(j->f, s ? s : "");
}

void json_nums(json_out *j, const char *key, const double *v, int n, int prec)
{
    json_array_inline(j, key);
    for (int i = 0; i < n; i++)
        json_num_p(j, NULL, v[i], prec);
    json_end(j);
}

void json_camera(json_out *j, const double K[9], const double *dist, double width, double height)
{
    json_num(j, "fx", K[0]);
    json_num(j, "fy", K[4]);
    json_num(j, "skew", K[1]);
    json_num(j, "cx", K[2]);
    json_num(j, "cy", K[5]);
    json_array_inline(j, "K");
    for (int r = 0; r < 3; r++)
        json_nums(j, NULL, K + 3 * r, 3, 10);
    json_end(j);
    if (dist) {
        const double d5[5] = {dist[0], dist[1], 0, 0, 0};
        json_nums(j, "distortion", d5, 5, 8);
    } else {
        json_null(j, "distortion");
    }
    if (width > 0 && height > 0) {
        json_num(j, "width", width);
        json_num(j, "height", height);
    } else {
        json_null(j, "width");
        json_null(j, "height");
    }
}

void json_refined(json_out *j, const ptcal_refine_result *r)
{
    static const char *const pn[PTCAL_P_COUNT] = {"fx", "fy", "skew", "cx", "cy", "k1", "k2"};
    json_object_inline(j, "sigma");
    for (int p = 0; p < PTCAL_P_COUNT; p++)
        json_num_p(j, pn[p], (double)r->sigma[p], 4);
    json_end(j);
    json_num_p(j, "rms_px", (double)r->rms_px, 5);
    json_int(j, "inliers", r->inliers);
    json_int(j, "iterations", r->iterations);
}

void json_linear(json_out *j, const char *method, double fx, double fy, double skew, double cx, double cy)
{
    json_object_inline(j, "linear");
    if (method)
        json_str(j, "method", method);
    json_num(j, "fx", fx);
    json_num(j, "fy", fy);
    json_num(j, "skew", skew);
    json_num(j, "cx", cx);
    json_num(j, "cy", cy);
    json_end(j);
}
