/*
 * ptcal rig: run the startup calibration routine on a camera and two axes
 * and write the calibration file (OpenCV FileStorage YAML; ROS camera_info
 * YAML with --ros) atomically.  When the gate fails, or anything fails, the
 * previous files stay as they were and the exit status is non-zero.
 *
 * ptcal record: drive the same plan on a real (or emulated) rig and save the
 * frames as a recorded sequence, for `ptcal frames DIR` or for replaying the
 * routine itself with --camera replay:DIR --pan replay --tilt replay.
 *
 * Backends (all behind the core's ops tables):
 *   camera  sim | harness:SOCKET | v4l2:DEVICE[:WxH] | replay:DIR
 *   axes    sim | maestro:PORT:CHANNEL[:US_PER_DEG] | pca9685:I2CDEV:ADDR:CHANNEL[:US_PER_DEG]
 *           | gpiod:STEP,DIR[,ENABLE[,HOME]][:STEPS_PER_DEG] | replay
 * "sim" (a simulated rig, host/sim/simrig.h; --sim-* set its truth) and
 * "replay" go together for all three.  Options may also come from a file:
 * --config FILE with one "key value" per line (the long option names without
 * the dashes, '#' comments).
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "calfile.h"
#include "cmds.h"
#include "harness_cam.h"
#include "maestro.h"
#include "numlist.h"
#include "pca9685.h"
#include "pgm.h"
#include "ptcal/ptcal.h"
#include "simrig.h"
#include "stepper.h"
#include "v4l2cam.h"

typedef struct rig_cfg {
    const char *camera, *pan, *tilt, *out, *ros;
    ptcal_rig_plan plan;
    int quiet;
    simrig sim;
} rig_cfg;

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
            "  --settle MS             settle time after a move (default 300)\n"
            "  --deadline MS           the whole routine (default 60000)\n"
            "  --hfov DEG              nominal horizontal field of view for the seed (default 60)\n"
            "  --one-direction         only +pan and +tilt\n"
            "  --config FILE           options from a file, one 'key value' per line\n"
            "  --quiet                 no progress on stderr\n"
            "  simulation truth: --sim-size WxH --sim-K fx,fy,skew,cx,cy --sim-gains pan,tilt\n"
            "                    --sim-fail grab:N | wait   (inject a fault)\n",
            record ? "record" : "rig", record ? "DIR" : "CALIB.yaml",
            record ? "DIR                 the recorded sequence (manifest.txt and PGM frames)"
                   : "FILE                OpenCV FileStorage YAML (camera_matrix, distortion_coefficients, ...)",
            record ? "" : "  --ros FILE              also a ROS camera_info YAML\n");
}

static int parse_args(int argc, char **argv, rig_cfg *c, int record, int depth);

/* "FILE:LINE: " while parsing a config file, for the error messages */
static char where[320];

/* --config FILE: "key value" lines become "--key value" */
static int parse_config(const char *path, rig_cfg *c, int record, int depth)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "ptcal: --config %s: %s\n", path, strerror(errno));
        return 2;
    }
    static char store[64][2][256];
    static int used = 0;
    char line[600];
    int lineno = 0, rc = 0;
    while (!rc && fgets(line, sizeof line, f)) {
        lineno++;
        char *h = strchr(line, '#');
        if (h)
            *h = 0;
        char key[200], val[256];
        int n = sscanf(line, "%199s %255s", key, val);
        if (n < 1)
            continue;
        if (used == 64) {
            fprintf(stderr, "ptcal: %s:%d: too many settings\n", path, lineno);
            rc = 2;
            break;
        }
        snprintf(store[used][0], sizeof store[used][0], "--%s", key);
        snprintf(store[used][1], sizeof store[used][1], "%s", n == 2 ? val : "");
        char *args[2] = {store[used][0], store[used][1]};
        used++;
        snprintf(where, sizeof where, "%s:%d: ", path, lineno);
        rc = parse_args(n == 2 ? 2 : 1, args, c, record, depth + 1);
        where[0] = 0;
    }
    fclose(f);
    return rc;
}

/* 0, or 2 after printing a usage error; -1 for --help (printed) */
static int parse_args(int argc, char **argv, rig_cfg *c, int record, int depth)
{
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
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
            ok = parse_doubles(v, d, 1) && d[0] >= 1 && d[0] <= 16;
            c->plan.frames_per_pose = (int)d[0];
        } else if (!strcmp(a, "--settle")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 0 && d[0] <= 60000;
            c->plan.settle_ms = (int)d[0];
        } else if (!strcmp(a, "--deadline")) {
            ok = parse_doubles(v, d, 1) && d[0] >= 0;
            c->plan.deadline_ms = (long)d[0];
        } else if (!strcmp(a, "--hfov")) {
            ok = parse_doubles(v, d, 1);
            c->plan.nominal_hfov_deg = (ptcal_real)d[0];
        } else if (!strcmp(a, "--one-direction")) {
            c->plan.both_directions = 0;
            takes = 0;
        } else if (!strcmp(a, "--quiet")) {
            c->quiet = 1;
            takes = 0;
        } else if (!strcmp(a, "--sim-size")) {
            ok = v && sscanf(v, "%dx%d", &c->sim.w, &c->sim.h) == 2 && c->sim.w >= 32 && c->sim.h >= 32 &&
                 c->sim.w <= 4096 && c->sim.h <= 4096;
        } else if (!strcmp(a, "--sim-K")) {
            ok = parse_doubles(v, c->sim.k, 5) && c->sim.k[0] > 0 && c->sim.k[1] > 0;
        } else if (!strcmp(a, "--sim-gains")) {
            ok = parse_doubles(v, d, 2);
            c->sim.pan_gain = d[0];
            c->sim.tilt_gain = d[1];
        } else if (!strcmp(a, "--sim-fail")) {
            if (v && !strcmp(v, "wait")) {
                c->sim.wait_fail = 1;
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
        i += takes;
    }
    return 0;
}

/* ---- time ---- */

static long mono_ms(void *ctx)
{
    (void)ctx;
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)t.tv_sec * 1000 + t.tv_nsec / 1000000;
}

static void sleep_ms(void *ctx, int ms)
{
    (void)ctx;
    struct timespec t = {ms / 1000, (long)(ms % 1000) * 1000000L};
    while (nanosleep(&t, &t) != 0 && errno == EINTR) {
    }
}

/* ---- replay: a recorded sequence served by the commanded pose ---- */

#define REPLAY_MAX 16
typedef struct replay {
    int n;
    double pan[REPLAY_MAX], tilt[REPLAY_MAX];
    pgm_image img[REPLAY_MAX];
    double pan_cmd, tilt_cmd;
} replay;

static int replay_load(replay *r, const char *dir)
{
    char mp[4096], line[1024];
    snprintf(mp, sizeof mp, "%s/manifest.txt", dir);
    FILE *f = fopen(mp, "r");
    if (!f)
        return PTCAL_ERR_NO_DEVICE;
    r->n = 0;
    int st = PTCAL_OK;
    while (st == PTCAL_OK && fgets(line, sizeof line, f)) {
        char name[256];
        double p, t;
        if (sscanf(line, "frame %255s pan %lf tilt %lf", name, &p, &t) != 3)
            continue;
        if (r->n == REPLAY_MAX || strchr(name, '/')) {
            st = PTCAL_ERR_DEVICE;
            break;
        }
        char path[4400], err[200];
        snprintf(path, sizeof path, "%s/%s", dir, name);
        if (pgm_read(path, &r->img[r->n], err, sizeof err) != 0) {
            st = PTCAL_ERR_DEVICE;
            break;
        }
        r->pan[r->n] = p;
        r->tilt[r->n] = t;
        r->n++;
    }
    fclose(f);
    return st == PTCAL_OK && r->n == 0 ? PTCAL_ERR_DEVICE : st;
}

static int rp_start(void *ctx, int *w, int *h)
{
    replay *r = ctx;
    *w = r->img[0].width;
    *h = r->img[0].height;
    return PTCAL_OK;
}

static int rp_grab(void *ctx, ptcal_image *f, int timeout_ms)
{
    (void)timeout_ms;
    replay *r = ctx;
    for (int i = 0; i < r->n; i++)
        if (fabs(r->pan[i] - r->pan_cmd) < 1e-6 && fabs(r->tilt[i] - r->tilt_cmd) < 1e-6) {
            f->width = r->img[i].width;
            f->height = r->img[i].height;
            f->stride = r->img[i].width;
            f->data = r->img[i].gray8;
            return PTCAL_OK;
        }
    return PTCAL_ERR_DEVICE; /* no frame recorded at this pose */
}

static int rp_stop(void *ctx)
{
    (void)ctx;
    return PTCAL_OK;
}

static int rp_pan(void *ctx, ptcal_real d)
{
    ((replay *)ctx)->pan_cmd = (double)d;
    return PTCAL_OK;
}

static int rp_tilt(void *ctx, ptcal_real d)
{
    ((replay *)ctx)->tilt_cmd = (double)d;
    return PTCAL_OK;
}

static int rp_home_pan(void *ctx) { return rp_pan(ctx, 0); }
static int rp_home_tilt(void *ctx) { return rp_tilt(ctx, 0); }

static int rp_wait(void *ctx, int ms)
{
    (void)ctx;
    (void)ms;
    return PTCAL_OK;
}

/* ---- opening the backends ---- */

typedef struct backends {
    ptcal_camera_ops cam;
    ptcal_axis_ops axis[2];
    ptcal_clock_ops clock;
    int width_hint, height_hint; /* 0: unknown until the camera starts */
    harness_cam hcam;
    ptcal_v4l2 vcam;
    char vpath[256];
    replay rp;
    ptcal_maestro ports[2];
    char port_path[2][256];
    int nports;
    ptcal_maestro_axis max[2];
    ptcal_pca9685 pca[2];
    ptcal_pca9685_axis pax[2];
    int i2c_fd[2];
    ptcal_stepper stp[2];
    int nstp;
    char gpio_names[2][4][64];
} backends;

static void close_backends(backends *b)
{
    for (int i = 0; i < b->nports; i++)
        ptcal_maestro_close(&b->ports[i]);
    for (int i = 0; i < 2; i++)
        if (b->i2c_fd[i] >= 0)
            ptcal_i2c_close(b->i2c_fd[i]);
    for (int i = 0; i < b->nstp; i++)
        ptcal_stepper_close(&b->stp[i]);
    for (int i = 0; i < b->rp.n; i++)
        pgm_free(&b->rp.img[i]);
    b->rp.n = 0;
}

/* A hobby servo's map, with the spec's microseconds per degree if given. */
static ptcal_servo_map servo_map(double us_per_deg)
{
    ptcal_servo_map m;
    ptcal_servo_map_default(&m);
    if (us_per_deg > 0)
        m.us_per_deg = us_per_deg;
    return m;
}

static int open_axis(backends *b, int k, const char *spec, const char *out)
{
    char path[256];
    int ch = -1, n = 0;
    double scale = 0;
    if (!strncmp(spec, "maestro:", 8)) {
        if (sscanf(spec + 8, "%255[^:]:%d%n", path, &ch, &n) != 2 || ch < 0 || ch > 23 ||
            (spec[8 + n] == ':' && sscanf(spec + 9 + n, "%lf", &scale) != 1))
            return 2;
        int p = -1;
        for (int i = 0; i < b->nports; i++)
            if (!strcmp(b->port_path[i], path))
                p = i;
        if (p < 0) {
            p = b->nports++;
            snprintf(b->port_path[p], sizeof b->port_path[p], "%s", path);
            int st = ptcal_maestro_open(&b->ports[p], path, 500);
            if (st != PTCAL_OK) {
                b->nports--;
                fprintf(stderr, "ptcal: %s: %s; %s left as it was\n", path, ptcal_strerror(st), out);
                return 1;
            }
        }
        memset(&b->max[k], 0, sizeof b->max[k]);
        b->max[k].dev = &b->ports[p];
        b->max[k].channel = ch;
        b->max[k].map = servo_map(scale);
        ptcal_maestro_axis_ops(&b->max[k], &b->axis[k]);
        return 0;
    }
    if (!strncmp(spec, "pca9685:", 8)) {
        int addr = 0x40;
        if (sscanf(spec + 8, "%255[^:]:%i:%d%n", path, &addr, &ch, &n) != 3 || ch < 0 || ch > 15 ||
            (spec[8 + n] == ':' && sscanf(spec + 9 + n, "%lf", &scale) != 1))
            return 2;
        ptcal_regs regs;
        int st = ptcal_i2c_open(path, addr, &b->i2c_fd[k], &regs);
        if (st == PTCAL_OK)
            st = ptcal_pca9685_init(&b->pca[k], &regs, 50);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: %s: %s; %s left as it was\n", path, ptcal_strerror(st), out);
            return 1;
        }
        b->pax[k].dev = &b->pca[k];
        b->pax[k].channel = ch;
        b->pax[k].map = servo_map(scale);
        ptcal_pca9685_axis_ops(&b->pax[k], &b->axis[k]);
        return 0;
    }
    if (!strncmp(spec, "gpiod:", 6)) {
        char list[256];
        if (sscanf(spec + 6, "%255[^:]%n", list, &n) != 1 ||
            (spec[6 + n] == ':' && sscanf(spec + 7 + n, "%lf", &scale) != 1))
            return 2;
        int nn = 0;
        for (char *tok = strtok(list, ","); tok && nn < 4; tok = strtok(NULL, ","))
            snprintf(b->gpio_names[k][nn++], sizeof b->gpio_names[k][0], "%s", tok);
        if (nn < 2)
            return 2;
        ptcal_stepper_config sc;
        ptcal_stepper_config_default(&sc);
        sc.step_line = b->gpio_names[k][0];
        sc.dir_line = b->gpio_names[k][1];
        sc.enable_line = nn > 2 ? b->gpio_names[k][2] : NULL;
        sc.home_line = nn > 3 ? b->gpio_names[k][3] : NULL;
        if (scale > 0)
            sc.steps_per_deg = scale;
        int st = ptcal_stepper_open(&b->stp[b->nstp], &sc);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: gpio lines %s: %s; %s left as it was\n", spec + 6, ptcal_strerror(st), out);
            return 1;
        }
        ptcal_stepper_axis_ops(&b->stp[b->nstp], &b->axis[k]);
        b->nstp++;
        return 0;
    }
    return 2;
}

/* 0; 1 after printing a device error; 2 after printing a usage error */
static int open_backends(backends *b, rig_cfg *c)
{
    memset(b, 0, sizeof *b);
    b->i2c_fd[0] = b->i2c_fd[1] = -1;
    b->clock.now_ms = mono_ms;
    b->clock.sleep_ms = sleep_ms;
    const int sim = !strcmp(c->camera, "sim"), rep = !strncmp(c->camera, "replay:", 7);
    if (sim || !strcmp(c->pan, "sim") || !strcmp(c->tilt, "sim")) {
        if (!(sim && !strcmp(c->pan, "sim") && !strcmp(c->tilt, "sim"))) {
            fprintf(stderr, "ptcal: sim must be used for the camera and both axes\n");
            return 2;
        }
        ptcal_clock_ops unused;
        simrig_ops(&c->sim, &b->cam, &b->axis[0], &b->axis[1], &unused);
        b->width_hint = c->sim.w;
        b->height_hint = c->sim.h;
        return 0;
    }
    if (rep || !strcmp(c->pan, "replay") || !strcmp(c->tilt, "replay")) {
        if (!(rep && !strcmp(c->pan, "replay") && !strcmp(c->tilt, "replay"))) {
            fprintf(stderr, "ptcal: replay must be used for the camera and both axes\n");
            return 2;
        }
        int st = replay_load(&b->rp, c->camera + 7);
        if (st != PTCAL_OK) {
            fprintf(stderr, "ptcal: replay %s: cannot read the recorded sequence; %s left as it was\n",
                    c->camera + 7, c->out);
            close_backends(b);
            return 1;
        }
        b->cam = (ptcal_camera_ops){.ctx = &b->rp, .start = rp_start, .grab = rp_grab, .stop = rp_stop};
        b->axis[0] = (ptcal_axis_ops){.ctx = &b->rp, .home = rp_home_pan, .move = rp_pan, .wait = rp_wait};
        b->axis[1] = (ptcal_axis_ops){.ctx = &b->rp, .home = rp_home_tilt, .move = rp_tilt, .wait = rp_wait};
        b->width_hint = b->rp.img[0].width;
        b->height_hint = b->rp.img[0].height;
        return 0;
    }
    int vw = 640, vh = 480;
    if (!strncmp(c->camera, "harness:", 8)) {
        harness_cam_ops(&b->hcam, c->camera + 8, &b->cam);
    } else if (!strncmp(c->camera, "v4l2:", 5) && sscanf(c->camera + 5, "%255[^:]", b->vpath) == 1 &&
               (c->camera[5 + strlen(b->vpath)] == 0 ||
                (sscanf(c->camera + 6 + strlen(b->vpath), "%dx%d", &vw, &vh) == 2 && vw >= 16 && vh >= 16))) {
        ptcal_v4l2_ops(&b->vcam, b->vpath, vw, vh, &b->cam);
    } else {
        fprintf(stderr, "ptcal: unsupported camera '%s' (sim, harness:SOCKET, v4l2:DEVICE[:WxH], replay:DIR)\n",
                c->camera);
        return 2;
    }
    const char *specs[2] = {c->pan, c->tilt};
    for (int k = 0; k < 2; k++) {
        int rc = open_axis(b, k, specs[k], c->out);
        if (rc == 2)
            fprintf(stderr,
                    "ptcal: unsupported axis '%s' (sim, maestro:PORT:CH[:US_PER_DEG], "
                    "pca9685:I2CDEV:ADDR:CH[:US_PER_DEG], gpiod:STEP,DIR[,EN[,HOME]][:STEPS_PER_DEG], replay)\n",
                    specs[k]);
        if (rc) {
            close_backends(b);
            return rc;
        }
    }
    return 0;
}

static void progress(void *user, int step, int total, const char *what)
{
    if (!*(int *)user)
        fprintf(stderr, "ptcal: [%d/%d] %s\n", step, total, what);
}

/* Parse the options and open the backends: 0; -1 after --help; 1 or 2
 * after printing a device or usage error. */
static int common_setup(int argc, char **argv, rig_cfg *c, backends *b, int record)
{
    memset(c, 0, sizeof *c);
    ptcal_rig_plan_default(&c->plan);
    simrig_default(&c->sim);
    int rc = parse_args(argc, argv, c, record, 0);
    if (rc)
        return rc < 0 ? -1 : rc;
    if (!c->camera || !c->pan || !c->tilt || !c->out) {
        fprintf(stderr, "ptcal: %s: --camera, --pan, --tilt and --out are required (see ptcal %s --help)\n",
                record ? "record" : "rig", record ? "record" : "rig");
        return 2;
    }
    return open_backends(b, c);
}

int cmd_rig(int argc, char **argv)
{
    static rig_cfg c;
    static backends b;
    int rc = common_setup(argc, argv, &c, &b, 0);
    if (rc)
        return rc < 0 ? 0 : rc;
    rc = 1;
    size_t need = b.width_hint ? ptcal_rig_workspace_size(b.width_hint, b.height_hint)
                               : ptcal_rig_workspace_size(1280, 960);
    void *work = need ? aligned_alloc(8, (need + 7) & ~(size_t)7) : NULL;
    ptcal_rig_result r;
    if (!work) {
        fprintf(stderr, "ptcal: rig: cannot allocate the workspace\n");
        goto out;
    }
    int st = ptcal_rig_calibrate(&b.cam, &b.axis[0], &b.axis[1], &b.clock, &c.plan, progress, &c.quiet, work, need,
                                 &r);
    free(work);
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: rig: %s; %s left as it was\n", ptcal_strerror(st), c.out);
        goto out;
    }
    printf("{\n  \"fx\": %.8g,\n  \"fy\": %.8g,\n  \"skew\": %.8g,\n  \"cx\": %.8g,\n  \"cy\": %.8g,\n", (double)r.calib.fx,
           (double)r.calib.fy, (double)r.calib.skew, (double)r.calib.cx, (double)r.calib.cy);
    printf("  \"width\": %d,\n  \"height\": %d,\n  \"method\": \"%s\",\n", r.width, r.height,
           ptcal_method_name(r.calib.method));
    printf("  \"pan_gain\": %.6g,\n  \"tilt_gain\": %.6g,\n", (double)r.pan_gain, (double)r.tilt_gain);
    printf("  \"pan_axis\": [%.6g, %.6g, %.6g],\n  \"tilt_axis\": [%.6g, %.6g, %.6g],\n", (double)r.pan_axis[0],
           (double)r.pan_axis[1], (double)r.pan_axis[2], (double)r.tilt_axis[0], (double)r.tilt_axis[1],
           (double)r.tilt_axis[2]);
    printf("  \"rotations\": [\n");
    for (int i = 0; i < r.n; i++)
        printf("    {\"commanded_deg\": %.6g, \"measured_deg\": %.6g, \"rotation_error\": %.4g, \"corner_sigma\": %.4g}%s\n",
               (double)r.commanded_deg[i], (double)r.measured_deg[i], (double)r.calib.motion[i].rotation_error,
               (double)r.align[i].corner_sigma, i + 1 < r.n ? "," : "");
    printf("  ],\n  \"pass\": %s,\n  \"gate\": %u\n}\n", r.pass ? "true" : "false", r.gate);
    fflush(stdout);
    if (!r.pass) {
        fprintf(stderr, "ptcal: rig: the result failed the gate (%s%s%s%s); %s left as it was\n",
                r.gate & PTCAL_GATE_ROTATION ? " rotation" : "", r.gate & PTCAL_GATE_ALIGN ? " alignment" : "",
                r.gate & PTCAL_GATE_SERVO ? " servo-gain" : "", r.gate & PTCAL_GATE_ASPECT ? " aspect" : "", c.out);
        goto out;
    }
    if (calfile_write_opencv(c.out, &r, ptcal_method_name(r.calib.method)) != 0) {
        fprintf(stderr, "ptcal: rig: cannot write %s: %s\n", c.out, strerror(errno));
        goto out;
    }
    if (c.ros && calfile_write_ros(c.ros, &r, "ptcal") != 0) {
        fprintf(stderr, "ptcal: rig: cannot write %s: %s\n", c.ros, strerror(errno));
        goto out;
    }
    rc = 0;
out:
    close_backends(&b);
    return rc;
}

/* ptcal record: the plan's poses, each averaged, as a recorded sequence. */
int cmd_record(int argc, char **argv)
{
    static rig_cfg c;
    static backends b;
    int rc = common_setup(argc, argv, &c, &b, 1);
    if (rc)
        return rc < 0 ? 0 : rc;
    rc = 1;
    int w = 0, h = 0, st = b.cam.open ? b.cam.open(b.cam.ctx) : PTCAL_OK;
    if (st == PTCAL_OK && b.cam.open && b.cam.lock_exposure)
        st = b.cam.lock_exposure(b.cam.ctx); /* before streaming, as in the routine */
    if (st == PTCAL_OK)
        st = b.cam.start(b.cam.ctx, &w, &h);
    unsigned short *sum = NULL;
    unsigned char *avg = NULL;
    FILE *m = NULL;
    char path[4400];
    if (st != PTCAL_OK) {
        fprintf(stderr, "ptcal: record: camera: %s\n", ptcal_strerror(st));
        goto out_nocam;
    }
    if (mkdir(c.out, 0777) != 0 && errno != EEXIST) {
        fprintf(stderr, "ptcal: record: cannot create %s: %s\n", c.out, strerror(errno));
        goto out;
    }
    sum = malloc(sizeof *sum * (size_t)w * h);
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
    if ((st = b.axis[0].home(b.axis[0].ctx)) != PTCAL_OK || (st = b.axis[1].home(b.axis[1].ctx)) != PTCAL_OK)
        goto dev;
    if (!b.cam.open && b.cam.lock_exposure && (st = b.cam.lock_exposure(b.cam.ctx)) != PTCAL_OK)
        goto dev;
    for (int i = 0; i < np; i++) {
        if (!c.quiet)
            fprintf(stderr, "ptcal: [%d/%d] pose pan %g tilt %g\n", i + 1, np, poses[i][0], poses[i][1]);
        if ((st = b.axis[0].move(b.axis[0].ctx, (ptcal_real)poses[i][0])) != PTCAL_OK ||
            (st = b.axis[1].move(b.axis[1].ctx, (ptcal_real)poses[i][1])) != PTCAL_OK ||
            (st = b.axis[0].wait(b.axis[0].ctx, c.plan.move_timeout_ms)) != PTCAL_OK ||
            (st = b.axis[1].wait(b.axis[1].ctx, c.plan.move_timeout_ms)) != PTCAL_OK)
            goto dev;
        sleep_ms(NULL, c.plan.settle_ms);
        ptcal_image f;
        if ((st = b.cam.grab(b.cam.ctx, &f, c.plan.grab_timeout_ms)) != PTCAL_OK) /* flush */
            goto dev;
        memset(sum, 0, sizeof *sum * (size_t)w * h);
        for (int k = 0; k < c.plan.frames_per_pose; k++) {
            if ((st = b.cam.grab(b.cam.ctx, &f, c.plan.grab_timeout_ms)) != PTCAL_OK)
                goto dev;
            for (int y = 0; y < h; y++)
                for (int x = 0; x < w; x++)
                    sum[(size_t)y * w + x] = (unsigned short)(sum[(size_t)y * w + x] + f.data[(size_t)y * f.stride + x]);
        }
        for (size_t p = 0; p < (size_t)w * h; p++)
            avg[p] = (unsigned char)((sum[p] + (unsigned)c.plan.frames_per_pose / 2) / (unsigned)c.plan.frames_per_pose);
        char name[64];
        snprintf(name, sizeof name, i == 0 ? "ref.pgm" : "frame%02d.pgm", i);
        snprintf(path, sizeof path, "%s/%s", c.out, name);
        if (pgm_write(path, avg, w, h, w) != 0) {
            fprintf(stderr, "ptcal: record: cannot write %s: %s\n", path, strerror(errno));
            goto out;
        }
        fprintf(m, "frame %s pan %.9g tilt %.9g\n", name, poses[i][0], poses[i][1]);
    }
    b.axis[0].move(b.axis[0].ctx, 0);
    b.axis[1].move(b.axis[1].ctx, 0);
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
    b.cam.stop(b.cam.ctx);
out_nocam:
    if (b.cam.close)
        b.cam.close(b.cam.ctx);
    free(sum);
    free(avg);
    close_backends(&b);
    return rc;
}
