/* SPDX-License-Identifier: MIT */
/* libFuzzer: `ptcal solve` as a whole (host/cli/solve_cmd.c and
 * matches.c): the first input byte picks the options (the method,
 * constraints, --strict, --size; built with -DFUZZ_MATCHES: --matches with
 * a lens model, the refinement's slow path, as its own harness), the rest
 * is the input file, read from stdin.  Invariants: exit
 * 0 prints exactly one valid JSON document (tests/json_check.h) whose K
 * (the "fx", "fy" members) is finite and positive; any other exit prints
 * nothing on stdout. */
#define _GNU_SOURCE /* fmemopen, open_memstream */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cmds.h"
#include "json_check.h"

static double member(const char *text, const char *key)
{
    const char *p = strstr(text, key);
    return p ? strtod(p + strlen(key), NULL) : NAN;
}

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    if (n < 1)
        return 0;
    static const char *const methods[8] = {"auto", "hartley", "formula", "alg1", "alg2", "auto", "hartley", "alg2"};
    static const char *const dist[4] = {"none", "k1", "k1k2", "none"};
    const unsigned o = d[0];
    char *argv[16];
    int argc = 0;
    argv[argc++] = "solve";
    argv[argc++] = "--method";
    argv[argc++] = (char *)methods[o & 7];
    if (o & 8)
        argv[argc++] = "--zero-skew";
    if (o & 16)
        argv[argc++] = "--square";
    if (o & 32)
        argv[argc++] = "--strict";
#ifdef FUZZ_MATCHES
    const int matches = 1;
#else
    const int matches = 0;
#endif
    if (matches || (o & 128)) {
        argv[argc++] = "--size";
        argv[argc++] = "640x480";
    }
    if (matches) {
        argv[argc++] = "--matches";
        argv[argc++] = "--distortion";
        argv[argc++] = (char *)dist[(o >> 3) & 3];
    }
    argv[argc] = NULL;

    FILE *in = fmemopen((void *)(d + 1), n - 1 ? n - 1 : 1, "r");
    char *text = NULL;
    size_t len = 0;
    FILE *out = open_memstream(&text, &len);
    if (!in || !out) {
        if (in)
            fclose(in);
        if (out)
            fclose(out);
        return 0;
    }
    FILE *keep_in = stdin, *keep_out = stdout, *keep_err = stderr;
    FILE *null = fopen("/dev/null", "w");
    stdin = in;
    stdout = out;
    if (null)
        stderr = null;
    const int rc = cmd_solve(argc, argv);
    stdin = keep_in;
    stdout = keep_out;
    stderr = keep_err;
    if (null)
        fclose(null);
    fclose(in);
    fclose(out);
    if (rc == 0) {
        if (!json_check(text, len))
            __builtin_trap();
        const double fx = member(text, "\"fx\": "), fy = member(text, "\"fy\": ");
        if (!(fx > 0) || !(fy > 0) || !isfinite(fx) || !isfinite(fy))
            __builtin_trap();
    } else if (len != 0 || (rc != 1 && rc != 2)) {
        __builtin_trap();
    }
    free(text);
    return 0;
}
