/* SPDX-License-Identifier: MIT */
/* Host-side 3x3 helpers in double (tools, tests, ports, the emulated
 * firmware's truth): the one copy of the product, Rodrigues' rotation, K
 * from (fx, fy, skew, cx, cy), its inverse, and K R K^-1.  Row-major.
 * Header-only; the library's own ptcal_mat3_* work in ptcal_real. */
#ifndef PTCAL_HOST_M3_H
#define PTCAL_HOST_M3_H

#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* o = a b; o may alias a or b. */
static inline void m3_mul(const double a[9], const double b[9], double o[9])
{
    double t[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            t[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    for (int i = 0; i < 9; i++)
        o[i] = t[i];
}

/* o = a^T; o may alias a. */
static inline void m3_transpose(const double a[9], double o[9])
{
    double t[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            t[3 * j + i] = a[3 * i + j];
    for (int i = 0; i < 9; i++)
        o[i] = t[i];
}

/* Rotation by angle (radians) about the axis (normalised here). */
static inline void m3_rot(const double axis[3], double angle, double r[9])
{
    const double n = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    const double x = axis[0] / n, y = axis[1] / n, z = axis[2] / n, c = cos(angle), s = sin(angle), v = 1 - c;
    const double m[9] = {v * x * x + c,     v * x * y - s * z, v * x * z + s * y, v * x * y + s * z, v * y * y + c,
                         v * y * z - s * x, v * x * z - s * y, v * y * z + s * x, v * z * z + c};
    for (int i = 0; i < 9; i++)
        r[i] = m[i];
}

/* K and K^-1 for k = {fx, fy, skew, cx, cy}. */
static inline void m3_kmat(const double k[5], double km[9])
{
    const double m[9] = {k[0], k[2], k[3], 0, k[1], k[4], 0, 0, 1};
    for (int i = 0; i < 9; i++)
        km[i] = m[i];
}

static inline void m3_kinv(const double k[5], double ki[9])
{
    const double fx = k[0], fy = k[1], s = k[2], cx = k[3], cy = k[4];
    const double m[9] = {1 / fx, -s / (fx * fy), (s * cy - cx * fy) / (fx * fy), 0, 1 / fy, -cy / fy, 0, 0, 1};
    for (int i = 0; i < 9; i++)
        ki[i] = m[i];
}

/* h = K r K^-1. */
static inline void m3_conj(const double k[5], const double r[9], double h[9])
{
    double km[9], ki[9];
    m3_kmat(k, km);
    m3_kinv(k, ki);
    m3_mul(km, r, h);
    m3_mul(h, ki, h);
}

#endif
