/* SPDX-License-Identifier: MIT */
/*
 * ptcal solve [options] [FILE]
 *
 * Reads homographies (9 numbers a line, row-major, '#' starts a comment;
 * x_i ~ H x_0 in OpenCV pixel coordinates) from FILE or standard input and
 * prints K and per-homography diagnostics as JSON on standard output
 * (--matches: point matches, through matches.c).
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "calflags.h"
#include "cmds.h"
#include "json.h"
#include "lines.h"
#include "opts.h"
#include "refine_host.h"
#include "ptcal/ptcal.h"

#define RAD2DEG (180.0 / 3.14159265358979323846)

static void solve_usage(FILE *f)
{
    fprintf(f, "usage: ptcal solve [options] [FILE]\n"
               "\n"
               "solve: intrinsics from homographies of a camera rotating about its centre.\n"
               "  FILE            one homography per line, 9 numbers row-major ('-' or none: stdin)\n"
               "  --method M      auto (default), hartley, formula, alg1, alg2\n"
               "  --size WxH      image size in pixels (normalisation; default: estimated)\n"
               "  --zero-skew     constrain skew = 0\n"
               "  --square        constrain fx = fy and skew = 0\n"
               "  --pp CX,CY      known principal point\n"
               "  --axes A,B,...  camera axis of each rotation for formula/alg1: x, y, z or auto\n"
               "  --min-angle D   smallest rotation accepted, degrees (default 0.2)\n"
               "  --strict        any bad homography fails the solve (default with 3 or more: the robust solve\n"
               "                  excludes the homographies the others disagree with, and lists them)\n"
               "  --matches       FILE holds point matches instead, \"i x0 y0 xi yi\" a line (frame i >= 1;\n"
               "                  (x0, y0) in the reference, (xi, yi) in frame i): K refined to the\n"
               "                  maximum-likelihood estimate, with 1-sigma and RMS; needs --size\n"
               "  --distortion D  with --matches: none (default), k1 or k1k2\n");
}

/* Parse the homography file.  Returns the count, or -1 after printing an error. */
static int read_homographies(FILE *in, const char *name, double (*h)[9], int cap)
{
    char line[4096];
    int n = 0, lineno = 0, got;
    /* whole lines, no NUL, bounded in length and count (read_line) */
    while ((got = read_line(in, line, sizeof line, &lineno, name)) != 0) {
        if (got < 0)
            return -1;
        char *hash = strchr(line, '#');
        if (hash)
            *hash = '\0';
        char *p = line;
        double v[9];
        int k = 0;
        for (;;) {
            while (*p == ' ' || *p == '\t' || *p == ',' || *p == '\r' || *p == '\n')
                p++;
            if (!*p)
                break;
            if (k == 9) {
                fprintf(stderr, "ptcal: %s:%d: more than 9 numbers\n", name, lineno);
                return -1;
            }
            char *end;
            errno = 0;
            v[k] = strtod(p, &end);
            if (end == p || (*end && !strchr(" \t,\r\n", *end))) {
                int tl = (int)strcspn(p, " \t,\r\n");
                fprintf(stderr, "ptcal: %s:%d: not a number: '%.*s'\n", name, lineno, tl > 20 ? 20 : tl, p);
                return -1;
            }
            if (!isfinite(v[k]) || errno == ERANGE) {
                fprintf(stderr, "ptcal: %s:%d: number out of range or not finite\n", name, lineno);
                return -1;
            }
            k++;
            p = end;
        }
        if (k == 0)
            continue;
        if (k != 9) {
            fprintf(stderr, "ptcal: %s:%d: expected 9 numbers, found %d\n", name, lineno, k);
            return -1;
        }
        if (n == cap) {
            fprintf(stderr, "ptcal: %s:%d: more than %d homographies\n", name, lineno, cap);
            return -1;
        }
        memcpy(h[n++], v, sizeof v);
    }
    if (ferror(in)) {
        fprintf(stderr, "ptcal: %s: read error\n", name);
        return -1;
    }
    if (n == 0) {
        fprintf(stderr, "ptcal: %s: no homographies\n", name);
        return -1;
    }
    return n;
}

static const char *axis_name(ptcal_axis a)
{
    switch (a) {
    case PTCAL_AXIS_X: return "x";
    case PTCAL_AXIS_Y: return "y";
    case PTCAL_AXIS_Z: return "z";
    default: return "auto";
    }
}

static void print_json(const ptcal_result *r, const double (*h)[9], const ptcal_options *o)
{
    json_out j;
    json_begin(&j, stdout);
    json_object(&j, NULL);
    double K[9];
    for (int k = 0; k < 9; k++)
        K[k] = (double)r->K[k];
    /* width and height: the size the solve was normalised by; null when
     * estimated from the homographies (no --size).  No distortion from
     * homographies alone: null. */
    json_camera(&j, K, NULL, o->width, o->height);
    json_str(&j, "method", ptcal_method_name(r->method));
    json_object_inline(&j, "constraints");
    json_bool(&j, "zero_skew", (o->constraints & (PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL)) != 0);
    json_bool(&j, "square_pixels", (o->constraints & PTCAL_SQUARE_PIXEL) != 0);
    json_bool(&j, "known_pp", (o->constraints & PTCAL_KNOWN_PP) != 0);
    json_end(&j);
    json_str(&j, "real", ptcal_real_size() == 4 ? "float" : "double");
    json_num_p(&j, "rms_rotation_error", (double)r->rms_rotation_error, 6);
    json_array_inline(&j, "excluded");
    for (int i = 0; i < r->n; i++)
        if (r->excluded & (1ul << i))
            json_int(&j, NULL, i);
    json_end(&j);
    json_array(&j, "homographies");
    for (int i = 0; i < r->n; i++) {
        const ptcal_motion *m = &r->motion[i];
        const int used = !(r->excluded & (1ul << i));
        json_object_inline(&j, NULL);
        json_int(&j, "index", i);
        json_bool(&j, "used", used);
        if (!used)
            json_str(&j, "reason", ptcal_strerror(m->status));
        json_num_p(&j, "angle_deg", (double)m->angle * RAD2DEG, 8);
        const double ax[3] = {(double)m->axis[0], (double)m->axis[1], (double)m->axis[2]};
        json_nums(&j, "axis", ax, 3, 8);
        json_str(&j, "camera_axis", axis_name(m->camera_axis));
        json_num_p(&j, "rotation_error", (double)m->rotation_error, 6);
        json_nums(&j, "H", h[i], 9, 12);
        json_end(&j);
    }
    json_end(&j);
    json_end(&j);
}

static int parse_axes(const char *s, ptcal_axis *axes, int cap, int *count)
{
    int n = 0;
    const char *p = s;
    while (*p) {
        if (n == cap)
            return 0;
        size_t len = strcspn(p, ",");
        if (len == 1 && (p[0] == 'x' || p[0] == 'X'))
            axes[n] = PTCAL_AXIS_X;
        else if (len == 1 && (p[0] == 'y' || p[0] == 'Y'))
            axes[n] = PTCAL_AXIS_Y;
        else if (len == 1 && (p[0] == 'z' || p[0] == 'Z'))
            axes[n] = PTCAL_AXIS_Z;
        else if (len == 4 && strncmp(p, "auto", 4) == 0)
            axes[n] = PTCAL_AXIS_AUTO;
        else
            return 0;
        n++;
        p += len;
        if (*p == ',')
            p++;
    }
    *count = n;
    return n > 0;
}

/* What the command line asks of ptcal solve. */
typedef struct solve_args {
    ptcal_options o;
    calflags cal;
    ptcal_axis axes[PTCAL_MAX_HOMOGRAPHIES];
    int naxes, matches, strict;
    const char *file; /* NULL or "-": standard input */
} solve_args;

/* One option other than a calibration flag: 0; 1 after --help (printed);
 * 2 after a usage error (printed). */
static int solve_option(solve_args *s, const char *a, const char *val)
{
    ptcal_options *o = &s->o;
    if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
        solve_usage(stdout);
        return 1;
    } else if (!strcmp(a, "--size")) {
        double w, h;
        char x;
        int used = 0;
        if (!val || sscanf(val, "%lf%c%lf%n", &w, &x, &h, &used) != 3 || val[used] || (x != 'x' && x != 'X') ||
            !(w >= 2) || !(h >= 2) || w > 1e6 || h > 1e6) {
            fprintf(stderr, "ptcal: --size: expected WxH, e.g. 640x480\n");
            return 2;
        }
        o->width = (ptcal_real)w;
        o->height = (ptcal_real)h;
    } else if (!strcmp(a, "--matches")) {
        s->matches = 1;
    } else if (!strcmp(a, "--strict")) {
        s->strict = 1;
    } else if (!strcmp(a, "--pp")) {
        double cx, cy;
        char c;
        int used = 0;
        if (!val || sscanf(val, "%lf%c%lf%n", &cx, &c, &cy, &used) != 3 || val[used] || c != ',' || !isfinite(cx) ||
            !isfinite(cy)) {
            fprintf(stderr, "ptcal: --pp: expected CX,CY\n");
            return 2;
        }
        s->cal.constraints |= PTCAL_KNOWN_PP;
        o->cx = (ptcal_real)cx;
        o->cy = (ptcal_real)cy;
    } else if (!strcmp(a, "--axes")) {
        if (!val || !parse_axes(val, s->axes, PTCAL_MAX_HOMOGRAPHIES, &s->naxes)) {
            fprintf(stderr, "ptcal: --axes: expected a comma list of x, y, z, auto\n");
            return 2;
        }
    } else if (!strcmp(a, "--min-angle")) {
        char *end;
        double d = val ? strtod(val, &end) : -1;
        if (!val || end == val || *end || !(d >= 0) || d > 90) {
            fprintf(stderr, "ptcal: --min-angle: expected degrees in [0, 90]\n");
            return 2;
        }
        o->min_angle = (ptcal_real)(d / RAD2DEG);
    }
    return 0;
}

/* The command line into s: 0; -1 after --help; 2 after a usage error
 * (printed). */
static int solve_parse(solve_args *s, int argc, char **argv)
{
    ptcal_options_default(&s->o);
    /* no constraint by default; --distortion only with --matches */
    s->cal = (calflags){s->o.method, s->o.constraints, PTCAL_DISTORTION_NONE, 0};
    static const struct option table[] = {
        {"help", no_argument, NULL, 0},
        {"method", required_argument, NULL, 0},
        {"size", required_argument, NULL, 0},
        {"zero-skew", no_argument, NULL, 0},
        {"square", no_argument, NULL, 0},
        {"matches", no_argument, NULL, 0},
        {"strict", no_argument, NULL, 0},
        {"distortion", required_argument, NULL, 0},
        {"pp", required_argument, NULL, 0},
        {"axes", required_argument, NULL, 0},
        {"min-angle", required_argument, NULL, 0},
        {NULL, 0, NULL, 0},
    };
    cli_opts it;
    cli_opts_init(&it, "solve", argc, argv, table);
    const char *a, *val;
    int got;
    while ((got = cli_opts_next(&it, &a, &val)) > 0) {
        const calflag_result cf = calflags_option(&s->cal, a, val);
        if (cf == CALFLAG_BAD) {
            calflags_complain(a, val);
            return 2;
        }
        const int rc = cf == CALFLAG_OK ? 0 : solve_option(s, a, val);
        if (rc)
            return rc == 1 ? -1 : rc;
    }
    if (got < 0)
        return 2;
    s->o.method = s->cal.method;
    s->o.constraints = s->cal.constraints;
    if (it.npos > 1) {
        fprintf(stderr, "ptcal: solve: more than one input file\n");
        return 2;
    }
    s->file = it.npos ? it.pos[0] : NULL;
    return 0;
}

/* Calibrate from the homographies in `in` and print the JSON: 0, 1 after
 * an error, 2 after a usage error (printed). */
static int solve_homographies(solve_args *s, FILE *in, const char *name)
{
    static double hd[PTCAL_MAX_HOMOGRAPHIES][9];
    static ptcal_real hr[PTCAL_MAX_HOMOGRAPHIES][9];
    const int n = read_homographies(in, name, hd, PTCAL_MAX_HOMOGRAPHIES);
    if (n < 0)
        return 1;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 9; j++)
            hr[i][j] = (ptcal_real)hd[i][j];
    ptcal_options *o = &s->o;
    if (s->naxes) {
        if (s->naxes != n) {
            fprintf(stderr, "ptcal: --axes names %d axes for %d homographies\n", s->naxes, n);
            return 2;
        }
        o->axes = s->axes;
    }
    static ptcal_result r;
    int st = s->strict || n < 3 ? ptcal_calibrate(hr[0], n, o, &r) : ptcal_calibrate_robust(hr[0], n, o, &r);
    if (st != PTCAL_OK) {
        /* name the homography at fault when it is one homography's own error */
        if (st == PTCAL_ERR_NONFINITE || st == PTCAL_ERR_SINGULAR || st == PTCAL_ERR_NOT_ROTATION ||
            st == PTCAL_ERR_STATIONARY) {
            for (int i = 0; i < n; i++) {
                int s1 = ptcal_analyze(hr[i], o, NULL, NULL, NULL);
                if (s1 != PTCAL_OK) {
                    fprintf(stderr, "ptcal: homography %d: %s\n", i + 1, ptcal_strerror(s1));
                    return 1;
                }
            }
        }
        fprintf(stderr, "ptcal: %s\n", ptcal_strerror(st));
        return 1;
    }
    print_json(&r, (const double(*)[9])hd, o);
    return 0;
}

int cmd_solve(int argc, char **argv)
{
    static solve_args s;
    memset(&s, 0, sizeof s);
    int rc = solve_parse(&s, argc, argv);
    if (rc)
        return rc < 0 ? 0 : rc;
    FILE *in = stdin;
    const char *name = "<stdin>";
    if (s.file && strcmp(s.file, "-")) {
        in = fopen(s.file, "r");
        if (!in) {
            fprintf(stderr, "ptcal: cannot open %s: %s\n", s.file, strerror(errno));
            return 1;
        }
        name = s.file;
    }
    if (s.cal.distortion_given && !s.matches) {
        fprintf(stderr, "ptcal: --distortion needs --matches (homographies cannot show the lens)\n");
        rc = 2;
    } else if (s.matches) {
        rc = solve_matches(in, name, &s.o, s.cal.distortion);
    } else {
        rc = solve_homographies(&s, in, name);
    }
    if (in != stdin)
        fclose(in);
    if (rc == 0 && (fflush(stdout) != 0 || ferror(stdout))) {
        fprintf(stderr, "ptcal: write error\n");
        return 1;
    }
    return rc;
}
