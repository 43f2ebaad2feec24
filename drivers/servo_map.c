/* SPDX-License-Identifier: MIT */
/* Angle <-> pulse mapping of a servo axis. */
#include "servo_map.h"

#include <math.h>

void ptcal_servo_map_default(ptcal_servo_map *m)
{
    m->centre_us = 1500;
    m->us_per_deg = 10;
    m->direction = 1;
    m->min_deg = -45;
    m->max_deg = 45;
    m->min_us = 1000;
    m->max_us = 2000;
}

ptcal_status ptcal_servo_map_pulse(const ptcal_servo_map *m, ptcal_real deg, ptcal_real *us)
{
    if (!m || !us || !isfinite(deg) || deg < m->min_deg || deg > m->max_deg)
        return PTCAL_ERR_ARG;
    ptcal_real p = m->centre_us + (m->direction < 0 ? -1 : 1) * m->us_per_deg * deg;
    if (!(p >= m->min_us && p <= m->max_us))
        return PTCAL_ERR_ARG;
    *us = p;
    return PTCAL_OK;
}

ptcal_real ptcal_servo_map_angle(const ptcal_servo_map *m, ptcal_real us)
{
    return (us - m->centre_us) / ((m->direction < 0 ? -1 : 1) * m->us_per_deg);
}
