/* SPDX-License-Identifier: MIT */
/* Pololu Maestro compact protocol over termios, with poll() timeouts. */
#define _DEFAULT_SOURCE
#include "maestro.h"

#include "errmap.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

/* A port's I/O error: a hung-up tty (the USB adapter was unplugged, the
 * emulator's pty closed) is the device gone; anything else is errmap's. */
static ptcal_status io_status(int fd, int err)
{
    struct pollfd p = {fd, POLLOUT, 0};
    if (err == EIO && poll(&p, 1, 0) >= 0 && (p.revents & POLLHUP))
        return PTCAL_ERR_NO_DEVICE;
    return ptcal_status_from_errno(err);
}
#define errno_status ptcal_status_from_errno

void ptcal_maestro_config_default(ptcal_maestro_config *cfg)
{
    if (!cfg)
        return;
    cfg->path = 0;
    cfg->timeout_ms = 500;
}

ptcal_status ptcal_maestro_open(const ptcal_maestro_config *cfg, ptcal_maestro *m)
{
    if (!m || !cfg || !cfg->path || cfg->timeout_ms <= 0)
        return PTCAL_ERR_ARG;
    const char *path = cfg->path;
    const int timeout_ms = cfg->timeout_ms;
    int fd = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd < 0)
        return errno_status(errno);
    struct termios t;
    if (tcgetattr(fd, &t) != 0) {
        int e = errno;
        close(fd);
        return e == ENOTTY ? PTCAL_ERR_DEVICE : errno_status(e);
    }
    cfmakeraw(&t);
    cfsetispeed(&t, B9600);
    cfsetospeed(&t, B9600);
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    if (tcsetattr(fd, TCSANOW, &t) != 0) {
        int e = errno;
        close(fd);
        return errno_status(e);
    }
    tcflush(fd, TCIOFLUSH);
    m->fd = fd;
    m->timeout_ms = timeout_ms;
    return PTCAL_OK;
}

void ptcal_maestro_close(ptcal_maestro *m)
{
    if (m && m->fd >= 0) {
        close(m->fd);
        m->fd = -1;
    }
}

static ptcal_status send_all(ptcal_maestro *m, const unsigned char *b, size_t n)
{
    size_t off = 0;
    while (off < n) {
        ssize_t w = write(m->fd, b + off, n - off);
        if (w < 0 && (errno == EINTR || errno == EAGAIN)) {
            struct pollfd p = {m->fd, POLLOUT, 0};
            if (poll(&p, 1, m->timeout_ms) == 0)
                return PTCAL_ERR_TIMEOUT;
            continue;
        }
        if (w < 0)
            return io_status(m->fd, errno);
        off += (size_t)w;
    }
    return PTCAL_OK;
}

static long now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)t.tv_sec * 1000 + t.tv_nsec / 1000000;
}

/* Read exactly n bytes within the timeout. */
static ptcal_status recv_all(ptcal_maestro *m, unsigned char *b, size_t n)
{
    size_t off = 0;
    const long end = now_ms() + m->timeout_ms;
    while (off < n) {
        long left = end - now_ms();
        if (left <= 0)
            return PTCAL_ERR_TIMEOUT;
        struct pollfd p = {m->fd, POLLIN, 0};
        int r = poll(&p, 1, (int)left);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0)
            return errno_status(errno);
        if (r == 0)
            return PTCAL_ERR_TIMEOUT;
        if (p.revents & (POLLERR | POLLHUP | POLLNVAL))
            return PTCAL_ERR_NO_DEVICE;
        ssize_t got = read(m->fd, b + off, n - off);
        if (got < 0 && (errno == EINTR || errno == EAGAIN))
            continue;
        if (got < 0)
            return io_status(m->fd, errno);
        if (got == 0)
            return PTCAL_ERR_NO_DEVICE;
        off += (size_t)got;
    }
    return PTCAL_OK;
}

static ptcal_status cmd3(ptcal_maestro *m, unsigned char op, int channel, unsigned v)
{
    if (!m || channel < 0 || channel > 23 || v > 0x3FFF)
        return PTCAL_ERR_ARG;
    const unsigned char b[4] = {op, (unsigned char)channel, (unsigned char)(v & 0x7F),
                                (unsigned char)((v >> 7) & 0x7F)};
    return send_all(m, b, 4);
}

ptcal_status ptcal_maestro_set_target(ptcal_maestro *m, int channel, unsigned target_qus)
{
    return cmd3(m, 0x84, channel, target_qus);
}

ptcal_status ptcal_maestro_set_speed(ptcal_maestro *m, int channel, unsigned speed)
{
    return cmd3(m, 0x87, channel, speed);
}

ptcal_status ptcal_maestro_set_acceleration(ptcal_maestro *m, int channel, unsigned accel)
{
    return cmd3(m, 0x89, channel, accel > 255 ? 0x4000 : accel);
}

ptcal_status ptcal_maestro_get_position(ptcal_maestro *m, int channel, unsigned *qus)
{
    if (!m || !qus || channel < 0 || channel > 23)
        return PTCAL_ERR_ARG;
    const unsigned char b[2] = {0x90, (unsigned char)channel};
    unsigned char r[2];
    ptcal_status st = send_all(m, b, 2);
    if (st == PTCAL_OK)
        st = recv_all(m, r, 2);
    if (st != PTCAL_OK)
        return st;
    unsigned v = (unsigned)r[0] | ((unsigned)r[1] << 8);
    if (v > 4 * 3000) /* no servo pulse is longer than 3 ms */
        return PTCAL_ERR_DEVICE;
    *qus = v;
    return PTCAL_OK;
}

ptcal_status ptcal_maestro_get_moving(ptcal_maestro *m, int *moving)
{
    if (!m || !moving)
        return PTCAL_ERR_ARG;
    const unsigned char b = 0x93;
    unsigned char r;
    ptcal_status st = send_all(m, &b, 1);
    if (st == PTCAL_OK)
        st = recv_all(m, &r, 1);
    if (st != PTCAL_OK)
        return st;
    if (r > 1)
        return PTCAL_ERR_DEVICE;
    *moving = r;
    return PTCAL_OK;
}

ptcal_status ptcal_maestro_get_errors(ptcal_maestro *m, unsigned *errors)
{
    if (!m || !errors)
        return PTCAL_ERR_ARG;
    const unsigned char b = 0xA1;
    unsigned char r[2];
    ptcal_status st = send_all(m, &b, 1);
    if (st == PTCAL_OK)
        st = recv_all(m, r, 2);
    if (st != PTCAL_OK)
        return st;
    *errors = (unsigned)r[0] | ((unsigned)r[1] << 8);
    return PTCAL_OK;
}

/* ---- the axis ops ---- */

static ptcal_status ax_move(void *ctx, ptcal_real deg)
{
    ptcal_maestro_axis *a = ctx;
    ptcal_real us;
    ptcal_status st = ptcal_servo_map_pulse(&a->cfg.map, deg, &us);
    if (st != PTCAL_OK)
        return st; /* refused, never sent */
    unsigned q = (unsigned)(us * 4 + (ptcal_real)0.5);
    st = ptcal_maestro_set_target(a->cfg.dev, a->cfg.channel, q);
    if (st == PTCAL_OK)
        a->target_qus = q;
    return st;
}

static ptcal_status ax_home(void *ctx) { return ax_move(ctx, 0); }

/* Settled when the controller reports no motion and this channel's output
 * pulse equals the target. */
static ptcal_status ax_wait(void *ctx, int timeout_ms)
{
    ptcal_maestro_axis *a = ctx;
    const long end = now_ms() + timeout_ms;
    for (;;) {
        int moving = 0;
        unsigned pos = 0;
        ptcal_status st = ptcal_maestro_get_moving(a->cfg.dev, &moving);
        if (st == PTCAL_OK)
            st = ptcal_maestro_get_position(a->cfg.dev, a->cfg.channel, &pos);
        if (st != PTCAL_OK)
            return st;
        if (!moving && pos == a->target_qus)
            return PTCAL_OK;
        if (now_ms() >= end)
            return PTCAL_ERR_TIMEOUT;
        struct timespec t = {0, 10 * 1000000L};
        nanosleep(&t, NULL);
    }
}

/* the pulse the controller outputs, back through the map */
static ptcal_status ax_position(void *ctx, ptcal_real *deg)
{
    ptcal_maestro_axis *a = ctx;
    unsigned q;
    ptcal_status st = ptcal_maestro_get_position(a->cfg.dev, a->cfg.channel, &q);
    if (st == PTCAL_OK)
        *deg = ptcal_servo_map_angle(&a->cfg.map, (ptcal_real)q / 4);
    return st;
}

ptcal_status ptcal_maestro_axis_open(const ptcal_maestro_axis_config *cfg, ptcal_maestro_axis *ax)
{
    if (!cfg || !ax || !cfg->dev || cfg->channel < 0 || cfg->channel > 23)
        return PTCAL_ERR_ARG;
    ax->cfg = *cfg;
    ax->target_qus = 0;
    return PTCAL_OK;
}

const ptcal_axis_ops ptcal_maestro_axis_ops = {
    .home = ax_home, .move = ax_move, .wait = ax_wait, .position = ax_position};
