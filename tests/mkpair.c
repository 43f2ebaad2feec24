/* SPDX-License-Identifier: MIT */
/* mkpair OUTDIR DEG [GAIN BIAS]: render a VGA pair A.pgm, B.pgm of the test
 * texture for a pan of DEG degrees (f = 600 px) and print the true H
 * (A -> B) as 9 numbers.  Test support for the CLI tests. */
#include <stdio.h>
#include <stdlib.h>
#include <math.h>

#include "ptcal/ptcal.h"
#include "texture.h"
#include "util/m3.h"


static int save(const char *path, const unsigned char *g, int w, int h)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    fprintf(f, "P5\n%d %d\n255\n", w, h);
    fwrite(g, 1, (size_t)w * h, f);
    return fclose(f);
}

int main(int argc, char **argv)
{
    if (argc < 3)
        return 2;
    const int w = 640, h = 480;
    double deg = atof(argv[2]), gain = argc > 3 ? atof(argv[3]) : 1, bias = argc > 4 ? atof(argv[4]) : 0;
    double t = deg * 3.14159265358979323846 / 180, c = cos(t), s = sin(t);
    double k[9] = {600, 0, 319.5, 0, 600, 239.5, 0, 0, 1},
           ki[9] = {1 / 600.0, 0, -319.5 / 600, 0, 1 / 600.0, -239.5 / 600, 0, 0, 1};
    double r[9] = {c, 0, s, 0, 1, 0, -s, 0, c}, rt[9] = {c, 0, -s, 0, 1, 0, s, 0, c}, tmp[9], hh[9], hinv[9];
    m3_mul(k, r, tmp);
    m3_mul(tmp, ki, hh);
    m3_mul(k, rt, tmp);
    m3_mul(tmp, ki, hinv);
    static unsigned char a[640 * 480], b[640 * 480];
    const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    ti_render(a, w, h, w, id, 1, 0, 1.0, 5, 5);
    ti_render(b, w, h, w, hinv, gain, bias, 1.0, 6, 5);
    char pa[4096], pb[4096];
    snprintf(pa, sizeof pa, "%s/A.pgm", argv[1]);
    snprintf(pb, sizeof pb, "%s/B.pgm", argv[1]);
    if (save(pa, a, w, h) || save(pb, b, w, h))
        return 1;
    for (int i = 0; i < 9; i++)
        printf("%.17g%s", hh[i] / hh[8], i < 8 ? " " : "\n");
    return 0;
}
