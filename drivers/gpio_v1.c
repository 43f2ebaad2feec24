/* SPDX-License-Identifier: MIT */
/* gpio_line.h over libgpiod 1.x (API v1, Debian 12): the library finds a
 * line by name over every chip (gpiod_line_find), and a line is its own
 * handle. */
#include "gpio_line.h"

#include <gpiod.h>

/* The handle is the libgpiod line itself (never dereferenced as ours). */
static ptcal__gpio_line *handle(struct gpiod_line *l) { return (ptcal__gpio_line *)(void *)l; }
static struct gpiod_line *line_of(ptcal__gpio_line *l) { return (struct gpiod_line *)(void *)l; }

/* The found line requested by req (0 or -1): the status, *out set on
 * success; a line whose request failed is closed. */
static ptcal_status requested(struct gpiod_line *l, int req, ptcal__gpio_line **out)
{
    if (req != 0) {
        gpiod_line_close_chip(l);
        return PTCAL_ERR_DEVICE;
    }
    *out = handle(l);
    return PTCAL_OK;
}

ptcal_status ptcal__gpio_output(const char *name, const char *consumer, int value, ptcal__gpio_line **out)
{
    *out = NULL;
    struct gpiod_line *l = gpiod_line_find(name);
    if (!l)
        return PTCAL_ERR_NO_DEVICE;
    return requested(l, gpiod_line_request_output(l, consumer, value), out);
}

ptcal_status ptcal__gpio_falling_input(const char *name, const char *consumer, ptcal__gpio_line **out)
{
    *out = NULL;
    struct gpiod_line *l = gpiod_line_find(name);
    if (!l)
        return PTCAL_ERR_NO_DEVICE;
    return requested(l, gpiod_line_request_falling_edge_events_flags(l, consumer, GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP),
                     out);
}

int ptcal__gpio_set(ptcal__gpio_line *l, int value) { return gpiod_line_set_value(line_of(l), value) == 0 ? 0 : -1; }

int ptcal__gpio_get(ptcal__gpio_line *l)
{
    const int v = gpiod_line_get_value(line_of(l));
    return v < 0 ? -1 : v != 0;
}

int ptcal__gpio_edge(ptcal__gpio_line *l)
{
    struct timespec zero = {0, 0};
    const int ev = gpiod_line_event_wait(line_of(l), &zero);
    if (ev <= 0)
        return ev < 0 ? -1 : 0;
    struct gpiod_line_event e;
    return gpiod_line_event_read(line_of(l), &e) == 0 ? 1 : -1;
}

void ptcal__gpio_release(ptcal__gpio_line *l)
{
    if (!l)
        return;
    gpiod_line_release(line_of(l));
    gpiod_line_close_chip(line_of(l));
}
