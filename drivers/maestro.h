/* SPDX-License-Identifier: MIT */
/*
 * Pololu Maestro servo controllers over a serial port (USB CDC ACM or TTL
 * UART), compact protocol, and an axis ops table on one channel.
 *
 * Every call returns 0 or a negative ptcal status: PTCAL_ERR_NO_DEVICE (no
 * such port, unplugged), PTCAL_ERR_TIMEOUT (the controller did not answer
 * within the timeout), PTCAL_ERR_DEVICE (I/O error, or an answer that makes
 * no sense), PTCAL_ERR_ARG (bad channel, value out of range).
 */
#ifndef PTCAL_MAESTRO_H
#define PTCAL_MAESTRO_H

#include "ptcal/rig.h"
#include "servo_map.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct ptcal_maestro_config {
    const char *path; /* the serial port, e.g. /dev/ttyACM0 */
    int timeout_ms;   /* per reply (500) */
} ptcal_maestro_config;

typedef struct ptcal_maestro {
    int fd;
    int timeout_ms;
} ptcal_maestro;

void ptcal_maestro_config_default(ptcal_maestro_config *cfg);
/* Open and configure the port (raw, 9600 8N1 is ignored by USB CDC ACM).
 * PTCAL_ERR_ARG for a NULL path or a timeout <= 0. */
ptcal_status ptcal_maestro_open(const ptcal_maestro_config *cfg, ptcal_maestro *m);
void ptcal_maestro_close(ptcal_maestro *m);
/* target in quarter-microseconds (0 = stop pulses), channel 0..23 */
ptcal_status ptcal_maestro_set_target(ptcal_maestro *m, int channel, unsigned target_qus);
ptcal_status ptcal_maestro_set_speed(ptcal_maestro *m, int channel, unsigned speed);
ptcal_status ptcal_maestro_set_acceleration(ptcal_maestro *m, int channel, unsigned accel);
/* the commanded pulse the controller is outputting now (quarter-us) */
ptcal_status ptcal_maestro_get_position(ptcal_maestro *m, int channel, unsigned *qus);
/* 1 while any servo is still moving (needs a speed or acceleration limit) */
ptcal_status ptcal_maestro_get_moving(ptcal_maestro *m, int *moving);
ptcal_status ptcal_maestro_get_errors(ptcal_maestro *m, unsigned *errors);

/* An axis on one channel of an open controller. */
typedef struct ptcal_maestro_axis_config {
    ptcal_maestro *dev;
    int channel;         /* 0..23 */
    ptcal_servo_map map; /* angle <-> pulse */
} ptcal_maestro_axis_config;

typedef struct ptcal_maestro_axis {
    ptcal_maestro_axis_config cfg;
    unsigned target_qus; /* last commanded */
} ptcal_maestro_axis;

/* PTCAL_ERR_ARG for a NULL device or a channel outside 0..23. */
ptcal_status ptcal_maestro_axis_open(const ptcal_maestro_axis_config *cfg, ptcal_maestro_axis *ax);

/* The axis ops; the context is a ptcal_maestro_axis:
 *   ptcal_rig_axis pan = {&ptcal_maestro_axis_ops, &ax}; */
extern const ptcal_axis_ops ptcal_maestro_axis_ops;

#ifdef __cplusplus
}
#endif

#endif
