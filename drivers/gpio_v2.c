/* SPDX-License-Identifier: MIT */
/*
 * gpio_line.h over libgpiod 2.x (API v2, Debian 13).  v2 has no global
 * lookup by name (v1's gpiod_line_find): every GPIO chip under /dev is
 * asked in name order, as v1 did, and the first that has the line is
 * used.  A line is one request of one offset on its chip.  Written to the
 * documented v2 API (gpiod.h of libgpiod 2.0 and later); Debian 12 has
 * only v1, so it is built only where pkg-config finds libgpiod 2.
 */
#define _DEFAULT_SOURCE /* scandir, alphasort */
#include "gpio_line.h"

#include <dirent.h>
#include <gpiod.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct ptcal__gpio_line {
    struct gpiod_chip *chip;
    struct gpiod_line_request *req;
    struct gpiod_edge_event_buffer *events; /* inputs: room for one edge */
    unsigned int offset;
};

static enum gpiod_line_value level(int value) { return value ? GPIOD_LINE_VALUE_ACTIVE : GPIOD_LINE_VALUE_INACTIVE; }

static int gpiochip_entry(const struct dirent *e) { return strncmp(e->d_name, "gpiochip", 8) == 0; }

/* The open chip that has a line called name, and its offset: 0, or -1
 * when no chip has it. */
static int find_line(const char *name, struct gpiod_chip **chip, unsigned int *offset)
{
    struct dirent **ents;
    const int n = scandir("/dev", &ents, gpiochip_entry, alphasort);
    int found = -1;
    for (int i = 0; i < n; i++) {
        char path[300];
        snprintf(path, sizeof path, "/dev/%s", ents[i]->d_name);
        struct gpiod_chip *c = found < 0 && gpiod_is_gpiochip_device(path) ? gpiod_chip_open(path) : NULL;
        const int off = c ? gpiod_chip_get_line_offset_from_name(c, name) : -1;
        if (off >= 0) {
            *chip = c;
            *offset = (unsigned int)off;
            found = 0;
        } else if (c) {
            gpiod_chip_close(c);
        }
        free(ents[i]);
    }
    if (n >= 0)
        free(ents);
    return found;
}

/* Request g's line with settings ls for consumer: 0, or -1. */
static int request(ptcal__gpio_line *g, const char *consumer, struct gpiod_line_settings *ls)
{
    struct gpiod_line_config *lc = gpiod_line_config_new();
    struct gpiod_request_config *rc = gpiod_request_config_new();
    if (lc && rc && gpiod_line_config_add_line_settings(lc, &g->offset, 1, ls) == 0) {
        gpiod_request_config_set_consumer(rc, consumer);
        g->req = gpiod_chip_request_lines(g->chip, rc, lc);
    }
    if (rc)
        gpiod_request_config_free(rc);
    if (lc)
        gpiod_line_config_free(lc);
    return g->req ? 0 : -1;
}

/* Find and request the line with the settings ls (NULL: they could not
 * be made), which are freed. */
static ptcal_status open_line(const char *name, const char *consumer, struct gpiod_line_settings *ls, int input,
                              ptcal__gpio_line **out)
{
    *out = NULL;
    ptcal__gpio_line *g = calloc(1, sizeof *g);
    ptcal_status st = PTCAL_ERR_DEVICE;
    if (g && ls) {
        if (find_line(name, &g->chip, &g->offset) != 0)
            st = PTCAL_ERR_NO_DEVICE;
        else if (request(g, consumer, ls) == 0 && (!input || (g->events = gpiod_edge_event_buffer_new(1)) != NULL))
            st = PTCAL_OK;
    }
    if (ls)
        gpiod_line_settings_free(ls);
    if (st == PTCAL_OK)
        *out = g;
    else
        ptcal__gpio_release(g);
    return st;
}

ptcal_status ptcal__gpio_output(const char *name, const char *consumer, int value, ptcal__gpio_line **out)
{
    struct gpiod_line_settings *ls = gpiod_line_settings_new();
    if (ls && (gpiod_line_settings_set_direction(ls, GPIOD_LINE_DIRECTION_OUTPUT) != 0 ||
               gpiod_line_settings_set_output_value(ls, level(value)) != 0)) {
        gpiod_line_settings_free(ls);
        ls = NULL;
    }
    return open_line(name, consumer, ls, 0, out);
}

ptcal_status ptcal__gpio_falling_input(const char *name, const char *consumer, ptcal__gpio_line **out)
{
    struct gpiod_line_settings *ls = gpiod_line_settings_new();
    if (ls && (gpiod_line_settings_set_direction(ls, GPIOD_LINE_DIRECTION_INPUT) != 0 ||
               gpiod_line_settings_set_edge_detection(ls, GPIOD_LINE_EDGE_FALLING) != 0 ||
               gpiod_line_settings_set_bias(ls, GPIOD_LINE_BIAS_PULL_UP) != 0)) {
        gpiod_line_settings_free(ls);
        ls = NULL;
    }
    return open_line(name, consumer, ls, 1, out);
}

int ptcal__gpio_set(ptcal__gpio_line *l, int value)
{
    return gpiod_line_request_set_value(l->req, l->offset, level(value)) == 0 ? 0 : -1;
}

int ptcal__gpio_get(ptcal__gpio_line *l)
{
    const enum gpiod_line_value v = gpiod_line_request_get_value(l->req, l->offset);
    return v == GPIOD_LINE_VALUE_ERROR ? -1 : v == GPIOD_LINE_VALUE_ACTIVE;
}

int ptcal__gpio_edge(ptcal__gpio_line *l)
{
    const int ev = gpiod_line_request_wait_edge_events(l->req, 0); /* 0 ns: never blocks */
    if (ev <= 0)
        return ev < 0 ? -1 : 0;
    return gpiod_line_request_read_edge_events(l->req, l->events, 1) == 1 ? 1 : -1;
}

void ptcal__gpio_release(ptcal__gpio_line *l)
{
    if (!l)
        return;
    if (l->req)
        gpiod_line_request_release(l->req);
    if (l->events)
        gpiod_edge_event_buffer_free(l->events);
    if (l->chip)
        gpiod_chip_close(l->chip);
    free(l);
}
