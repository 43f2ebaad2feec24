/* PCA9685 over a register seam; i2c-dev seam for Linux. */
#define _DEFAULT_SOURCE
#include "pca9685.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/i2c-dev.h>
#include <math.h>
#include <sys/ioctl.h>
#include <time.h>
#include <unistd.h>

#define MODE1 0x00
#define PRESCALE 0xFE
#define LED0_ON_L 0x06
#define MODE1_SLEEP 0x10
#define MODE1_AI 0x20

static int i2c_read(void *ctx, unsigned reg, unsigned char *v)
{
    int fd = (int)(long)ctx;
    unsigned char r = (unsigned char)reg;
    if (write(fd, &r, 1) != 1 || read(fd, v, 1) != 1)
        return errno == ENXIO || errno == ENODEV ? PTCAL_ERR_NO_DEVICE : PTCAL_ERR_DEVICE;
    return PTCAL_OK;
}

static int i2c_write(void *ctx, unsigned reg, unsigned char v)
{
    int fd = (int)(long)ctx;
    unsigned char b[2] = {(unsigned char)reg, v};
    if (write(fd, b, 2) != 2)
        return errno == ENXIO || errno == ENODEV ? PTCAL_ERR_NO_DEVICE : PTCAL_ERR_DEVICE;
    return PTCAL_OK;
}

int ptcal_i2c_open(const char *path, int addr, int *fd_out, ptcal_regs *regs)
{
    int fd = open(path, O_RDWR);
    if (fd < 0)
        return errno == ENOENT || errno == ENODEV ? PTCAL_ERR_NO_DEVICE : PTCAL_ERR_DEVICE;
    if (ioctl(fd, I2C_SLAVE, addr) < 0) {
        close(fd);
        return PTCAL_ERR_DEVICE;
    }
    *fd_out = fd;
    regs->ctx = (void *)(long)fd;
    regs->read = i2c_read;
    regs->write = i2c_write;
    return PTCAL_OK;
}

void ptcal_i2c_close(int fd)
{
    if (fd >= 0)
        close(fd);
}

int ptcal_pca9685_init(ptcal_pca9685 *p, const ptcal_regs *regs, double freq_hz)
{
    if (!p || !regs || !regs->read || !regs->write || !(freq_hz >= 24 && freq_hz <= 1526))
        return PTCAL_ERR_ARG;
    p->regs = *regs;
    long pre = lround(25e6 / (4096.0 * freq_hz)) - 1;
    unsigned char m1;
    int st = p->regs.read(p->regs.ctx, MODE1, &m1);
    /* the prescaler can only be written while SLEEP is set */
    if (st == PTCAL_OK)
        st = p->regs.write(p->regs.ctx, MODE1, (unsigned char)((m1 & 0x7F) | MODE1_SLEEP));
    if (st == PTCAL_OK)
        st = p->regs.write(p->regs.ctx, PRESCALE, (unsigned char)pre);
    if (st == PTCAL_OK)
        st = p->regs.write(p->regs.ctx, MODE1, (unsigned char)(((m1 & 0x7F) & ~MODE1_SLEEP) | MODE1_AI));
    if (st != PTCAL_OK)
        return st;
    struct timespec t = {0, 500000}; /* the oscillator needs 500 us */
    nanosleep(&t, NULL);
    p->freq_hz = 25e6 / (4096.0 * (double)(pre + 1));
    return PTCAL_OK;
}

int ptcal_pca9685_set_pulse(ptcal_pca9685 *p, int channel, double us)
{
    if (!p || channel < 0 || channel > 15 || !(us >= 0) || !(p->freq_hz > 0))
        return PTCAL_ERR_ARG;
    long off = lround(us * p->freq_hz * 4096.0 / 1e6);
    if (off > 4095)
        return PTCAL_ERR_ARG;
    const unsigned base = LED0_ON_L + 4u * (unsigned)channel;
    const unsigned char v[4] = {0, 0, (unsigned char)(off & 0xFF), (unsigned char)(off >> 8)};
    for (unsigned i = 0; i < 4; i++) {
        int st = p->regs.write(p->regs.ctx, base + i, v[i]);
        if (st != PTCAL_OK)
            return st;
    }
    return PTCAL_OK;
}

static int ax_move(void *ctx, ptcal_real deg)
{
    ptcal_pca9685_axis *a = ctx;
    double us;
    int st = ptcal_servo_map_pulse(&a->map, (double)deg, &us);
    return st != PTCAL_OK ? st : ptcal_pca9685_set_pulse(a->dev, a->channel, us);
}

static int ax_home(void *ctx) { return ax_move(ctx, 0); }

static int ax_wait(void *ctx, int timeout_ms)
{
    (void)ctx;
    (void)timeout_ms;
    return PTCAL_OK; /* open loop: the routine's settle time covers the motion */
}

void ptcal_pca9685_axis_ops(ptcal_pca9685_axis *ax, ptcal_axis_ops *ops)
{
    ops->ctx = ax;
    ops->home = ax_home;
    ops->move = ax_move;
    ops->wait = ax_wait;
    ops->position = NULL; /* no feedback from a hobby servo */
}
