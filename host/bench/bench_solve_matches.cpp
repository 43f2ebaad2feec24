/* SPDX-License-Identifier: MIT */
// `ptcal solve --matches` on the seed's section 5.1 set-up with few matches
// a frame (issue 21, item 5): 752x582, a random realistic K, a pan and a
// tilt about axes up to 3 degrees off the camera axes, angles 25-60 % of
// the field of view, Gaussian noise sigma on both points of every match.
// Below 12 matches a frame the CLI fits each homography by one normalised
// DLT (no RANSAC).  Compared: the CLI's focal length, as a user gets it
// (the process run on the matches, its JSON read back), and the limit of
// bench_refine: the maximum-likelihood estimate (ptcal_refine) started at
// the truth, on the same matches.  The target: the CLI within 1.1x
// the limit's median focal error with 8 matches a frame over 40 trials.
//
// Not a test: it prints figures.
// Usage: bench_solve_matches PTCAL [trials]
// Build: g++ -std=c++17 -O2 -Iinclude host/bench/bench_solve_matches.cpp
//        build/double/libptcal.a -lm (no OpenCV)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <stdint.h>
#include <unistd.h>

extern "C" {
#include "ptcal/ptcal.h"
}

namespace {

// seed_setup.hpp's pieces without OpenCV (its headers are not always
// installed; this bench needs none of its algorithms)
struct Cam {
    double fx, fy, s, cx, cy;
};
struct M3 {
    double val[9];
};
struct V3 {
    double v[3];
    double operator[](int i) const { return v[i]; }
};
M3 mul(const M3 &a, const M3 &b)
{
    M3 o;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            o.val[3 * i + j] = a.val[3 * i] * b.val[j] + a.val[3 * i + 1] * b.val[3 + j] + a.val[3 * i + 2] * b.val[6 + j];
    return o;
}
V3 mul(const M3 &a, const V3 &x)
{
    V3 o;
    for (int i = 0; i < 3; i++) o.v[i] = a.val[3 * i] * x[0] + a.val[3 * i + 1] * x[1] + a.val[3 * i + 2] * x[2];
    return o;
}
M3 kmat(const Cam &c) { return M3{{c.fx, c.s, c.cx, 0, c.fy, c.cy, 0, 0, 1}}; }
M3 kinv(const Cam &c)
{
    return M3{{1 / c.fx, -c.s / (c.fx * c.fy), (c.s * c.cy - c.cx * c.fy) / (c.fx * c.fy), 0, 1 / c.fy, -c.cy / c.fy, 0, 0, 1}};
}
M3 rot(V3 axis, double rad)
{
    const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    const double x = axis[0] / n, y = axis[1] / n, z = axis[2] / n, c = std::cos(rad), s = std::sin(rad), t = 1 - c;
    return M3{{t * x * x + c, t * x * y - s * z, t * x * z + s * y, t * x * y + s * z, t * y * y + c, t * y * z - s * x,
               t * x * z - s * y, t * y * z + s * x, t * z * z + c}};
}

struct Trial {
    Cam cam;
    std::vector<M3> r;
    std::vector<ptcal_match> m;
};

// as bench_refine's make_trial (the same draws, in the same order)
Trial make_trial(std::mt19937_64 &rng, int w, int h, int npts, double sigma)
{
    std::uniform_real_distribution<double> U(0, 1);
    std::normal_distribution<double> N(0, 1);
    Trial t;
    double f = 600 + 600 * U(rng);
    t.cam = {f, f * (0.95 + 0.1 * U(rng)), 2 * (U(rng) - 0.5), (w - 1) / 2.0 + 40 * (U(rng) - 0.5),
             (h - 1) / 2.0 + 40 * (U(rng) - 0.5)};
    M3 k = kmat(t.cam), ki = kinv(t.cam);
    double fovx = 2 * std::atan(w / (2 * t.cam.fx)), fovy = 2 * std::atan(h / (2 * t.cam.fy));
    for (int i = 0; i < 2; i++) {
        bool pan = i == 0;
        double off = 3.0 * M_PI / 180;
        // two draws each, in bench_refine's order (the braces fix it)
        V3 ax;
        if (pan) {
            const double a0 = off * (2 * U(rng) - 1), a2 = off * (2 * U(rng) - 1);
            ax = V3{{a0, 1, a2}};
        } else {
            const double a1 = off * (2 * U(rng) - 1), a2 = off * (2 * U(rng) - 1);
            ax = V3{{1, a1, a2}};
        }
        double frac = 0.25 + 0.35 * U(rng);
        double ang = (pan ? fovx : fovy) * frac * (U(rng) < 0.5 ? -1 : 1);
        M3 r = rot(ax, ang), hh = mul(mul(k, r), ki);
        t.r.push_back(r);
        int n = 0, guard = 0;
        while (n < npts && guard++ < 100000) {
            const double px = U(rng) * (w - 1), py = U(rng) * (h - 1);
            V3 q = mul(hh, V3{{px, py, 1}});
            const double qx = q[0] / q[2], qy = q[1] / q[2];
            if (q[2] <= 0 || qx < 0 || qx > w - 1 || qy < 0 || qy > h - 1) continue;
            const double ax0 = px + sigma * N(rng), ay0 = py + sigma * N(rng);
            const double bx0 = qx + sigma * N(rng), by0 = qy + sigma * N(rng);
            t.m.push_back({0, i + 1, (ptcal_real)ax0, (ptcal_real)ay0, (ptcal_real)bx0, (ptcal_real)by0});
            n++;
        }
    }
    return t;
}

double ferr(double fx, double fy, const Cam &t) { return 0.5 * (std::fabs(fx / t.fx - 1) + std::fabs(fy / t.fy - 1)); }

// the focal lengths from the JSON's first "fx" and "fy" (the refined K)
bool json_num(const std::string &s, const char *key, double *v)
{
    const std::string k = std::string("\"") + key + "\":";
    size_t p = s.find(k);
    if (p == std::string::npos) return false;
    *v = std::strtod(s.c_str() + p + k.size(), nullptr);
    return true;
}

// The CLI on the trial's matches: "fit" of each frame counted.
bool cli(const char *ptcal, const Trial &t, int w, int h, double *fx, double *fy, int *dlt_frames)
{
    char tmp[] = "/tmp/bench_solve_matches_XXXXXX";
    int fd = mkstemp(tmp);
    if (fd < 0) return false;
    FILE *f = fdopen(fd, "w");
    for (const ptcal_match &m : t.m)
        std::fprintf(f, "%d %.9f %.9f %.9f %.9f\n", m.b, (double)m.xa, (double)m.ya, (double)m.xb, (double)m.yb);
    std::fclose(f);
    std::string cmd = std::string(ptcal) + " solve --matches --size " + std::to_string(w) + "x" + std::to_string(h) +
                      " --distortion none " + tmp + " 2>/dev/null";
    FILE *p = popen(cmd.c_str(), "r");
    std::string out;
    char buf[4096];
    size_t n;
    while (p && (n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    const int rc = p ? pclose(p) : -1;
    unlink(tmp);
    if (rc != 0) return false;
    *dlt_frames = 0;
    for (size_t q = out.find("\"fit\": \"dlt\""); q != std::string::npos; q = out.find("\"fit\": \"dlt\"", q + 1))
        ++*dlt_frames;
    return json_num(out, "fx", fx) && json_num(out, "fy", fy);
}

std::vector<unsigned char> work;

// the limit: ptcal_refine started at the truth (bench_refine's definition)
bool limit(const Trial &t, int w, int h, double *fx, double *fy)
{
    ptcal_refine_options o;
    ptcal_refine_options_default(&o);
    o.width = (ptcal_real)w;
    o.height = (ptcal_real)h;
    o.distortion = PTCAL_DISTORTION_NONE;
    const size_t need = ptcal_refine_workspace_size(3, (int)t.m.size());
    if (work.size() < need + 8) work.resize(need + 8);
    void *wp = (void *)(((uintptr_t)work.data() + 7) & ~(uintptr_t)7);
    M3 kt = kmat(t.cam), kti = kinv(t.cam);
    ptcal_real kr[9], ht[18];
    for (int i = 0; i < 9; i++) kr[i] = (ptcal_real)kt.val[i];
    for (int i = 0; i < 2; i++) {
        M3 hh = mul(mul(kt, t.r[i]), kti);
        for (int j = 0; j < 9; j++) ht[9 * i + j] = (ptcal_real)hh.val[j];
    }
    ptcal_refine_result r;
    if (ptcal_refine(t.m.data(), (int)t.m.size(), 3, kr, ht, &o, wp, need, nullptr, &r) != PTCAL_OK) return false;
    *fx = r.fx;
    *fy = r.fy;
    return true;
}

double median(std::vector<double> v)
{
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

} // namespace

int main(int argc, char **argv)
{
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_solve_matches PTCAL [trials]\n");
        return 2;
    }
    const char *ptcal = argv[1];
    const int trials = argc > 2 ? std::atoi(argv[2]) : 40;
    const int w = 752, h = 582;
    std::printf("ptcal solve --matches (%s) vs the ML limit, seed §5.1 set-up, %d trials a row\n\n", ptcal, trials);
    std::printf("focal error = mean of |fx-fx0|/fx0 and |fy-fy0|/fy0, median over the trials (a failure counted as the worst); ratio = CLI / limit\n\n");
    std::printf("| matches a frame | σ px | CLI focal err | limit focal err | ratio | frames by DLT | CLI failures |"
                " limit failures |\n|---|---|---|---|---|---|---|---|\n");
    std::mt19937_64 rng(11);
    for (int npts : {4, 5, 8, 11, 12})
        for (double sigma : {0.5, 1.0, 2.0}) {
            std::vector<double> fc, fl;
            int fails_c = 0, fails_l = 0, dlt = 0;
            for (int tr = 0; tr < trials; tr++) {
                Trial t = make_trial(rng, w, h, npts, sigma);
                double fx, fy;
                int d = 0;
                if (cli(ptcal, t, w, h, &fx, &fy, &d))
                    fc.push_back(ferr(fx, fy, t.cam));
                else {
                    fails_c++;
                    fc.push_back(INFINITY); // a failure counts as the worst
                }
                dlt += d;
                if (limit(t, w, h, &fx, &fy))
                    fl.push_back(ferr(fx, fy, t.cam));
                else {
                    fails_l++;
                    fl.push_back(INFINITY);
                }
            }
            const double mc = median(fc), ml = median(fl);
            std::printf("| %d | %.1f | %.3f %% | %.3f %% | %.3f | %d of %d | %d | %d |\n", npts, sigma, 100 * mc,
                        100 * ml, mc / ml, dlt, 2 * trials, fails_c, fails_l);
            std::fflush(stdout);
        }
    return 0;
}
