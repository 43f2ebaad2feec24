/* SPDX-License-Identifier: MIT */
/* libFuzzer: the startup routine, ptcal_rig_calibrate, against a simulated
 * rig (ports/sim/simrig.h) whose every parameter comes from the input:
 * frame size, K, lens, rig axes, servo gains, noise, a servo that reads
 * back off, faults (a grab failing, the frame shrinking, waits timing out
 * or hanging, a slow clock), and the plan (angles, frames, deadline,
 * tracking, lens model, method, workspace one byte short).  Invariants:
 *  - on error the result is untouched and a started camera is stopped;
 *  - on OK K is finite with positive focal lengths and the axes are home;
 *  - a result that passes the gate is right: focal lengths within 5 % of
 *    the simulated truth (a wrong K must fail the gate, never pass). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ptcal/ptcal.h"
#include "simrig.h"

static double u(const unsigned char **d, size_t *n) /* [0, 1) from one byte */
{
    if (!*n)
        return 0.5;
    const double v = **d / 256.0;
    (*d)++;
    (*n)--;
    return v;
}

int LLVMFuzzerTestOneInput(const unsigned char *d, size_t n)
{
    simrig s;
    simrig_default(&s);
    s.w = 48 + (int)(u(&d, &n) * 113);
    s.h = 48 + (int)(u(&d, &n) * 73);
    const double f = 0.6 * s.w + u(&d, &n) * 1.4 * s.w;
    s.k[0] = f;
    s.k[1] = f * (0.9 + 0.2 * u(&d, &n));
    s.k[2] = (u(&d, &n) - 0.5) * 2;
    s.k[3] = s.w * (0.4 + 0.2 * u(&d, &n));
    s.k[4] = s.h * (0.4 + 0.2 * u(&d, &n));
    s.k1 = (u(&d, &n) - 0.5) * 0.6;
    s.k2 = (u(&d, &n) - 0.5) * 0.2;
    for (int i = 0; i < 3; i++) {
        s.pan_axis[i] += (u(&d, &n) - 0.5) * 0.2;
        s.tilt_axis[i] += (u(&d, &n) - 0.5) * 0.2;
    }
    s.pan_gain = 0.5 + u(&d, &n);
    s.tilt_gain = 0.5 + u(&d, &n);
    s.noise = u(&d, &n) * 6;
    s.seed = (unsigned)(u(&d, &n) * 256);
    const unsigned faults = (unsigned)(u(&d, &n) * 256);
    if (faults & 1)
        s.grab_fail_at = 1 + (int)(u(&d, &n) * 12), s.grab_fail_status = PTCAL_ERR_NO_DEVICE;
    if (faults & 2)
        s.shrink_at = 1 + (int)(u(&d, &n) * 12);
    if (faults & 4)
        s.wait_fail = 1;
    if (faults & 8)
        s.wait_hang = 1;
    if (faults & 16)
        s.stuck_deg = (u(&d, &n) - 0.5) * 4;
    if (faults & 32)
        s.ms_per_sleep = (long)(u(&d, &n) * 2000);

    ptcal_rig_plan p;
    ptcal_rig_plan_default(&p);
    p.settle_ms = (int)(u(&d, &n) * 50);
    p.pan_deg = (ptcal_real)(1 + u(&d, &n) * 14);
    p.tilt_deg = (ptcal_real)(1 + u(&d, &n) * 14);
    p.both_directions = u(&d, &n) < 0.7;
    p.frames_per_pose = 1 + (int)(u(&d, &n) * 3);
    p.deadline_ms = u(&d, &n) < 0.2 ? (long)(u(&d, &n) * 5000) : 60000;
    p.track_points = u(&d, &n) < 0.3 ? 0 : 20 + (int)(u(&d, &n) * 200);
    p.distortion = (ptcal_distortion)(int)(u(&d, &n) * 3);
    p.method = (ptcal_method)(int)(u(&d, &n) * 5);
    if (u(&d, &n) < 0.5)
        p.constraints |= PTCAL_SQUARE_PIXEL;
    const int short_by = u(&d, &n) < 0.1;

    const size_t need = ptcal_rig_workspace_size(&p, s.w, s.h);
    if (!need)
        return 0;
    void *work = malloc(need);
    if (!work)
        return 0;
    ptcal_rig rig;
    simrig_rig(&s, &rig);
    ptcal_rig_result r, keep;
    memset(&r, 0x5a, sizeof r);
    keep = r;
    const ptcal_status st = ptcal_rig_calibrate(&rig, &p, NULL, NULL, work, need - (size_t)short_by, &r);
    free(work);
    if (short_by && st == PTCAL_OK)
        __builtin_trap();
    if (st != PTCAL_OK) {
        if (memcmp(&r, &keep, sizeof r) != 0)
            __builtin_trap();
        if (s.started && !s.stopped)
            __builtin_trap();
        free(s.frame);
        return 0;
    }
    free(s.frame);
    if (!isfinite(r.fx) || !isfinite(r.fy) || !isfinite(r.cx) || !isfinite(r.cy) || !isfinite(r.skew) ||
        !(r.fx > 0) || !(r.fy > 0) || !isfinite(r.k1) || !isfinite(r.k2))
        __builtin_trap();
    if (s.pan_cmd != 0 || s.tilt_cmd != 0)
        __builtin_trap();
    /* a pass is right, but for a lens the plan declared distortion-free
     * while the simulated one distorts (nothing can tell without tracking) */
    const int declared_wrong = p.distortion == PTCAL_DISTORTION_NONE && (s.k1 != 0 || s.k2 != 0) && !r.refined;
    if (r.pass && !declared_wrong && (fabs(r.fx / s.k[0] - 1) > 0.05 || fabs(r.fy / s.k[1] - 1) > 0.05))
        __builtin_trap();
    return 0;
}
