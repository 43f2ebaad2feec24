/* SPDX-License-Identifier: MIT */
// Benchmark of ptcal_align against OpenCV 4.6's findTransformECC (homography,
// coarse-to-fine pyramid) and ORB + findHomography (RANSAC), on the same
// rendered VGA pairs, single thread.  Not a test: it prints figures.
//
// Pairs: a photograph (host/data/textures) seen by a 640x480 camera with
// f = 600 px, panned by 2, 5, 10, 20 degrees about an axis a few degrees off
// the camera's y axis; sigma = 1 grey-level noise on both frames.
// Usage: bench_align TEXTURE.pgm [trials]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

extern "C" {
#include "ptcal/ptcal.h"
}

namespace {

const int W = 640, H = 480;

cv::Matx33d rot(cv::Vec3d a, double deg)
{
    a *= 1.0 / cv::norm(a);
    double t = deg * CV_PI / 180;
    cv::Matx33d k(0, -a[2], a[1], a[2], 0, -a[0], -a[1], a[0], 0);
    return cv::Matx33d::eye() + std::sin(t) * k + (1 - std::cos(t)) * (k * k);
}

double corner_error(const cv::Matx33d &t, const cv::Matx33d &e)
{
    double s = 0;
    for (int k = 0; k < 4; k++) {
        cv::Vec3d x((k & 1) ? W - 1 : 0, (k & 2) ? H - 1 : 0, 1);
        cv::Vec3d a = t * x, b = e * x;
        s += std::hypot(a[0] / a[2] - b[0] / b[2], a[1] / a[2] - b[1] / b[2]);
    }
    return s / 4;
}

double median(std::vector<double> v)
{
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

struct Pair {
    cv::Mat a, b;
    cv::Matx33d h;     // x_b ~ h x_a
    cv::Matx33d guess; // K0 R_commanded K0^-1: pan about the ideal axis, f0 5 % off
};

// A(x) = T(S x), B(x) = T(S Hinv x), texture mirrored beyond its edges.
Pair make_pair(const cv::Mat &tex, double deg, std::mt19937 &rng)
{
    std::uniform_real_distribution<double> U(-1, 1);
    const cv::Matx33d k(600, 0, 319.5, 0, 600, 239.5, 0, 0, 1);
    cv::Vec3d axis(0.03 * U(rng), 1, 0.03 * U(rng));
    Pair p;
    p.h = k * rot(axis, deg).t() * k.inv();
    const cv::Matx33d k0(630, 0, 319.5, 0, 630, 239.5, 0, 0, 1);
    p.guess = k0 * rot(cv::Vec3d(0, 1, 0), deg).t() * k0.inv();
    // image -> texture: scale so the 640 px frame spans ~80 % of the texture
    double sc = 0.8 * tex.cols / W;
    cv::Matx33d s(sc, 0, 0.5 * tex.cols - sc * 319.5 + 20 * U(rng), 0, sc, 0.5 * tex.rows - sc * 239.5 + 20 * U(rng),
                  0, 0, 1);
    cv::Mat a, b;
    cv::warpPerspective(tex, a, cv::Mat(s), cv::Size(W, H), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                        cv::BORDER_REFLECT);
    cv::warpPerspective(tex, b, cv::Mat(s * p.h.inv()), cv::Size(W, H), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                        cv::BORDER_REFLECT);
    cv::Mat na(H, W, CV_32F), nb(H, W, CV_32F);
    cv::randn(na, 0, 1);
    cv::randn(nb, 0, 1);
    a.convertTo(a, CV_32F);
    b.convertTo(b, CV_32F);
    cv::Mat(a + na).convertTo(p.a, CV_8U);
    cv::Mat(b + nb).convertTo(p.b, CV_8U);
    return p;
}

// photometric: the model (1, the default; 2, gain and bias: the startup
// routine's locked exposure)
bool run_ptcal(const Pair &p, std::vector<unsigned char> &work, cv::Matx33d *out, const cv::Matx33d *guess,
               int photometric = 1)
{
    ptcal_image a = {W, H, (int)p.a.step, p.a.data}, b = {W, H, (int)p.b.step, p.b.data};
    ptcal_real h[9], g[9];
    ptcal_align_options o;
    ptcal_align_options_default(&o);
    o.photometric = photometric;
    if (guess) {
        for (int i = 0; i < 9; i++) g[i] = (ptcal_real)guess->val[i];
        o.initial = g;
    }
    if (ptcal_align(&a, &b, &o, work.data(), work.size(), h, NULL) != PTCAL_OK) return false;
    for (int i = 0; i < 9; i++) out->val[i] = h[i];
    return true;
}

// ECC, 4-level pyramid from identity (the usual coarse-to-fine use).
bool run_ecc(const Pair &p, cv::Matx33d *out)
{
    std::vector<cv::Mat> pa{p.a}, pb{p.b};
    for (int l = 1; l < 4; l++) {
        cv::Mat x, y;
        cv::pyrDown(pa.back(), x);
        cv::pyrDown(pb.back(), y);
        pa.push_back(x);
        pb.push_back(y);
    }
    cv::Mat w = cv::Mat::eye(3, 3, CV_32F);
    try {
        for (int l = 3; l >= 0; l--) {
            if (l < 3) {
                w.at<float>(0, 2) *= 2;
                w.at<float>(1, 2) *= 2;
                w.at<float>(2, 0) /= 2;
                w.at<float>(2, 1) /= 2;
            }
            cv::findTransformECC(pa[l], pb[l], w, cv::MOTION_HOMOGRAPHY,
                                 cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-6),
                                 cv::noArray(), 5);
        }
    } catch (const cv::Exception &) {
        return false;
    }
    // ECC's warp maps template (A) coordinates into the input (B): x_b ~ W x_a
    cv::Matx33d m;
    for (int i = 0; i < 9; i++) m.val[i] = w.at<float>(i / 3, i % 3);
    *out = m * (1.0 / m(2, 2));
    return true;
}

bool run_orb(const Pair &p, cv::Matx33d *out)
{
    static cv::Ptr<cv::ORB> orb = cv::ORB::create(1000);
    std::vector<cv::KeyPoint> ka, kb;
    cv::Mat da, db;
    orb->detectAndCompute(p.a, cv::noArray(), ka, da);
    orb->detectAndCompute(p.b, cv::noArray(), kb, db);
    if (da.empty() || db.empty()) return false;
    cv::BFMatcher bf(cv::NORM_HAMMING, true);
    std::vector<cv::DMatch> m;
    bf.match(da, db, m);
    if (m.size() < 8) return false;
    std::vector<cv::Point2f> xa, xb;
    for (auto &d : m) {
        xa.push_back(ka[d.queryIdx].pt);
        xb.push_back(kb[d.trainIdx].pt);
    }
    cv::Mat h = cv::findHomography(xa, xb, cv::RANSAC, 3.0);
    if (h.empty()) return false;
    cv::Matx33d r(h);
    *out = r * (1.0 / r(2, 2));
    return true;
}

template <class F> void row(const char *name, double deg, const std::vector<Pair> &pairs, F f)
{
    std::vector<double> err, ms;
    int fails = 0, wrong = 0;
    for (auto &p : pairs) {
        cv::Matx33d h;
        auto t0 = std::chrono::steady_clock::now();
        bool ok = f(p, &h);
        auto t1 = std::chrono::steady_clock::now();
        ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        double e = ok ? corner_error(p.h, h) : NAN;
        if (!ok) {
            fails++;
            continue;
        }
        if (!(e < 1)) {
            wrong++;
            continue;
        }
        err.push_back(e);
    }
    std::vector<double> e2 = err;
    std::sort(e2.begin(), e2.end());
    double p90 = e2.empty() ? NAN : e2[(size_t)(0.9 * (e2.size() - 1))];
    std::printf("| %4.0f° | %s | %.3f | %.3f | %.1f ms | %d | %d |\n", deg, name, median(err), p90, median(ms), fails,
                wrong);
}

} // namespace

int main(int argc, char **argv)
{
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_align TEXTURE.pgm [trials]\n");
        return 2;
    }
    cv::setNumThreads(1);
    cv::Mat tex = cv::imread(argv[1], cv::IMREAD_GRAYSCALE);
    if (tex.empty()) {
        std::fprintf(stderr, "bench_align: cannot read %s\n", argv[1]);
        return 1;
    }
    // the texture at twice its size, so the VGA frame samples it near 1:1
    cv::resize(tex, tex, cv::Size(), 2, 2, cv::INTER_CUBIC);
    int trials = argc > 2 ? std::atoi(argv[2]) : 10;
    std::vector<unsigned char> work(ptcal_align_workspace_size(W, H, 0));
    std::printf("ptcal_align vs OpenCV %s on %dx%d rendered pairs (%s), %d pairs per angle, one thread\n\n", CV_VERSION,
                W, H, argv[1], trials);
    std::printf("ptcal workspace: %zu bytes (%.2f x w*h); corner error and p90 over the pairs that succeeded\n\n",
                work.size(), (double)work.size() / (W * H));
    std::printf("| pan | method | median corner err px | p90 | median time | reported failures | returned, but err > 1 px |\n"
                "|---|---|---|---|---|---|---|\n");
    std::mt19937 rng(5);
    for (double deg : {2.0, 5.0, 10.0, 20.0}) {
        std::vector<Pair> pairs;
        for (int i = 0; i < trials; i++) pairs.push_back(make_pair(tex, deg, rng));
        row("ptcal_align", deg, pairs, [&](const Pair &p, cv::Matx33d *h) { return run_ptcal(p, work, h, nullptr); });
        row("ptcal_align, commanded guess", deg, pairs,
            [&](const Pair &p, cv::Matx33d *h) { return run_ptcal(p, work, h, &p.guess); });
        row("ptcal_align, guess, locked exposure (the rig's)", deg, pairs,
            [&](const Pair &p, cv::Matx33d *h) { return run_ptcal(p, work, h, &p.guess, 2); });
        row("OpenCV ECC (4 levels)", deg, pairs, run_ecc);
        row("OpenCV ORB + RANSAC", deg, pairs, run_orb);
    }
    return 0;
}
