/* SPDX-License-Identifier: MIT */
/* The stepper axis against a simulated stepper: steps counted from the STEP
 * edges and DIR, a home switch that closes at a known position and bounces
 * once.  With libgpiod v1 the driver runs through its v1 backend
 * (gpio_v1.c) with libgpiod's calls replaced by -Wl,--wrap; with
 * TEST_GPIO_LAYER (the Makefile's choice under libgpiod v2) the simulation
 * stands in for gpio_line.h itself. */
#define _DEFAULT_SOURCE
#include <string.h>

#include "testutil.h"
#include "stepper.h"

enum { L_STEP = 1, L_DIR, L_EN, L_HOME };
static struct {
    long pos; /* motor position in steps (truth) */
    int step_level, dir_level, en_level;
    long switch_at; /* the switch is closed (low) at pos <= switch_at */
    int bounce;     /* the first contact reads open once */
    int pending_edge;
    long max_abs_rate; /* not measured; steps are counted */
    int released, missing_line;
    long steps_total;
} sim;

/* The line called name (0: none). */
static int sim_find(const char *name)
{
    static const char *const names[] = {NULL, "PAN_STEP", "PAN_DIR", "PAN_EN", "PAN_HOME"};
    for (int id = L_STEP; id <= L_HOME && !sim.missing_line; id++)
        if (!strcmp(name, names[id]))
            return id;
    return 0;
}

static int switch_closed(void) { return sim.pos <= sim.switch_at; }

/* Line id driven to v: 0, or -1 for a line that is not an output. */
static int sim_set(int id, int v)
{
    switch (id) {
    case L_STEP:
        if (v && !sim.step_level && sim.en_level == 0) { /* rising edge, enabled (active low) */
            int was = switch_closed();
            sim.pos += sim.dir_level ? 1 : -1;
            sim.steps_total++;
            if (!was && switch_closed())
                sim.pending_edge = 1;
        }
        sim.step_level = v;
        return 0;
    case L_DIR: sim.dir_level = v; return 0;
    case L_EN: sim.en_level = v; return 0;
    default: return -1;
    }
}

/* The switch's level (low: closed), -1 for another line. */
static int sim_get(int id)
{
    if (id != L_HOME)
        return -1;
    if (sim.bounce) {
        sim.bounce = 0;
        return 1; /* bounced open */
    }
    return switch_closed() ? 0 : 1;
}

#ifdef TEST_GPIO_LAYER
#include "gpio_line.h"

struct ptcal__gpio_line {
    int id;
};
static ptcal__gpio_line lines[] = {{0}, {L_STEP}, {L_DIR}, {L_EN}, {L_HOME}};

ptcal_status ptcal__gpio_output(const char *name, const char *consumer, int value, ptcal__gpio_line **out)
{
    (void)consumer;
    const int id = sim_find(name);
    *out = id && id != L_HOME ? &lines[id] : NULL;
    if (id == L_EN)
        sim.en_level = value;
    return *out ? PTCAL_OK : id ? PTCAL_ERR_DEVICE : PTCAL_ERR_NO_DEVICE;
}

ptcal_status ptcal__gpio_falling_input(const char *name, const char *consumer, ptcal__gpio_line **out)
{
    (void)consumer;
    const int id = sim_find(name);
    *out = id == L_HOME ? &lines[id] : NULL;
    return *out ? PTCAL_OK : id ? PTCAL_ERR_DEVICE : PTCAL_ERR_NO_DEVICE;
}

int ptcal__gpio_set(ptcal__gpio_line *l, int value) { return sim_set(l->id, value); }
int ptcal__gpio_get(ptcal__gpio_line *l) { return sim_get(l->id); }

int ptcal__gpio_edge(ptcal__gpio_line *l)
{
    const int e = l->id == L_HOME ? sim.pending_edge : -1;
    sim.pending_edge = 0;
    return e;
}

void ptcal__gpio_release(ptcal__gpio_line *l)
{
    if (l)
        sim.released++;
}
#else
#include <gpiod.h>

static struct gpiod_line *fake(int id) { return (struct gpiod_line *)(size_t)(0x1000 + id); }
static int id_of(struct gpiod_line *l) { return (int)((size_t)l - 0x1000); }

struct gpiod_line *__wrap_gpiod_line_find(const char *name)
{
    const int id = sim_find(name);
    return id ? fake(id) : NULL;
}

int __wrap_gpiod_line_request_output(struct gpiod_line *l, const char *consumer, int v)
{
    (void)consumer;
    if (id_of(l) == L_EN)
        sim.en_level = v;
    return 0;
}

int __wrap_gpiod_line_request_falling_edge_events_flags(struct gpiod_line *l, const char *c, int flags)
{
    (void)l, (void)c;
    return (flags & GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP) ? 0 : -1;
}

int __wrap_gpiod_line_set_value(struct gpiod_line *l, int v) { return sim_set(id_of(l), v); }

int __wrap_gpiod_line_get_value(struct gpiod_line *l) { return sim_get(id_of(l)); }

int __wrap_gpiod_line_event_wait(struct gpiod_line *l, const struct timespec *t)
{
    (void)l, (void)t;
    return sim.pending_edge;
}

int __wrap_gpiod_line_event_read(struct gpiod_line *l, struct gpiod_line_event *e)
{
    (void)l;
    memset(e, 0, sizeof *e);
    e->event_type = GPIOD_LINE_EVENT_FALLING_EDGE;
    sim.pending_edge = 0;
    return 0;
}

void __wrap_gpiod_line_release(struct gpiod_line *l)
{
    (void)l;
    sim.released++;
}

void __wrap_gpiod_line_close_chip(struct gpiod_line *l) { (void)l; }
#endif

static void config(ptcal_stepper_config *c)
{
    ptcal_stepper_config_default(c);
    c->step_line = "PAN_STEP";
    c->dir_line = "PAN_DIR";
    c->enable_line = "PAN_EN";
    c->home_line = "PAN_HOME";
    c->steps_per_deg = 10;
    c->max_speed = 40000;
    c->accel = 400000;
    c->home_offset_deg = -30;
    c->min_deg = -30;
    c->max_deg = 30;
    c->debounce_ms = 1;
    c->home_max_steps = 2000;
}

static void test_home_and_move(void **state)
{
    (void)state;
    memset(&sim, 0, sizeof sim);
    sim.pos = 137;        /* wherever it was at power-on */
    sim.switch_at = -150; /* the switch */
    sim.bounce = 1;
    ptcal_stepper_config c;
    config(&c);
    ptcal_stepper s;
    assert_int_equal(ptcal_stepper_open(&c, &s), PTCAL_OK);
    assert_int_equal(sim.en_level, 1); /* requested disabled (active low) */
    const ptcal_axis_ops *ops = &ptcal_stepper_axis_ops;
    assert_int_equal(ops->move(&s, 5), PTCAL_ERR_DEVICE); /* not homed yet */
    assert_int_equal(ops->home(&s), PTCAL_OK);
    /* homed on the switch despite the bounce: one step past the first contact */
    assert_true(sim.pos <= sim.switch_at && sim.pos >= sim.switch_at - 2);
    const long at_home = sim.pos;
    /* 0 deg is 30 deg from the switch: 300 steps */
    assert_int_equal(ops->move(&s, 0), PTCAL_OK);
    assert_int_equal(sim.pos - at_home, 300);
    assert_int_equal(ops->move(&s, 12.5), PTCAL_OK);
    assert_int_equal(sim.pos - at_home, 425);
    assert_int_equal(ops->move(&s, -7.5), PTCAL_OK);
    assert_int_equal(sim.pos - at_home, 225);
    assert_int_equal(ops->wait(&s, 100), PTCAL_OK);
    ptcal_real pos;
    assert_int_equal(ops->position(&s, &pos), PTCAL_OK);
    assert_true(fabs(pos + 7.5) < 1e-9);
    /* outside the limits: refused, no step taken */
    long before = sim.steps_total;
    assert_int_equal(ops->move(&s, 31), PTCAL_ERR_ARG);
    assert_int_equal(ops->move(&s, (ptcal_real)NAN), PTCAL_ERR_ARG);
    assert_int_equal(sim.steps_total, before);
    ptcal_stepper_close(&s);
    assert_int_equal(sim.released, 4);
    assert_int_equal(sim.en_level, 1); /* disabled again */
}

static void test_failures(void **state)
{
    (void)state;
    ptcal_stepper_config c;
    config(&c);
    ptcal_stepper s;
    /* a line that is not there */
    memset(&sim, 0, sizeof sim);
    sim.missing_line = 1;
    assert_int_equal(ptcal_stepper_open(&c, &s), PTCAL_ERR_NO_DEVICE);
    /* a switch that never closes: homing gives up */
    memset(&sim, 0, sizeof sim);
    sim.switch_at = -100000;
    assert_int_equal(ptcal_stepper_open(&c, &s), PTCAL_OK);
    const ptcal_axis_ops *ops = &ptcal_stepper_axis_ops;
    assert_int_equal(ops->home(&s), PTCAL_ERR_TIMEOUT);
    assert_int_equal(sim.steps_total, c.home_max_steps);
    ptcal_stepper_close(&s);
    c.steps_per_deg = 0;
    assert_int_equal(ptcal_stepper_open(&c, &s), PTCAL_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_home_and_move),
        cmocka_unit_test(test_failures),
    };
    return cmocka_run_group_tests_name("stepper driver", tests, NULL, NULL);
}
