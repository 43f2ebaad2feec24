/* SPDX-License-Identifier: MIT */
/*
 * A step/dir stepper axis on GPIO lines through libgpiod (gpio_line.h: the
 * v1 API of Debian 12 or the v2 API of Debian 13), behind ptcal_axis_ops:
 * an enable line, a home switch (falling edge, pull-up, software debounce),
 * a trapezoidal acceleration ramp, steps per degree and angle limits.
 * Lines are found by name, never by number.
 * The driver timing (STEP high/low, DIR set-up) covers A4988, DRV8825 and
 * TMC2209 (2 us / 650 ns minimum).  Host code (Linux, user space).
 */
#ifndef PTCAL_STEPPER_H
#define PTCAL_STEPPER_H

#include "ptcal/rig.h"

#ifdef __cplusplus
extern "C" {
#endif

struct ptcal__gpio_line; /* gpio_line.h */

typedef struct ptcal_stepper_config {
    const char *step_line, *dir_line, *enable_line, *home_line; /* line names */
    int enable_active_low;                                      /* A4988 / DRV8825 EN is active low (1) */
    int dir_positive;                                           /* DIR level for positive angles (1) */
    ptcal_real steps_per_deg;                                   /* full steps x microsteps / 360 x gearing */
    ptcal_real min_deg, max_deg;
    ptcal_real max_speed;       /* steps per second (800) */
    ptcal_real accel;           /* steps per second^2 (2000) */
    ptcal_real home_offset_deg; /* angle of the home switch (min_deg) */
    int debounce_ms;            /* a switch edge counts when stable this long (5) */
    int home_max_steps;         /* give up homing after this many steps */
} ptcal_stepper_config;

typedef struct ptcal_stepper {
    ptcal_stepper_config cfg;
    struct ptcal__gpio_line *step, *dir, *enable, *home;
    long position; /* steps from home */
    int homed;
} ptcal_stepper;

void ptcal_stepper_config_default(ptcal_stepper_config *c);
/* Find and request the lines.  PTCAL_ERR_NO_DEVICE when a line name is not
 * found, PTCAL_ERR_DEVICE when a request fails. */
ptcal_status ptcal_stepper_open(const ptcal_stepper_config *cfg, ptcal_stepper *s);
void ptcal_stepper_close(ptcal_stepper *s);
/* Move by n steps (signed) with the ramp. */
ptcal_status ptcal_stepper_steps(ptcal_stepper *s, long n);
/* The axis ops; the context is an open ptcal_stepper. */
extern const ptcal_axis_ops ptcal_stepper_axis_ops;

#ifdef __cplusplus
}
#endif

#endif
