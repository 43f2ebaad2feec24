/* SPDX-License-Identifier: MIT */
/* Step/dir stepper on GPIO lines (gpio_line.h: libgpiod v1 or v2). */
#define _DEFAULT_SOURCE
#include "stepper.h"

#include <errno.h>
#include <math.h>
#include <string.h>
#include <time.h>

#include "gpio_line.h"

#define CONSUMER "ptcal"

void ptcal_stepper_config_default(ptcal_stepper_config *c)
{
    memset(c, 0, sizeof *c);
    c->enable_active_low = 1;
    c->dir_positive = 1;
    c->steps_per_deg = 200.0 * 16 / 360.0; /* 1.8 deg motor, 1/16 microstepping */
    c->min_deg = -90;
    c->max_deg = 90;
    c->max_speed = 800;
    c->accel = 2000;
    c->home_offset_deg = -90;
    c->debounce_ms = 5;
    c->home_max_steps = 200 * 16;
}

static void sleep_ns(long ns)
{
    struct timespec t = {ns / 1000000000L, ns % 1000000000L};
    while (clock_nanosleep(CLOCK_MONOTONIC, 0, &t, &t) == EINTR) {
    }
}

ptcal_status ptcal_stepper_open(const ptcal_stepper_config *cfg, ptcal_stepper *s)
{
    if (!s || !cfg || !cfg->step_line || !cfg->dir_line || !(cfg->steps_per_deg > 0) || !(cfg->max_speed > 0) ||
        !(cfg->accel > 0) || cfg->min_deg >= cfg->max_deg)
        return PTCAL_ERR_ARG;
    memset(s, 0, sizeof *s);
    s->cfg = *cfg;
    ptcal_status st = ptcal__gpio_output(cfg->step_line, CONSUMER, 0, &s->step);
    if (st == PTCAL_OK)
        st = ptcal__gpio_output(cfg->dir_line, CONSUMER, 0, &s->dir);
    if (st == PTCAL_OK && cfg->enable_line)
        st = ptcal__gpio_output(cfg->enable_line, CONSUMER, cfg->enable_active_low ? 1 : 0, &s->enable); /* disabled */
    if (st == PTCAL_OK && cfg->home_line)
        st = ptcal__gpio_falling_input(cfg->home_line, CONSUMER, &s->home); /* a switch to ground */
    if (st != PTCAL_OK)
        ptcal_stepper_close(s);
    return st;
}

void ptcal_stepper_close(ptcal_stepper *s)
{
    ptcal__gpio_line **ls[4] = {&s->step, &s->dir, &s->enable, &s->home};
    if (s->enable)
        ptcal__gpio_set(s->enable, s->cfg.enable_active_low ? 1 : 0);
    for (int i = 0; i < 4; i++) {
        ptcal__gpio_release(*ls[i]);
        *ls[i] = NULL;
    }
}

static ptcal_status set_enable(ptcal_stepper *s, int on)
{
    if (!s->enable)
        return PTCAL_OK;
    int v = s->cfg.enable_active_low ? !on : on;
    return ptcal__gpio_set(s->enable, v) == 0 ? PTCAL_OK : PTCAL_ERR_DEVICE;
}

static ptcal_status pulse(ptcal_stepper *s, long period_ns)
{
    if (ptcal__gpio_set(s->step, 1) != 0)
        return PTCAL_ERR_DEVICE;
    sleep_ns(2000); /* >= 2 us high: DRV8825 1.9 us */
    if (ptcal__gpio_set(s->step, 0) != 0)
        return PTCAL_ERR_DEVICE;
    sleep_ns(period_ns > 4000 ? period_ns - 2000 : 2000);
    return PTCAL_OK;
}

/* Period of step i of n under the trapezoidal ramp (v^2 = 2 a x). */
static long period_ns(const ptcal_stepper_config *c, long i, long n)
{
    long from_end = n - 1 - i, k = i < from_end ? i : from_end;
    double v = sqrt(2.0 * c->accel * (double)(k + 1));
    if (v > c->max_speed)
        v = c->max_speed;
    return (long)(1e9 / v);
}

ptcal_status ptcal_stepper_steps(ptcal_stepper *s, long n)
{
    if (n == 0)
        return PTCAL_OK;
    int up = n > 0;
    if (ptcal__gpio_set(s->dir, up == s->cfg.dir_positive ? 1 : 0) != 0)
        return PTCAL_ERR_DEVICE;
    sleep_ns(1000); /* DIR set-up before the edge: 650 ns on a DRV8825 */
    long m = n < 0 ? -n : n;
    for (long i = 0; i < m; i++) {
        ptcal_status st = pulse(s, period_ns(&s->cfg, i, m));
        if (st != PTCAL_OK)
            return st;
        s->position += up ? 1 : -1;
    }
    return PTCAL_OK;
}

static ptcal_status st_move(void *ctx, ptcal_real deg)
{
    ptcal_stepper *s = ctx;
    if (!isfinite((double)deg) || deg < s->cfg.min_deg || deg > s->cfg.max_deg)
        return PTCAL_ERR_ARG; /* refused, never stepped */
    if (!s->homed)
        return PTCAL_ERR_DEVICE;
    long target = lround(((double)deg - (double)s->cfg.home_offset_deg) * (double)s->cfg.steps_per_deg);
    ptcal_status st = set_enable(s, 1);
    if (st == PTCAL_OK)
        st = ptcal_stepper_steps(s, target - s->position);
    return st;
}

static ptcal_status st_wait(void *ctx, int timeout_ms)
{
    (void)ctx;
    (void)timeout_ms;
    return PTCAL_OK; /* moves are synchronous */
}

/* Step towards the switch until a debounced falling edge. */
static ptcal_status st_home(void *ctx)
{
    ptcal_stepper *s = ctx;
    if (!s->home) {
        s->position = 0; /* no switch: where it is counts as home */
        s->homed = 1;
        return PTCAL_OK;
    }
    ptcal_status st = set_enable(s, 1);
    if (st != PTCAL_OK)
        return st;
    if (ptcal__gpio_set(s->dir, s->cfg.dir_positive ? 0 : 1) != 0)
        return PTCAL_ERR_DEVICE;
    const long slow = (long)(1e9 / ((double)s->cfg.max_speed / 4));
    int contact = 0; /* an edge was seen: confirm the level after each step */
    for (int i = 0; i < s->cfg.home_max_steps; i++) {
        st = pulse(s, slow);
        if (st != PTCAL_OK)
            return st;
        const int ev = ptcal__gpio_edge(s->home);
        if (ev < 0)
            return PTCAL_ERR_DEVICE;
        if (ev > 0)
            contact = 1;
        if (!contact)
            continue;
        /* debounce: the switch must read closed (low) once the delay passed;
         * after a bounce keep stepping and checking */
        sleep_ns((long)s->cfg.debounce_ms * 1000000L);
        int v = ptcal__gpio_get(s->home);
        if (v < 0)
            return PTCAL_ERR_DEVICE;
        if (v == 0) {
            s->position = 0;
            s->homed = 1;
            return PTCAL_OK;
        }
    }
    return PTCAL_ERR_TIMEOUT; /* never reached the switch */
}

static ptcal_status st_position(void *ctx, ptcal_real *deg)
{
    ptcal_stepper *s = ctx;
    if (!s->homed)
        return PTCAL_ERR_DEVICE;
    *deg = (ptcal_real)((double)s->position / (double)s->cfg.steps_per_deg + (double)s->cfg.home_offset_deg);
    return PTCAL_OK;
}

const ptcal_axis_ops ptcal_stepper_axis_ops = {
    .home = st_home, .move = st_move, .wait = st_wait, .position = st_position};
