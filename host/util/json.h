/* SPDX-License-Identifier: MIT */
/* JSON output helpers of the host tools (header-only). */
#ifndef PTCAL_HOST_JSON_H
#define PTCAL_HOST_JSON_H

#include <stdio.h>

/* s as a JSON string, quotes included (RFC 8259): a path or a file name
 * may hold a quote, a backslash or a control character, any of which
 * printed as it is would make the whole output unparseable.  Bytes from
 * 0x80 up pass through (UTF-8 names stay readable). */
static inline void json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s; s++) {
        const unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            fprintf(f, "\\%c", c);
        else if (c == '\n')
            fputs("\\n", f);
        else if (c == '\t')
            fputs("\\t", f);
        else if (c < 0x20 || c == 0x7f)
            fprintf(f, "\\u%04x", c);
        else
            fputc(c, f);
    }
    fputc('"', f);
}

#endif
