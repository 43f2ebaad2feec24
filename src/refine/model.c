/* SPDX-License-Identifier: MIT */
/* The camera model of the refinement (OpenCV's radial distortion) with its
 * Jacobians, and the rotation helpers. */
#include "refine/refine_int.h"

#include <string.h>

/* c = a x b */
PTCAL_SHAPED_FN void cross(const ptcal_real a[3], const ptcal_real b[3], ptcal_real c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

void ptcal__tangent(const ptcal_real d[3], ptcal_real t[6])
{
    /* cross with the axis d is least aligned with */
    int k = 0;
    for (int i = 1; i < 3; i++)
        if (RFABS(d[i]) < RFABS(d[k]))
            k = i;
    ptcal_real e[3] = {0, 0, 0};
    e[k] = 1;
    cross(d, e, t);
    const ptcal_real in = R_(1.0) / RSQRT(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
    for (int i = 0; i < 3; i++)
        t[i] *= in;
    cross(d, t, t + 3);
}

void ptcal__rotate(const ptcal_real w[3], ptcal_real r[9])
{
    /* The Cayley map of v = w / 2: E = I + 2 ([v]x + [v]x^2) / (1 + |v|^2),
     * a rotation with exp's first-order term, rational (no trigonometry). */
    const ptcal_real x = R_(0.5) * w[0], y = R_(0.5) * w[1], z = R_(0.5) * w[2];
    const ptcal_real c = 2 / (1 + x * x + y * y + z * z);
    const ptcal_real e[9] = {1 - c * (y * y + z * z), c * (x * y - z),         c * (x * z + y),
                             c * (x * y + z),         1 - c * (x * x + z * z), c * (y * z - x),
                             c * (x * z - y),         c * (y * z + x),         1 - c * (x * x + y * y)};
    ptcal_real t[9];
    ptcal_mat3_mul(e, r, t);
    memcpy(r, t, sizeof t);
}

int ptcal__observe(const ptcal__cam *c, const ptcal_real *r, const ptcal_real d[3], const ptcal_real t[6], ptcal_real u,
                   ptcal_real v, ptcal_real e[2], ptcal_real *jd, ptcal_real *jw, ptcal_real *jq)
{
    const ptcal_real *q = c->q;
    ptcal_real x[3];
    if (r) {
        for (int i = 0; i < 3; i++)
            x[i] = r[3 * i] * d[0] + r[3 * i + 1] * d[1] + r[3 * i + 2] * d[2];
    } else {
        x[0] = d[0];
        x[1] = d[1];
        x[2] = d[2];
    }
    if (!(x[2] > R_(0.01))) /* behind, or at a grazing angle no camera sees */
        return 0;
    const ptcal_real iz = R_(1.0) / x[2], px = x[0] * iz, py = x[1] * iz;
    const ptcal_real r2 = px * px + py * py, k1 = q[PTCAL_P_K1], k2 = q[PTCAL_P_K2];
    const ptcal_real g = 1 + r2 * (k1 + k2 * r2), gp = k1 + 2 * k2 * r2;
    const ptcal_real xd = px * g, yd = py * g;
    const ptcal_real fx = q[PTCAL_P_FX], fy = q[PTCAL_P_FY], sk = q[PTCAL_P_SKEW];
    e[0] = fx * xd + sk * yd + q[PTCAL_P_CX] - u;
    e[1] = fy * yd + q[PTCAL_P_CY] - v;
    if (!jd)
        return 1;
    /* d pixel / d p = A D, A = [[fx, sk], [0, fy]], D the distortion's */
    const ptcal_real d00 = g + 2 * gp * px * px, d01 = 2 * gp * px * py, d11 = g + 2 * gp * py * py;
    const ptcal_real ad[4] = {fx * d00 + sk * d01, fx * d01 + sk * d11, fy * d01, fy * d11};
    /* d pixel / d X = A D P, P = [[iz, 0, -px iz], [0, iz, -py iz]] */
    ptcal_real jx[6];
    for (int i = 0; i < 2; i++) {
        jx[3 * i] = ad[2 * i] * iz;
        jx[3 * i + 1] = ad[2 * i + 1] * iz;
        jx[3 * i + 2] = -(ad[2 * i] * px + ad[2 * i + 1] * py) * iz;
    }
    /* the ray's tangent update: d X = R t */
    for (int k = 0; k < 2; k++) {
        ptcal_real rt[3];
        for (int i = 0; i < 3; i++)
            rt[i] = r ? r[3 * i] * t[3 * k] + r[3 * i + 1] * t[3 * k + 1] + r[3 * i + 2] * t[3 * k + 2] : t[3 * k + i];
        for (int i = 0; i < 2; i++)
            jd[2 * i + k] = jx[3 * i] * rt[0] + jx[3 * i + 1] * rt[1] + jx[3 * i + 2] * rt[2];
    }
    /* the rotation update: d X = w x X = -[X]x w */
    if (r && jw)
        for (int i = 0; i < 2; i++)
            cross(x, &jx[3 * i], &jw[3 * i]);
    /* the intrinsics */
    const ptcal_real p1[2] = {px * r2, py * r2}, p2[2] = {px * r2 * r2, py * r2 * r2};
    jq[0 * 7 + PTCAL_P_FX] = xd;
    jq[0 * 7 + PTCAL_P_FY] = 0;
    jq[0 * 7 + PTCAL_P_SKEW] = yd;
    jq[0 * 7 + PTCAL_P_CX] = 1;
    jq[0 * 7 + PTCAL_P_CY] = 0;
    jq[0 * 7 + PTCAL_P_K1] = fx * p1[0] + sk * p1[1];
    jq[0 * 7 + PTCAL_P_K2] = fx * p2[0] + sk * p2[1];
    jq[1 * 7 + PTCAL_P_FX] = 0;
    jq[1 * 7 + PTCAL_P_FY] = yd;
    jq[1 * 7 + PTCAL_P_SKEW] = 0;
    jq[1 * 7 + PTCAL_P_CX] = 0;
    jq[1 * 7 + PTCAL_P_CY] = 1;
    jq[1 * 7 + PTCAL_P_K1] = fy * p1[1];
    jq[1 * 7 + PTCAL_P_K2] = fy * p2[1];
    return 1;
}
