/* SPDX-License-Identifier: MIT */
/*
 * ptcal record: drive the startup routine's plan on a real (or emulated)
 * rig and save the frames as a recorded sequence, for `ptcal frames DIR` or
 * for replaying the routine itself with --camera replay:DIR --pan replay
 * --tilt replay.  The capture itself is the core's session
 * (ptcal_rig_begin / home / capture / end): the routine's own steps.
 */
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "atomic.h"
#include "cmds.h"
#include "pgm.h"
#include "rig_common.h"
#include "json.h"

/* Remove a staged or replaced sequence directory: the files record writes
 * (no recursion, nothing else: a directory that holds more is left). */
static void remove_sequence(const char *dir)
{
    char path[4400];
    snprintf(path, sizeof path, "%s/manifest.txt", dir);
    unlink(path);
    snprintf(path, sizeof path, "%s/ref.pgm", dir);
    unlink(path);
    for (int i = 1; i < 100; i++) {
        snprintf(path, sizeof path, "%s/frame%02d.pgm", dir, i);
        unlink(path);
    }
    rmdir(dir);
}

/* ptcal record: the plan's poses, each averaged, as a recorded sequence.
 * Everything goes into a new directory beside DIR (mkdtemp: ours alone, so
 * nothing planted there can redirect a write); only when every frame and
 * the manifest are written is it renamed to DIR, the previous DIR (if any)
 * moved aside first and removed after.  On any failure DIR is as it was. */
int cmd_record(int argc, char **argv)
{
    static rig_cfg c;
    static backends b;
    int rc = rig_setup(argc, argv, &c, &b, 1);
    if (rc)
        return rc < 0 ? 0 : rc;
    rc = 1;
    {
        /* no directory on the way to DIR reached through another user's
         * link (the writer's rule, atomic.h), checked before the run */
        const char *const paths[1] = {c.out}, *const labels[1] = {"--out"};
        char err[PATH_MAX + 256];
        if (atomic_check(1, paths, labels, err, sizeof err) != 0) {
            fprintf(stderr, "ptcal: record: %s; nothing written\n", err);
            close_backends(&b);
            return 1;
        }
    }
    ptcal_rig_session ses;
    ptcal_status st = ptcal_rig_begin(&ses, &b.rig, &c.plan);
    void *sum = NULL;
    unsigned char *avg = NULL;
    FILE *m = NULL;
    char path[4400], stage[4200] = "", old[4200] = "";
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: record: camera: %s\n", ptcal_strerror(st));
        goto out;
    }
    const int w = ses.width, h = ses.height;
    const size_t ssize = ptcal_rig_capture_size(w, h);
    if (snprintf(stage, sizeof stage, "%s.tmp.XXXXXX", c.out) >= (int)sizeof stage || !mkdtemp(stage)) {
        fprintf(stderr, "ptcal: record: cannot create a directory beside %s: %s\n", c.out, strerror(errno));
        stage[0] = 0;
        goto out;
    }
    sum = malloc(ssize);
    avg = malloc((size_t)w * h);
    snprintf(path, sizeof path, "%s/manifest.txt", stage);
    m = fopen(path, "wx");
    if (!sum || !avg || !m) {
        fprintf(stderr, "ptcal: record: cannot write %s\n", path);
        goto out;
    }
    fprintf(m, "ptcal-sequence 1\n# recorded by ptcal record (camera %s, pan %s, tilt %s)\nsize %d %d\n", c.camera,
            c.pan, c.tilt, w, h);
    const double P = c.plan.pan_deg, T = c.plan.tilt_deg;
    const double poses[5][2] = {{0, 0}, {P, 0}, {0, T}, {-P, 0}, {0, -T}};
    const int np = c.plan.both_directions ? 5 : 3;
    if ((st = ptcal_rig_home(&ses)) != PTCAL_OK)
        goto dev;
    for (int i = 0; i < np; i++) {
        if (!c.quiet)
            fprintf(stderr, "ptcal: [%d/%d] pose pan %g tilt %g\n", i + 1, np, poses[i][0], poses[i][1]);
        if ((st = ptcal_rig_capture(&ses, (ptcal_real)poses[i][0], (ptcal_real)poses[i][1], sum, ssize, avg)) !=
            PTCAL_OK)
            goto dev;
        char name[64];
        snprintf(name, sizeof name, i == 0 ? "ref.pgm" : "frame%02d.pgm", i);
        snprintf(path, sizeof path, "%s/%s", stage, name);
        if (pgm_write(path, avg, w, h, w) != 0) {
            fprintf(stderr, "ptcal: record: cannot write %s: %s\n", path, strerror(errno));
            goto out;
        }
        fprintf(m, "frame %s pan %.9g tilt %.9g\n", name, poses[i][0], poses[i][1]);
    }
    if ((st = ptcal_rig_home(&ses)) != PTCAL_OK)
        goto dev;
    const int mfail = fflush(m) != 0 || fsync(fileno(m)) != 0;
    if (fclose(m) != 0 || mfail) {
        m = NULL;
        fprintf(stderr, "ptcal: record: cannot write the manifest\n");
        goto out;
    }
    m = NULL;
    /* the directory as the umask has it (mkdtemp made it 0700) */
    const mode_t um = umask(0);
    umask(um);
    chmod(stage, 0777 & ~um);
    /* swap it in: the previous sequence aside, the new one in, the old out */
    struct stat sb;
    if (lstat(c.out, &sb) == 0) {
        if (!S_ISDIR(sb.st_mode)) {
            fprintf(stderr, "ptcal: record: %s exists and is not a directory\n", c.out);
            goto out;
        }
        if (snprintf(old, sizeof old, "%s.old.XXXXXX", c.out) >= (int)sizeof old || !mkdtemp(old) ||
            rename(c.out, old) != 0) {
            fprintf(stderr, "ptcal: record: cannot replace %s: %s\n", c.out, strerror(errno));
            if (old[0])
                rmdir(old);
            old[0] = 0;
            goto out;
        }
    }
    if (rename(stage, c.out) != 0) {
        fprintf(stderr, "ptcal: record: cannot write %s: %s\n", c.out, strerror(errno));
        if (old[0] && rename(old, c.out) == 0)
            old[0] = 0;
        goto out;
    }
    stage[0] = 0;
    if (old[0]) {
        remove_sequence(old);
        old[0] = 0;
    }
    json_out j;
    json_begin(&j, stdout);
    json_object_inline(&j, NULL);
    json_str(&j, "recorded", c.out);
    json_int(&j, "frames", np);
    json_int(&j, "width", w);
    json_int(&j, "height", h);
    json_end(&j);
    rc = 0;
    goto out;
dev:
    fprintf(stderr, "ptcal: record: %s\n", ptcal_strerror(st));
out:
    if (m)
        fclose(m);
    if (stage[0])
        remove_sequence(stage);
    ptcal_rig_end(&ses);
    free(sum);
    free(avg);
    close_backends(&b);
    return rc;
}
