/* SPDX-License-Identifier: MIT */
/*
 * PCA9685 16-channel PWM (the usual Raspberry Pi servo HAT) behind a small
 * register read/write seam, with a Linux i2c-dev implementation of the seam,
 * and an axis ops table for a servo on one channel.
 */
#ifndef PTCAL_PCA9685_H
#define PTCAL_PCA9685_H

#include "ptcal/rig.h"
#include "servo_map.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The register seam: one byte at a time (the chip auto-increments, but
 * single-byte transfers work on every bus adapter). */
typedef struct ptcal_regs_ops {
    ptcal_status (*read)(void *ctx, unsigned reg, unsigned char *value);
    ptcal_status (*write)(void *ctx, unsigned reg, unsigned char value);
} ptcal_regs_ops;

typedef struct ptcal_regs {
    const ptcal_regs_ops *ops;
    void *ctx;
} ptcal_regs;

/* ---- the Linux i2c-dev implementation of the seam ---- */
typedef struct ptcal_i2c_config {
    const char *path; /* /dev/i2c-N */
    int addr;         /* 7-bit address (0x40) */
} ptcal_i2c_config;

typedef struct ptcal_i2c {
    int fd;
} ptcal_i2c;

/* PTCAL_ERR_ARG for a NULL path or an address outside 0x03..0x77. */
ptcal_status ptcal_i2c_open(const ptcal_i2c_config *cfg, ptcal_i2c *bus);
void ptcal_i2c_close(ptcal_i2c *bus);
/* Context: a ptcal_i2c.  ptcal_regs regs = {&ptcal_i2c_regs_ops, &bus}; */
extern const ptcal_regs_ops ptcal_i2c_regs_ops;

/* ---- the chip ---- */
typedef struct ptcal_pca9685_config {
    ptcal_regs regs;
    ptcal_real freq_hz; /* PWM frequency, 24..1526 Hz (50 for servos) */
} ptcal_pca9685_config;

typedef struct ptcal_pca9685 {
    ptcal_regs regs;
    ptcal_real freq_hz; /* the frequency the prescaler gives */
} ptcal_pca9685;

/* Sleep, prescale = round(25 MHz / (4096 f)) - 1 (121 at 50 Hz), wake with
 * register auto-increment.  PTCAL_ERR_ARG for f outside 24..1526 Hz or a
 * seam without ops. */
ptcal_status ptcal_pca9685_open(const ptcal_pca9685_config *cfg, ptcal_pca9685 *p);

/* Channel 0..15 high for us microseconds of each period. */
ptcal_status ptcal_pca9685_set_pulse(ptcal_pca9685 *p, int channel, ptcal_real us);

/* A servo on one channel.  Hobby servos have no position feedback: the
 * axis's wait() returns at once (the routine's settle time covers the
 * motion) and it has no position op. */
typedef struct ptcal_pca9685_axis_config {
    ptcal_pca9685 *dev;
    int channel; /* 0..15 */
    ptcal_servo_map map;
} ptcal_pca9685_axis_config;

typedef struct ptcal_pca9685_axis {
    ptcal_pca9685_axis_config cfg;
} ptcal_pca9685_axis;

/* PTCAL_ERR_ARG for a NULL device or a channel outside 0..15. */
ptcal_status ptcal_pca9685_axis_open(const ptcal_pca9685_axis_config *cfg, ptcal_pca9685_axis *ax);
/* Context: a ptcal_pca9685_axis. */
extern const ptcal_axis_ops ptcal_pca9685_axis_ops;

#ifdef __cplusplus
}
#endif

#endif
