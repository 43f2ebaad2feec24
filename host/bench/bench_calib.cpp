/* SPDX-License-Identifier: MIT */
// Benchmark of ptcal's calibration methods against OpenCV 4.6's
// cv::detail::calibrateRotatingCamera, side by side, same inputs, one run.
//
//  1. time per solve, 2 and 10 homographies;
//  2. accuracy on the seed's section 5.1 simulation: 752x582 image, random
//     realistic K, a pan and a tilt with axes up to 3 degrees off the camera
//     axes, angles 25-60 % of the field of view, 8 and 100 matches per pair,
//     Gaussian noise sigma on the second image's points, H by normalised DLT.
//
// Not a test: it prints figures.  Usage: bench_calib [trials]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/stitching/detail/autocalib.hpp>

extern "C" {
#include "ptcal/ptcal.h"
}
#include "seed_setup.hpp"

namespace {

using seed_setup::Cam;
using seed_setup::dlt;
using seed_setup::kmat;
using seed_setup::rot;

struct Method {
    std::string name;
    int ptcal_method; // -1: OpenCV raw, -2: OpenCV on centred H
    unsigned constraints;
};

// Solve; returns false on failure (a status, or a non-finite K).
bool solve(const Method &m, const std::vector<cv::Matx33d> &hs, int w, int h, Cam *out,
           const ptcal_axis *axes)
{
    if (m.ptcal_method < 0) {
        std::vector<cv::Mat> v;
        cv::Matx33d n = cv::Matx33d::eye(), ni = cv::Matx33d::eye();
        if (m.ptcal_method == -2) {
            n = cv::Matx33d(1, 0, -(w - 1) / 2.0, 0, 1, -(h - 1) / 2.0, 0, 0, 1);
            ni = n.inv();
        }
        for (auto &x : hs) v.push_back(cv::Mat(n * x * ni));
        cv::Mat k;
        if (!cv::detail::calibrateRotatingCamera(v, k)) return false;
        cv::Matx33d kk = ni * cv::Matx33d(k);
        kk = kk * (1.0 / kk(2, 2));
        *out = {kk(0, 0), kk(1, 1), kk(0, 1), kk(0, 2), kk(1, 2)};
        return std::isfinite(out->fx) && std::isfinite(out->fy) && std::isfinite(out->cx) &&
               std::isfinite(out->cy) && std::isfinite(out->s);
    }
    ptcal_real hr[PTCAL_MAX_HOMOGRAPHIES][9];
    for (size_t i = 0; i < hs.size(); i++)
        for (int j = 0; j < 9; j++) hr[i][j] = (ptcal_real)hs[i].val[j];
    ptcal_options o;
    ptcal_options_default(&o);
    o.method = (ptcal_method)m.ptcal_method;
    o.constraints = m.constraints;
    o.width = (ptcal_real)w;
    o.height = (ptcal_real)h;
    o.axes = axes;
    ptcal_result r;
    if (ptcal_calibrate(hr[0], (int)hs.size(), &o, &r) != PTCAL_OK) return false;
    *out = {r.fx, r.fy, r.skew, r.cx, r.cy};
    return true;
}

double pct(std::vector<double> v, double q)
{
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    double idx = q * (v.size() - 1);
    size_t i = (size_t)idx;
    double f = idx - i;
    return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

struct Trial {
    Cam cam;
    std::vector<cv::Matx33d> hs;
};

Trial make_trial(std::mt19937_64 &rng, int w, int h, int npts, double sigma, int nrot)
{
    std::uniform_real_distribution<double> U(0, 1);
    std::normal_distribution<double> N(0, 1);
    Trial t;
    double f = 600 + 600 * U(rng);
    t.cam = {f, f * (0.95 + 0.1 * U(rng)), 2 * (U(rng) - 0.5), (w - 1) / 2.0 + 40 * (U(rng) - 0.5),
             (h - 1) / 2.0 + 40 * (U(rng) - 0.5)};
    cv::Matx33d k = kmat(t.cam), ki = k.inv();
    double fovx = 2 * std::atan(w / (2 * t.cam.fx)), fovy = 2 * std::atan(h / (2 * t.cam.fy));
    for (int i = 0; i < nrot; i++) {
        bool pan = (i % 2 == 0);
        double off = 3.0 * M_PI / 180;
        cv::Vec3d ax = pan ? cv::Vec3d(off * (2 * U(rng) - 1), 1, off * (2 * U(rng) - 1))
                           : cv::Vec3d(1, off * (2 * U(rng) - 1), off * (2 * U(rng) - 1));
        double frac = 0.25 + 0.35 * U(rng);
        double ang = (pan ? fovx : fovy) * frac * (U(rng) < 0.5 ? -1 : 1);
        cv::Matx33d hh = k * rot(ax, ang) * ki;
        std::vector<cv::Vec2d> x0, x1;
        int guard = 0;
        while ((int)x0.size() < npts && guard++ < 100000) {
            cv::Vec3d p(U(rng) * (w - 1), U(rng) * (h - 1), 1);
            cv::Vec3d q = hh * p;
            cv::Vec2d qq(q[0] / q[2], q[1] / q[2]);
            if (q[2] <= 0 || qq[0] < 0 || qq[0] > w - 1 || qq[1] < 0 || qq[1] > h - 1) continue;
            x0.push_back(cv::Vec2d(p[0], p[1]));
            x1.push_back(qq + cv::Vec2d(sigma * N(rng), sigma * N(rng)));
        }
        t.hs.push_back(sigma == 0 && npts == 0 ? hh : dlt(x0, x1));
    }
    return t;
}

// One batch: mean time per solve over reps calls.
double time_batch(const Method &m, const std::vector<cv::Matx33d> &hs, int w, int h, const ptcal_axis *axes,
                  int reps)
{
    Cam c;
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < reps; i++) solve(m, hs, w, h, &c, axes);
    auto t1 = std::chrono::steady_clock::now();
    return std::chrono::duration<double, std::micro>(t1 - t0).count() / reps;
}

} // namespace

int main(int argc, char **argv)
{
    int trials = argc > 1 ? std::atoi(argv[1]) : 100;
    const int w = 752, h = 582;
    cv::setNumThreads(1);
    const std::vector<Method> methods = {
        {"ptcal hartley (default)", PTCAL_METHOD_HARTLEY, 0},
        {"ptcal alg2", PTCAL_METHOD_ALG2, 0},
        {"ptcal alg1", PTCAL_METHOD_ALG1, 0},
        {"ptcal formula", PTCAL_METHOD_FORMULA, 0},
        {"ptcal alg2 zero-skew", PTCAL_METHOD_ALG2, PTCAL_ZERO_SKEW},
        {"ptcal hartley zero-skew", PTCAL_METHOD_HARTLEY, PTCAL_ZERO_SKEW},
        {"OpenCV raw", -1, 0},
        {"OpenCV centred H", -2, 0},
    };
    std::printf("ptcal %s (%s core) vs OpenCV %s\n\n", ptcal_version(), ptcal_real_size() == 4 ? "float" : "double",
                CV_VERSION);

    // ---- 1. time per solve
    std::mt19937_64 rng(7);
    // Rounds of short batches, every method (and both sizes) once per round,
    // so a slow spell of a shared machine falls on all of them alike; per
    // method the best batch (the usual microbenchmark figure: interference
    // only ever adds time) and the median batch.
    const int rounds = 200;
    std::printf("## Time per solve (exact homographies, single thread; best of %d interleaved batches, median in "
                "brackets)\n\n", rounds);
    std::printf("| method | 2 homographies | 10 homographies |\n|---|---|---|\n");
    Trial t2 = make_trial(rng, w, h, 0, 0, 2), t10 = make_trial(rng, w, h, 0, 0, 10);
    std::vector<ptcal_axis> ax10(10);
    for (int i = 0; i < 10; i++) ax10[i] = (i % 2 == 0) ? PTCAL_AXIS_Y : PTCAL_AXIS_X;
    std::vector<std::vector<double>> b2(methods.size()), b10(methods.size());
    for (int r = 0; r < rounds; r++)
        for (size_t k = 0; k < methods.size(); k++) {
            const Method &m = methods[k];
            const int reps = m.ptcal_method < 0 ? 100 : 1000;
            b2[k].push_back(time_batch(m, t2.hs, w, h, ax10.data(), reps));
            b10[k].push_back(time_batch(m, t10.hs, w, h, ax10.data(), reps / 4));
        }
    double cv_best = 0, cv_med = 0;
    for (size_t k = 0; k < methods.size(); k++) {
        const double a = pct(b2[k], 0), am = pct(b2[k], 0.5), b = pct(b10[k], 0), bm = pct(b10[k], 0.5);
        if (methods[k].ptcal_method == -1) {
            cv_best = a;
            cv_med = am;
        }
        std::printf("| %s | %.2f µs (%.2f) | %.2f µs (%.2f) |\n", methods[k].name.c_str(), a, am, b, bm);
    }
    std::printf("\nOpenCV raw / ptcal default, 2 homographies: %.1fx (medians: %.1fx)\n\n", cv_best / pct(b2[0], 0),
                cv_med / pct(b2[0], 0.5));

    // ---- 2. accuracy
    std::printf("## Accuracy, seed §5.1 simulation (%d trials per row; pan + tilt; axes up to 3° off)\n\n", trials);
    std::printf("focal error = mean of |fx-fx0|/fx0 and |fy-fy0|/fy0; pp error = |(cx,cy)-(cx0,cy0)| in px; "
                "median (90th percentile) over the trials that did not fail\n\n");
    std::printf("| matches | σ px | method | focal err | pp err px | failures |\n|---|---|---|---|---|---|\n");
    const int npts_list[2] = {8, 100};
    const double sig_list[4] = {0, 0.5, 1, 2};
    for (int np : npts_list)
        for (double sg : sig_list) {
            std::mt19937_64 r2(1000 + np * 10 + (int)(sg * 10));
            std::vector<Trial> ts;
            for (int i = 0; i < trials; i++) ts.push_back(make_trial(r2, w, h, np, sg, 2));
            ptcal_axis ax2[2] = {PTCAL_AXIS_Y, PTCAL_AXIS_X};
            for (auto &m : methods) {
                std::vector<double> fe, pe;
                int fails = 0;
                for (auto &t : ts) {
                    Cam c;
                    if (!solve(m, t.hs, w, h, &c, ax2)) {
                        fails++;
                        continue;
                    }
                    fe.push_back(0.5 * (std::fabs(c.fx - t.cam.fx) / t.cam.fx + std::fabs(c.fy - t.cam.fy) / t.cam.fy));
                    pe.push_back(std::hypot(c.cx - t.cam.cx, c.cy - t.cam.cy));
                }
                std::printf("| %d | %.1f | %s | %.2f %% (%.2f) | %.2f (%.2f) | %d / %d |\n", np, sg, m.name.c_str(),
                            100 * pct(fe, 0.5), 100 * pct(fe, 0.9), pct(pe, 0.5), pct(pe, 0.9), fails, trials);
            }
        }
    return 0;
}
