/* SPDX-License-Identifier: MIT */
/* The startup routine against a simulated rig: it recovers the rig's K,
 * servo gains and axes; faults give their statuses and leave the result
 * untouched with the camera stopped. */
#include "testutil.h"
#include "simrig.h"

static unsigned char work[8u << 20] __attribute__((aligned(8)));

static int last_step, last_total, calls;
static int progress(void *user, int step, int total, const char *what)
{
    (void)user;
    assert_non_null(what);
    /* each step once, then again inside the long ones (their polls) */
    assert_true((step == last_step + 1 || (step == last_step && step > 0)) && step <= total);
    calls += step != last_step;
    last_step = step;
    last_total = total;
    return 0;
}

static int run(simrig *s, const ptcal_rig_plan *plan, ptcal_rig_result *res, size_t wsize)
{
    ptcal_rig rig;
    simrig_rig(s, &rig);
    last_step = calls = 0;
    return ptcal_rig_calibrate(&rig, plan, progress, NULL, work, wsize, res);
}

static double angle_between(const double a[3], const ptcal_real b[3])
{
    double na = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    double d = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / na;
    return acos(d > 1 ? 1 : d) * 180 / M_PI;
}

/* The default simulated rig with another camera: w x h, K (fx fy skew cx
 * cy), lens k1 k2 (the fuzzed rigs' cameras). */
static void camera(simrig *s, int w, int h, const double k[5], double k1, double k2)
{
    simrig_default(s);
    s->w = w;
    s->h = h;
    memcpy(s->k, k, 5 * sizeof k[0]);
    s->k1 = k1;
    s->k2 = k2;
}

static void test_recovers_rig(void **state)
{
    (void)state;
    simrig s;
    simrig_default(&s);
    ptcal_rig_result r;
    int st = run(&s, NULL, &r, sizeof work);
    if (st != PTCAL_OK)
        fail_msg("status %d (%s)", st, ptcal_strerror(st));
    print_message("K %.2f %.2f %.3f %.2f %.2f; gains %.4f %.4f; pass %d gate %u\n", (double)r.calib.fx,
                  (double)r.calib.fy, (double)r.calib.skew, (double)r.calib.cx, (double)r.calib.cy, (double)r.pan_gain,
                  (double)r.tilt_gain, r.pass, r.gate);
    assert_true(r.pass && r.gate == 0);
    assert_true(fabs(r.calib.fx - 300) < 1.5 && fabs(r.calib.fy - 305) < 1.5);
    assert_true(fabs(r.calib.cx - 165) < 1.0 && fabs(r.calib.cy - 118) < 1.0);
    assert_true(fabs(r.pan_gain - 1.07) < 0.01 && fabs(r.tilt_gain - 0.95) < 0.01);
    assert_true(angle_between(s.pan_axis, r.pan_axis) < 0.3);
    assert_true(angle_between(s.tilt_axis, r.tilt_axis) < 0.3);
    assert_int_equal(r.n, 4);
    for (int i = 0; i < r.n; i++) {
        double g = r.commanded_deg[i] == 0 ? 0 : r.measured_deg[i] / r.commanded_deg[i];
        assert_true(g > 0.9 && g < 1.1);
    }
    assert_true(s.locked && s.stopped == 1);
    assert_true(s.pan_cmd == 0 && s.tilt_cmd == 0); /* left at home */
    assert_int_equal(last_step, last_total);
}

static int untouched(const ptcal_rig_result *r)
{
    const unsigned char *p = (const unsigned char *)r;
    for (size_t i = 0; i < sizeof *r; i++)
        if (p[i] != 0x5A)
            return 0;
    return 1;
}

static void expect_fault(simrig *s, const ptcal_rig_plan *plan, size_t wsize, int want)
{
    ptcal_rig_result r;
    memset(&r, 0x5A, sizeof r);
    int st = run(s, plan, &r, wsize);
    if (st != want)
        fail_msg("expected %d (%s), got %d (%s)", want, ptcal_strerror(want), st, ptcal_strerror(st));
    assert_true(untouched(&r));
    assert_int_equal(s->stopped, 1); /* the camera is stopped on every failure */
}

static void test_faults(void **state)
{
    (void)state;
    simrig s;
    /* camera unplugged mid-run */
    simrig_default(&s);
    s.grab_fail_at = 5;
    s.grab_fail_status = PTCAL_ERR_NO_DEVICE;
    expect_fault(&s, NULL, sizeof work, PTCAL_ERR_NO_DEVICE);
    /* a servo that never settles */
    simrig_default(&s);
    s.wait_fail = 1;
    expect_fault(&s, NULL, sizeof work, PTCAL_ERR_TIMEOUT);
    /* the overall deadline */
    simrig_default(&s);
    s.ms_per_sleep = 20000;
    expect_fault(&s, NULL, sizeof work, PTCAL_ERR_TIMEOUT);
    /* ... holds inside a wait: a servo that never settles ends the routine
     * at a 200 ms deadline, not at the 3 s move timeout */
    {
        simrig_default(&s);
        s.wait_hang = 1;
        ptcal_rig_plan dp;
        ptcal_rig_plan_default(&dp);
        dp.deadline_ms = 200;
        dp.settle_ms = 0;
        expect_fault(&s, &dp, sizeof work, PTCAL_ERR_TIMEOUT);
        print_message("deadline 200 ms, a servo that never settles: returned at %ld ms, longest wait %ld ms\n",
                      s.clock_ms, s.longest_wait_ms);
        assert_true(s.longest_wait_ms <= 200 && s.clock_ms <= 200 + 50);
    }
    /* a servo that does not go where it is told (read-back 2 deg off) */
    simrig_default(&s);
    s.stuck_deg = 2;
    expect_fault(&s, NULL, sizeof work, PTCAL_ERR_DEVICE);
    /* too small a workspace */
    simrig_default(&s);
    {
        /* short by a byte: refused before the camera starts (it tells its
         * size first) */
        ptcal_rig_result r;
        memset(&r, 0x5A, sizeof r);
        assert_int_equal(run(&s, NULL, &r, ptcal_rig_workspace_size(NULL, 320, 240) - 1), PTCAL_ERR_WORKSPACE);
        assert_true(untouched(&r));
        assert_false(s.started);
    }
    /* a bad plan */
    simrig_default(&s);
    ptcal_rig_plan p;
    ptcal_rig_plan_default(&p);
    p.frames_per_pose = 0;
    ptcal_rig_result r;
    memset(&r, 0x5A, sizeof r);
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_ERR_ARG);
    assert_true(untouched(&r) && !s.started);
}

static void test_gate(void **state)
{
    (void)state;
    /* a servo that turns half as far as commanded fails the gate, but the
     * run itself succeeds and reports it */
    simrig s;
    simrig_default(&s);
    s.pan_gain = 0.5;
    ptcal_rig_result r;
    assert_int_equal(run(&s, NULL, &r, sizeof work), PTCAL_OK);
    print_message("servo at half gain: pan gain %.3f, pass %d, gate %u\n", (double)r.pan_gain, r.pass, r.gate);
    assert_false(r.pass);
    assert_true(r.gate & PTCAL_GATE_SERVO);
    assert_true(fabs(r.pan_gain - 0.5) < 0.01);
}

/* Each gate check produces its own bit, with the run itself a success:
 * a lens with fx / fy = 0.75 (ASPECT); homographies judged against a
 * rotation tolerance the noise cannot meet (ROTATION); alignments judged
 * against an uncertainty no frame pair has (ALIGN). */
/* Cancelling through the progress callback: at every step, and inside the
 * alignment, the tracking and the refinement (their polls repeat the
 * step): always PTCAL_ERR_CANCELLED, the result untouched, the camera
 * stopped and the axes at home. */
static int cancel_at, cancel_poll, seen, polls_in_step, polls_at;
static const char *cancel_what;
static int cancelling(void *user, int step, int total, const char *what)
{
    (void)user;
    (void)total;
    if (step != seen) {
        seen = step;
        polls_in_step = 0;
    } else {
        polls_in_step++;
    }
    if (step == cancel_at) { /* the polls of the step to cancel */
        cancel_what = what;
        polls_at = polls_in_step;
    }
    return step == cancel_at && polls_in_step >= cancel_poll;
}

static void test_cancel(void **state)
{
    (void)state;
    static unsigned char mb[1 << 20] __attribute__((aligned(8))); /* a workspace of its own */
    int total = 0, inner = 0, in_refine = 0;
    for (int k = 1; k <= 12; k++)
        for (int poll = 0; poll <= 2; poll += 2) {
            simrig s;
            simrig_default(&s);
            s.pan_cmd = 3;
            s.tilt_cmd = -2;
            ptcal_rig rig;
            simrig_rig(&s, &rig);
            ptcal_rig_result r;
            memset(&r, 0x5A, sizeof r);
            cancel_at = k;
            cancel_poll = poll;
            seen = polls_in_step = polls_at = 0;
            cancel_what = "";
            const ptcal_status st = ptcal_rig_calibrate(&rig, NULL, cancelling, NULL, mb, sizeof mb, &r);
            if (seen < k) /* past the last step: nothing to cancel */
                continue;
            if (poll > 0 && polls_at < poll) { /* a step without polls: it ran through */
                assert_int_equal(st, PTCAL_OK);
                free(s.frame);
                continue;
            }
            if (st != PTCAL_ERR_CANCELLED)
                fail_msg("cancel at step %d, poll %d: %s", k, poll, ptcal_strerror(st));
            assert_true(untouched(&r));
            assert_true(s.stopped == 1 && s.pan_cmd == 0 && s.tilt_cmd == 0);
            total++;
            inner += poll > 0;
            in_refine += poll > 0 && strcmp(cancel_what, "calibrating") == 0;
            free(s.frame);
        }
    print_message("cancelled at %d points, %d of them inside a step, %d inside the refinement\n", total, inner,
                  in_refine);
    assert_true(total >= 10 && inner >= 5 && in_refine == 1);
}

/* A camera that knows its size before streaming: a workspace one byte
 * short is refused before the camera is opened or an axis moves, and a
 * camera that then starts at another size than it said is a device error
 * (stopped again). */
static ptcal_status size_wrong(void *ctx, int *w, int *h)
{
    const simrig *s = ctx;
    *w = s->w + 2;
    *h = s->h;
    return PTCAL_OK;
}

static void test_size_before_streaming(void **state)
{
    (void)state;
    static unsigned char mb[1 << 20] __attribute__((aligned(8))); /* a workspace of its own */
    simrig s;
    simrig_default(&s);
    s.pan_cmd = 7; /* homing would zero it */
    ptcal_rig rig;
    simrig_rig(&s, &rig);
    int w = 0, h = 0;
    assert_int_equal(ptcal_rig_frame_size(&rig, &w, &h), PTCAL_OK);
    assert_true(w == 320 && h == 240);
    const size_t need = ptcal_rig_workspace_size(NULL, w, h);
    ptcal_rig_result r, keep;
    memset(&r, 0x5a, sizeof r);
    keep = r;
    assert_int_equal(ptcal_rig_calibrate(&rig, NULL, NULL, NULL, mb, need - 1, &r), PTCAL_ERR_WORKSPACE);
    assert_false(s.started);
    assert_true(s.pan_cmd == 7);
    assert_memory_equal(&r, &keep, sizeof r);
    ptcal_camera_ops wrong = *rig.camera.ops;
    wrong.size = size_wrong;
    rig.camera.ops = &wrong;
    assert_int_equal(ptcal_rig_calibrate(&rig, NULL, NULL, NULL, mb, sizeof mb, &r), PTCAL_ERR_DEVICE);
    assert_true(s.started && s.stopped == 1);
    assert_memory_equal(&r, &keep, sizeof r);
    wrong.size = NULL; /* no size op: the routine learns it from start */
    assert_int_equal(ptcal_rig_frame_size(&rig, &w, &h), PTCAL_ERR_ARG);
    s.w = 8;
    wrong.size = rig.camera.ops == &wrong ? simrig_camera_ops.size : NULL;
    assert_int_equal(ptcal_rig_frame_size(&rig, &w, &h), PTCAL_ERR_DEVICE);
    free(s.frame);
}

/* The plan sizes the aligner: its default budget follows the frame size,
 * a smaller budget is a smaller workspace, and out-of-range budget values
 * are refused by the size query (0). */
static void test_plan_budget(void **state)
{
    (void)state;
    ptcal_rig_plan p;
    ptcal_rig_plan_default(&p);
    assert_int_equal(ptcal_rig_align_points(&p, 160, 120), 500);
    assert_int_equal(ptcal_rig_align_points(&p, 240, 200), 500);
    assert_int_equal(ptcal_rig_align_points(&p, 256, 192), 512);
    assert_int_equal(ptcal_rig_align_points(&p, 320, 240), 800);
    assert_int_equal(ptcal_rig_align_points(&p, 640, 480), 3200);
    assert_int_equal(ptcal_rig_align_points(&p, 1280, 960), 10000);
    assert_int_equal(ptcal_rig_align_points(&p, 8, 8), 0);
    const size_t small = ptcal_rig_workspace_size(&p, 160, 120);
    p.align_points = 10000;
    const size_t big = ptcal_rig_workspace_size(&p, 160, 120);
    print_message("160x120 rig workspace: %zu B with the default budget, %zu B with 10000 points\n", small, big);
    assert_true(small > 0 && big > small + 100000); /* the aligner no longer the largest step */
    /* the refinement's patches follow the frame size too; an explicit
     * count, or 0 (no refinement), is taken as it is */
    ptcal_rig_plan_default(&p);
    assert_int_equal(p.track_points, PTCAL_RIG_TRACK_AUTO);
    assert_int_equal(ptcal_rig_track_points(&p, 160, 120), 100);
    assert_int_equal(ptcal_rig_track_points(&p, 320, 240), 100);
    assert_int_equal(ptcal_rig_track_points(&p, 640, 480), 200);
    assert_int_equal(ptcal_rig_track_points(&p, 1280, 960), 200);
    assert_int_equal(ptcal_rig_track_points(&p, 64, 48), 100);
    assert_int_equal(ptcal_rig_track_points(&p, 8, 8), 0);
    p.track_points = 0;
    assert_int_equal(ptcal_rig_track_points(&p, 160, 120), 0);
    p.track_points = 300;
    assert_int_equal(ptcal_rig_track_points(&p, 160, 120), 300);
    p.track_points = -2;
    assert_int_equal(ptcal_rig_workspace_size(&p, 160, 120), 0);
    /* the constant expression for static buffers covers the query, and is
     * not wildly larger (its largest steps are bounded, not summed; in the
     * size shape the refinement asks a fifth of the speed shape's bound) */
    static const int sz[][2] = {{16, 16},    {64, 48},     {160, 120},   {320, 240}, {640, 480},
                                {1280, 960}, {1920, 1080}, {4000, 3000}, {17, 4096}};
    for (size_t i = 0; i < sizeof sz / sizeof sz[0]; i++) {
        const size_t q = ptcal_rig_workspace_size(NULL, sz[i][0], sz[i][1]);
        const size_t m = PTCAL_RIG_WORKSPACE_SIZE(sz[i][0], sz[i][1]);
        if (!(q > 0 && q <= m && m <= 3 * q + 131072))
            fail_msg("%dx%d: the query %zu, the macro %zu", sz[i][0], sz[i][1], q, m);
    }
    static unsigned char fixed[PTCAL_RIG_WORKSPACE_SIZE(160, 120)];
    assert_true(sizeof fixed >= ptcal_rig_workspace_size(NULL, 160, 120));
    p.align_points = 10000;
    assert_int_equal(ptcal_rig_align_points(&p, 160, 120), 10000);
    const int bad[][3] = {{-1, PTCAL_ALIGN_SEARCH_AUTO, 0}, {0, 65, 0}, {0, -2, 0}, {0, 0, PTCAL_ALIGN_MAX_LEVELS + 1}};
    for (int i = 0; i < 4; i++) {
        ptcal_rig_plan_default(&p);
        p.align_points = bad[i][0];
        p.align_search = bad[i][1];
        p.align_levels = bad[i][2];
        assert_int_equal(ptcal_rig_workspace_size(&p, 160, 120), 0);
    }
}

static void test_gate_checks(void **state)
{
    (void)state;
    simrig s;
    ptcal_rig_result r;
    simrig_default(&s);
    s.k[0] = 240; /* fy stays 305 */
    assert_int_equal(run(&s, NULL, &r, sizeof work), PTCAL_OK);
    assert_true(fabs(r.calib.fx / r.calib.fy - 240.0 / 305.0) < 0.01);
    assert_int_equal(r.gate, PTCAL_GATE_ASPECT);
    assert_false(r.pass);
    ptcal_rig_plan p;
    ptcal_rig_plan_default(&p);
    p.max_rotation_error = (ptcal_real)1e-7;
    p.track_points = 0;                   /* the linear K alone: the homographies judge */
    p.distortion = PTCAL_DISTORTION_NONE; /* a lens declared distortion-free */
    simrig_default(&s);
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    assert_int_equal(r.gate, PTCAL_GATE_ROTATION);
    assert_false(r.refined);
    /* linear only with a lens model that allows distortion: nothing measured
     * it, so the gate cannot pass (found by fuzz_rig: k1 -0.07 at 92 x 76
     * gave a linear fx 10 % long that passed every other check) */
    p.max_rotation_error = (ptcal_real)0.02;
    p.distortion = PTCAL_DISTORTION_K1K2;
    simrig_default(&s);
    s.k1 = -0.066;
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    assert_true(r.gate & PTCAL_GATE_MODEL);
    assert_false(r.pass);
    ptcal_rig_plan_default(&p);
    p.max_rms_px = (ptcal_real)1e-4;
    simrig_default(&s);
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    assert_int_equal(r.gate, PTCAL_GATE_RMS);
    ptcal_rig_plan_default(&p);
    p.max_focal_sigma = (ptcal_real)1e-6;
    simrig_default(&s);
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    assert_int_equal(r.gate, PTCAL_GATE_SIGMA);
    ptcal_rig_plan_default(&p);
    p.max_corner_sigma = (ptcal_real)1e-5;
    simrig_default(&s);
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    assert_int_equal(r.gate, PTCAL_GATE_ALIGN);
    for (int i = 0; i < r.n; i++)
        assert_true(r.align[i].corner_sigma > (ptcal_real)1e-5 && r.align[i].corner_sigma < (ptcal_real)0.25);
}

/* A webcam-like lens (k1 = -0.25, k2 = 0.08): the routine recovers K, the
 * distortion and the servo gains; with the distortion model switched off,
 * it must fail the gate (the reprojection error shows the unmodelled
 * lens), never write a wrong K as a pass; and a mild lens (k1 = -0.1)
 * without a model fails it too. */
static void test_distorting_lens(void **state)
{
    (void)state;
    simrig s;
    ptcal_rig_result r;
    simrig_default(&s);
    s.k[2] = 0;
    s.k1 = -0.25;
    s.k2 = 0.08;
    assert_int_equal(run(&s, NULL, &r, sizeof work), PTCAL_OK);
    print_message("lens k1 -0.25: K %.2f %.2f %.2f %.2f, k1 %.4f k2 %.4f (sigma f %.3f), rms %.3f px, gains %.4f %.4f, "
                  "linear fx %.1f, %d of %d matches kept, gate %u\n",
                  (double)r.fx, (double)r.fy, (double)r.cx, (double)r.cy, (double)r.k1, (double)r.k2,
                  (double)r.refine.sigma[PTCAL_P_FX], (double)r.refine.rms_px, (double)r.pan_gain, (double)r.tilt_gain,
                  (double)r.calib.fx, r.refine.inliers, r.refine.n, r.gate);
    assert_true(r.pass && r.refined);
    assert_true(fabs(r.fx - 300) < 0.005 * 300 && fabs(r.fy - 305) < 0.005 * 305);
    assert_true(fabs(r.cx - 165) < 1.5 && fabs(r.cy - 118) < 1.5);
    assert_true(fabs(r.k1 + 0.25) < 0.01 && fabs(r.k2 - 0.08) < 0.02);
    assert_true(fabs(r.pan_gain - 1.07) < 0.01 && fabs(r.tilt_gain - 0.95) < 0.01);
    ptcal_rig_plan p;
    ptcal_rig_plan_default(&p);
    p.distortion = PTCAL_DISTORTION_NONE;
    const double ks[2] = {-0.25, -0.1};
    for (int i = 0; i < 2; i++) {
        simrig_default(&s);
        s.k[2] = 0;
        s.k1 = ks[i];
        assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
        print_message("lens k1 %.2f, no distortion model: fx %.1f, rms %.3f px, %d of %d matches kept, gate %u\n",
                      ks[i], (double)r.fx, (double)r.refine.rms_px, r.refine.inliers, r.refine.n, r.gate);
        assert_false(r.pass);
        assert_true(r.gate & PTCAL_GATE_MODEL);
    }
    /* a mild lens on a small frame (found by fuzz_rig: 127 x 84, k1 = -0.03):
     * a k1 k2 model fits no better to significance, but gives focal
     * lengths 5 % from the plan's; the data cannot test "no distortion",
     * and K depends on it, so the gate fails */
    camera(&s, 127, 84, (const double[5]){165.1, 167.4, 0, 55.8, 40.0}, -0.03, 0);
    s.noise = 1.45;
    ptcal_rig_plan_default(&p);
    p.distortion = PTCAL_DISTORTION_NONE;
    p.pan_deg = p.tilt_deg = 8;
    p.track_points = 120;
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    print_message("127 x 84, k1 -0.03, no distortion model: fx %.1f (truth 165.1), rms %.3f px, gate %u\n",
                  (double)r.fx, (double)r.refine.rms_px, r.gate);
    assert_false(r.pass);
    assert_true(r.gate & PTCAL_GATE_MODEL);
    ptcal_rig_plan_default(&p);
    p.distortion = PTCAL_DISTORTION_NONE;
    /* an undistorted lens without the model passes */
    simrig_default(&s);
    s.k[2] = 0;
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    print_message("no lens distortion, no model: fx %.2f, rms %.3f px, gate %u\n", (double)r.fx,
                  (double)r.refine.rms_px, r.gate);
    assert_true(r.pass);
    assert_true(fabs(r.fx - 300) < 0.005 * 300);
}

/* Square pixels declared: fx = fy is forced, so fx / fy cannot judge the
 * declaration; a free-aspect refit (or, linear only, a free-aspect linear
 * K) must.  Found by fuzz_rig: a 127 x 93 camera with fy / fx = 0.9
 * passed with fx = fy 3 % and 7 % off. */
static void test_square_pixels(void **state)
{
    (void)state;
    simrig s;
    ptcal_rig_result r;
    ptcal_rig_plan p;
    const double fys[3] = {300, 305, 270}; /* fx 300: square, 1.6 %, 10 % */
    for (int lin = 0; lin < 2; lin++)
        for (int i = 0; i < 3; i++) {
            ptcal_rig_plan_default(&p);
            p.constraints = PTCAL_SQUARE_PIXEL;
            if (lin) {
                p.track_points = 0;
                p.distortion = PTCAL_DISTORTION_NONE;
            }
            simrig_default(&s);
            s.k[1] = fys[i];
            s.k[2] = 0;
            if (lin)
                s.k1 = s.k2 = 0;
            assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
            print_message("square pixels declared, %s, fy/fx %.3f: f %.2f %.2f, gate %u\n", lin ? "linear" : "refined",
                          fys[i] / 300, (double)r.fx, (double)r.fy, r.gate);
            assert_true(r.fx == r.fy);
            if (i == 0) {
                assert_true(r.pass);
                assert_true(fabs(r.fx - 300) < 0.005 * 300);
            } else if (i == 2 || !lin) {
                /* 1.6 % is below what the linear K can tell (4 %) */
                assert_false(r.pass);
                assert_true(r.gate & PTCAL_GATE_ASPECT);
            }
        }
    /* the fuzz input's camera: 127 x 93, f 104.0 passed (truth 107.45, 96.71) */
    camera(&s, 127, 93, (const double[5]){107.45, 96.71, -1, 63.4, 42.1}, 0.0023, -0.014);
    ptcal_rig_plan_default(&p);
    p.constraints = PTCAL_SQUARE_PIXEL;
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    print_message("127 x 93, fy/fx 0.9, square declared: f %.2f, gate %u\n", (double)r.fx, r.gate);
    assert_false(r.pass);
    assert_true(r.gate & PTCAL_GATE_ASPECT);
    /* fuzz_rig again, linear only on a small noisy frame: 92 x 76, fy / fx
     * 1.06, noise 2.8, a tilt servo at 0.73.  The free-aspect linear K said
     * 0.968 (itself 4 % off) and f = 123.2 passed with fy 6 % short: the
     * check must count the linear K's own spread */
    camera(&s, 92, 76, (const double[5]){123.62, 131.06, 0.094, 46.0, 38.0}, 0, 0);
    memcpy(s.pan_axis, (const double[3]){0.0081, 0.9938, -0.0106}, sizeof s.pan_axis);
    memcpy(s.tilt_axis, (const double[3]){0.9938, 0.0364, 0.0288}, sizeof s.tilt_axis);
    s.tilt_gain = 0.73;
    s.noise = 2.81;
    s.seed = 120;
    ptcal_rig_plan_default(&p);
    p.constraints = PTCAL_SQUARE_PIXEL | PTCAL_ZERO_SKEW;
    p.track_points = 0;
    p.distortion = PTCAL_DISTORTION_NONE;
    p.method = PTCAL_METHOD_HARTLEY;
    p.pan_deg = 9.1f;
    p.tilt_deg = 7.6f;
    p.frames_per_pose = 1;
    p.settle_ms = 39;
    assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
    print_message("92 x 76, fy/fx 1.06, noise 2.8, linear, square declared: f %.2f, gate %u\n", (double)r.fx, r.gate);
    assert_true(fabs(r.fy / 131.06 - 1) > 0.05); /* the constrained K is wrong ... */
    assert_false(r.pass);                        /* ... so it must not pass */
    assert_true(r.gate & PTCAL_GATE_ASPECT);
}

/* The capture session on its own, as a recorder uses it: exposure locked
 * before streaming, the frame at a pose is the rendered view (the reference
 * again at (0, 0)), a camera that changes its frame size mid-run is a
 * device error, and end is safe twice. */
static void test_session(void **state)
{
    (void)state;
    simrig s;
    simrig_default(&s);
    s.noise = 0;
    ptcal_rig rig;
    simrig_rig(&s, &rig);
    ptcal_rig_session ses;
    s.w = 8; /* a camera that reports a frame too small to align */
    assert_int_equal(ptcal_rig_begin(&ses, &rig, NULL), PTCAL_ERR_DEVICE);
    assert_int_equal(s.stopped, 1);
    s.w = 320;
    s.stopped = 0;
    assert_int_equal(ptcal_rig_begin(&ses, &rig, NULL), PTCAL_OK);
    assert_true(s.locked && s.started && ses.width == 320 && ses.height == 240);
    static unsigned char a[320 * 240], b[320 * 240];
    static unsigned short sum[320 * 240];
    const size_t ss = ptcal_rig_capture_size(320, 240);
    assert_int_equal(ss, sizeof sum);
    assert_int_equal(ptcal_rig_home(&ses), PTCAL_OK);
    assert_int_equal(ptcal_rig_capture(&ses, 0, 0, sum, ss, a), PTCAL_OK);
    /* two frames a pose (the default) are averaged in place: no scratch;
     * more need the sums */
    assert_int_equal(ptcal_rig_capture(&ses, 0, 0, NULL, 0, b), PTCAL_OK);
    assert_memory_equal(a, b, sizeof a);
    ses.plan.frames_per_pose = 3;
    assert_int_equal(ptcal_rig_capture(&ses, 0, 0, sum, ss - 1, b), PTCAL_ERR_WORKSPACE);
    assert_int_equal(ptcal_rig_capture(&ses, 0, 0, NULL, 0, b), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_rig_capture(&ses, 0, 0, sum, ss, b), PTCAL_OK);
    assert_memory_equal(a, b, sizeof a); /* noise-free: sums and in-place agree */
    ses.plan.frames_per_pose = 2;
    assert_int_equal(ptcal_rig_capture(&ses, 5, 0, sum, ss, b), PTCAL_OK);
    assert_true(s.pan_cmd == 5);
    assert_true(memcmp(a, b, sizeof a) != 0);
    assert_int_equal(ptcal_rig_capture(&ses, 0, 0, sum, ss, b), PTCAL_OK);
    assert_memory_equal(a, b, sizeof a); /* noise-free: the same view */
    s.w = 160;                           /* the camera now delivers another size */
    assert_int_equal(ptcal_rig_capture(&ses, 0, 0, sum, ss, b), PTCAL_ERR_DEVICE);
    assert_int_equal(ptcal_rig_end(&ses), PTCAL_OK);
    assert_int_equal(s.stopped, 1);
    assert_int_equal(ptcal_rig_end(&ses), PTCAL_OK);
    assert_int_equal(s.stopped, 1);
    assert_int_equal(ptcal_rig_capture(&ses, 0, 0, sum, ss, b), PTCAL_ERR_ARG); /* not open */
    /* size queries: consistent and growing with the frame (overflow on a
     * 32-bit size_t is checked by test-mcu) */
    const size_t w1 = ptcal_rig_workspace_size(NULL, 160, 120), w2 = ptcal_rig_workspace_size(NULL, 320, 240);
    assert_true(w1 > 0 && w2 > w1);
    assert_int_equal(ptcal_rig_workspace_size(NULL, 8, 8), 0);
    assert_int_equal(ptcal_rig_capture_size(8, 8), 0);
    /* commanded H: a pan by a turns the image centre's ray by a */
    ptcal_real h[9];
    ptcal_rig_commanded_h(300, 320, 240, 10, 0, h);
    const double x = (h[0] * 159.5 + h[1] * 119.5 + h[2]) / (h[6] * 159.5 + h[7] * 119.5 + h[8]);
    assert_true(fabs(x - (159.5 - 300 * tan(10 * M_PI / 180))) < 1e-3);
}

/* The static-size macro is an upper bound of the query over frame sizes and
 * over the plans within its assumptions (the frame-size defaults of points
 * or fewer patches, either pose pattern, up to two frames a pose: more need
 * the capture's sums, 2 w h bytes, which the macro leaves out; any lens
 * model, constraints and pyramid), and the
 * query is the sum of the parts the workspace holds (independent of the
 * routine's layout: two frames, the matches and points of the default
 * patches, at least the aligner's workspace). */
static void test_static_size_bounds_query(void **state)
{
    (void)state;
    static const int sz[][2] = {{16, 16},     {33, 17},     {64, 48},     {92, 76},   {127, 84},  {160, 120},
                                {240, 180},   {320, 240},   {333, 222},   {640, 480}, {800, 600}, {1280, 960},
                                {1920, 1080}, {2592, 1944}, {4000, 3000}, {17, 4096}, {4096, 17}};
    int checked = 0;
    for (size_t i = 0; i < sizeof sz / sizeof sz[0]; i++) {
        const int w = sz[i][0], h = sz[i][1];
        for (int v = 0; v < 2 * 2 * 3 * 3; v++) {
            ptcal_rig_plan p;
            ptcal_rig_plan_default(&p);
            p.both_directions = v % 2;
            p.frames_per_pose = 1 + v / 2 % 2;
            p.track_points = (int[]){PTCAL_RIG_TRACK_AUTO, 0, 50}[v / 4 % 3];
            p.distortion = v / 12 == 1 ? PTCAL_DISTORTION_NONE : PTCAL_DISTORTION_K1K2;
            p.constraints = v / 12 == 2 ? PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL : PTCAL_ZERO_SKEW;
            p.align_levels = v / 12;
            const size_t q = ptcal_rig_workspace_size(&p, w, h), m = PTCAL_RIG_WORKSPACE_SIZE(w, h);
            const size_t px = (size_t)w * (size_t)h;
            const size_t tn = (size_t)ptcal_rig_track_points(&p, w, h), np = p.both_directions ? 4 : 2;
            const size_t parts = 2 * px + tn * (np * sizeof(ptcal_match) + 4 * sizeof(ptcal_real)) +
                                 ptcal_align_workspace_size(w, h, ptcal_rig_align_points(&p, w, h));
            if (!(q >= parts && q <= m))
                fail_msg("%dx%d plan %d: the query %zu, its parts %zu, the macro %zu", w, h, v, q, parts, m);
            checked++;
        }
    }
    print_message("static size >= query: %d sizes and plans\n", checked);
}

/* ptcal_rig_workspace_view reads the workspace of a run and writes
 * nothing into it (the square-pixel plans' records differ from a fresh
 * run's starting values, so a re-initialising view would show). */
static void test_view_writes_nothing(void **state)
{
    (void)state;
    static unsigned char before[1u << 20];
    for (int linear = 0; linear < 2; linear++) {
        simrig s;
        simrig_default(&s);
        ptcal_rig_plan p;
        ptcal_rig_plan_default(&p);
        p.constraints |= PTCAL_SQUARE_PIXEL;
        if (linear) {
            p.track_points = 0;
            p.distortion = PTCAL_DISTORTION_NONE;
        }
        const size_t need = ptcal_rig_workspace_size(&p, s.w, s.h);
        assert_true(need > 0 && need <= sizeof before);
        ptcal_rig_result r;
        assert_int_equal(run(&s, &p, &r, need), PTCAL_OK);
        memcpy(before, work, need);
        ptcal_rig_view v;
        assert_int_equal(ptcal_rig_workspace_view(&p, &r, work, &v), PTCAL_OK);
        assert_memory_equal(before, work, need);
        /* and what it shows is the run's: the reference inside the
         * workspace, the tracked matches between the reference and a pose */
        assert_true(v.reference >= work && v.reference + (size_t)s.w * (size_t)s.h <= work + need);
        assert_int_equal(v.n, linear ? 0 : r.refine.n);
        for (int k = 0; k < v.n; k++)
            assert_true(v.matches[k].a == 0 && v.matches[k].b >= 1 && v.matches[k].b <= r.n);
    }
}

/* The compact result: the same routine, the same bits as the full result's
 * fields, and the rest (per-pose reports, the linear and refined results)
 * in the workspace through the view; refined and linear. */
static void test_summary(void **state)
{
    (void)state;
    static ptcal_rig_result r;
    assert_true(sizeof(ptcal_rig_summary) <= 200 && sizeof(ptcal_rig_summary) * 16 < sizeof r);
    for (int linear = 0; linear < 2; linear++) {
        ptcal_rig_plan p;
        ptcal_rig_plan_default(&p);
        if (linear) {
            p.track_points = 0;
            p.distortion = PTCAL_DISTORTION_NONE;
        }
        simrig s;
        simrig_default(&s);
        assert_int_equal(run(&s, &p, &r, sizeof work), PTCAL_OK);
        simrig_default(&s);
        ptcal_rig rig;
        simrig_rig(&s, &rig);
        ptcal_rig_summary sm;
        assert_int_equal(ptcal_rig_calibrate_summary(&rig, &p, NULL, NULL, work, sizeof work, &sm), PTCAL_OK);
        /* against the simulated truth, then against the full result */
        assert_true(fabs(sm.K[0] - 300) < 1.5 && fabs(sm.K[4] - 305) < 1.5 && sm.K[8] == 1);
        assert_true(fabs(sm.pan_gain - 1.07) < 0.01 && fabs(sm.tilt_gain - 0.95) < 0.01);
        assert_true(sm.pass && sm.gate == 0 && sm.refined == !linear && sm.n == 4);
        assert_true(s.stopped == 1 && s.pan_cmd == 0 && s.tilt_cmd == 0);
        assert_memory_equal(sm.K, r.K, sizeof r.K);
        assert_true(sm.k1 == r.k1 && sm.k2 == r.k2 && sm.pan_gain == r.pan_gain && sm.tilt_gain == r.tilt_gain);
        assert_true(sm.width == r.width && sm.height == r.height && sm.pass == r.pass && sm.gate == r.gate);
        ptcal_rig_view v;
        assert_int_equal(ptcal_rig_summary_view(&p, &sm, work, &v), PTCAL_OK);
        assert_int_equal(v.poses, r.n);
        assert_memory_equal(v.calib, &r.calib, sizeof r.calib);
        for (int i = 0; i < r.n; i++) {
            assert_true(v.commanded_deg[i] == r.commanded_deg[i] && v.measured_deg[i] == r.measured_deg[i]);
            assert_memory_equal(&v.align[i], &r.align[i], sizeof r.align[i]);
        }
        if (linear) {
            assert_null(v.refine);
            assert_int_equal(v.n, 0);
            /* the linear K's spread: small on clean frames, but measured */
            assert_true(sm.sigma[PTCAL_P_FX] > 0 && sm.sigma[PTCAL_P_FX] < 0.01 * sm.K[0]);
            assert_true(sm.sigma[PTCAL_P_FY] > 0 && sm.sigma[PTCAL_P_FY] < 0.01 * sm.K[4] && sm.rms_px == 0);
        } else {
            assert_non_null(v.refine);
            assert_memory_equal(v.refine, &r.refine, sizeof r.refine);
            assert_memory_equal(sm.sigma, r.refine.sigma, sizeof sm.sigma);
            assert_true(sm.rms_px == r.refine.rms_px && v.n == r.refine.n);
        }
    }
    assert_int_equal(ptcal_rig_calibrate_summary(NULL, NULL, NULL, NULL, work, sizeof work, NULL), PTCAL_ERR_ARG);
    assert_int_equal(ptcal_rig_summary_view(NULL, NULL, work, &(ptcal_rig_view){0}), PTCAL_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_recovers_rig),
        cmocka_unit_test(test_faults),
        cmocka_unit_test(test_gate),
        cmocka_unit_test(test_gate_checks),
        cmocka_unit_test(test_plan_budget),
        cmocka_unit_test(test_static_size_bounds_query),
        cmocka_unit_test(test_view_writes_nothing),
        cmocka_unit_test(test_summary),
        cmocka_unit_test(test_size_before_streaming),
        cmocka_unit_test(test_cancel),
        cmocka_unit_test(test_session),
        cmocka_unit_test(test_distorting_lens),
        cmocka_unit_test(test_square_pixels),
    };
    return cmocka_run_group_tests_name(IS_FLOAT ? "rig (float)" : "rig (double)", tests, NULL, NULL);
}
