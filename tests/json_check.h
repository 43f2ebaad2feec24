/* SPDX-License-Identifier: MIT */
/*
 * A strict JSON validator for the tests (RFC 8259): one value, optional
 * whitespace around it, UTF-8 text, no trailing bytes.  Written apart from
 * the CLI's writer so that a test checks the writer against the grammar,
 * not against itself.  json_check(s, n) is 1 when s[0..n) is valid JSON.
 */
#ifndef PTCAL_TESTS_JSON_CHECK_H
#define PTCAL_TESTS_JSON_CHECK_H

#include <stddef.h>

typedef struct {
    const unsigned char *p, *end;
    int depth;
} jc_state;

static void jc_ws(jc_state *s)
{
    while (s->p < s->end && (*s->p == ' ' || *s->p == '\t' || *s->p == '\n' || *s->p == '\r'))
        s->p++;
}

static int jc_lit(jc_state *s, const char *w)
{
    for (; *w; w++, s->p++)
        if (s->p >= s->end || *s->p != (unsigned char)*w)
            return 0;
    return 1;
}

static int jc_hex(unsigned char c)
{
    return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}

static int jc_string(jc_state *s)
{
    if (s->p >= s->end || *s->p != '"')
        return 0;
    s->p++;
    while (s->p < s->end) {
        const unsigned c = *s->p;
        if (c == '"') {
            s->p++;
            return 1;
        }
        if (c < 0x20)
            return 0;
        if (c == '\\') {
            if (++s->p >= s->end)
                return 0;
            const unsigned char e = *s->p++;
            if (e == 'u') {
                for (int k = 0; k < 4; k++, s->p++)
                    if (s->p >= s->end || !jc_hex(*s->p))
                        return 0;
            } else if (!(e == '"' || e == '\\' || e == '/' || e == 'b' || e == 'f' || e == 'n' || e == 'r' ||
                         e == 't')) {
                return 0;
            }
            continue;
        }
        if (c < 0x80) {
            s->p++;
            continue;
        }
        /* UTF-8: shortest form, no surrogates, at most U+10FFFF */
        int n;
        unsigned cp, min;
        if (c >= 0xc2 && c <= 0xdf)
            n = 2, cp = c & 0x1f, min = 0x80;
        else if (c >= 0xe0 && c <= 0xef)
            n = 3, cp = c & 0x0f, min = 0x800;
        else if (c >= 0xf0 && c <= 0xf4)
            n = 4, cp = c & 0x07, min = 0x10000;
        else
            return 0;
        if (s->end - s->p < n)
            return 0;
        for (int k = 1; k < n; k++) {
            if ((s->p[k] & 0xc0) != 0x80)
                return 0;
            cp = (cp << 6) | (s->p[k] & 0x3f);
        }
        if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff))
            return 0;
        s->p += n;
    }
    return 0;
}

static int jc_digits(jc_state *s)
{
    const unsigned char *b = s->p;
    while (s->p < s->end && *s->p >= '0' && *s->p <= '9')
        s->p++;
    return s->p > b;
}

static int jc_number(jc_state *s)
{
    if (s->p < s->end && *s->p == '-')
        s->p++;
    if (s->p < s->end && *s->p == '0')
        s->p++;
    else if (!jc_digits(s))
        return 0;
    if (s->p < s->end && *s->p == '.') {
        s->p++;
        if (!jc_digits(s))
            return 0;
    }
    if (s->p < s->end && (*s->p == 'e' || *s->p == 'E')) {
        s->p++;
        if (s->p < s->end && (*s->p == '+' || *s->p == '-'))
            s->p++;
        if (!jc_digits(s))
            return 0;
    }
    return 1;
}

static int jc_value(jc_state *s)
{
    jc_ws(s);
    if (s->p >= s->end || ++s->depth > 64)
        return 0;
    int ok;
    const unsigned char c = *s->p;
    if (c == '{' || c == '[') {
        const unsigned char close = c == '{' ? '}' : ']';
        s->p++;
        jc_ws(s);
        if (s->p < s->end && *s->p == close) {
            s->p++;
            s->depth--;
            return 1;
        }
        for (;;) {
            if (c == '{') {
                jc_ws(s);
                if (!jc_string(s))
                    return 0;
                jc_ws(s);
                if (s->p >= s->end || *s->p++ != ':')
                    return 0;
            }
            if (!jc_value(s))
                return 0;
            jc_ws(s);
            if (s->p >= s->end)
                return 0;
            if (*s->p == ',') {
                s->p++;
                continue;
            }
            if (*s->p++ != close)
                return 0;
            break;
        }
        ok = 1;
    } else if (c == '"') {
        ok = jc_string(s);
    } else if (c == 't') {
        ok = jc_lit(s, "true");
    } else if (c == 'f') {
        ok = jc_lit(s, "false");
    } else if (c == 'n') {
        ok = jc_lit(s, "null");
    } else {
        ok = jc_number(s);
    }
    s->depth--;
    return ok;
}

static int json_check(const char *text, size_t n)
{
    jc_state s = {(const unsigned char *)text, (const unsigned char *)text + n, 0};
    if (!jc_value(&s))
        return 0;
    jc_ws(&s);
    return s.p == s.end;
}

#endif
