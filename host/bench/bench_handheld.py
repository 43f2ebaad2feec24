#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Benchmark (not a test): alignment of hand-held and panorama-style
rendered sequences, ptcal against OpenCV 4.6's ORB + RANSAC and SIFT +
RANSAC on the same pairs; the robust solve against a fraction of outlier
homographies; `ptcal frames` on 16 hand-held 1020x768 frames.

Usage: bench_handheld.py BUILD_DIR TEXTURE_DIR [SEQUENCES]

The scenes (ptcal-render): a background at infinity, a near object at 2 m
with the camera centre 1-5 cm off the rotation centre (parallax), a moving
disc, auto exposure (gain 0.5-2) through gamma and S-curves, motion blur,
vignetting, sensor noise and JPEG artefacts; rotations of 10-40 degrees
with roll up to 30.  The truth is the background's H (exact): a pair's
error is the median over the overlap of |H_est x - H_true x|.
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

B, TEX = sys.argv[1], sys.argv[2]
NSEQ = int(sys.argv[3]) if len(sys.argv) > 3 else 3
sys.path.insert(0, os.path.join(B, "python"))
import cv2  # noqa: E402
import ptcal  # noqa: E402

cv2.setNumThreads(1)
VERBOSE = os.environ.get("BENCH_DUMP")  # a directory: failed pairs go there
RENDER = os.path.join(B, "ptcal-render")
PTCAL = os.path.join(B, "ptcal")
TEXTURES = [os.path.join(TEX, t) for t in ("astronaut.pgm", "coffee.pgm")]


def rot(axis, deg):
    a = np.radians(deg)
    ax = np.asarray(axis, float) / np.linalg.norm(axis)
    x = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    return np.eye(3) + np.sin(a) * x + (1 - np.cos(a)) * x @ x


def render(out, size, k, poses, seed, tex, tex_scale, extra):
    args = [RENDER, "--texture", tex, "--out", out, "--size", "%dx%d" % size, "--K", ",".join(map(str, k)),
            "--tex-scale", str(tex_scale), "--jpeg", "85", "--noise", "2", "--vignette", "0.2", "--seed",
            str(seed)] + extra
    for p in poses:
        args += ["--pose", "%g,%g,%g" % p["pose"]]
        for key in ("centre", "photometric", "tone", "motion-blur"):
            if key in p:
                args += ["--" + key, ",".join("%g" % v for v in p[key])]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(r.stderr)


def handheld_poses(rng, n):
    poses = [{"pose": (0, 0, 0)}]
    for _ in range(n - 1):
        ang = rng.uniform(10, 40)
        d = rng.uniform(0, 2 * np.pi)
        poses.append({"pose": (ang * np.cos(d), 0.8 * ang * np.sin(d), rng.uniform(-30, 30)),
                      "centre": tuple(rng.uniform(-0.05, 0.05, 3) * [1, 1, 0.5]),
                      "photometric": (float(np.exp(rng.uniform(np.log(0.5), np.log(2)))), rng.uniform(-10, 10)),
                      "tone": (rng.uniform(0.7, 1.4), rng.uniform(0, 0.5)),
                      "motion-blur": (rng.choice([0, 0, 1, 2]), rng.uniform(0, 180))})
    return poses


def panorama_poses(rng, step):
    """The reference in the middle, two frames either side, each step
    degrees from its neighbour (rays stay within 80 degrees of the
    reference axis, where the background plane is)."""
    poses = [{"pose": (0, 0, 0)}]
    for pan in (step, 2 * step, -step, -2 * step):
        poses.append({"pose": (pan, rng.uniform(-3, 3), rng.uniform(-4, 4)),
                      "centre": tuple(rng.uniform(-0.02, 0.02, 3) * [1, 1, 0.5]),
                      "photometric": (float(np.exp(rng.uniform(np.log(0.7), np.log(1.4)))), rng.uniform(-5, 5)),
                      "tone": (rng.uniform(0.85, 1.2), rng.uniform(0, 0.3))})
    return poses


PANO_NEIGHBOUR = {1: 0, 2: 1, 3: 0, 4: 3}


def manifest(d):
    k, hs, frames = None, {}, []
    for line in open(os.path.join(d, "manifest.txt")):
        w = line.split()
        if not w:
            continue
        if w[0] == "K":
            k = [float(x) for x in w[1:6]]
        elif w[0] == "frame":
            frames.append(w[1])
        elif w[0] == "H":
            hs[w[1]] = np.array([float(x) for x in w[2:]]).reshape(3, 3)
    return k, frames, hs


def overlap_error(ht, he, w, h):
    """Median error over the overlap grid, and the overlap fraction."""
    xs, ys = np.meshgrid(np.linspace(0, w - 1, 32), np.linspace(0, h - 1, 24))
    p = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
    qt = ht @ p
    ok = qt[2] > 0
    qt = qt[:2] / qt[2]
    ok &= (qt[0] >= 0) & (qt[0] <= w - 1) & (qt[1] >= 0) & (qt[1] <= h - 1)
    if he is None or not ok.any():
        return None, ok.mean()
    qe = he @ p
    qe = qe[:2] / qe[2]
    return float(np.median(np.hypot(*(qe - qt))[ok])), float(ok.mean())


def m_ptcal(a, b):
    try:
        return ptcal.align(a, b)[0]
    except ptcal.Error:
        return None


def make_feature(kind):
    det = cv2.ORB_create(nfeatures=3000) if kind == "orb" else cv2.SIFT_create()
    norm = cv2.NORM_HAMMING if kind == "orb" else cv2.NORM_L2
    matcher = cv2.BFMatcher(norm)

    def run(a, b):
        ka, da = det.detectAndCompute(a, None)
        kb, db = det.detectAndCompute(b, None)
        if da is None or db is None or len(ka) < 4 or len(kb) < 4:
            return None
        good = [m[0] for m in matcher.knnMatch(da, db, k=2) if len(m) == 2 and m[0].distance < 0.75 * m[1].distance]
        if len(good) < 8:
            return None
        pa = np.float32([ka[m.queryIdx].pt for m in good])
        pb = np.float32([kb[m.trainIdx].pt for m in good])
        h, mask = cv2.findHomography(pa, pb, cv2.RANSAC, 3.0)
        if h is None or mask.sum() < 8:
            return None
        return h / h[2, 2]
    return run


METHODS = [("ptcal_align", m_ptcal), ("OpenCV ORB + RANSAC", make_feature("orb")),
           ("OpenCV SIFT + RANSAC", make_feature("sift"))]


def pairs_of(d, kind):
    k, frames, hs = manifest(d)
    imgs = {f: cv2.imread(os.path.join(d, f), cv2.IMREAD_GRAYSCALE) for f in frames}
    out = []
    if kind == "hand-held":
        for f in frames[1:]:
            out.append((imgs[frames[0]], imgs[f], hs[f]))
    else:
        # neighbours (the chain) and the far frames against the reference
        for i, p in PANO_NEIGHBOUR.items():
            hi, hp = hs[frames[i]], hs[frames[p]]
            out.append((imgs[frames[p]], imgs[frames[i]], hi @ np.linalg.inv(hp)))
            if p != 0:
                out.append((imgs[frames[0]], imgs[frames[i]], hi))
    return out


def bench_alignment(tmp):
    rng = np.random.default_rng(7)
    scenes = []
    for s in range(NSEQ):
        d = os.path.join(tmp, "hh%d" % s)
        render(d, (1020, 768), [800, 803, 0, 512, 381], handheld_poses(rng, 16), 20 + s, TEXTURES[s % 2], 0.6,
               ["--near", "2,0.3,0.25,%g,%g" % tuple(rng.uniform(-0.3, 0.3, 2)), "--mover", "50"])
        scenes.append(("hand-held", d))
    for s in range(max(1, NSEQ - 1)):
        d = os.path.join(tmp, "pano%d" % s)
        render(d, (640, 480), [520, 520, 0, 322, 238], panorama_poses(rng, 24), 40 + s, TEXTURES[(s + 1) % 2],
               0.7, [])
        scenes.append(("panorama", d))
    print("\n### Alignment: hand-held and panorama-style sequences (ptcal against OpenCV 4.6, one thread)\n")
    print("%d hand-held sequences (1020x768, 15 pairs each: the reference against every frame, 10-40 deg "
          "with roll up to 30, gain 0.5-2, tone curves, parallax, a moving disc, JPEG q85) and %d panoramas "
          "(640x480, 24 deg steps: neighbours, and the reference against the far frames).  Error: the median over "
          "the overlap of |H x - H_true x|.\n" % (NSEQ, max(1, NSEQ - 1)))
    print("| scenes | method | pairs >= 30 % overlap aligned | median err px | p90 | wrong H reported (err > 1 px) "
          "| reported failures | median time / pair |")
    print("|---|---|---|---|---|---|---|---|")
    for kind in ("hand-held", "panorama"):
        pairs = [p for k, d in scenes if k == kind for p in pairs_of(d, kind)]
        for name, fn in METHODS:
            errs, times, wrong, fails, ok30, n30 = [], [], 0, 0, 0, 0
            for a, b, ht in pairs:
                t = time.perf_counter()
                he = fn(a, b)
                times.append(time.perf_counter() - t)
                e, ov = overlap_error(ht, he, a.shape[1], a.shape[0])
                big = ov >= 0.3
                n30 += big
                if he is None:
                    fails += 1
                    if VERBOSE and big:
                        print("  %s: failed at overlap %.2f" % (name, ov), file=sys.stderr)
                        cv2.imwrite(os.path.join(VERBOSE, "fail%d_a.png" % fails), a)
                        cv2.imwrite(os.path.join(VERBOSE, "fail%d_b.png" % fails), b)
                        np.savetxt(os.path.join(VERBOSE, "fail%d_h.txt" % fails), ht / ht[2, 2])
                    continue
                if e is None or e > 1:
                    wrong += 1
                    continue
                errs.append(e)
                ok30 += big
            print("| %s | %s | %d / %d | %.3f | %.3f | %d | %d | %.1f ms |" % (
                kind, name, ok30, n30, np.median(errs) if errs else np.nan,
                np.percentile(errs, 90) if errs else np.nan, wrong, fails, 1000 * np.median(times)))
    return scenes


def bench_robust(scenes):
    # the homographies ptcal aligns on the hand-held sequences, with a
    # fraction replaced by wrong ones: a true H bent by a similarity
    # (20-60 px, 2-5 deg, 2-5 % scale), as a misregistered pair gives
    rng = np.random.default_rng(11)
    sets = []
    for kind, d in scenes:
        if kind != "hand-held":
            continue
        k, frames, hs = manifest(d)
        a = cv2.imread(os.path.join(d, frames[0]), cv2.IMREAD_GRAYSCALE)
        got = []
        for f in frames[1:]:
            try:
                got.append(ptcal.align(a, cv2.imread(os.path.join(d, f), cv2.IMREAD_GRAYSCALE))[0])
            except ptcal.Error:
                pass
        sets.append((k, got, a.shape))
    print("\n### Robust solve against outlier homographies\n")
    print("The homographies ptcal_align gives on the hand-held sequences (15 a set); a fraction replaced by "
          "wrong ones (a true H bent by a 20-60 px, 2-5 deg, 2-5 % similarity); `ptcal_calibrate_robust`, zero "
          "skew; 30 draws a fraction and set.\n")
    print("Two references: the solve on the whole set before any was replaced (all 15 good), and the oracle: "
          "the plain solve on the same draw with the wrong ones taken out by hand (what a perfect rejection "
          "gives; the first also counts the information the replaced ones took away).\n")
    print("| outliers | median focal error | p90 | ratio to all-good | oracle median | ratio to the oracle "
          "| outliers left in (median) | good ones left out (median) |")
    print("|---|---|---|---|---|---|---|---|")
    base = None
    for frac in (0.0, 0.1, 0.2, 0.3):
        errs, left, lost, oracle = [], [], [], []
        for k, hs, shape in sets:
            for _ in range(30):
                hs2 = [h.copy() for h in hs]
                bad = rng.choice(len(hs2), int(round(frac * len(hs2))), replace=False)
                for i in bad:
                    hs2[i] = bent(rng, hs2[i], shape)
                good = [hs[i] for i in range(len(hs)) if i not in set(bad)]
                oracle.append(focal_error(good, k, shape, robust=False))
                e, lf, lo = robust_run(hs2, set(bad), k, shape)
                errs.append(e)
                if lf is not None:
                    left.append(lf)
                    lost.append(lo)
        med, omed = float(np.median(errs)), float(np.median(oracle))
        base = med if base is None else base
        print("| %d %% | %.3f %% | %.3f %% | %.2f | %.3f %% | %.2f | %d | %d |" % (
            100 * frac, med, np.percentile(errs, 90), med / base, omed, med / omed,
            int(np.median(left)) if left else -1, int(np.median(lost)) if lost else -1))
    # the same outliers added to the whole set instead: the outlier-free
    # solve is then one set, all 15 good, under either reading
    print("\nThe same wrong homographies added to the whole set instead (n good and m wrong, m / (n + m) the "
          "fraction; each a bent copy of a random good one): the outlier-free solve is then the n good ones "
          "under either reading.\n")
    print("| outliers | median focal error | p90 | ratio to the outlier-free solve | outliers left in (median) "
          "| good ones left out (median) |")
    print("|---|---|---|---|---|---|")
    base = None
    for frac in (0.0, 0.1, 0.2, 0.3):
        errs, left, lost = [], [], []
        n0 = len(sets[0][1])
        nb = int(round(frac * n0 / (1 - frac)))
        for k, hs, shape in sets:
            m = int(round(frac * len(hs) / (1 - frac)))
            for _ in range(30 if m else 1):
                extra = [bent(rng, hs[i], shape) for i in rng.choice(len(hs), m)]
                e, lf, lo = robust_run(list(hs) + extra, set(range(len(hs), len(hs) + m)), k, shape)
                errs.append(e)
                if lf is not None:
                    left.append(lf)
                    lost.append(lo)
        med = float(np.median(errs))
        base = med if base is None else base
        print("| %.0f %% (%d of %d) | %.3f %% | %.3f %% | %.2f | %d | %d |" % (
            100 * nb / (n0 + nb), nb, n0 + nb, med, np.percentile(errs, 90), med / base,
            int(np.median(left)) if left else -1, int(np.median(lost)) if lost else -1))


def bent(rng, h, shape):
    """A wrong homography as a misregistered pair gives: h bent by a 20-60
    px, 2-5 deg, 2-5 % similarity about the frame's centre."""
    an = np.radians(rng.uniform(2, 5)) * rng.choice([-1, 1])
    sc = 1 + rng.uniform(0.02, 0.05) * rng.choice([-1, 1])
    t = rng.uniform(20, 60) * np.array([np.cos(rng.uniform(0, 6.3)), np.sin(rng.uniform(0, 6.3))])
    c = np.array([shape[1] / 2, shape[0] / 2])
    s = np.array([[sc * np.cos(an), -sc * np.sin(an), 0], [sc * np.sin(an), sc * np.cos(an), 0], [0, 0, 1]])
    tc = np.array([[1, 0, c[0] + t[0]], [0, 1, c[1] + t[1]], [0, 0, 1]])
    tci = np.array([[1, 0, -c[0]], [0, 1, -c[1]], [0, 0, 1]])
    return tc @ s @ tci @ h


def focal_error(hs, k, shape, robust):
    try:
        r = ptcal.calibrate(hs, shape[1], shape[0], robust=robust, zero_skew=True)
    except ptcal.Error:
        return np.inf
    return abs(r["fx"] / k[0] - 1) * 100


def robust_run(hs, bad, k, shape):
    """The robust solve's focal error (%), the wrong ones it kept and the
    good ones it left out (None, None when it failed)."""
    try:
        r = ptcal.calibrate(hs, shape[1], shape[0], zero_skew=True)
    except ptcal.Error:
        return np.inf, None, None
    return abs(r["fx"] / k[0] - 1) * 100, len(bad - set(r["excluded"])), len(set(r["excluded"]) - bad)


def bench_frames(tmp):
    rng = np.random.default_rng(3)
    d = os.path.join(tmp, "frames16")
    render(d, (1020, 768), [800, 803, 0, 512, 381], handheld_poses(rng, 16), 9, TEXTURES[0], 0.6,
           ["--near", "2,0.3,0.25,0.1,0.1", "--mover", "50"])
    t = []
    for _ in range(3):
        t0 = time.perf_counter()
        r = subprocess.run(["taskset", "-c", "0", PTCAL, "frames", d], capture_output=True, text=True)
        t.append(time.perf_counter() - t0)
    if r.returncode:
        print("\nptcal frames failed: %s" % r.stderr.strip())
        return
    j = json.loads(r.stdout)
    tr = j["truth"]
    print("\n### `ptcal frames` on 16 hand-held 1020x768 JPEG frames (one core)\n")
    print("| time (best of 3) | frames used | fx err | fy err | cx err | cy err | rms |")
    print("|---|---|---|---|---|---|---|")
    print("| %.2f s | %d of 16 | %.3f %% | %.3f %% | %.2f px | %.2f px | %.3f px |" % (
        min(t), j["frames_used"], 100 * abs(j["fx"] / tr["fx"] - 1), 100 * abs(j["fy"] / tr["fy"] - 1),
        abs(j["cx"] - tr["cx"]), abs(j["cy"] - tr["cy"]), j["rms_px"]))


with tempfile.TemporaryDirectory() as tmp:
    sc = bench_alignment(tmp)
    bench_robust(sc)
    bench_frames(tmp)
