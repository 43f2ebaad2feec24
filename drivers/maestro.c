/* Pololu Maestro compact protocol over termios, with poll() timeouts. */
#define _DEFAULT_SOURCE
#include "maestro.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

static int errno_status(int e)
{
    return (e == ENOENT || e == ENODEV || e == ENXIO || e == EIO) ? PTCAL_ERR_NO_DEVICE : PTCAL_ERR_DEVICE;
}

int ptcal_maestro_open(ptcal_maestro *m, const char *path, int timeout_ms)
{
    if (!m || !path || timeout_ms <= 0)
        return PTCAL_ERR_ARG;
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

static int send_all(ptcal_maestro *m, const unsigned char *b, size_t n)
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
            return errno_status(errno);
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
static int recv_all(ptcal_maestro *m, unsigned char *b, size_t n)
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
            return errno_status(errno);
        if (got == 0)
            return PTCAL_ERR_NO_DEVICE;
        off += (size_t)got;
    }
    return PTCAL_OK;
}

static int cmd3(ptcal_maestro *m, unsigned char op, int channel, unsigned v)
{
    if (!m || channel < 0 || channel > 23 || v > 0x3FFF)
        return PTCAL_ERR_ARG;
    const unsigned char b[4] = {op, (unsigned char)channel, (unsigned char)(v & 0x7F), (unsigned char)((v >> 7) & 0x7F)};
    return send_all(m, b, 4);
}

int ptcal_maestro_set_target(ptcal_maestro *m, int channel, unsigned target_qus)
{
    return cmd3(m, 0x84, channel, target_qus);
}

int ptcal_maestro_set_speed(ptcal_maestro *m, int channel, unsigned speed) { return cmd3(m, 0x87, channel, speed); }

int ptcal_maestro_set_acceleration(ptcal_maestro *m, int channel, unsigned accel)
{
    return cmd3(m, 0x89, channel, accel > 255 ? 0x4000 : accel);
}

int ptcal_maestro_get_position(ptcal_maestro *m, int channel, unsigned *qus)
{
    if (!m || !qus || channel < 0 || channel > 23)
        return PTCAL_ERR_ARG;
    const unsigned char b[2] = {0x90, (unsigned char)channel};
    unsigned char r[2];
    int st = send_all(m, b, 2);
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

int ptcal_maestro_get_moving(ptcal_maestro *m, int *moving)
{
    if (!m || !moving)
        return PTCAL_ERR_ARG;
    const unsigned char b = 0x93;
    unsigned char r;
    int st = send_all(m, &b, 1);
    if (st == PTCAL_OK)
        st = recv_all(m, &r, 1);
    if (st != PTCAL_OK)
        return st;
    if (r > 1)
        return PTCAL_ERR_DEVICE;
    *moving = r;
    return PTCAL_OK;
}

int ptcal_maestro_get_errors(ptcal_maestro *m, unsigned *errors)
{
    if (!m || !errors)
        return PTCAL_ERR_ARG;
    const unsigned char b = 0xA1;
    unsigned char r[2];
    int st = send_all(m, &b, 1);
    if (st == PTCAL_OK)
        st = recv_all(m, r, 2);
    if (st != PTCAL_OK)
        return st;
    *errors = (unsigned)r[0] | ((unsigned)r[1] << 8);
    return PTCAL_OK;
}

/* ---- the axis ops ---- */

static int ax_move(void *ctx, ptcal_real deg)
{
    ptcal_maestro_axis *a = ctx;
    double us;
    int st = ptcal_servo_map_pulse(&a->map, (double)deg, &us);
    if (st != PTCAL_OK)
        return st; /* refused, never sent */
    unsigned q = (unsigned)(us * 4 + 0.5);
    st = ptcal_maestro_set_target(a->dev, a->channel, q);
    if (st == PTCAL_OK)
        a->target_qus = q;
    return st;
}

static int ax_home(void *ctx) { return ax_move(ctx, 0); }

/* Settled when the controller reports no motion and this channel's output
 * pulse equals the target. */
static int ax_wait(void *ctx, int timeout_ms)
{
    ptcal_maestro_axis *a = ctx;
    const long end = now_ms() + timeout_ms;
    for (;;) {
        int moving = 0;
        unsigned pos = 0;
        int st = ptcal_maestro_get_moving(a->dev, &moving);
        if (st == PTCAL_OK)
            st = ptcal_maestro_get_position(a->dev, a->channel, &pos);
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
static int ax_position(void *ctx, ptcal_real *deg)
{
    ptcal_maestro_axis *a = ctx;
    unsigned q;
    int st = ptcal_maestro_get_position(a->dev, a->channel, &q);
    if (st == PTCAL_OK)
        *deg = (ptcal_real)ptcal_servo_map_angle(&a->map, q / 4.0);
    return st;
}

void ptcal_maestro_axis_ops(ptcal_maestro_axis *ax, ptcal_axis_ops *ops)
{
    ops->ctx = ax;
    ops->home = ax_home;
    ops->move = ax_move;
    ops->wait = ax_wait;
    ops->position = ax_position;
}
