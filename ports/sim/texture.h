/* SPDX-License-Identifier: MIT */
/* Test images: a procedural texture defined on the whole plane (multi-
 * octave value noise), rendered through a known homography, so alignment is
 * checked against the true H. */
#ifndef PTCAL_SIM_TEXTURE_H
#define PTCAL_SIM_TEXTURE_H

#include <math.h>
#include <stdlib.h>

static inline double ti_hash(int x, int y, int seed)
{
    unsigned h = (unsigned)x * 374761393u + (unsigned)y * 668265263u + (unsigned)seed * 2246822519u;
    h = (h ^ (h >> 13)) * 1274126177u;
    h ^= h >> 16;
    return (h & 0xffffff) / (double)0xffffff;
}

static inline double ti_noise(double x, double y, int seed)
{
    double fx = floor(x), fy = floor(y);
    /* a ray near the plane's horizon lands beyond int: fold such lattice
     * coordinates (the noise is the same everywhere) instead of
     * overflowing the conversion; ordinary coordinates are untouched */
    if (!(fabs(fx) < 1e9))
        fx = isfinite(fx) ? fmod(fx, 1e9) : 0;
    if (!(fabs(fy) < 1e9))
        fy = isfinite(fy) ? fmod(fy, 1e9) : 0;
    int ix = (int)fx, iy = (int)fy;
    double tx = x - floor(x), ty = y - floor(y);
    tx = tx * tx * (3 - 2 * tx);
    ty = ty * ty * (3 - 2 * ty);
    double a = ti_hash(ix, iy, seed), b = ti_hash(ix + 1, iy, seed), c = ti_hash(ix, iy + 1, seed),
           d = ti_hash(ix + 1, iy + 1, seed);
    return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}

/* texture value 0..255 at plane point (x, y) */
static inline double ti_texture(double x, double y, int seed)
{
    double v = 0, amp = 0.5, f = 1.0 / 24;
    for (int o = 0; o < 4; o++) {
        v += amp * ti_noise(x * f, y * f, seed + o);
        amp *= 0.5;
        f *= 2;
    }
    return 255 * v / 0.9375;
}

static inline double ti_gauss(unsigned *s)
{
    double u1, u2;
    *s = *s * 1664525u + 1013904223u;
    u1 = ((*s >> 8) + 1) / 16777217.0;
    *s = *s * 1664525u + 1013904223u;
    u2 = ((*s >> 8) + 1) / 16777217.0;
    return sqrt(-2 * log(u1)) * cos(6.283185307179586 * u2);
}

/* img(x) = gain * T(Hinv x) + bias + noise, clamped; hinv maps img -> plane. */
static inline void ti_render(unsigned char *img, int w, int h, int stride, const double hinv[9], double gain,
                             double bias, double sigma, unsigned seed, int tex)
{
    unsigned s = seed;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double z = hinv[6] * x + hinv[7] * y + hinv[8];
            double u = (hinv[0] * x + hinv[1] * y + hinv[2]) / z, v = (hinv[3] * x + hinv[4] * y + hinv[5]) / z;
            double val = gain * ti_texture(u, v, tex) + bias + (sigma > 0 ? sigma * ti_gauss(&s) : 0);
            img[(size_t)y * stride + x] = (unsigned char)(val < 0 ? 0 : val > 255 ? 255 : val + 0.5);
        }
}

/* mean distance of the image corners under two homographies */
static inline double ti_corner_error(const double ht[9], const ptcal_real he[9], int w, int h)
{
    double e = 0;
    for (int k = 0; k < 4; k++) {
        double x = (k & 1) ? w - 1 : 0, y = (k & 2) ? h - 1 : 0;
        double zt = ht[6] * x + ht[7] * y + ht[8], ze = he[6] * x + he[7] * y + he[8];
        double xt = (ht[0] * x + ht[1] * y + ht[2]) / zt, yt = (ht[3] * x + ht[4] * y + ht[5]) / zt;
        double xe = (he[0] * x + he[1] * y + he[2]) / ze, ye = (he[3] * x + he[4] * y + he[5]) / ze;
        e += hypot(xt - xe, yt - ye);
    }
    return e / 4;
}

#endif
