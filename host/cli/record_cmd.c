/*
 * ptcal record: drive the startup routine's plan on a real (or emulated)
 * rig and save the frames as a recorded sequence, for `ptcal frames DIR` or
 * for replaying the routine itself with --camera replay:DIR --pan replay
 * --tilt replay.  The capture itself is the core's session
 * (ptcal_rig_begin / home / capture / end): the routine's own steps.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cmds.h"
#include "pgm.h"
#include "rig_common.h"

/* ptcal record: the plan's poses, each averaged, as a recorded sequence. */
int cmd_record(int argc, char **argv)
{
    static rig_cfg c;
    static backends b;
    int rc = rig_setup(argc, argv, &c, &b, 1);
    if (rc)
        return rc < 0 ? 0 : rc;
    rc = 1;
    ptcal_rig_session ses;
    ptcal_status st = ptcal_rig_begin(&ses, &b.rig, &c.plan);
    void *sum = NULL;
    unsigned char *avg = NULL;
    FILE *m = NULL;
    char path[4400];
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: record: camera: %s\n", ptcal_strerror(st));
        goto out;
    }
    const int w = ses.width, h = ses.height;
    const size_t ssize = ptcal_rig_capture_size(w, h);
    if (mkdir(c.out, 0777) != 0 && errno != EEXIST) {
        fprintf(stderr, "ptcal: record: cannot create %s: %s\n", c.out, strerror(errno));
        goto out;
    }
    sum = malloc(ssize);
    avg = malloc((size_t)w * h);
    snprintf(path, sizeof path, "%s/manifest.txt.tmp", c.out);
    m = fopen(path, "w");
    if (!sum || !avg || !m) {
        fprintf(stderr, "ptcal: record: cannot write %s\n", path);
        goto out;
    }
    fprintf(m, "ptcal-sequence 1\n# recorded by ptcal record (camera %s, pan %s, tilt %s)\nsize %d %d\n",
            c.camera, c.pan, c.tilt, w, h);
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
        snprintf(path, sizeof path, "%s/%s", c.out, name);
        if (pgm_write(path, avg, w, h, w) != 0) {
            fprintf(stderr, "ptcal: record: cannot write %s: %s\n", path, strerror(errno));
            goto out;
        }
        fprintf(m, "frame %s pan %.9g tilt %.9g\n", name, poses[i][0], poses[i][1]);
    }
    if ((st = ptcal_rig_home(&ses)) != PTCAL_OK)
        goto dev;
    if (fclose(m) != 0) {
        m = NULL;
        fprintf(stderr, "ptcal: record: cannot write the manifest\n");
        goto out;
    }
    m = NULL;
    {
        char from[4400], to[4400];
        snprintf(from, sizeof from, "%s/manifest.txt.tmp", c.out);
        snprintf(to, sizeof to, "%s/manifest.txt", c.out);
        if (rename(from, to) != 0) {
            fprintf(stderr, "ptcal: record: cannot write %s: %s\n", to, strerror(errno));
            goto out;
        }
    }
    printf("{\"recorded\": \"%s\", \"frames\": %d, \"width\": %d, \"height\": %d}\n", c.out, np, w, h);
    rc = 0;
    goto out;
dev:
    fprintf(stderr, "ptcal: record: %s\n", ptcal_strerror(st));
out:
    if (m) {
        fclose(m);
        snprintf(path, sizeof path, "%s/manifest.txt.tmp", c.out);
        remove(path);
    }
    ptcal_rig_end(&ses);
    free(sum);
    free(avg);
    close_backends(&b);
    return rc;
}
