/* SPDX-License-Identifier: MIT */
/* The sequence manifest reader: see manifest.h. */
#include "manifest.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "lines.h"

const char *manifest_base_name(const char *p)
{
    const char *s = strrchr(p, '/');
    return s ? s + 1 : p;
}

int manifest_read(const char *dir, manifest *s)
{
    char mp[4096];
    snprintf(mp, sizeof mp, "%s/manifest.txt", dir);
    int notreg;
    FILE *f = open_regular(mp, &notreg);
    if (!f) {
        if (notreg)
            fprintf(stderr, "ptcal: %s: not a regular file (a FIFO, device or directory)\n", mp);
        else
            fprintf(stderr, "ptcal: %s: cannot open: %s\n", mp, strerror(errno));
        return -1;
    }
    char line[1024];
    int lineno = 0, magic = 0, got;
    memset(s, 0, sizeof *s);
    s->has_cmd = 1;
    /* whole lines only (a long comment's tail is never parsed), every
     * number finite and nothing after the ones a key takes */
    while ((got = read_line(f, line, sizeof line, &lineno, mp)) != 0) {
        if (got < 0) {
            fclose(f);
            return -1;
        }
        char *tok[24];
        const int nt = split_tokens(line, tok, 24);
        if (nt == 0)
            continue;
        const char *key = tok[0], *err = NULL;
        if (!strcmp(key, "ptcal-sequence")) {
            magic = 1;
        } else if (!strcmp(key, "frame")) {
            /* frame NAME [pan P tilt T] [gain G bias B] [roll R] [centre X Y Z] [tone G S] */
            double pan = NAN, tilt = NAN;
            if (nt < 2 || nt > 24 || strchr(tok[1], '/') || strlen(tok[1]) > 255)
                err = "expected: frame NAME [pan P tilt T ...]";
            else if (s->n == MAXF)
                err = "too many frames";
            for (int k = 2; !err && k < nt;) {
                static const struct {
                    const char *name;
                    int nv;
                } known[] = {{"pan", 1},  {"tilt", 1},   {"gain", 1}, {"bias", 1},
                             {"roll", 1}, {"centre", 3}, {"tone", 2}};
                int kk = -1;
                for (int q = 0; q < (int)(sizeof known / sizeof known[0]); q++)
                    if (!strcmp(tok[k], known[q].name))
                        kk = q;
                if (kk < 0 || k + known[kk].nv >= nt) {
                    err = "expected: frame NAME [pan P tilt T ...] (an unknown field or a missing value)";
                    break;
                }
                double v[3];
                for (int q = 0; q < known[kk].nv; q++)
                    if (!parse_finite(tok[k + 1 + q], &v[q]))
                        err = "a field's value is not a finite number";
                if (!err && kk == 0)
                    pan = v[0];
                if (!err && kk == 1)
                    tilt = v[0];
                k += 1 + known[kk].nv;
            }
            if (!err) {
                snprintf(s->name[s->n], sizeof s->name[0], "%s", tok[1]);
                snprintf(s->path[s->n], sizeof s->path[0], "%s/%s", dir, tok[1]);
                s->pan[s->n] = pan;
                s->tilt[s->n] = tilt;
                if (!isfinite(pan) || !isfinite(tilt))
                    s->has_cmd = 0;
                s->n++;
            }
        } else if (!strcmp(key, "distortion")) {
            if (nt != 3 || !parse_finite(tok[1], &s->dist[0]) || !parse_finite(tok[2], &s->dist[1]))
                err = "expected: distortion k1 k2 (finite)";
            else
                s->has_dist = 1;
        } else if (!strcmp(key, "K")) {
            int ok = nt == 6;
            for (int q = 0; ok && q < 5; q++)
                ok = parse_finite(tok[1 + q], &s->truth[q]);
            if (!ok)
                err = "expected: K fx fy skew cx cy (finite)";
            else
                s->has_truth = 1;
        }
        if (err) {
            fprintf(stderr, "ptcal: %s:%d: %s\n", mp, lineno, err);
            fclose(f);
            return -1;
        }
    }
    fclose(f);
    if (!magic) {
        fprintf(stderr, "ptcal: %s: not a ptcal sequence manifest (no 'ptcal-sequence' line)\n", mp);
        return -1;
    }
    if (s->n < 2) {
        fprintf(stderr, "ptcal: %s: needs a reference and at least one more frame\n", mp);
        return -1;
    }
    return 0;
}
