/* SPDX-License-Identifier: MIT */
/*
 * The whole startup routine, ptcal_rig_calibrate, on the emulated
 * Cortex-M4F (qemu mps2-an386, -icount), against a rig that lives in this
 * firmware:
 *  - the scene: a texture in flash (tests/mcu/gen_texture.py);
 *  - pan and tilt axes slightly off the camera's axes, with servo gains
 *    not 1, read back as commanded;
 *  - a camera rendering 160x120 (then 320x240) frames of the scene through
 *    a known K and a radial lens, with noise, into its own frame buffer.
 * Measured for each size, and checked against the budgets of issue 12:
 *  - instructions: SysTick counts qemu's virtual clock, which -icount
 *    advances 2^shift ns an instruction; the camera's rendering (a real
 *    camera's DMA) is counted apart and left out;
 *  - the workspace: ptcal_rig_workspace_size, in a static buffer;
 *  - the stack: painted before the call, its high-water mark after,
 *    including libm and this firmware's own ops;
 *  - K against the truth.
 * One line each: "mcu rig WxH: instructions N, workspace W B, stack S B,
 * focal error E %"; exit 1 when a budget or the accuracy is missed.
 *
 * Built with -DMCU_HOST (make mcu-scenes) the same rig and routine run on
 * the host over many placements of the scene (turned a little about each
 * axis, with other noise), so that the focal error is judged by its
 * distribution, not by the one scene above; no instruction count or stack
 * there.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#ifdef MCU_HOST
#include <stdlib.h>
#endif

#include "ptcal/ptcal.h"
#include "texture_flash.h"

#ifndef ICOUNT_SHIFT
#define ICOUNT_SHIFT 3
#endif
/* The scene's half-width (tan of its half angle) and the sensor noise (grey
 * levels), for experiments. */
#ifndef MCU_TEX_TAN
#define MCU_TEX_TAN 0.839f
#endif
#ifndef MCU_NOISE
#define MCU_NOISE 1.0f
#endif
#define SYSCLK_HZ 25000000.0 /* mps2-an386: SysTick on the 25 MHz system clock */

/* ---- instruction counting through SysTick ---- */

#define SYST_CSR (*(volatile uint32_t *)0xE000E010)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018)
static volatile uint32_t wraps;
void systick_handler(void) { wraps++; }

#ifdef MCU_HOST
static uint64_t ticks(void) { return 0; }
/* the scene's placement and the noise's seed (the firmware's: identity, 0) */
static float scene_rot[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
static unsigned scene_seed;
static int quiet;                 /* the scenes print one line each, no report */
static double last_efx, last_efy; /* the last run's signed focal errors, % */
#else
#define quiet 0
static uint64_t ticks(void)
{
    uint32_t w, v;
    do {
        w = wraps;
        v = SYST_CVR;
    } while (w != wraps);
    return (uint64_t)w * 0x1000000u + (0xFFFFFFu - v);
}
#endif
#define say(...)                                                                                                       \
    do {                                                                                                               \
        if (!quiet)                                                                                                    \
            printf(__VA_ARGS__);                                                                                       \
    } while (0)

/* ticks -> instructions: one instruction is 2^shift ns of virtual time */
static double insns(uint64_t t) { return (double)t / SYSCLK_HZ * 1e9 / (double)(1u << ICOUNT_SHIFT); }

/* ---- the simulated rig ---- */

typedef struct sim {
    int w, h;
    float k[5]; /* fx fy skew cx cy */
    float k1, k2;
    float pan_axis[3], tilt_axis[3];
    float pan_gain, tilt_gain;
    float pan_cmd, tilt_cmd;
    float noise;
    uint32_t rng;
    uint64_t render_ticks; /* spent rendering, left out of the count */
    long slept_ms;
    int started, stopped;
} sim;

static unsigned char frame[320 * 240];

static void rotation(const float a[3], float deg, float r[9])
{
    const float n = sqrtf(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    const float x = a[0] / n, y = a[1] / n, z = a[2] / n, t = deg * 3.14159265f / 180.0f;
    const float c = cosf(t), s = sinf(t), C = 1 - c;
    const float m[9] = {c + x * x * C,     x * y * C - z * s, x * z * C + y * s, y * x * C + z * s, c + y * y * C,
                        y * z * C - x * s, z * x * C - y * s, z * y * C + x * s, c + z * z * C};
    memcpy(r, m, sizeof m);
}

static float gauss(sim *s) /* about N(0, 1): a sum of four uniforms */
{
    float a = 0;
    for (int i = 0; i < 4; i++) {
        s->rng ^= s->rng << 13;
        s->rng ^= s->rng >> 17;
        s->rng ^= s->rng << 5;
        a += (float)(s->rng >> 8) * (1.0f / 16777216.0f);
    }
    return (a - 2.0f) * 1.7320508f;
}

/* The scene seen along the undistorted ray (xu, yu) turned by r, on the
 * plane z = 1 (the texture spans tan 40 degrees each way): bilinear in the
 * mip level t of width tw. */
static float scene(const float r[9], float xu, float yu, const unsigned char *t, int tw)
{
    const float dx = r[0] * xu + r[1] * yu + r[2], dy = r[3] * xu + r[4] * yu + r[5],
                dz = r[6] * xu + r[7] * yu + r[8];
    if (dz < 0.1f)
        return 128;
    const float scale = 0.5f * (float)tw / MCU_TEX_TAN;
    const float tx = dx / dz * scale + 0.5f * (float)tw, ty = dy / dz * scale + 0.5f * (float)tw;
    if (!(tx >= 0 && ty >= 0 && tx < (float)(tw - 1) && ty < (float)(tw - 1)))
        return 128;
    const int ix = (int)tx, iy = (int)ty;
    const float ax = tx - (float)ix, ay = ty - (float)iy;
    const unsigned char *p = t + iy * tw + ix;
    const float t0 = p[0] + ax * (p[1] - p[0]), t1 = p[tw] + ax * (p[tw + 1] - p[tw]);
    return t0 + ay * (t1 - t0);
}

/* One frame: each pixel the mean of 2 x 2 samples (a sensor integrates
 * over its pixel; point samples would alias the texture differently in
 * every pose), each through the lens inverted by fixed-point steps; the
 * mip level whose texels are about a pixel; then noise. */
static void render(sim *s)
{
    float rp[9], rt[9], r[9];
    rotation(s->pan_axis, s->pan_gain * s->pan_cmd, rp);
    rotation(s->tilt_axis, s->tilt_gain * s->tilt_cmd, rt);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r[3 * i + j] = rp[3 * i] * rt[j] + rp[3 * i + 1] * rt[3 + j] + rp[3 * i + 2] * rt[6 + j];
#ifdef MCU_HOST
    {
        float t[9];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                t[3 * i + j] =
                    scene_rot[3 * i] * r[j] + scene_rot[3 * i + 1] * r[3 + j] + scene_rot[3 * i + 2] * r[6 + j];
        memcpy(r, t, sizeof t);
    }
#endif
    const float fx = s->k[0], fy = s->k[1], sk = s->k[2], cx = s->k[3], cy = s->k[4];
    const int half = s->w <= 200;
    const unsigned char *t = half ? tex_half : tex;
    const int tw = half ? TEX_W / 2 : TEX_W;
    for (int y = 0; y < s->h; y++)
        for (int x = 0; x < s->w; x++) {
            float v = 0;
            for (int sy = 0; sy < 2; sy++)
                for (int sx = 0; sx < 2; sx++) {
                    const float py = (float)y - 0.25f + 0.5f * (float)sy, pxl = (float)x - 0.25f + 0.5f * (float)sx;
                    const float yd = (py - cy) / fy, xd = (pxl - cx - sk * yd) / fx;
                    float xu = xd, yu = yd;
                    for (int it = 0; it < 4; it++) {
                        const float r2 = xu * xu + yu * yu, f = 1 + s->k1 * r2 + s->k2 * r2 * r2;
                        xu = xd / f;
                        yu = yd / f;
                    }
                    v += 0.25f * scene(r, xu, yu, t, tw);
                }
            v += s->noise * gauss(s);
            frame[y * s->w + x] = (unsigned char)(v < 0 ? 0 : v > 255 ? 255 : v + 0.5f);
        }
}

static ptcal_status cam_start(void *ctx, int *w, int *h)
{
    sim *s = ctx;
    s->started = 1;
    *w = s->w;
    *h = s->h;
    return PTCAL_OK;
}

static ptcal_status cam_size(void *ctx, int *w, int *h)
{
    const sim *s = ctx;
    *w = s->w;
    *h = s->h;
    return PTCAL_OK;
}

static ptcal_status cam_grab(void *ctx, ptcal_image *f, int timeout_ms)
{
    (void)timeout_ms;
    sim *s = ctx;
    const uint64_t t0 = ticks();
    render(s);
    s->render_ticks += ticks() - t0;
    *f = (ptcal_image){s->w, s->h, s->w, frame};
    return PTCAL_OK;
}

static ptcal_status cam_stop(void *ctx)
{
    ((sim *)ctx)->stopped++;
    return PTCAL_OK;
}

static ptcal_status pan_home(void *ctx)
{
    ((sim *)ctx)->pan_cmd = 0;
    return PTCAL_OK;
}
static ptcal_status tilt_home(void *ctx)
{
    ((sim *)ctx)->tilt_cmd = 0;
    return PTCAL_OK;
}
static ptcal_status pan_move(void *ctx, ptcal_real d)
{
    ((sim *)ctx)->pan_cmd = d;
    return PTCAL_OK;
}
static ptcal_status tilt_move(void *ctx, ptcal_real d)
{
    ((sim *)ctx)->tilt_cmd = d;
    return PTCAL_OK;
}
static ptcal_status axis_wait(void *ctx, int timeout_ms)
{
    (void)ctx;
    (void)timeout_ms;
    return PTCAL_OK;
}
static ptcal_status pan_pos(void *ctx, ptcal_real *d)
{
    *d = ((sim *)ctx)->pan_cmd;
    return PTCAL_OK;
}
static ptcal_status tilt_pos(void *ctx, ptcal_real *d)
{
    *d = ((sim *)ctx)->tilt_cmd;
    return PTCAL_OK;
}
/* the virtual clock: time run (instructions) plus time slept */
static long clock_now(void *ctx)
{
    return (long)(insns(ticks()) * (double)(1u << ICOUNT_SHIFT) * 1e-6) + ((sim *)ctx)->slept_ms;
}
static void clock_sleep(void *ctx, int ms) { ((sim *)ctx)->slept_ms += ms; }

static const ptcal_camera_ops cam_ops = {.start = cam_start, .grab = cam_grab, .stop = cam_stop, .size = cam_size};
static const ptcal_axis_ops pan_ops = {.home = pan_home, .move = pan_move, .wait = axis_wait, .position = pan_pos};
static const ptcal_axis_ops tilt_ops = {.home = tilt_home, .move = tilt_move, .wait = axis_wait, .position = tilt_pos};
static const ptcal_clock_ops clk_ops = {.now_ms = clock_now, .sleep_ms = clock_sleep};

/* ---- where the instructions go: the routine's steps, by its progress ---- */

typedef struct steps {
    sim *s;
    uint64_t last, last_render;
    const char *what;
    double insns[16];
    const char *name[16];
    int n;
} steps;

static void step_close(steps *p)
{
    if (p->what && p->n < 16) {
        const uint64_t t = ticks();
        p->insns[p->n] = insns(t - p->last - (p->s->render_ticks - p->last_render));
        p->name[p->n++] = p->what;
    }
}

static int progress(void *user, int step, int total, const char *what)
{
    (void)step;
    (void)total;
    steps *p = user;
    if (p->what == what)
        return 0; /* a poll inside the step */
    step_close(p);
    p->what = what;
    p->last = ticks();
    p->last_render = p->s->render_ticks;
    return 0;
}

/* ---- the run ---- */

/* a static buffer by the constant expression, for the larger size; the
 * routine is given what the query asks for */
static uint64_t work_store[PTCAL_RIG_WORKSPACE_SIZE(320, 240) / 8 + 1];

#define STACK_PAINT (24 * 1024)
#define PAINT 0xA5C3E10Fu

#ifdef MCU_HOST
static uint32_t host_stack[STACK_PAINT / 4 + 64];
static uint32_t *stack_base(void) { return host_stack + STACK_PAINT / 4 + 64; }
#else
static uint32_t *stack_base(void)
{
    uint32_t *sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    return sp;
}
#endif

/* Paint below the caller's frame, from 128 bytes under sp down. */
static __attribute__((noinline)) void paint(uint32_t *top)
{
    volatile uint32_t *p = top - 32;
    for (int i = 0; i < STACK_PAINT / 4; i++)
        *(p - i) = PAINT;
}

static __attribute__((noinline)) size_t high_water(uint32_t *top)
{
    const uint32_t *p = top - 32 - (STACK_PAINT / 4 - 1);
    int k = 0;
    while (k < STACK_PAINT / 4 && p[k] == PAINT)
        k++;
    return (size_t)(STACK_PAINT / 4 - k) * 4 + 128;
}

#ifndef MCU_HOST
/* Aiming with the calibration (issue 23): ptcal_point centres pixels
 * spread to the corners; instructions and stack per call (budgets 20,000
 * and 512 B, the stack as painted, the 128 B under sp included), and where
 * each lands by this rig's own truth (R = Rot(pan_axis, g_p p)
 * Rot(tilt_axis, g_t t), the lens inverted by fixed-point steps). */
static __attribute__((noinline)) int aim(const sim *s, const ptcal_rig_result *res, int w, int h)
{
    uint32_t *top = stack_base(); /* below this frame: painting must not reach it */
    ptcal_rig_model m;
    if (ptcal_rig_model_from_result(&m, res) != PTCAL_OK) {
        say("[FAIL] mcu rig %dx%d: no aiming model from the result\n", w, h);
        return 1;
    }
    double worst_insns = 0, worst_px = 0, sum_px = 0;
    size_t worst_stack = 0;
    const float u = 0.5f * (float)w, v = 0.5f * (float)h;
    for (int i = 0; i < 8; i++) {
        const float x = i < 4 ? ((i & 1) ? (float)w - 4 : 4) : (float)(i - 3) * (float)w / 5;
        const float y = i < 4 ? ((i & 2) ? (float)h - 4 : 4) : (i & 1 ? 6 : (float)h - 6);
        ptcal_real p, t;
        paint(top);
        const uint64_t t0 = ticks();
        const ptcal_status st = ptcal_point(&m, 0, 0, x, y, u, v, &p, &t);
        const uint64_t t1 = ticks();
        const size_t stack = high_water(top);
        if (st != PTCAL_OK) {
            say("[FAIL] mcu rig %dx%d: ptcal_point %g %g: %s\n", w, h, (double)x, (double)y, ptcal_strerror(st));
            return 1;
        }
        /* the truth: the home ray of (x, y), seen after the command */
        const float yd = (y - s->k[4]) / s->k[1], xd = (x - s->k[3] - s->k[2] * yd) / s->k[0];
        float xu = xd, yu = yd;
        for (int it = 0; it < 60; it++) {
            const float r2 = xu * xu + yu * yu, f = 1 + s->k1 * r2 + s->k2 * r2 * r2;
            xu = xd / f;
            yu = yd / f;
        }
        float rp[9], rt[9], n[3];
        rotation(s->pan_axis, s->pan_gain * p, rp);
        rotation(s->tilt_axis, s->tilt_gain * t, rt);
        const float d[3] = {xu, yu, 1};
        float e[3];
        for (int k = 0; k < 3; k++) /* Rp^T d */
            e[k] = rp[k] * d[0] + rp[3 + k] * d[1] + rp[6 + k] * d[2];
        for (int k = 0; k < 3; k++) /* Rt^T Rp^T d */
            n[k] = rt[k] * e[0] + rt[3 + k] * e[1] + rt[6 + k] * e[2];
        const float px = n[0] / n[2], py = n[1] / n[2], r2 = px * px + py * py, g = 1 + s->k1 * r2 + s->k2 * r2 * r2;
        const float lu = s->k[0] * px * g + s->k[2] * py * g + s->k[3], lv = s->k[1] * py * g + s->k[4];
        const double epx = hypot((double)(lu - u), (double)(lv - v));
        worst_px = epx > worst_px ? epx : worst_px;
        sum_px += epx;
        const double ni = insns(t1 - t0);
        worst_insns = ni > worst_insns ? ni : worst_insns;
        worst_stack = stack > worst_stack ? stack : worst_stack;
    }
    say("mcu rig %dx%d: aiming: ptcal_point %.0f instructions, stack %u B (worst of 8); pixels near the corners "
        "centred to %.3f px mean, %.3f px worst\n",
        w, h, worst_insns, (unsigned)worst_stack, sum_px / 8, worst_px);
    int fail = 0;
    if (worst_insns > 20000 || worst_stack > 512) {
        say("[FAIL] mcu rig %dx%d: ptcal_point %.0f instructions, %u B stack, budget 20000 and 512 B\n", w, h,
            worst_insns, (unsigned)worst_stack);
        fail = 1;
    }
    if (worst_px > 1.5) {
        say("[FAIL] mcu rig %dx%d: aimed pixels land %.3f px from the target, budget 1.5 px\n", w, h, worst_px);
        fail = 1;
    }
    return fail;
}
#endif

static int run(int w, int h, double max_insns, size_t max_work, size_t max_stack, double max_err_pct)
{
    static sim s;
    memset(&s, 0, sizeof s);
    s.w = w;
    s.h = h;
    const float k[5] = {0.87f * (float)w, 0.87f * (float)w * 1.012f, 0, 0.5f * (float)w + 1.3f,
                        0.5f * (float)h - 0.8f};
    memcpy(s.k, k, sizeof k);
    s.k1 = -0.12f;
    s.k2 = 0.02f;
    const float pa[3] = {0.02f, 1, -0.015f}, ta[3] = {1, 0.015f, 0.02f};
    memcpy(s.pan_axis, pa, sizeof pa);
    memcpy(s.tilt_axis, ta, sizeof ta);
    s.pan_gain = 1.04f;
    s.tilt_gain = 0.97f;
    s.noise = MCU_NOISE;
    s.rng = 12345u + (uint32_t)w;
#ifdef MCU_HOST
    s.rng += 7919u * scene_seed;
#endif
    ptcal_rig rig = {{&cam_ops, &s}, {&pan_ops, &s}, {&tilt_ops, &s}, {&clk_ops, &s}};
    ptcal_rig_plan plan;
    ptcal_rig_plan_default(&plan);
    const size_t need = ptcal_rig_workspace_size(&plan, w, h);
    if (need == 0 || need > PTCAL_RIG_WORKSPACE_SIZE(w, h) || need > sizeof work_store) {
        say("[FAIL] mcu rig %dx%d: workspace %u B does not fit the pool\n", w, h, (unsigned)need);
        return 1;
    }
    static ptcal_rig_result res;
    uint32_t *top = stack_base();
    paint(top);
    const uint64_t t0 = ticks();
    static steps sp;
    memset(&sp, 0, sizeof sp);
    sp.s = &s;
    const ptcal_status st = ptcal_rig_calibrate(&rig, &plan, progress, &sp, work_store, need, &res);
    step_close(&sp);
    const uint64_t t1 = ticks();
    const size_t stack = high_water(top);
    const double n = insns(t1 - t0 - s.render_ticks), nr = insns(s.render_ticks);
    if (st != PTCAL_OK || !isfinite(res.fx) || !isfinite(res.fy) || !(res.fx > 0) || !(res.fy > 0)) {
        say("[FAIL] mcu rig %dx%d: %s\n", w, h, st != PTCAL_OK ? ptcal_strerror(st) : "K not finite");
        return 1;
    }
    const double ef = fabs(res.fx / s.k[0] - 1) * 100, eg = fabs(res.fy / s.k[1] - 1) * 100;
    const double err = ef > eg ? ef : eg;
#ifdef MCU_HOST
    last_efx = (res.fx / s.k[0] - 1) * 100;
    last_efy = (res.fy / s.k[1] - 1) * 100;
#endif
    say("mcu rig %dx%d: K %.2f %.2f %.2f %.2f (truth %.2f %.2f %.2f %.2f), k1 %.4f k2 %.4f (truth %.2f %.2f), "
           "pan gain %.4f tilt gain %.4f (truth %.2f %.2f), sigma fx %.3f, rms %.3f px, %d of %d matches, "
           "linear fx %.2f, gate %s (%u)\n",
           w, h, (double)res.fx, (double)res.fy, (double)res.cx, (double)res.cy, (double)s.k[0], (double)s.k[1],
           (double)s.k[3], (double)s.k[4], (double)res.k1, (double)res.k2, (double)s.k1, (double)s.k2,
           (double)res.pan_gain, (double)res.tilt_gain, (double)s.pan_gain, (double)s.tilt_gain,
           (double)res.refine.sigma[PTCAL_P_FX], (double)res.refine.rms_px, res.refine.inliers, res.refine.n,
           (double)res.calib.fx, res.pass ? "passed" : "FAILED", res.gate);
    say("mcu rig %dx%d: instructions %.1f M (the camera's rendering, left out: %.1f M), workspace %u B, "
           "stack %u B, focal error %.3f %%\n",
           w, h, n / 1e6, nr / 1e6, (unsigned)need, (unsigned)stack, err);
    say("mcu rig %dx%d: PTCAL_RIG_WORKSPACE_SIZE %u B (a static buffer's bound)\n", w, h,
           (unsigned)PTCAL_RIG_WORKSPACE_SIZE(w, h));
    say("mcu rig %dx%d: alignments (levels, points, iterations, corner sigma):", w, h);
    for (int i = 0; i < res.n; i++)
        say(" (%d, %d, %d, %.3f)", res.align[i].levels, res.align[i].points, res.align[i].iterations,
               (double)res.align[i].corner_sigma);
    say("; refinement iterations %d\n", res.refine.iterations);
    if (!quiet) {
        /* the last pose's step again, apart: the alignment and the
         * tracking of the camera's last frame against the reference */
        static uint64_t diag[(300 * 1024) / 8];
        ptcal_rig_view v;
        if (ptcal_rig_workspace_view(&plan, &res, work_store, &v) == PTCAL_OK) {
            const ptcal_image a = {w, h, w, v.reference}, b = {w, h, w, frame};
            ptcal_real g[9], hh[9], pts[4 * 200];
            const ptcal_real half = plan.nominal_hfov_deg * 3.14159265f / 360.0f;
            ptcal_rig_commanded_h(0.5f * (float)w / sinf(half) * cosf(half), w, h, 0, -plan.tilt_deg, g);
            ptcal_align_options ao;
            ptcal_align_options_default(&ao);
            ao.initial = g;
            ao.max_points = ptcal_rig_align_points(&plan, w, h);
            ao.photometric = 2;
            ptcal_align_quality q;
            uint64_t a0 = ticks();
            const ptcal_status sa = ptcal_align(&a, &b, &ao, diag, sizeof diag, hh, &q);
            uint64_t a1 = ticks();
            ptcal_track_options to;
            ptcal_track_options_default(&to);
            to.max_points = ptcal_rig_track_points(&plan, w, h);
            if (w < 240)
                to.radius = 4;
            int nt = 0;
            const ptcal_status stt = sa == PTCAL_OK ? ptcal_track(&a, &b, hh, &to, diag, sizeof diag, pts, 200, &nt)
                                                    : sa;
            uint64_t a2 = ticks();
            say("mcu rig %dx%d: ncc %.3f, path %d, feature matches %d\n", w, h, (double)q.ncc, q.path,
                q.feature_matches);
            say("mcu rig %dx%d: the last pose again: align %.1f M (%d iterations, %d levels), track %.1f M "
                   "(%d patches), status %d %d\n",
                   w, h, insns(a1 - a0) / 1e6, q.iterations, q.levels, insns(a2 - a1) / 1e6, nt, sa, stt);
        }
    }
    say("mcu rig %dx%d: steps (M instructions):", w, h);
    for (int i = 0; i < sp.n; i++)
        say(" %s %.1f%s", sp.name[i], sp.insns[i] / 1e6, i + 1 < sp.n ? "," : "\n");
    int fail = 0;
    if (!res.pass) {
        say("[FAIL] mcu rig %dx%d: the gate failed (%u)\n", w, h, res.gate);
        fail = 1;
    }
    if (err > max_err_pct) {
        say("[FAIL] mcu rig %dx%d: focal error %.3f %%, budget %.1f %%\n", w, h, err, max_err_pct);
        fail = 1;
    }
    if (n > max_insns) {
        say("[FAIL] mcu rig %dx%d: %.1f M instructions, budget %.0f M\n", w, h, n / 1e6, max_insns / 1e6);
        fail = 1;
    }
    if (need > max_work) {
        say("[FAIL] mcu rig %dx%d: workspace %u B, budget %u B\n", w, h, (unsigned)need, (unsigned)max_work);
        fail = 1;
    }
    if (stack > max_stack) {
        say("[FAIL] mcu rig %dx%d: stack %u B, budget %u B\n", w, h, (unsigned)stack, (unsigned)max_stack);
        fail = 1;
    }
#ifndef MCU_HOST
    fail |= aim(&s, &res, w, h);
#endif
    return fail;
}

#ifdef MCU_HOST
static int cmp(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* mcu_scenes W H N [BUDGET %]: the routine over N placements of the scene
 * (the first the firmware's), each turned by up to 1.5 degrees in pan and
 * tilt and 10 in roll, with its own noise; the focal errors' distribution. */
int main(int argc, char **argv)
{
    const int w = argc > 1 ? atoi(argv[1]) : 320, h = argc > 2 ? atoi(argv[2]) : 240;
    const int n = argc > 3 ? atoi(argv[3]) : 30;
    const double budget = argc > 4 ? atof(argv[4]) : w >= 320 ? 0.5 : 1.0;
    if (w < 16 || h < 16 || w > 320 || h > 240 || n < 1 || n > 1000) {
        fprintf(stderr, "usage: mcu_scenes W H N [BUDGET%%] (W x H at most 320 x 240, N 1..1000)\n");
        return 2;
    }
    static double fx[1000], fy[1000], worst[1000];
    unsigned g = 777u;
    double mx = 0, my = 0;
    quiet = 1;
    for (int k = 0; k < n; k++) {
        float a[3], ry[9], rp[9], rr[9], t[9];
        for (int i = 0; i < 3; i++) {
            g = g * 1103515245u + 12345u;
            a[i] = (float)((g >> 8) & 0xffff) / 65536.0f - 0.5f;
        }
        const float ya[3] = {0, 1, 0}, pa[3] = {1, 0, 0}, za[3] = {0, 0, 1};
        rotation(ya, k ? 3 * a[0] : 0, ry);
        rotation(pa, k ? 3 * a[1] : 0, rp);
        rotation(za, k ? 20 * a[2] : 0, rr);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                t[3 * i + j] = ry[3 * i] * rp[j] + ry[3 * i + 1] * rp[3 + j] + ry[3 * i + 2] * rp[6 + j];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                scene_rot[3 * i + j] = t[3 * i] * rr[j] + t[3 * i + 1] * rr[3 + j] + t[3 * i + 2] * rr[6 + j];
        scene_seed = (unsigned)k;
        last_efx = last_efy = NAN;
        if (run(w, h, 1e15, (size_t)1 << 30, (size_t)1 << 30, 100.0))
            printf("scene %d: the routine failed\n", k);
        fx[k] = last_efx;
        fy[k] = last_efy;
        worst[k] = fabs(fx[k]) > fabs(fy[k]) ? fabs(fx[k]) : fabs(fy[k]);
        if (!(worst[k] >= 0))
            worst[k] = INFINITY; /* a failed run counts as the worst */
        mx += fx[k] / n;
        my += fy[k] / n;
        printf("scene %d: fx %+.3f %%, fy %+.3f %%\n", k, fx[k], fy[k]);
    }
    double sx = 0, sy = 0;
    int over = 0;
    for (int k = 0; k < n; k++) {
        sx += (fx[k] - mx) * (fx[k] - mx) / n;
        sy += (fy[k] - my) * (fy[k] - my) / n;
        over += !(worst[k] <= budget);
    }
    qsort(worst, (size_t)n, sizeof worst[0], cmp);
    printf("mcu scenes %dx%d, %d scenes: fx %+.3f %% (sd %.3f), fy %+.3f %% (sd %.3f); focal error median %.3f %%, "
           "p90 %.3f %%, worst %.3f %%; above %.2f %%: %d\n",
           w, h, n, mx, sqrt(sx), my, sqrt(sy), worst[n / 2], worst[(9 * n) / 10 < n ? (9 * n) / 10 : n - 1],
           worst[n - 1], budget, over);
    return 0;
}
#else
int main(void)
{
    SYST_RVR = 0xFFFFFF;
    SYST_CVR = 0;
    SYST_CSR = 7; /* enable, interrupt on wrap, processor clock */
    for (volatile int i = 0; i < 1000; i++) {
    }
    int fail = run(160, 120, 65e6, 128 * 1024, 4096, 1.0);
    fail |= run(320, 240, 200e6, 256 * 1024, 4096, 0.5);
    printf("mcu rig: %s\n", fail ? "FAILED" : "all budgets met");
    return fail;
}
#endif
