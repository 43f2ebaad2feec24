/* SPDX-License-Identifier: MIT */
/* PCA9685 over a register seam; i2c-dev seam for Linux. */
#define _DEFAULT_SOURCE
#include "pca9685.h"

#include "errmap.h"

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

static ptcal_status i2c_read(void *ctx, unsigned reg, unsigned char *v)
{
    const ptcal_i2c *bus = ctx;
    unsigned char r = (unsigned char)reg;
    if (write(bus->fd, &r, 1) != 1 || read(bus->fd, v, 1) != 1)
        return ptcal_status_from_errno(errno);
    return PTCAL_OK;
}

static ptcal_status i2c_write(void *ctx, unsigned reg, unsigned char v)
{
    const ptcal_i2c *bus = ctx;
    unsigned char b[2] = {(unsigned char)reg, v};
    if (write(bus->fd, b, 2) != 2)
        return ptcal_status_from_errno(errno);
    return PTCAL_OK;
}

const ptcal_regs_ops ptcal_i2c_regs_ops = {.read = i2c_read, .write = i2c_write};

ptcal_status ptcal_i2c_open(const ptcal_i2c_config *cfg, ptcal_i2c *bus)
{
    if (!cfg || !bus || !cfg->path || cfg->addr < 0x03 || cfg->addr > 0x77)
        return PTCAL_ERR_ARG;
    int fd = open(cfg->path, O_RDWR | O_CLOEXEC);
    if (fd < 0)
        return ptcal_status_from_errno(errno);
    if (ioctl(fd, I2C_SLAVE, cfg->addr) < 0) {
        const int e = errno;
        close(fd);
        return e == ENOTTY ? PTCAL_ERR_DEVICE : ptcal_status_from_errno(e);
    }
    bus->fd = fd;
    return PTCAL_OK;
}

void ptcal_i2c_close(ptcal_i2c *bus)
{
    if (bus && bus->fd >= 0) {
        close(bus->fd);
        bus->fd = -1;
    }
}

ptcal_status ptcal_pca9685_open(const ptcal_pca9685_config *cfg, ptcal_pca9685 *p)
{
    if (!p || !cfg || !cfg->regs.ops || !cfg->regs.ops->read || !cfg->regs.ops->write ||
        !(cfg->freq_hz >= 24 && cfg->freq_hz <= 1526))
        return PTCAL_ERR_ARG;
    const double freq_hz = (double)cfg->freq_hz;
    p->regs = cfg->regs;
    long pre = lround(25e6 / (4096.0 * freq_hz)) - 1;
    unsigned char m1;
    ptcal_status st = p->regs.ops->read(p->regs.ctx, MODE1, &m1);
    /* the prescaler can only be written while SLEEP is set */
    if (st == PTCAL_OK)
        st = p->regs.ops->write(p->regs.ctx, MODE1, (unsigned char)((m1 & 0x7F) | MODE1_SLEEP));
    if (st == PTCAL_OK)
        st = p->regs.ops->write(p->regs.ctx, PRESCALE, (unsigned char)pre);
    if (st == PTCAL_OK)
        st = p->regs.ops->write(p->regs.ctx, MODE1, (unsigned char)(((m1 & 0x7F) & ~MODE1_SLEEP) | MODE1_AI));
    if (st != PTCAL_OK)
        return st;
    struct timespec t = {0, 500000}; /* the oscillator needs 500 us */
    nanosleep(&t, NULL);
    p->freq_hz = (ptcal_real)(25e6 / (4096.0 * (double)(pre + 1)));
    return PTCAL_OK;
}

ptcal_status ptcal_pca9685_set_pulse(ptcal_pca9685 *p, int channel, ptcal_real us)
{
    if (!p || channel < 0 || channel > 15 || !(us >= 0) || !(p->freq_hz > 0))
        return PTCAL_ERR_ARG;
    long off = lround((double)us * (double)p->freq_hz * 4096.0 / 1e6);
    if (off > 4095)
        return PTCAL_ERR_ARG;
    const unsigned base = LED0_ON_L + 4u * (unsigned)channel;
    const unsigned char v[4] = {0, 0, (unsigned char)(off & 0xFF), (unsigned char)(off >> 8)};
    for (unsigned i = 0; i < 4; i++) {
        ptcal_status st = p->regs.ops->write(p->regs.ctx, base + i, v[i]);
        if (st != PTCAL_OK)
            return st;
    }
    return PTCAL_OK;
}

static ptcal_status ax_move(void *ctx, ptcal_real deg)
{
    ptcal_pca9685_axis *a = ctx;
    ptcal_real us;
    ptcal_status st = ptcal_servo_map_pulse(&a->cfg.map, deg, &us);
    return st != PTCAL_OK ? st : ptcal_pca9685_set_pulse(a->cfg.dev, a->cfg.channel, us);
}

static ptcal_status ax_home(void *ctx) { return ax_move(ctx, 0); }

static ptcal_status ax_wait(void *ctx, int timeout_ms)
{
    (void)ctx;
    (void)timeout_ms;
    return PTCAL_OK; /* open loop: the routine's settle time covers the motion */
}

ptcal_status ptcal_pca9685_axis_open(const ptcal_pca9685_axis_config *cfg, ptcal_pca9685_axis *ax)
{
    if (!cfg || !ax || !cfg->dev || cfg->channel < 0 || cfg->channel > 15)
        return PTCAL_ERR_ARG;
    ax->cfg = *cfg;
    return PTCAL_OK;
}

/* no position op: a hobby servo gives no feedback */
const ptcal_axis_ops ptcal_pca9685_axis_ops = {.home = ax_home, .move = ax_move, .wait = ax_wait};
