/* SPDX-License-Identifier: MIT */
/* libFuzzer: the options of `ptcal rig` and `ptcal record` (host/cli/opts.c
 * over getopt_long, rig_opts.c) and a --config file.  The input is split at
 * the first 0xff byte: before it, NUL-separated argument words; after it,
 * the config file's bytes (given as --config when the first word asks for
 * it).  Invariants: the status is 0, 2 or -1 (help); on 0 the devices and
 * the output are set and every bounded setting is within its bounds. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "rig_common.h"

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    static char cfgpath[64];
    if (!cfgpath[0])
        snprintf(cfgpath, sizeof cfgpath, "/tmp/ptcal-fuzz-options-%ld.conf", (long)getpid());
    const unsigned char *split = memchr(d, 0xff, n);
    const size_t na = split ? (size_t)(split - d) : n;
    FILE *cf = fopen(cfgpath, "wb");
    if (!cf)
        return 0;
    if (split)
        fwrite(split + 1, 1, n - na - 1, cf);
    fclose(cf);
    char *words = malloc(na + 1);
    if (!words)
        return 0;
    memcpy(words, d, na);
    words[na] = 0;
    char *argv[40];
    int argc = 0;
    const int record = na > 0 && (d[0] & 1);
    argv[argc++] = record ? "record" : "rig";
    for (size_t i = 0; i < na && argc < 36;) {
        argv[argc++] = words + i;
        i += strlen(words + i) + 1;
    }
    if (split && argc < 36) {
        argv[argc++] = "--config";
        argv[argc++] = cfgpath;
    }
    argv[argc] = NULL;
    static rig_cfg c;
    FILE *keep_err = stderr, *keep_out = stdout, *null = fopen("/dev/null", "w");
    if (null)
        stderr = stdout = null;
    const int rc = rig_parse(argc, argv, &c, record);
    stderr = keep_err;
    stdout = keep_out;
    if (null)
        fclose(null);
    if (rc != 0 && rc != 2 && rc != -1)
        __builtin_trap();
    if (rc == 0) {
        const ptcal_rig_plan *p = &c.plan;
        if (!c.camera || !c.pan || !c.tilt || !c.out)
            __builtin_trap();
        if (p->settle_ms < 0 || p->settle_ms > 10000 || p->deadline_ms < 0 || p->deadline_ms > 3600000 ||
            p->frames_per_pose < 1 || p->frames_per_pose > 16 ||
            (p->track_points < 0 && p->track_points != PTCAL_RIG_TRACK_AUTO) ||
            p->track_points > PTCAL_RIG_MAX_TRACK || !(p->max_rms_px > 0) || p->max_rms_px >= 1000)
            __builtin_trap();
        if (c.sim.w < 32 || c.sim.h < 32 || c.sim.w > 4096 || c.sim.h > 4096)
            __builtin_trap();
    }
    free(words);
    return 0;
}
