/* SPDX-License-Identifier: MIT */
/* Options of ptcal rig and ptcal record: the command line, and --config
 * FILE with one "key value" per line (the long option names without the
 * dashes, '#' comments). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "calflags.h"
#include "numlist.h"
#include "opts.h"
#include "refine_host.h"
#include "lines.h"
#include "rig_common.h"

static void rig_usage(FILE *f, int record)
{
    fprintf(f,
            "usage: ptcal %s --camera SPEC --pan SPEC --tilt SPEC --out %s [options]\n"
            "  --camera sim | harness:SOCKET | v4l2:DEVICE[:WxH] | replay:DIR\n"
            "  --pan/--tilt sim | maestro:PORT:CH[:US_PER_DEG] | pca9685:I2CDEV:ADDR:CH[:US_PER_DEG]\n"
            "               | gpiod:STEP,DIR[,EN[,HOME]][:STEPS_PER_DEG] | replay\n"
            "  --out %s\n"
            "%s"
            "  --pan-deg D, --tilt-deg D   commanded rotations (default 8, 6)\n"
            "  --frames N              frames averaged per pose (default 2)\n"
            "  --settle MS             settle time after a move (default 300, at most 10000)\n"
            "  --deadline MS           the whole routine (default 60000, at most 3600000)\n"
            "  --hfov DEG              nominal horizontal field of view for the seed (default 60)\n"
            "  --one-direction         only +pan and +tilt\n"
            "  --distortion D          lens model of the refinement: none | k1 | k1k2 (default k1k2)\n"
            "  --zero-skew             skew = 0 (the default: what OpenCV and ROS expect)\n"
            "  --free-skew             estimate the skew too\n"
            "  --square                square pixels too (fx = fy)\n"
            "  --method M              the linear start: auto (default), hartley, alg2, formula, alg1\n"
            "                          (formula and alg1 take pan as the camera's y axis, tilt as x)\n"
            "  --track N               patches tracked per pose for the refinement (default by frame size:\n"
            "                          100 up to 320x240, 200 from 640x480; 0: linear K only)\n"
            "  --max-rms PX            gate: largest reprojection RMS (default 0.5)\n"
            "  --config FILE           options from a file, one 'key value' per line\n"
            "  --quiet                 no progress on stderr\n"
            "  simulation truth: --sim-size WxH --sim-K fx,fy,skew,cx,cy --sim-dist k1,k2 --sim-gains pan,tilt\n"
            "                    --sim-fail grab:N | wait | shrink:N   (inject a fault)\n",
            record ? "record" : "rig", record ? "DIR" : "CALIB.yaml",
            record ? "DIR                 the recorded sequence (manifest.txt and PGM frames)"
                   : "FILE                OpenCV FileStorage YAML (camera_matrix, distortion_coefficients, ...)",
            record ? ""
                   : "  --ros FILE              also a ROS camera_info YAML\n"
                     "  --camera-name NAME      its camera_name (default ptcal; letters, digits, _ and /)\n"
                     "  --report FILE.svg       also a calibration report (residuals, coverage, distortion)\n");
}

static int rig_option(rig_cfg *c, int record, int depth, const char *a, const char *v);

/* The options of rig and record; rig's own three last (record's table
 * ends before them). */
static const struct option rig_table[] = {
    {"help", no_argument, NULL, 0},
    {"camera", required_argument, NULL, 0},
    {"pan", required_argument, NULL, 0},
    {"tilt", required_argument, NULL, 0},
    {"out", required_argument, NULL, 0},
    {"config", required_argument, NULL, 0},
    {"pan-deg", required_argument, NULL, 0},
    {"tilt-deg", required_argument, NULL, 0},
    {"frames", required_argument, NULL, 0},
    {"settle", required_argument, NULL, 0},
    {"deadline", required_argument, NULL, 0},
    {"hfov", required_argument, NULL, 0},
    {"distortion", required_argument, NULL, 0},
    {"free-skew", no_argument, NULL, 0},
    {"square", no_argument, NULL, 0},
    {"method", required_argument, NULL, 0},
    {"track", required_argument, NULL, 0},
    {"max-rms", required_argument, NULL, 0},
    {"sim-dist", required_argument, NULL, 0},
    {"one-direction", no_argument, NULL, 0},
    {"quiet", no_argument, NULL, 0},
    {"sim-size", required_argument, NULL, 0},
    {"sim-K", required_argument, NULL, 0},
    {"sim-gains", required_argument, NULL, 0},
    {"sim-fail", required_argument, NULL, 0},
    {"zero-skew", no_argument, NULL, 0},
    {NULL, 0, NULL, 0}, /* record's end */
    {"ros", required_argument, NULL, 0},
    {"camera-name", required_argument, NULL, 0},
    {"report", required_argument, NULL, 0},
    {NULL, 0, NULL, 0},
};

static const struct option *table_of(int record)
{
    static struct option rig[sizeof rig_table / sizeof rig_table[0] - 1];
    if (record)
        return rig_table;
    /* rig: the common part and its own, without record's terminator */
    if (!rig[0].name) {
        int n = 0, skipped = 0;
        for (int i = 0; i < (int)(sizeof rig_table / sizeof rig_table[0]); i++)
            if (rig_table[i].name || skipped++)
                rig[n++] = rig_table[i];
    }
    return rig;
}

/* "FILE:LINE: " while parsing a config file, for the error messages */
static char where[320];
/* a config file's keys and values, which the settings point into (reset
 * by rig_parse) */
static char store[64][2][256];
static int used;

/* --config FILE: "key value" lines become "--key value".  A line is whole
 * or an error (over 1023 bytes, a NUL, a third token, a key or value too
 * long): nothing is cut or split silently. */
static int parse_config(const char *path, rig_cfg *c, int record, int depth)
{
    int notreg;
    FILE *f = open_regular(path, &notreg);
    if (!f) {
        if (notreg)
            fprintf(stderr, "ptcal: --config %s: not a regular file (a FIFO, device or directory)\n", path);
        else
            fprintf(stderr, "ptcal: --config %s: %s\n", path, strerror(errno));
        return 2;
    }
    char line[1024];
    int lineno = 0, rc = 0, got;
    while (!rc && (got = read_line(f, line, sizeof line, &lineno, path)) != 0) {
        if (got < 0) {
            rc = 2;
            break;
        }
        char *tok[2];
        const int n = split_tokens(line, tok, 2);
        if (n == 0)
            continue;
        if (n > 2) {
            fprintf(stderr, "ptcal: %s:%d: expected 'key value', found more after the value\n", path, lineno);
            rc = 2;
            break;
        }
        if (strlen(tok[0]) > 200 || (n == 2 && strlen(tok[1]) >= sizeof store[0][1])) {
            fprintf(stderr, "ptcal: %s:%d: %s longer than %zu bytes\n", path, lineno,
                    n == 2 && strlen(tok[0]) <= 200 ? "value" : "key",
                    n == 2 && strlen(tok[0]) <= 200 ? sizeof store[0][1] - 1 : (size_t)200);
            rc = 2;
            break;
        }
        if (used == 64) {
            fprintf(stderr, "ptcal: %s:%d: too many settings\n", path, lineno);
            rc = 2;
            break;
        }
        const struct option *o = cli_opts_find(table_of(record), tok[0]);
        if (!o || !strcmp(tok[0], "help")) {
            fprintf(stderr, "ptcal: %s:%d: unknown key '%s' (the long options of ptcal %s --help)\n", path, lineno,
                    tok[0], record ? "record" : "rig");
            rc = 2;
            break;
        }
        if ((o->has_arg == required_argument) != (n == 2)) {
            fprintf(stderr, "ptcal: %s:%d: %s %s\n", path, lineno, tok[0], n == 2 ? "takes no value" : "needs a value");
            rc = 2;
            break;
        }
        snprintf(store[used][0], sizeof store[used][0], "--%s", tok[0]);
        snprintf(store[used][1], sizeof store[used][1], "%s", n == 2 ? tok[1] : "");
        used++;
        snprintf(where, sizeof where, "%s:%d: ", path, lineno);
        rc = rig_option(c, record, depth + 1, store[used - 1][0], n == 2 ? store[used - 1][1] : NULL);
        where[0] = 0;
    }
    fclose(f);
    return rc;
}

/* One option (a its full "--name", v its value or NULL): 0, or 2 after
 * printing a usage error; -1 for --help (printed). */
static int rig_option(rig_cfg *c, int record, int depth, const char *a, const char *v)
{
    calflags cal = {c->plan.method, c->plan.constraints, c->plan.distortion, 0};
    const calflag_result cf = calflags_option(&cal, a, v);
    if (cf == CALFLAG_BAD) {
        fprintf(stderr, "ptcal: %s%s: bad value for %s\n", where, record ? "record" : "rig", a);
        return 2;
    }
    if (cf == CALFLAG_OK) {
        c->plan.method = cal.method;
        c->plan.constraints = cal.constraints;
        c->plan.distortion = cal.distortion;
        return 0;
    }
    {
        double d[5] = {0, 0, 0, 0, 0};
        int ok = 1, takes = 1;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            rig_usage(stdout, record);
            return -1;
        } else if (!strcmp(a, "--camera")) {
            c->camera = v;
        } else if (!strcmp(a, "--pan")) {
            c->pan = v;
        } else if (!strcmp(a, "--tilt")) {
            c->tilt = v;
        } else if (!strcmp(a, "--out")) {
            c->out = v;
        } else if (!strcmp(a, "--ros") && !record) {
            c->ros = v;
        } else if (!strcmp(a, "--camera-name") && !record) {
            /* ROS's camera_info_manager compares it with the node's name;
             * the characters ROS names allow, so the YAML needs no quoting */
            ok = v && *v && strlen(v) < 64;
            for (const char *q = v; ok && *q; q++)
                ok = (*q >= 'a' && *q <= 'z') || (*q >= 'A' && *q <= 'Z') || (*q >= '0' && *q <= '9') || *q == '_' ||
                     *q == '/';
            c->camera_name = v;
        } else if (!strcmp(a, "--report") && !record) {
            c->report = v;
        } else if (!strcmp(a, "--config")) {
            if (!v || depth > 0) {
                fprintf(stderr, "ptcal: --config: expected a file (and no nesting)\n");
                return 2;
            }
            int rc = parse_config(v, c, record, depth);
            if (rc)
                return rc;
        } else if (!strcmp(a, "--pan-deg")) {
            ok = parse_doubles(v, d, 1);
            c->plan.pan_deg = (ptcal_real)d[0];
        } else if (!strcmp(a, "--tilt-deg")) {
            ok = parse_doubles(v, d, 1);
            c->plan.tilt_deg = (ptcal_real)d[0];
        } else if (!strcmp(a, "--frames")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 1 && d[0] <= 16 && d[0] == floor(d[0]);
            if (ok) /* cast only what was validated (a float-to-int cast out of range is UB) */
                c->plan.frames_per_pose = (int)d[0];
        } else if (!strcmp(a, "--settle")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 0 && d[0] <= 10000;
            if (ok)
                c->plan.settle_ms = (int)d[0];
        } else if (!strcmp(a, "--deadline")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 0 && d[0] <= 3600000;
            if (ok)
                c->plan.deadline_ms = (long)d[0];
        } else if (!strcmp(a, "--hfov")) {
            ok = parse_doubles(v, d, 1);
            c->plan.nominal_hfov_deg = (ptcal_real)d[0];
        } else if (!strcmp(a, "--track")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 0 && d[0] <= PTCAL_RIG_MAX_TRACK;
            c->plan.track_points = ok ? (int)d[0] : 0;
        } else if (!strcmp(a, "--max-rms")) {
            ok = parse_doubles(v, d, 1) && d[0] > 0 && d[0] < 1000;
            c->plan.max_rms_px = (ptcal_real)d[0];
        } else if (!strcmp(a, "--sim-dist")) {
            ok = parse_doubles(v, d, 2) && d[0] > -1 && d[0] < 1 && d[1] > -1 && d[1] < 1;
            c->sim.k1 = d[0];
            c->sim.k2 = d[1];
        } else if (!strcmp(a, "--one-direction")) {
            c->plan.both_directions = 0;
            takes = 0;
        } else if (!strcmp(a, "--quiet")) {
            c->quiet = 1;
            takes = 0;
        } else if (!strcmp(a, "--sim-size")) {
            int nread = 0;
            ok = v && sscanf(v, "%dx%d%n", &c->sim.w, &c->sim.h, &nread) == 2 && !v[nread] && c->sim.w >= 32 &&
                 c->sim.h >= 32 && c->sim.w <= 4096 && c->sim.h <= 4096;
        } else if (!strcmp(a, "--sim-K")) {
            ok = parse_doubles(v, c->sim.k, 5) && c->sim.k[0] > 0 && c->sim.k[1] > 0;
        } else if (!strcmp(a, "--sim-gains")) {
            ok = parse_doubles(v, d, 2);
            c->sim.pan_gain = d[0];
            c->sim.tilt_gain = d[1];
        } else if (!strcmp(a, "--sim-fail")) {
            if (v && !strcmp(v, "wait")) {
                c->sim.wait_fail = 1;
            } else if (v && sscanf(v, "shrink:%d", &c->sim.shrink_at) == 1 && c->sim.shrink_at > 0) {
                /* from grab N on the camera delivers 16 x 16 frames */
            } else if (v && sscanf(v, "grab:%d", &c->sim.grab_fail_at) == 1 && c->sim.grab_fail_at > 0) {
                c->sim.grab_fail_status = PTCAL_ERR_NO_DEVICE;
            } else {
                ok = 0;
            }
        } else {
            fprintf(stderr, "ptcal: %s%s: unknown option '%s' (see ptcal %s --help)\n", where,
                    record ? "record" : "rig", a, record ? "record" : "rig");
            return 2;
        }
        if (takes && (!v || !*v))
            ok = 0;
        if (!ok) {
            fprintf(stderr, "ptcal: %s%s: bad value for %s\n", where, record ? "record" : "rig", a);
            return 2;
        }
    }
    return 0;
}

/* The command line: 0, 2 after a usage error, -1 for --help. */
static int parse_args(int argc, char **argv, rig_cfg *c, int record)
{
    cli_opts it;
    cli_opts_init(&it, record ? "record" : "rig", argc, argv, table_of(record));
    const char *a, *v;
    int got;
    while ((got = cli_opts_next(&it, &a, &v)) > 0) {
        const int rc = rig_option(c, record, 0, a, v);
        if (rc)
            return rc;
    }
    if (got < 0)
        return 2;
    if (it.npos) {
        fprintf(stderr, "ptcal: %s: unexpected argument '%s' (see ptcal %s --help)\n", record ? "record" : "rig",
                it.pos[0], record ? "record" : "rig");
        return 2;
    }
    return 0;
}

volatile sig_atomic_t rig_cancel;

int rig_progress(void *user, int step, int total, const char *what)
{
    static int last;
    if (!*(int *)user && step != last)
        fprintf(stderr, "ptcal: [%d/%d] %s\n", step, total, what);
    last = step;
    return rig_cancel != 0; /* SIGINT or SIGTERM: home, stop, leave the files */
}

int rig_parse(int argc, char **argv, rig_cfg *c, int record)
{
    memset(c, 0, sizeof *c);
    used = 0;
    where[0] = 0;
    ptcal_rig_plan_default(&c->plan);
    simrig_default(&c->sim);
    c->camera_name = "ptcal";
    const int rc = parse_args(argc, argv, c, record);
    if (rc)
        return rc < 0 ? -1 : rc;
    if (!c->camera || !c->pan || !c->tilt || !c->out) {
        fprintf(stderr, "ptcal: %s: --camera, --pan, --tilt and --out are required (see ptcal %s --help)\n",
                record ? "record" : "rig", record ? "record" : "rig");
        return 2;
    }
    return 0;
}
