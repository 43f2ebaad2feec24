/* SPDX-License-Identifier: MIT */
// The benchmarks' shared simulation pieces (the seed's section 5.1 set-up):
// a camera, rotations about an axis, and the normalised DLT that turns
// noisy matches into the homographies the methods start from.
#ifndef PTCAL_BENCH_SEED_SETUP_HPP
#define PTCAL_BENCH_SEED_SETUP_HPP

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core.hpp>

namespace seed_setup {

struct Cam {
    double fx, fy, s, cx, cy;
};

inline cv::Matx33d kmat(const Cam &c) { return cv::Matx33d(c.fx, c.s, c.cx, 0, c.fy, c.cy, 0, 0, 1); }

inline cv::Matx33d rot(cv::Vec3d axis, double rad)
{
    axis *= 1.0 / cv::norm(axis);
    cv::Matx33d k(0, -axis[2], axis[1], axis[2], 0, -axis[0], -axis[1], axis[0], 0);
    return cv::Matx33d::eye() + std::sin(rad) * k + (1 - std::cos(rad)) * (k * k);
}

// Normalised DLT (Hartley): x1 ~ H x0.
inline cv::Matx33d dlt(const std::vector<cv::Vec2d> &x0, const std::vector<cv::Vec2d> &x1)
{
    auto norm = [](const std::vector<cv::Vec2d> &p) {
        cv::Vec2d c(0, 0);
        for (auto &q : p) c += q;
        c *= 1.0 / p.size();
        double d = 0;
        for (auto &q : p) d += cv::norm(q - c);
        double s = std::sqrt(2.0) / (d / p.size());
        return cv::Matx33d(s, 0, -s * c[0], 0, s, -s * c[1], 0, 0, 1);
    };
    cv::Matx33d t0 = norm(x0), t1 = norm(x1);
    cv::Mat a((int)x0.size() * 2, 9, CV_64F);
    for (size_t i = 0; i < x0.size(); i++) {
        cv::Vec3d p = t0 * cv::Vec3d(x0[i][0], x0[i][1], 1), q = t1 * cv::Vec3d(x1[i][0], x1[i][1], 1);
        double *r0 = a.ptr<double>((int)(2 * i)), *r1 = a.ptr<double>((int)(2 * i + 1));
        double v0[9] = {0, 0, 0, -q[2] * p[0], -q[2] * p[1], -q[2] * p[2], q[1] * p[0], q[1] * p[1], q[1] * p[2]};
        double v1[9] = {q[2] * p[0], q[2] * p[1], q[2] * p[2], 0, 0, 0, -q[0] * p[0], -q[0] * p[1], -q[0] * p[2]};
        std::copy(v0, v0 + 9, r0);
        std::copy(v1, v1 + 9, r1);
    }
    cv::Mat w, u, vt;
    cv::SVD::compute(a, w, u, vt, cv::SVD::FULL_UV);
    cv::Matx33d h;
    for (int i = 0; i < 9; i++) h.val[i] = vt.at<double>(8, i);
    h = t1.inv() * h * t0;
    return h * (1.0 / h(2, 2));
}

} // namespace seed_setup

#endif
