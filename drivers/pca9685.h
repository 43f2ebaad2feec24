/*
 * PCA9685 16-channel PWM (the usual Raspberry Pi servo HAT) behind a small
 * register read/write seam, with a Linux i2c-dev implementation of the seam,
 * and an axis ops table for a servo on one channel.  Hobby servos have no
 * position feedback: wait() sleeps the plan's settle time instead.
 */
#ifndef PTCAL_PCA9685_H
#define PTCAL_PCA9685_H

#include "ptcal/rig.h"
#include "servo_map.h"

typedef struct ptcal_regs {
    void *ctx;
    int (*read)(void *ctx, unsigned reg, unsigned char *value);
    int (*write)(void *ctx, unsigned reg, unsigned char value);
} ptcal_regs;

typedef struct ptcal_pca9685 {
    ptcal_regs regs;
    double freq_hz; /* set by init */
} ptcal_pca9685;

/* i2c-dev seam: /dev/i2c-N, 7-bit address (0x40).  fd in *fd_out. */
int ptcal_i2c_open(const char *path, int addr, int *fd_out, ptcal_regs *regs);
void ptcal_i2c_close(int fd);

/* Sleep, prescale = round(25 MHz / (4096 f)) - 1 (121 at 50 Hz), wake with
 * register auto-increment.  PTCAL_ERR_ARG for f outside 24..1526 Hz. */
int ptcal_pca9685_init(ptcal_pca9685 *p, const ptcal_regs *regs, double freq_hz);
/* Channel 0..15 high for us microseconds of each period. */
int ptcal_pca9685_set_pulse(ptcal_pca9685 *p, int channel, double us);

typedef struct ptcal_pca9685_axis {
    ptcal_pca9685 *dev;
    int channel;
    ptcal_servo_map map;
} ptcal_pca9685_axis;

void ptcal_pca9685_axis_ops(ptcal_pca9685_axis *ax, ptcal_axis_ops *ops);

#endif
