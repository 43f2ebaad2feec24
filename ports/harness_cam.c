/* SPDX-License-Identifier: MIT */
/* Camera backend fed by a rig emulator over a Unix socket. */
#define _DEFAULT_SOURCE
#include "harness_cam.h"

#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

static long now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)t.tv_sec * 1000 + t.tv_nsec / 1000000;
}

/* read at least want bytes into c->buf (grows), within the deadline */
static ptcal_status fill(harness_cam *c, size_t *len, size_t want, long end)
{
    while (*len < want) {
        if (want > c->cap) {
            size_t ncap = want * 2;
            unsigned char *nb = realloc(c->buf, ncap);
            if (!nb)
                return PTCAL_ERR_DEVICE;
            c->buf = nb;
            c->cap = ncap;
        }
        long left = end - now_ms();
        if (left <= 0)
            return PTCAL_ERR_TIMEOUT;
        struct pollfd p = {c->fd, POLLIN, 0};
        int r = poll(&p, 1, (int)left);
        if (r < 0 && errno == EINTR)
            continue;
        if (r == 0)
            return PTCAL_ERR_TIMEOUT;
        ssize_t got = recv(c->fd, c->buf + *len, c->cap - *len, 0);
        if (got < 0 && errno == EINTR)
            continue;
        if (got <= 0)
            return PTCAL_ERR_NO_DEVICE; /* the emulator went away: unplugged */
        *len += (size_t)got;
    }
    return PTCAL_OK;
}

static ptcal_status harness_cam_grab(void *ctx, ptcal_image *frame, int timeout_ms);

static ptcal_status hc_start(void *ctx, int *w, int *h)
{
    harness_cam *c = ctx;
    c->fd = socket(AF_UNIX, SOCK_STREAM, 0);
    if (c->fd < 0)
        return PTCAL_ERR_DEVICE;
    struct sockaddr_un a;
    memset(&a, 0, sizeof a);
    a.sun_family = AF_UNIX;
    memcpy(a.sun_path, c->path, sizeof a.sun_path - 1); /* c->path is NUL-terminated and as long */
    if (connect(c->fd, (struct sockaddr *)&a, sizeof a) != 0) {
        close(c->fd);
        c->fd = -1;
        return PTCAL_ERR_NO_DEVICE;
    }
    /* one frame tells the size */
    ptcal_image f;
    ptcal_status st = harness_cam_grab(c, &f, 2000);
    if (st != PTCAL_OK)
        return st;
    *w = c->width;
    *h = c->height;
    return PTCAL_OK;
}

static ptcal_status harness_cam_grab(void *ctx, ptcal_image *frame, int timeout_ms)
{
    harness_cam *c = ctx;
    if (c->fd < 0)
        return PTCAL_ERR_NO_DEVICE;
    if (send(c->fd, "G", 1, MSG_NOSIGNAL) != 1)
        return PTCAL_ERR_NO_DEVICE;
    const long end = now_ms() + timeout_ms;
    size_t len = 0;
    /* header: "P5\nW H\n255\n" */
    ptcal_status st = fill(c, &len, 16, end);
    if (st != PTCAL_OK)
        return st;
    int w, h, mv, hl = 0;
    char head[17];
    memcpy(head, c->buf, 16);
    head[16] = 0;
    if (sscanf(head, "P5 %d %d %d%n", &w, &h, &mv, &hl) != 3 || w < 16 || h < 16 || w > 8192 || h > 8192 || mv != 255)
        return PTCAL_ERR_DEVICE;
    hl++; /* the single whitespace byte */
    st = fill(c, &len, (size_t)hl + (size_t)w * h, end);
    if (st != PTCAL_OK)
        return st;
    if (c->frame == NULL || c->width != w || c->height != h) {
        free(c->frame);
        c->frame = malloc((size_t)w * h);
        if (!c->frame)
            return PTCAL_ERR_DEVICE;
        c->width = w;
        c->height = h;
    }
    memcpy(c->frame, c->buf + hl, (size_t)w * h);
    frame->width = w;
    frame->height = h;
    frame->stride = w;
    frame->data = c->frame;
    return PTCAL_OK;
}

static ptcal_status hc_stop(void *ctx)
{
    harness_cam *c = ctx;
    if (c->fd >= 0)
        close(c->fd);
    c->fd = -1;
    free(c->frame);
    free(c->buf);
    c->frame = c->buf = NULL;
    c->cap = 0;
    return PTCAL_OK;
}

ptcal_status harness_cam_open(const char *socket_path, harness_cam *c)
{
    if (!socket_path || !c)
        return PTCAL_ERR_ARG;
    memset(c, 0, sizeof *c);
    c->fd = -1;
    /* a path the socket address cannot hold would connect elsewhere */
    if (strlen(socket_path) >= sizeof c->path)
        return PTCAL_ERR_ARG;
    memcpy(c->path, socket_path, strlen(socket_path) + 1);
    return PTCAL_OK;
}

const ptcal_camera_ops harness_cam_ops = {.start = hc_start, .grab = harness_cam_grab, .stop = hc_stop};
