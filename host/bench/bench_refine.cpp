/* SPDX-License-Identifier: MIT */
// Benchmark of ptcal's refinement against OpenCV 4.6's stitching bundle
// adjusters (cv::detail::BundleAdjusterRay / BundleAdjusterReproj) on the
// same matches, side by side, one run:
//
//  1. accuracy on the seed's section 5.1 simulation with matches: 752x582,
//     random realistic K, a pan and a tilt with axes up to 3 degrees off the
//     camera axes, angles 25-60 % of the field of view; 8 and 100 matches a
//     pair, Gaussian noise sigma on both points of every match; compared:
//     the refinement (from the linear default, else Algorithm II, else a
//     nominal camera, as ptcal solve --matches starts), the linear default itself
//     (Hartley on DLT homographies), the maximum-likelihood estimate started
//     at the truth (the limit), and OpenCV's adjusters started where the
//     refinement starts (the linear K and its rotations);
//  2. time per refinement against those adjusters.
//
// Not a test: it prints figures.  Usage: bench_refine [trials]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/stitching/detail/motion_estimators.hpp>

extern "C" {
#include "ptcal/ptcal.h"
}
#include "seed_setup.hpp"

namespace {

using seed_setup::Cam;
using seed_setup::dlt;
using seed_setup::kmat;
using seed_setup::rot;

struct Trial {
    Cam cam;
    std::vector<cv::Matx33d> r;    // true rotations of frames 1, 2 (x_i ~ K R_i K^-1 x_0)
    std::vector<cv::Matx33d> hdlt; // homographies from the noisy matches
    std::vector<ptcal_match> m;
};

Trial make_trial(std::mt19937_64 &rng, int w, int h, int npts, double sigma)
{
    std::uniform_real_distribution<double> U(0, 1);
    std::normal_distribution<double> N(0, 1);
    Trial t;
    double f = 600 + 600 * U(rng);
    t.cam = {f, f * (0.95 + 0.1 * U(rng)), 2 * (U(rng) - 0.5), (w - 1) / 2.0 + 40 * (U(rng) - 0.5),
             (h - 1) / 2.0 + 40 * (U(rng) - 0.5)};
    cv::Matx33d k = kmat(t.cam), ki = k.inv();
    double fovx = 2 * std::atan(w / (2 * t.cam.fx)), fovy = 2 * std::atan(h / (2 * t.cam.fy));
    for (int i = 0; i < 2; i++) {
        bool pan = i == 0;
        double off = 3.0 * M_PI / 180;
        cv::Vec3d ax = pan ? cv::Vec3d(off * (2 * U(rng) - 1), 1, off * (2 * U(rng) - 1))
                           : cv::Vec3d(1, off * (2 * U(rng) - 1), off * (2 * U(rng) - 1));
        double frac = 0.25 + 0.35 * U(rng);
        double ang = (pan ? fovx : fovy) * frac * (U(rng) < 0.5 ? -1 : 1);
        cv::Matx33d r = rot(ax, ang), hh = k * r * ki;
        t.r.push_back(r);
        std::vector<cv::Vec2d> x0, x1;
        int guard = 0;
        while ((int)x0.size() < npts && guard++ < 100000) {
            cv::Vec3d p(U(rng) * (w - 1), U(rng) * (h - 1), 1);
            cv::Vec3d q = hh * p;
            cv::Vec2d qq(q[0] / q[2], q[1] / q[2]);
            if (q[2] <= 0 || qq[0] < 0 || qq[0] > w - 1 || qq[1] < 0 || qq[1] > h - 1) continue;
            cv::Vec2d a(p[0] + sigma * N(rng), p[1] + sigma * N(rng)), b = qq + cv::Vec2d(sigma * N(rng), sigma * N(rng));
            x0.push_back(a);
            x1.push_back(b);
            t.m.push_back({0, i + 1, (ptcal_real)a[0], (ptcal_real)a[1], (ptcal_real)b[0], (ptcal_real)b[1]});
        }
        t.hdlt.push_back(dlt(x0, x1));
    }
    return t;
}

bool linear(const Trial &t, int w, int h, Cam *out, ptcal_real k[9])
{
    ptcal_real hr[2][9];
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 9; j++) hr[i][j] = (ptcal_real)t.hdlt[i].val[j];
    ptcal_options o;
    ptcal_options_default(&o);
    o.width = (ptcal_real)w;
    o.height = (ptcal_real)h;
    ptcal_result r;
    if (ptcal_calibrate(hr[0], 2, &o, &r) != PTCAL_OK) return false;
    *out = {r.fx, r.fy, r.skew, r.cx, r.cy};
    for (int i = 0; i < 9; i++) k[i] = r.K[i];
    return true;
}

// The refinement's start as ptcal solve --matches makes it: the linear
// default, else Algorithm II, else a nominal camera (f = width, centred).
void start(const Trial &t, int w, int h, ptcal_real k[9])
{
    Cam c;
    if (linear(t, w, h, &c, k)) return;
    ptcal_real hr[2][9];
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 9; j++) hr[i][j] = (ptcal_real)t.hdlt[i].val[j];
    ptcal_options o;
    ptcal_options_default(&o);
    o.method = PTCAL_METHOD_ALG2;
    o.width = (ptcal_real)w;
    o.height = (ptcal_real)h;
    ptcal_result r;
    if (ptcal_calibrate(hr[0], 2, &o, &r) == PTCAL_OK) {
        for (int i = 0; i < 9; i++) k[i] = r.K[i];
        return;
    }
    const ptcal_real n[9] = {(ptcal_real)w, 0, (ptcal_real)(0.5 * (w - 1)), 0, (ptcal_real)w, (ptcal_real)(0.5 * (h - 1)), 0, 0, 1};
    for (int i = 0; i < 9; i++) k[i] = n[i];
}

std::vector<unsigned char> work;

bool refine(const Trial &t, int w, int h, const ptcal_real k0[9], const ptcal_real *h0, Cam *out)
{
    ptcal_refine_options o;
    ptcal_refine_options_default(&o);
    o.width = (ptcal_real)w;
    o.height = (ptcal_real)h;
    o.distortion = PTCAL_DISTORTION_NONE; // the seed's five-parameter K
    const size_t need = ptcal_refine_workspace_size(3, (int)t.m.size());
    if (work.size() < need + 8) work.resize(need + 8);
    void *wp = (void *)(((uintptr_t)work.data() + 7) & ~(uintptr_t)7);
    ptcal_refine_result r;
    if (ptcal_refine(t.m.data(), (int)t.m.size(), 3, k0, h0, &o, wp, need, nullptr, &r) != PTCAL_OK) return false;
    *out = {r.fx, r.fy, r.skew, r.cx, r.cy};
    return true;
}

// OpenCV's adjusters on the same matches, started from K0 and the
// rotations K0^-1 H K0 (orthonormalised), as the refinement starts.
struct CvSetup {
    std::vector<cv::detail::ImageFeatures> features;
    std::vector<cv::detail::MatchesInfo> pairwise;
    std::vector<cv::detail::CameraParams> cams;
};

CvSetup cv_setup(const Trial &t, int w, int h, const ptcal_real k0[9])
{
    CvSetup c;
    c.features.resize(3);
    c.pairwise.resize(9);
    for (int i = 0; i < 3; i++) {
        c.features[i].img_idx = i;
        c.features[i].img_size = cv::Size(w, h);
    }
    for (const ptcal_match &m : t.m) {
        const int qa = (int)c.features[0].keypoints.size(), qb = (int)c.features[m.b].keypoints.size();
        c.features[0].keypoints.push_back(cv::KeyPoint((float)m.xa, (float)m.ya, 1));
        c.features[m.b].keypoints.push_back(cv::KeyPoint((float)m.xb, (float)m.yb, 1));
        cv::detail::MatchesInfo &mi = c.pairwise[m.b]; // pair (0, b)
        mi.src_img_idx = 0;
        mi.dst_img_idx = m.b;
        mi.matches.push_back(cv::DMatch(qa, qb, 0));
        mi.inliers_mask.push_back(1);
        mi.num_inliers++;
    }
    for (int b = 1; b < 3; b++) {
        c.pairwise[b].confidence = 2;
        c.pairwise[b].H = cv::Mat(t.hdlt[b - 1]);
    }
    const cv::Matx33d K(k0[0], 0, k0[2], 0, k0[4], k0[5], 0, 0, 1), Ki = K.inv();
    c.cams.resize(3);
    for (int i = 0; i < 3; i++) {
        c.cams[i].focal = k0[0];
        c.cams[i].aspect = k0[4] / k0[0];
        c.cams[i].ppx = k0[2];
        c.cams[i].ppy = k0[5];
        cv::Matx33d r = cv::Matx33d::eye();
        if (i > 0) {
            cv::Matx33d a = Ki * t.hdlt[i - 1] * K;
            cv::Mat wv, u, vt;
            cv::SVD::compute(cv::Mat(a), wv, u, vt);
            r = cv::Matx33d(cv::Mat(u * vt));
        }
        // OpenCV: R_i maps camera i's rays to the panorama's; x_i ~ K R_i^-1 K^-1 x_0
        cv::Mat(r.t()).convertTo(c.cams[i].R, CV_32F);
        c.cams[i].t = cv::Mat::zeros(3, 1, CV_64F);
    }
    return c;
}

// The adjuster on a prepared set-up (copied: the adjuster writes the
// cameras; CameraParams' copy clones R and t), so that only the adjustment
// is timed, as only the refinement is on ptcal's side.
bool opencv_ba_on(const CvSetup &c0, bool reproj, Cam *out)
{
    CvSetup c = c0;
    cv::Ptr<cv::detail::BundleAdjusterBase> ba;
    if (reproj)
        ba = cv::makePtr<cv::detail::BundleAdjusterReproj>();
    else
        ba = cv::makePtr<cv::detail::BundleAdjusterRay>();
    ba->setConfThresh(1);
    cv::Mat_<uchar> mask = cv::Mat::ones(3, 3, CV_8U);
    ba->setRefinementMask(mask);
    if (!(*ba)(c.features, c.pairwise, c.cams)) return false;
    const cv::detail::CameraParams &p = c.cams[0];
    *out = {p.focal, p.focal * p.aspect, 0, p.ppx, p.ppy};
    return std::isfinite(out->fx) && std::isfinite(out->cx);
}

bool opencv_ba(const Trial &t, int w, int h, const ptcal_real k0[9], bool reproj, Cam *out)
{
    return opencv_ba_on(cv_setup(t, w, h, k0), reproj, out);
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

double ferr(const Cam &e, const Cam &t) { return 0.5 * (std::fabs(e.fx / t.fx - 1) + std::fabs(e.fy / t.fy - 1)); }
double perr(const Cam &e, const Cam &t) { return std::hypot(e.cx - t.cx, e.cy - t.cy); }

} // namespace

int main(int argc, char **argv)
{
    int trials = argc > 1 ? std::atoi(argv[1]) : 100;
    const int w = 752, h = 582;
    cv::setNumThreads(1);
    std::printf("ptcal %s (%s core) refinement vs OpenCV %s bundle adjusters\n\n", ptcal_version(),
                ptcal_build_info()->real_type, CV_VERSION);
    std::printf("## Accuracy with matches, seed §5.1 set-up (%d trials per row; pan + tilt, axes up to 3° off; "
                "noise σ on both points of every match; --distortion none)\n\n", trials);
    std::printf("focal error = mean of |fx-fx0|/fx0 and |fy-fy0|/fy0; pp error = |(cx,cy)-(cx0,cy0)|; median (90th "
                "percentile); ratio = median / the ML limit's median\n\n");
    std::printf("| matches | σ px | estimate | focal err | pp err px | focal / limit | pp / limit | failures |\n"
                "|---|---|---|---|---|---|---|---|\n");
    const char *names[] = {"ptcal refinement", "ptcal linear (default)", "ML started at the truth (the limit)",
                           "OpenCV BundleAdjusterRay", "OpenCV BundleAdjusterReproj"};
    std::mt19937_64 rng(11);
    for (int npts : {8, 100})
        for (double sigma : {0.5, 1.0, 2.0}) {
            std::vector<double> fe[5], pe[5];
            int fails[5] = {0, 0, 0, 0, 0};
            for (int tr = 0; tr < trials; tr++) {
                Trial t = make_trial(rng, w, h, npts, sigma);
                Cam lin, e;
                ptcal_real k0[9], h0[18];
                for (int i = 0; i < 2; i++)
                    for (int j = 0; j < 9; j++) h0[9 * i + j] = (ptcal_real)t.hdlt[i].val[j];
                if (linear(t, w, h, &lin, k0)) {
                    fe[1].push_back(ferr(lin, t.cam));
                    pe[1].push_back(perr(lin, t.cam));
                } else {
                    fails[1]++;
                }
                start(t, w, h, k0);
                {
                    if (refine(t, w, h, k0, h0, &e)) {
                        fe[0].push_back(ferr(e, t.cam));
                        pe[0].push_back(perr(e, t.cam));
                    } else {
                        fails[0]++;
                    }
                    for (int k = 0; k < 2; k++) {
                        if (opencv_ba(t, w, h, k0, k == 1, &e)) {
                            fe[3 + k].push_back(ferr(e, t.cam));
                            pe[3 + k].push_back(perr(e, t.cam));
                        } else {
                            fails[3 + k]++;
                        }
                    }
                }
                // the limit: the same estimator started at the truth
                cv::Matx33d kt = kmat(t.cam);
                ptcal_real kr[9], ht[18];
                for (int i = 0; i < 9; i++) kr[i] = (ptcal_real)kt.val[i];
                for (int i = 0; i < 2; i++) {
                    cv::Matx33d hh = kt * t.r[i] * kt.inv();
                    for (int j = 0; j < 9; j++) ht[9 * i + j] = (ptcal_real)hh.val[j];
                }
                if (refine(t, w, h, kr, ht, &e)) {
                    fe[2].push_back(ferr(e, t.cam));
                    pe[2].push_back(perr(e, t.cam));
                } else {
                    fails[2]++;
                }
            }
            for (int k = 0; k < 5; k++)
                std::printf("| %d | %.1f | %s | %.3f %% (%.3f %%) | %.2f (%.2f) | %.2f | %.2f | %d |\n", npts, sigma,
                            names[k], 100 * pct(fe[k], 0.5), 100 * pct(fe[k], 0.9), pct(pe[k], 0.5), pct(pe[k], 0.9),
                            pct(fe[k], 0.5) / pct(fe[2], 0.5), pct(pe[k], 0.5) / pct(pe[2], 0.5), fails[k]);
        }

    // ---- time: over TT different trials (cameras, rotations, noise), each
    // estimator from the same start; set-ups are built outside the timing
    const int TT = 10;
    std::printf("\n## Time per refinement (100 matches a pair, σ = 1 px, %d different trials, single thread;"
                " best of 30 interleaved batches, median in brackets)\n\n| estimator | time |\n|---|---|\n", TT);
    std::vector<Trial> tt;
    std::vector<std::vector<ptcal_real>> tk0, th0;
    std::vector<CvSetup> tcv;
    for (int q = 0; q < TT; q++) {
        tt.push_back(make_trial(rng, w, h, 100, 1.0));
        Cam lin;
        std::vector<ptcal_real> k0(9), h0(18);
        for (int i = 0; i < 2; i++)
            for (int j = 0; j < 9; j++) h0[9 * i + j] = (ptcal_real)tt[q].hdlt[i].val[j];
        linear(tt[q], w, h, &lin, k0.data());
        tk0.push_back(k0);
        th0.push_back(h0);
        tcv.push_back(cv_setup(tt[q], w, h, k0.data()));
    }
    Cam e;
    std::vector<double> tb[3];
    for (int round = 0; round < 30; round++)
        for (int k = 0; k < 3; k++) {
            const int reps = k == 0 ? 4 : 1;
            auto t0 = std::chrono::steady_clock::now();
            for (int i = 0; i < reps; i++)
                for (int q = 0; q < TT; q++) {
                    if (k == 0)
                        refine(tt[q], w, h, tk0[q].data(), th0[q].data(), &e);
                    else
                        opencv_ba_on(tcv[q], k == 2, &e);
                }
            auto t1 = std::chrono::steady_clock::now();
            tb[k].push_back(std::chrono::duration<double, std::milli>(t1 - t0).count() / (reps * TT));
        }
    const char *tn[] = {"ptcal refinement", "OpenCV BundleAdjusterRay", "OpenCV BundleAdjusterReproj"};
    for (int k = 0; k < 3; k++) std::printf("| %s | %.3f ms (%.3f) |\n", tn[k], pct(tb[k], 0), pct(tb[k], 0.5));
    std::printf("\nOpenCV / ptcal (best batches): Ray %.1fx, Reproj %.1fx\n", pct(tb[1], 0) / pct(tb[0], 0),
                pct(tb[2], 0) / pct(tb[0], 0));
    return 0;
}
