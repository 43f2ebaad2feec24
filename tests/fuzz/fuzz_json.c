/* SPDX-License-Identifier: MIT */
/* libFuzzer: the CLI's JSON writer (host/cli/json.c) driven by the input as
 * a little program: open/close objects and arrays, strings of any bytes as
 * keys and values, doubles of any bit pattern (NaN, Inf, subnormal), ints
 * and booleans.  Invariant: whatever the calls, once every container is
 * closed the text is one valid RFC 8259 document (tests/json_check.h, a
 * validator written apart from the writer). */
#define _GNU_SOURCE /* open_memstream */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json.h"
#include "json_check.h"

/* a string of up to 31 input bytes (NUL ends it early) */
static const char *take_str(const unsigned char **d, size_t *n, char *buf)
{
    size_t len = *n ? (**d & 31) : 0;
    if (*n) {
        (*d)++;
        (*n)--;
    }
    if (len > *n)
        len = *n;
    memcpy(buf, *d, len);
    buf[len] = 0;
    *d += len;
    *n -= len;
    return buf;
}

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    char *text = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&text, &len);
    if (!f)
        return 0;
    json_out j;
    json_begin(&j, f);
    json_object(&j, NULL);
    int depth = 1, in_object[64] = {1};
    char key[32], val[32];
    while (n > 0 && depth > 0) {
        const unsigned op = *d++ % 9;
        n--;
        const char *k = in_object[depth - 1] ? take_str(&d, &n, key) : NULL;
        switch (op) {
        case 0:
        case 1:
            if (depth < 60) {
                if (op == 0)
                    json_object(&j, k);
                else
                    json_array_inline(&j, k);
                in_object[depth++] = op == 0; /* past the writer's depth: left out whole */
            }
            break;
        case 2:
            json_end(&j);
            depth--;
            break;
        case 3: {
            double v = 0;
            memcpy(&v, d, n < sizeof v ? n : sizeof v);
            d += n < sizeof v ? n : sizeof v;
            n -= n < sizeof v ? n : sizeof v;
            json_num_p(&j, k, v, 1 + (int)(v != v ? 0 : (unsigned)(n % 17)));
            break;
        }
        case 4:
            json_str(&j, k, take_str(&d, &n, val));
            break;
        case 5:
            json_int(&j, k, (long long)n * (n & 1 ? -1 : 1));
            break;
        case 6:
            json_bool(&j, k, (int)(n & 1));
            break;
        case 7:
            json_null(&j, k);
            break;
        default: {
            double v[3] = {0, 0, 0};
            memcpy(v, d, n < sizeof v ? n : sizeof v);
            d += n < sizeof v ? n : sizeof v;
            n -= n < sizeof v ? n : sizeof v;
            json_nums(&j, k, v, 3, 12);
            break;
        }
        }
    }
    while (depth-- > 0)
        json_end(&j);
    fclose(f);
    if (!json_check(text, len)) {
        fwrite(text, 1, len, stderr);
        __builtin_trap();
    }
    free(text);
    return 0;
}
