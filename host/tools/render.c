/* SPDX-License-Identifier: MIT */
/*
 * ptcal-render: render a pan-tilt rig's frames of a textured scene and write
 * them as a recorded sequence (the format `ptcal frames DIR` reads and a
 * real rig records): DIR/manifest.txt plus one PGM per frame.
 *
 * Scene: the texture lies on the plane z = 1 of the reference camera (pose
 * 0), tex_px = tex_centre + tex_f (d_x / d_z, d_y / d_z), mirrored beyond its
 * edges so there are no borders.  Camera i looks along R_i with
 * R_i = Rot(pan_axis, pan_i) Rot(tilt_axis, tilt_i): a pixel x_i sees world
 * direction d = R_0^T R_i K^-1 undistort(x_i).  Then x_0 ~ K R_0^T R_i K^-1 x_i,
 * so the true homography from the reference to frame i (x_i ~ H x_0) is
 * K R_i^T R_0 K^-1.
 *
 * Hand-held and real-world effects (all optional): a roll about the
 * optical axis and a camera centre off the rotation centre per pose; a
 * near textured rectangle at finite depth in front of the background at
 * infinity (parallax: the H above is the background's, which the near
 * object disagrees with by about f t / Z); a moving textured disc; a tone
 * curve (gamma, S-curve) after gain and bias; linear motion blur; JPEG
 * output at a chosen quality.
 *
 * Options: see usage().  Host code (allocates, does I/O).
 */
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <jpeglib.h>

#include "numlist.h"
#include "pgm.h"
#include "util/m3.h"

#define MAXPOSE 32
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct cfg {
    const char *texture, *out;
    int w, h;
    double k[5];    /* fx fy skew cx cy */
    double dist[2]; /* k1 k2 */
    double pan_axis[3], tilt_axis[3];
    double pose[MAXPOSE][3]; /* pan, tilt, roll in degrees */
    double gain[MAXPOSE], bias[MAXPOSE];
    double centre[MAXPOSE][3]; /* camera centre off the rotation centre, metres */
    double tone[MAXPOSE][2];   /* gamma, S-curve strength */
    double mblur[MAXPOSE][2];  /* motion blur length (px), direction (deg) */
    int nposes;
    double noise, vignette, blur, tex_scale;
    double near[5]; /* depth Z, half width, half height, centre x, y (metres); Z = 0: none */
    double mover;   /* radius (px) of a disc moving across the frames; 0: none */
    int jpeg;       /* JPEG quality, 0: PGM */
    unsigned seed;
} cfg;

static void usage(FILE *f)
{
    fprintf(f, "usage: ptcal-render --texture T.pgm --out DIR [options]\n"
               "  --size WxH            frame size (default 320x240)\n"
               "  --K fx,fy,skew,cx,cy  true intrinsics (default 300,300,0,(W-1)/2,(H-1)/2)\n"
               "  --dist k1,k2          radial distortion (default 0,0)\n"
               "  --pose PAN,TILT[,ROLL] a pose in degrees (roll about the optical axis);\n"
               "                        repeat; the first is the reference\n"
               "  --centre X,Y,Z        camera centre of the last --pose off the rotation\n"
               "                        centre, metres (hand-held motion; default 0,0,0)\n"
               "  --tone GAMMA,S        tone curve of the last --pose: t^GAMMA, then an\n"
               "                        S-curve of strength S in [0,1] (default 1,0)\n"
               "  --motion-blur L,DEG   linear motion blur of the last --pose: L px along DEG\n"
               "  --near Z,HW,HH[,X,Y]  a textured rectangle at depth Z m (half sizes HW, HH,\n"
               "                        centre X, Y) in front of the background at infinity\n"
               "  --mover R             a textured disc of radius R px moving across the frames\n"
               "  --jpeg Q              write JPEG frames at quality Q (1-100) instead of PGM\n"
               "  --pan-axis x,y,z      rig pan axis in the camera frame (default 0.03,1,-0.02)\n"
               "  --tilt-axis x,y,z     rig tilt axis (default 1,0.02,0.04)\n"
               "  --photometric G,B     gain and bias of the last --pose (default 1,0)\n"
               "  --noise SIGMA         Gaussian sensor noise, grey levels (default 1)\n"
               "  --vignette V          brightness 1 - V r^2, r = 1 at the corners (default 0)\n"
               "  --blur SIGMA          Gaussian blur in pixels (default 0)\n"
               "  --tex-scale S         texture pixels per image pixel at the centre (default 1)\n"
               "  --seed N              noise seed (default 1)\n");
}

static void rot(const double axis[3], double deg, double r[9]) { m3_rot(axis, deg * M_PI / 180, r); }

static void pose_rotation(const cfg *c, int i, double r[9])
{
    static const double zaxis[3] = {0, 0, 1};
    double rp[9], rt[9], rr[9], t[9];
    rot(c->pan_axis, c->pose[i][0], rp);
    rot(c->tilt_axis, c->pose[i][1], rt);
    rot(zaxis, c->pose[i][2], rr);
    m3_mul(rp, rt, t);
    m3_mul(t, rr, r);
}

/* gamma, then a blend towards smoothstep (an S-curve), on 0..255 */
static double tone(double v, const double tc[2])
{
    double t = v / 255;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    t = pow(t, tc[0]);
    t = (1 - tc[1]) * t + tc[1] * t * t * (3 - 2 * t);
    return 255 * t;
}

/* linear motion blur: the mean of 2L+1 bilinear samples along the direction */
static void motion_blur(double *img, int w, int h, double len, double deg)
{
    if (len <= 0)
        return;
    const int n = (int)ceil(len) + 1;
    const double dx = cos(deg * M_PI / 180) * len / (2.0 * n), dy = sin(deg * M_PI / 180) * len / (2.0 * n);
    double *src = malloc(sizeof(double) * (size_t)w * h);
    memcpy(src, img, sizeof(double) * (size_t)w * h);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double acc = 0;
            for (int k = -n; k <= n; k++) {
                double sx = x + k * dx, sy = y + k * dy;
                sx = sx < 0 ? 0 : sx > w - 1.001 ? w - 1.001 : sx;
                sy = sy < 0 ? 0 : sy > h - 1.001 ? h - 1.001 : sy;
                int ix = (int)sx, iy = (int)sy;
                double fx = sx - ix, fy = sy - iy;
                const double *p = src + (size_t)iy * w + ix;
                acc += (p[0] * (1 - fx) + p[1] * fx) * (1 - fy) + (p[w] * (1 - fx) + p[w + 1] * fx) * fy;
            }
            img[(size_t)y * w + x] = acc / (2 * n + 1);
        }
    free(src);
}

static int write_jpeg(const char *path, const unsigned char *g, int w, int h, int quality)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr e;
    c.err = jpeg_std_error(&e);
    jpeg_create_compress(&c);
    jpeg_stdio_dest(&c, f);
    c.image_width = (JDIMENSION)w;
    c.image_height = (JDIMENSION)h;
    c.input_components = 1;
    c.in_color_space = JCS_GRAYSCALE;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, quality, TRUE);
    jpeg_start_compress(&c, TRUE);
    while (c.next_scanline < c.image_height) {
        /* libjpeg takes rows as non-const and only reads them */
        JSAMPROW row = (JSAMPROW)(uintptr_t)(g + (size_t)c.next_scanline * (size_t)w);
        jpeg_write_scanlines(&c, &row, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    return fclose(f) == 0 ? 0 : -1;
}

/* mirrored bilinear texture sample */
static double tex_sample(const pgm_image *t, double x, double y)
{
    const double pw = 2.0 * (t->width - 1), ph = 2.0 * (t->height - 1);
    x = fmod(x, pw);
    if (x < 0)
        x += pw;
    if (x > t->width - 1)
        x = pw - x;
    y = fmod(y, ph);
    if (y < 0)
        y += ph;
    if (y > t->height - 1)
        y = ph - y;
    int ix = (int)x, iy = (int)y;
    if (ix >= t->width - 1)
        ix = t->width - 2;
    if (iy >= t->height - 1)
        iy = t->height - 2;
    double fx = x - ix, fy = y - iy;
    const unsigned char *p = t->gray8 + (size_t)iy * t->width + ix;
    return (p[0] * (1 - fx) + p[1] * fx) * (1 - fy) + (p[t->width] * (1 - fx) + p[t->width + 1] * fx) * fy;
}

static double gauss(unsigned *s)
{
    *s = *s * 1664525u + 1013904223u;
    double u1 = ((*s >> 8) + 1) / 16777217.0;
    *s = *s * 1664525u + 1013904223u;
    double u2 = ((*s >> 8) + 1) / 16777217.0;
    return sqrt(-2 * log(u1)) * cos(2 * M_PI * u2);
}

static void blur(double *img, int w, int h, double sigma)
{
    int r = (int)ceil(3 * sigma);
    double *k = malloc(sizeof(double) * (2 * r + 1)), *tmp = malloc(sizeof(double) * (size_t)w * h), sum = 0;
    for (int i = -r; i <= r; i++)
        sum += k[i + r] = exp(-0.5 * i * i / (sigma * sigma));
    for (int i = 0; i <= 2 * r; i++)
        k[i] /= sum;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double v = 0;
            for (int i = -r; i <= r; i++) {
                int xx = x + i < 0 ? -(x + i) : (x + i >= w ? 2 * w - 2 - (x + i) : x + i);
                v += k[i + r] * img[(size_t)y * w + xx];
            }
            tmp[(size_t)y * w + x] = v;
        }
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double v = 0;
            for (int i = -r; i <= r; i++) {
                int yy = y + i < 0 ? -(y + i) : (y + i >= h ? 2 * h - 2 - (y + i) : y + i);
                v += k[i + r] * tmp[(size_t)yy * w + x];
            }
            img[(size_t)y * w + x] = v;
        }
    free(k);
    free(tmp);
}

static int render(const cfg *c, const pgm_image *tex)
{
    if (mkdir(c->out, 0777) != 0 && errno != EEXIST) {
        fprintf(stderr, "ptcal-render: cannot create %s: %s\n", c->out, strerror(errno));
        return 1;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s/manifest.txt", c->out);
    FILE *m = fopen(path, "w");
    if (!m) {
        fprintf(stderr, "ptcal-render: cannot write %s: %s\n", path, strerror(errno));
        return 1;
    }
    const double fx = c->k[0], fy = c->k[1], s = c->k[2], cx = c->k[3], cy = c->k[4];
    double km[9] = {fx, s, cx, 0, fy, cy, 0, 0, 1};
    double ki[9] = {1 / fx, -s / (fx * fy), (s * cy - cx * fy) / (fx * fy), 0, 1 / fy, -cy / fy, 0, 0, 1};
    fprintf(m, "ptcal-sequence 1\n");
    fprintf(m, "# rendered by ptcal-render from %s\n", c->texture);
    fprintf(m, "size %d %d\n", c->w, c->h);
    fprintf(m, "K %.9g %.9g %.9g %.9g %.9g\n", fx, fy, s, cx, cy);
    fprintf(m, "distortion %.9g %.9g\n", c->dist[0], c->dist[1]);
    fprintf(m, "pan_axis %.9g %.9g %.9g\n", c->pan_axis[0], c->pan_axis[1], c->pan_axis[2]);
    fprintf(m, "tilt_axis %.9g %.9g %.9g\n", c->tilt_axis[0], c->tilt_axis[1], c->tilt_axis[2]);
    if (c->near[0] > 0)
        fprintf(m, "# near rectangle: depth %.9g m, half size %.9g x %.9g m, centre %.9g %.9g m (parallax)\n",
                c->near[0], c->near[1], c->near[2], c->near[3], c->near[4]);
    if (c->mover > 0)
        fprintf(m, "# a moving disc of radius %.9g px\n", c->mover);
    double r0[9];
    pose_rotation(c, 0, r0);
    const double tex_f = fx * c->tex_scale, tcx = 0.5 * (tex->width - 1), tcy = 0.5 * (tex->height - 1);
    double *img = malloc(sizeof(double) * (size_t)c->w * c->h);
    unsigned char *out = malloc((size_t)c->w * c->h);
    unsigned seed = c->seed;
    const double rmax2 = cx * cx + cy * cy;
    for (int i = 0; i < c->nposes; i++) {
        double ri[9], r0t[9], rw[9];
        pose_rotation(c, i, ri);
        m3_transpose(r0, r0t);
        m3_mul(r0t, ri, rw); /* camera i -> reference frame */
        for (int y = 0; y < c->h; y++)
            for (int x = 0; x < c->w; x++) {
                double acc = 0;
                for (int sy = 0; sy < 2; sy++)
                    for (int sx = 0; sx < 2; sx++) {
                        double px = x - 0.25 + 0.5 * sx, py = y - 0.25 + 0.5 * sy;
                        /* distorted normalised coordinates, then undistort */
                        double yd = (py - cy) / fy, xd = (px - cx - s * yd) / fx, xu = xd, yu = yd;
                        for (int it = 0; it < 8; it++) {
                            double r2 = xu * xu + yu * yu, f = 1 + c->dist[0] * r2 + c->dist[1] * r2 * r2;
                            xu = xd / f;
                            yu = yd / f;
                        }
                        double d[3] = {rw[0] * xu + rw[1] * yu + rw[2], rw[3] * xu + rw[4] * yu + rw[5],
                                       rw[6] * xu + rw[7] * yu + rw[8]};
                        double val =
                            d[2] > 1e-6 ? tex_sample(tex, tcx + tex_f * d[0] / d[2], tcy + tex_f * d[1] / d[2]) : 0;
                        if (c->near[0] > 0 && d[2] > 1e-6) {
                            /* the ray from the camera centre meets the near plane z = Z */
                            const double *cc = c->centre[i], lam = (c->near[0] - cc[2]) / d[2];
                            const double px3 = cc[0] + lam * d[0] - c->near[3], py3 = cc[1] + lam * d[1] - c->near[4];
                            if (lam > 0 && fabs(px3) <= c->near[1] && fabs(py3) <= c->near[2])
                                val = tex_sample(tex, 0.31 * tex->width + tex_f * px3 / c->near[0],
                                                 0.62 * tex->height + tex_f * py3 / c->near[0]);
                        }
                        if (c->mover > 0) {
                            const double mx = c->w * (0.2 + 0.6 * i / (c->nposes - 1.0)), my = 0.7 * c->h;
                            const double ex = px - mx, ey = py - my;
                            if (ex * ex + ey * ey <= c->mover * c->mover)
                                val = tex_sample(tex, 0.77 * tex->width + 0.8 * ex, 0.23 * tex->height + 0.8 * ey);
                        }
                        acc += val;
                    }
                double v = acc / 4;
                if (c->vignette > 0) {
                    double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / rmax2;
                    v *= 1 - c->vignette * r2;
                }
                img[(size_t)y * c->w + x] = v;
            }
        if (c->blur > 0)
            blur(img, c->w, c->h, c->blur);
        motion_blur(img, c->w, c->h, c->mblur[i][0], c->mblur[i][1]);
        for (size_t p = 0; p < (size_t)c->w * c->h; p++) {
            double v = c->gain[i] * img[p] + c->bias[i] + (c->noise > 0 ? c->noise * gauss(&seed) : 0);
            if (c->tone[i][0] != 1 || c->tone[i][1] != 0)
                v = tone(v, c->tone[i]);
            out[p] = (unsigned char)(v < 0 ? 0 : v > 255 ? 255 : v + 0.5);
        }
        char name[64];
        const char *ext = c->jpeg ? "jpg" : "pgm";
        if (i == 0)
            snprintf(name, sizeof name, "ref.%s", ext);
        else
            snprintf(name, sizeof name, "frame%02d.%s", i, ext);
        snprintf(path, sizeof path, "%s/%s", c->out, name);
        if ((c->jpeg ? write_jpeg(path, out, c->w, c->h, c->jpeg) : pgm_write(path, out, c->w, c->h, c->w)) != 0) {
            fprintf(stderr, "ptcal-render: cannot write %s: %s\n", path, strerror(errno));
            fclose(m);
            return 1;
        }
        fprintf(m, "frame %s pan %.9g tilt %.9g gain %.9g bias %.9g", name, c->pose[i][0], c->pose[i][1], c->gain[i],
                c->bias[i]);
        if (c->pose[i][2] != 0)
            fprintf(m, " roll %.9g", c->pose[i][2]);
        if (c->centre[i][0] != 0 || c->centre[i][1] != 0 || c->centre[i][2] != 0)
            fprintf(m, " centre %.9g %.9g %.9g", c->centre[i][0], c->centre[i][1], c->centre[i][2]);
        if (c->tone[i][0] != 1 || c->tone[i][1] != 0)
            fprintf(m, " tone %.9g %.9g", c->tone[i][0], c->tone[i][1]);
        fprintf(m, "\n");
        if (c->dist[0] == 0 && c->dist[1] == 0) {
            /* x_i ~ K R_i^T R_0 K^-1 x_0 */
            double rit[9], t[9], hh[9];
            m3_transpose(ri, rit);
            m3_mul(rit, r0, t);
            m3_mul(km, t, hh);
            m3_mul(hh, ki, hh);
            fprintf(m, "H %s", name);
            for (int k = 0; k < 9; k++)
                fprintf(m, " %.12g", hh[k] / hh[8]);
            fprintf(m, "\n");
        }
    }
    free(img);
    free(out);
    return fclose(m) == 0 ? 0 : 1;
}

int main(int argc, char **argv)
{
    cfg c;
    memset(&c, 0, sizeof c);
    c.w = 320;
    c.h = 240;
    c.k[0] = -1;
    double pa[3] = {0.03, 1, -0.02}, ta[3] = {1, 0.02, 0.04};
    memcpy(c.pan_axis, pa, sizeof pa);
    memcpy(c.tilt_axis, ta, sizeof ta);
    c.noise = 1;
    c.tex_scale = 1;
    c.seed = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok = 1;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--texture")) {
            c.texture = v;
            ok = v != NULL;
        } else if (!strcmp(a, "--out")) {
            c.out = v;
            ok = v != NULL;
        } else if (!strcmp(a, "--size")) {
            ok = v && sscanf(v, "%dx%d", &c.w, &c.h) == 2 && c.w >= 16 && c.h >= 16 && c.w <= 8192 && c.h <= 8192;
        } else if (!strcmp(a, "--K")) {
            ok = parse_doubles(v, c.k, 5) && c.k[0] > 0 && c.k[1] > 0;
        } else if (!strcmp(a, "--dist")) {
            ok = parse_doubles(v, c.dist, 2);
        } else if (!strcmp(a, "--pose")) {
            ok = c.nposes < MAXPOSE && (parse_doubles(v, c.pose[c.nposes], 3) || parse_doubles(v, c.pose[c.nposes], 2));
            if (ok) {
                if (!parse_doubles(v, c.pose[c.nposes], 3))
                    c.pose[c.nposes][2] = 0;
                c.tone[c.nposes][0] = 1;
                c.gain[c.nposes] = 1;
                c.bias[c.nposes] = 0;
                c.nposes++;
            }
        } else if (!strcmp(a, "--photometric")) {
            double gb[2];
            ok = c.nposes > 0 && parse_doubles(v, gb, 2);
            if (ok) {
                c.gain[c.nposes - 1] = gb[0];
                c.bias[c.nposes - 1] = gb[1];
            }
        } else if (!strcmp(a, "--centre")) {
            ok = c.nposes > 0 && parse_doubles(v, c.centre[c.nposes - 1], 3);
        } else if (!strcmp(a, "--tone")) {
            ok = c.nposes > 0 && parse_doubles(v, c.tone[c.nposes - 1], 2) && c.tone[c.nposes - 1][0] > 0 &&
                 c.tone[c.nposes - 1][0] <= 5 && c.tone[c.nposes - 1][1] >= 0 && c.tone[c.nposes - 1][1] <= 1;
        } else if (!strcmp(a, "--motion-blur")) {
            ok = c.nposes > 0 && parse_doubles(v, c.mblur[c.nposes - 1], 2) && c.mblur[c.nposes - 1][0] >= 0 &&
                 c.mblur[c.nposes - 1][0] <= 50;
        } else if (!strcmp(a, "--near")) {
            c.near[3] = c.near[4] = 0;
            ok = (parse_doubles(v, c.near, 5) || parse_doubles(v, c.near, 3)) && c.near[0] > 0 && c.near[1] > 0 &&
                 c.near[2] > 0;
        } else if (!strcmp(a, "--mover")) {
            ok = parse_doubles(v, &c.mover, 1) && c.mover >= 0;
        } else if (!strcmp(a, "--jpeg")) {
            ok = v && sscanf(v, "%d", &c.jpeg) == 1 && c.jpeg >= 1 && c.jpeg <= 100;
        } else if (!strcmp(a, "--pan-axis")) {
            ok = parse_doubles(v, c.pan_axis, 3);
        } else if (!strcmp(a, "--tilt-axis")) {
            ok = parse_doubles(v, c.tilt_axis, 3);
        } else if (!strcmp(a, "--noise")) {
            ok = parse_doubles(v, &c.noise, 1) && c.noise >= 0;
        } else if (!strcmp(a, "--vignette")) {
            ok = parse_doubles(v, &c.vignette, 1) && c.vignette >= 0 && c.vignette < 1;
        } else if (!strcmp(a, "--blur")) {
            ok = parse_doubles(v, &c.blur, 1) && c.blur >= 0 && c.blur <= 20;
        } else if (!strcmp(a, "--tex-scale")) {
            ok = parse_doubles(v, &c.tex_scale, 1) && c.tex_scale > 0;
        } else if (!strcmp(a, "--seed")) {
            ok = v && sscanf(v, "%u", &c.seed) == 1;
        } else {
            fprintf(stderr, "ptcal-render: unknown option '%s'\n", a);
            return 2;
        }
        if (!ok) {
            fprintf(stderr, "ptcal-render: bad value for %s\n", a);
            return 2;
        }
        i++;
    }
    if (!c.texture || !c.out || c.nposes < 2) {
        usage(stderr);
        return 2;
    }
    if (c.k[0] < 0) {
        double d[5] = {300, 300, 0, 0.5 * (c.w - 1), 0.5 * (c.h - 1)};
        memcpy(c.k, d, sizeof d);
    }
    pgm_image tex;
    char err[256];
    if (pgm_read(c.texture, &tex, err, sizeof err) != 0) {
        fprintf(stderr, "ptcal-render: %s: %s\n", c.texture, err);
        return 1;
    }
    int rc = render(&c, &tex);
    pgm_free(&tex);
    return rc;
}
