/* SPDX-License-Identifier: MIT */
/*
 * The GPIO lines of the stepper driver, found by name, behind one thin
 * layer so that each libgpiod API is one file: gpio_v1.c (libgpiod 1.x,
 * Debian 12) or gpio_v2.c (libgpiod 2.x, Debian 13).  The Makefile builds
 * the one that pkg-config's libgpiod version asks for.  Values are logical
 * levels, 0 or 1 (no active-low inversion is requested).  Internal to the
 * drivers (ptcal__: not exported by libptcal_drivers.so).  Host code
 * (Linux, user space).
 */
#ifndef PTCAL_GPIO_LINE_H
#define PTCAL_GPIO_LINE_H

#include "ptcal/ptcal.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A requested line (each backend's own). */
typedef struct ptcal__gpio_line ptcal__gpio_line;

/* Find the line called name and request it as an output at value, for
 * consumer.  PTCAL_ERR_NO_DEVICE when no line has that name,
 * PTCAL_ERR_DEVICE when the request fails; *out is then NULL. */
ptcal_status ptcal__gpio_output(const char *name, const char *consumer, int value, ptcal__gpio_line **out);
/* The same for an input with the pull-up on and falling edges reported
 * (a switch to ground). */
ptcal_status ptcal__gpio_falling_input(const char *name, const char *consumer, ptcal__gpio_line **out);
/* 0, or -1 when the value could not be set. */
int ptcal__gpio_set(ptcal__gpio_line *l, int value);
/* 0 or 1, or -1 when the value could not be read. */
int ptcal__gpio_get(ptcal__gpio_line *l);
/* Without waiting: 1 when a falling edge was pending (one is consumed), 0
 * when none is, -1 on an error. */
int ptcal__gpio_edge(ptcal__gpio_line *l);
/* Release the line (NULL: nothing). */
void ptcal__gpio_release(ptcal__gpio_line *l);

#ifdef __cplusplus
}
#endif

#endif
