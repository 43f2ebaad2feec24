/* SPDX-License-Identifier: MIT */
/* libFuzzer: the sequence manifest reader (host/io/manifest.c) that
 * ptcal frames and the replay rig share, on the input as DIR/manifest.txt.
 * Invariants: success means at least two frames, at most MAXF, each named
 * without a '/' and with its path inside DIR, every commanded pose and
 * truth finite (a missing pose is NaN for both and clears has_cmd). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "manifest.h"

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    static char dir[64], path[96];
    if (!dir[0]) {
        snprintf(dir, sizeof dir, "/tmp/ptcal-fuzz-manifest-%ld", (long)getpid());
        snprintf(path, sizeof path, "%s/manifest.txt", dir);
        char cmd[128];
        snprintf(cmd, sizeof cmd, "mkdir -p %s", dir);
        if (system(cmd) != 0)
            return 0;
    }
    FILE *f = fopen(path, "wb");
    if (!f)
        return 0;
    fwrite(d, 1, n, f);
    fclose(f);
    static manifest m;
    FILE *keep = stderr, *null = fopen("/dev/null", "w");
    if (null)
        stderr = null;
    const int rc = manifest_read(dir, &m);
    stderr = keep;
    if (null)
        fclose(null);
    if (rc != 0) {
        if (rc != -1)
            __builtin_trap();
        return 0;
    }
    if (m.n < 2 || m.n > MAXF)
        __builtin_trap();
    int cmd = 1;
    for (int i = 0; i < m.n; i++) {
        if (strchr(m.name[i], '/') || strncmp(m.path[i], dir, strlen(dir)) != 0 || !m.name[i][0])
            __builtin_trap();
        if (isfinite(m.pan[i]) != isfinite(m.tilt[i]) && (isinf(m.pan[i]) || isinf(m.tilt[i])))
            __builtin_trap();
        cmd &= isfinite(m.pan[i]) && isfinite(m.tilt[i]);
    }
    if (m.has_cmd != cmd)
        __builtin_trap();
    for (int k = 0; m.has_truth && k < 5; k++)
        if (!isfinite(m.truth[k]))
            __builtin_trap();
    if (m.has_dist && (!isfinite(m.dist[0]) || !isfinite(m.dist[1])))
        __builtin_trap();
    return 0;
}
