/* SPDX-License-Identifier: MIT */
/* Angle <-> pulse mapping of one servo axis: centre pulse, microseconds per
 * degree, direction, and limits.  Angles outside the limits are refused
 * (PTCAL_ERR_ARG) and never reach the hardware. */
#ifndef PTCAL_SERVO_MAP_H
#define PTCAL_SERVO_MAP_H

#include "ptcal/types.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct ptcal_servo_map {
    ptcal_real centre_us;  /* pulse at 0 degrees (1500) */
    ptcal_real us_per_deg; /* pulse change per degree (about 10 for hobby servos) */
    int direction;         /* +1 or -1 */
    ptcal_real min_deg, max_deg;
    ptcal_real min_us, max_us; /* the servo's own pulse limits (e.g. 1000, 2000) */
} ptcal_servo_map;

void ptcal_servo_map_default(ptcal_servo_map *m);
/* degrees -> microseconds; PTCAL_ERR_ARG outside either limit or for NaN. */
ptcal_status ptcal_servo_map_pulse(const ptcal_servo_map *m, ptcal_real deg, ptcal_real *us);
/* microseconds -> degrees (no limit check). */
ptcal_real ptcal_servo_map_angle(const ptcal_servo_map *m, ptcal_real us);

#ifdef __cplusplus
}
#endif

#endif
