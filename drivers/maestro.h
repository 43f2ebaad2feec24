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

typedef struct ptcal_maestro {
    int fd;
    int timeout_ms; /* per reply */
} ptcal_maestro;

int ptcal_maestro_open(ptcal_maestro *m, const char *path, int timeout_ms);
void ptcal_maestro_close(ptcal_maestro *m);
/* target in quarter-microseconds (0 = stop pulses), channel 0..23 */
int ptcal_maestro_set_target(ptcal_maestro *m, int channel, unsigned target_qus);
int ptcal_maestro_set_speed(ptcal_maestro *m, int channel, unsigned speed);
int ptcal_maestro_set_acceleration(ptcal_maestro *m, int channel, unsigned accel);
/* the commanded pulse the controller is outputting now (quarter-us) */
int ptcal_maestro_get_position(ptcal_maestro *m, int channel, unsigned *qus);
/* 1 while any servo is still moving (needs a speed or acceleration limit) */
int ptcal_maestro_get_moving(ptcal_maestro *m, int *moving);
int ptcal_maestro_get_errors(ptcal_maestro *m, unsigned *errors);

/* An axis on one channel; fill and pass to ptcal_maestro_axis_ops. */
typedef struct ptcal_maestro_axis {
    ptcal_maestro *dev;
    int channel;
    ptcal_servo_map map;
    unsigned target_qus; /* last commanded */
} ptcal_maestro_axis;

void ptcal_maestro_axis_ops(ptcal_maestro_axis *ax, ptcal_axis_ops *ops);

#endif
