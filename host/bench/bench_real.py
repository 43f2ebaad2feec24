#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Benchmark (not a test): the anchors side by side (issue 21, item 6).

On every real rotation sequence in ../shared/data/real (read in place, never
copied) and on rendered hand-held and distorted sequences, runs

  ptcal    `ptcal frames FILES...` (all frames, name order, default options)
  Hugin    pto_gen -f 50, cpfind --multirow, cpclean, autooptimiser -a -m -l -s
           (its "Align": positions, then the field of view v and the barrel
           term b when the control points allow; when -a left v or b out,
           pto_var --opt y,p,r,v,b and autooptimiser -n add them)
  OpenCV   the stitching pipeline's calibration (cv2.detail, as in
           stitching_detailed.py): SIFT, BestOf2NearestMatcher (0.65),
           leaveBiggestComponent (1.0), HomographyBasedEstimator,
           BundleAdjusterRay (one focal length per camera: the median is
           printed)

and prints, per set and tool, the frames used, the focal length, the
distortion, the time and the error against the set's reference (the README's
table; the truth for rendered sets).  Hugin's focal length is
f = w / (2 tan(v / 2)); its distortion is b (PanoTools: r_src = (b r^2 + 1 - b) r
with r in units of half the shorter side), printed also as the equivalent k1 on
focal-normalised coordinates, k1 = b / (1 - b) (f / (min(w, h) / 2))^2, to set
beside ptcal's k1.  Times are wall clock and CPU (children's user + system; the
machine is shared, cpfind is multi-threaded).

Usage: bench_real.py BUILD_DIR [REAL_DIR] [TEXTURE_DIR] [--sets a,b,...]
                     [--no-rendered] [--no-real] [--json OUT.json]
       bench_real.py --from-json A.json[,B.json]   (the table of earlier runs)
"""
import glob
import json
import math
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import cv2

args = [a for a in sys.argv[1:] if not a.startswith("--")]
opts = {}
it = iter(sys.argv[1:])
for a in it:
    if a in ("--sets", "--json", "--from-json"):
        opts[a] = next(it, "")
        args.remove(opts[a]) if opts[a] in args else None
    elif a.startswith("--"):
        opts[a] = True
B = args[0] if args else "build/double"
ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
REAL = args[1] if len(args) > 1 else os.path.join(ROOT, "..", "shared", "data", "real")
TEX = args[2] if len(args) > 2 else os.path.join(ROOT, "host", "data", "textures")
PTCAL = os.path.join(B, "ptcal")
RENDER = os.path.join(B, "ptcal-render")
TIMEOUT = 1800  # per step, seconds (cpclean took 13 min on rio's 56 frames on a loaded machine)
HUGIN_FOV0 = 50.0  # no EXIF in these frames: every set starts Hugin from the same guess
IMG_EXT = (".jpg", ".jpeg", ".png", ".pgm", ".tif", ".tiff")


def cpu_children():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(cmd, cwd=None):
    try:
        return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return subprocess.CompletedProcess(cmd, -1, "", "timed out after %d s" % TIMEOUT)


# ---------------------------------------------------------------- references

def read_references(real):
    """The README's first table: set -> (reference f, text).  A range a-b gives
    its middle; further figures (mountain's radial fit) are alternatives."""
    refs = {}
    try:
        text = open(os.path.join(real, "README.md")).read()
    except OSError:
        return refs
    for line in text.splitlines():
        cols = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cols) < 5 or not cols[0].startswith("`"):
            continue
        name = cols[0].strip("`").split("/")[0]
        ref = cols[4]
        nums = [float(x) for x in re.findall(r"\d+(?:\.\d+)?", ref.split("(")[0])]
        alt = [float(x) for x in re.findall(r"~(\d+(?:\.\d+)?)", ref)]
        if re.match(r"\s*\d+\s*[–-]\s*\d+", ref) and len(nums) >= 2:
            refs[name] = {"f": (nums[0] + nums[1]) / 2, "range": (nums[0], nums[1]), "alt": [], "text": ref}
        elif alt:
            refs[name] = {"f": alt[0], "range": None, "alt": alt[1:], "text": ref}
        elif nums:
            refs[name] = {"f": nums[0], "range": None, "alt": [], "text": ref}
    return refs


# --------------------------------------------------------------------- tools

def tool_ptcal(files, w, h):
    c0, t0 = cpu_children(), time.perf_counter()
    r = run([PTCAL, "frames"] + files)
    out = {"wall": time.perf_counter() - t0, "cpu": cpu_children() - c0}
    if r.returncode:
        out["error"] = (r.stderr.strip().splitlines() or ["exit %d" % r.returncode])[-1]
        return out
    j = json.loads(r.stdout)
    out.update(used=j.get("frames_used"), f=(j["fx"] + j["fy"]) / 2, fx=j["fx"], fy=j["fy"],
               k1=j["distortion"][0], k2=j["distortion"][1], cx=j["cx"], cy=j["cy"])
    out["dist"] = "k1 %+.3f k2 %+.3f" % (out["k1"], out["k2"])
    return out


def pto_images(path):
    """The i lines' variables (the file name n"..." left out: a path can
    look like a variable)."""
    out = []
    for line in open(path):
        if line.startswith("i "):
            line = re.sub(r'n"[^"]*"', "", line)
            out.append(dict(m.groups() for m in (re.fullmatch(r"([a-zA-Z]+)(=?[-+0-9.eE]+)", t)
                                                 for t in line.split()[1:]) if m))
    return out


def pto_value(imgs, i, key):
    v = imgs[i].get(key)
    if v is None:
        return None
    if v.startswith("="):
        return pto_value(imgs, int(v[1:]), key)
    return float(v)


def pto_optimised(path):
    return {line.split()[1] for line in open(path) if line.startswith("v ") and len(line.split()) > 1}


def pto_component(path, n):
    """Frames in the largest component of the control-point graph."""
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a
    cps = 0
    for line in open(path):
        if line.startswith("c "):
            m = dict(re.findall(r"\b([nN])(\d+)", line))
            if "n" in m and "N" in m:
                parent[find(int(m["n"]))] = find(int(m["N"]))
                cps += 1
    sizes = {}
    for i in range(n):
        sizes[find(i)] = sizes.get(find(i), 0) + 1
    return max(sizes.values()) if sizes else 0, cps


def tool_hugin(files, w, h, tmp):
    d = tempfile.mkdtemp(dir=tmp)
    steps = [["pto_gen", "-f", "%g" % HUGIN_FOV0, "-o", "p0.pto"] + files,
             ["cpfind", "--multirow", "-o", "p1.pto", "p0.pto"],
             ["cpclean", "-o", "p2.pto", "p1.pto"],
             ["autooptimiser", "-a", "-m", "-l", "-s", "-o", "p3.pto", "p2.pto"]]
    c0, t0 = cpu_children(), time.perf_counter()
    out = {}
    for s in steps:
        r = run(s, cwd=d)
        if r.returncode or not os.path.exists(os.path.join(d, s[s.index("-o") + 1])):
            out["error"] = "%s: %s" % (s[0], (r.stderr.strip().splitlines() or ["exit %d" % r.returncode])[-1])
            break
    final = os.path.join(d, "p3.pto")
    if "error" not in out:
        opt = pto_optimised(final)
        out["auto_opt"] = sorted(x for x in opt if x[0] in "vb")
        if "v0" not in opt or "b0" not in opt:
            for s in (["pto_var", "--opt", "y,p,r,v,b", "-o", "p4.pto", "p3.pto"],
                      ["autooptimiser", "-n", "-o", "p5.pto", "p4.pto"]):
                r = run(s, cwd=d)
                if r.returncode:
                    out["error"] = "%s: %s" % (s[0], (r.stderr.strip().splitlines() or ["?"])[-1])
                    break
            final = os.path.join(d, "p5.pto")
            out["forced"] = True
    out.update(wall=time.perf_counter() - t0, cpu=cpu_children() - c0)
    if "error" in out:
        return out
    imgs = pto_images(final)
    v = pto_value(imgs, 0, "v")
    b = pto_value(imgs, 0, "b") or 0.0
    a = pto_value(imgs, 0, "a") or 0.0
    c = pto_value(imgs, 0, "c") or 0.0
    iw = pto_value(imgs, 0, "w") or w
    if v is None or not 0 < v < 180:
        out["error"] = "no field of view in the project"
        return out
    f = iw / (2 * math.tan(math.radians(v) / 2))
    dd = 1 - a - b - c
    k1 = b / dd * (f / (min(w, h) / 2)) ** 2
    used, cps = pto_component(final, len(files))
    out.update(used=used, f=f, v=v, a=a, b=b, c=c, k1=k1, control_points=cps,
               dist="b %+.4f (k1 %+.3f)" % (b, k1))
    shutil.rmtree(d, ignore_errors=True)
    return out


def tool_opencv(files, w, h):
    t0, c0 = time.perf_counter(), time.process_time()
    out = {}
    try:
        finder = cv2.SIFT_create()
        feats = []
        for i, fn in enumerate(files):
            f = cv2.detail.computeImageFeatures2(finder, cv2.imread(fn))
            f.img_idx = i
            feats.append(f)
        matcher = cv2.detail_BestOf2NearestMatcher(False, 0.65)
        p = matcher.apply2(feats)
        matcher.collectGarbage()
        n = len(feats)
        # the Python binding returns the indices but does not shrink its
        # arguments as the C++ one does: subset and renumber here
        idx = [int(i) for i in np.asarray(cv2.detail.leaveBiggestComponent(feats, p, 1.0)).ravel()]
        k = len(idx)
        feats = [feats[i] for i in idx]
        for a, f in enumerate(feats):
            f.img_idx = a
        p2 = []
        for a in range(k):
            for b in range(k):
                mi = p[idx[a] * n + idx[b]]
                if mi.src_img_idx >= 0:
                    mi.src_img_idx, mi.dst_img_idx = a, b
                p2.append(mi)
        if k < 2:
            out["error"] = "biggest component of %d frame" % k
        else:
            ok, cams = cv2.detail_HomographyBasedEstimator().apply(feats, p2, None)
            if not ok:
                out["error"] = "homography-based estimate failed"
            else:
                for cam in cams:
                    cam.R = cam.R.astype(np.float32)
                f_start = float(np.median([cam.focal for cam in cams]))
                ad = cv2.detail_BundleAdjusterRay()
                ad.setConfThresh(1.0)
                ad.setRefinementMask(np.ones((3, 3), np.uint8))
                ok, cams = ad.apply(feats, p2, cams)
                if not ok:
                    out["error"] = "bundle adjustment failed"
                else:
                    fs = [float(cam.focal) for cam in cams]
                    out.update(used=k, f=float(np.median(fs)), f_min=min(fs), f_max=max(fs), f_start=f_start,
                               dist="none (f %.0f-%.0f)" % (min(fs), max(fs)))
    except cv2.error as e:
        out["error"] = "cv2: %s" % str(e).strip().splitlines()[-1]
    out.update(wall=time.perf_counter() - t0, cpu=time.process_time() - c0)
    return out


# ------------------------------------------------------------- rendered sets

def rot_poses_handheld(rng, n):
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


def manifest_frames(d):
    fr = [line.split()[1] for line in open(os.path.join(d, "manifest.txt")) if line.startswith("frame ")]
    return [os.path.join(d, f) for f in fr]


def to_png(files, d):
    """PNG copies of rendered PGM frames for the other tools (ptcal reads the
    PGMs themselves)."""
    out = []
    for f in files:
        if f.endswith(".pgm"):
            g = os.path.join(d, os.path.basename(f)[:-4] + ".png")
            cv2.imwrite(g, cv2.imread(f, cv2.IMREAD_GRAYSCALE))
            out.append(g)
        else:
            out.append(f)
    return out


def rendered_sets(tmp):
    """The hand-held bench's 16-frame sequence (bench_handheld.py's
    bench_frames: 1020x768 JPEG, parallax, a near object, a moving disc,
    gain and tone changes) and three of bench_distorted.py's lens sequences
    (640x480, 5 frames, f 480-700, k1 -0.3..-0.04)."""
    import random
    sets = []
    if not os.path.exists(RENDER):
        print("(rendered sets skipped: no %s)" % RENDER)
        return sets
    rng = np.random.default_rng(3)
    d = os.path.join(tmp, "handheld16")
    a = [RENDER, "--texture", os.path.join(TEX, "astronaut.pgm"), "--out", d, "--size", "1020x768",
         "--K", "800,803,0,512,381", "--tex-scale", "0.6", "--jpeg", "85", "--noise", "2", "--vignette", "0.2",
         "--seed", "9", "--near", "2,0.3,0.25,0.1,0.1", "--mover", "50"]
    for p in rot_poses_handheld(rng, 16):
        a += ["--pose", "%g,%g,%g" % p["pose"]]
        for key in ("centre", "photometric", "tone", "motion-blur"):
            if key in p:
                a += ["--" + key, ",".join("%g" % v for v in p[key])]
    subprocess.run(a, check=True, capture_output=True)
    sets.append({"name": "rendered hand-held", "files": manifest_frames(d), "truth": {"f": 801.5, "k1": 0.0},
                 "size": (1020, 768)})
    rnd = random.Random(21)
    for k in range(3):
        f = rnd.uniform(480, 700)
        k1 = rnd.uniform(-0.3, -0.04)
        k2 = rnd.uniform(0.25, 0.4) * abs(k1)
        cx, cy = 319.5 + rnd.uniform(-8, 8), 239.5 + rnd.uniform(-8, 8)
        pan, tilt = rnd.uniform(8, 12), rnd.uniform(6, 9)

        def ax():
            return rnd.uniform(-0.05, 0.05)
        d = os.path.join(tmp, "dist%d" % k)
        fy = f * rnd.uniform(0.99, 1.01)
        a = [RENDER, "--texture", os.path.join(TEX, rnd.choice(["astronaut.pgm", "coffee.pgm"])),
             "--out", d, "--size", "640x480", "--K", "%g,%g,0,%g,%g" % (f, fy, cx, cy),
             "--dist", "%g,%g" % (k1, k2), "--pan-axis", "%g,1,%g" % (ax(), ax()), "--tilt-axis",
             "1,%g,%g" % (ax(), ax()), "--noise", "1", "--seed", str(k + 1), "--tex-scale", "0.6", "--pose", "0,0",
             "--pose", "%g,0" % pan, "--photometric", "%g,%g" % (rnd.uniform(0.95, 1.05), rnd.uniform(-3, 3)),
             "--pose", "0,%g" % tilt, "--photometric", "%g,%g" % (rnd.uniform(0.95, 1.05), rnd.uniform(-3, 3)),
             "--pose", "%g,0" % -pan, "--pose", "0,%g" % -tilt]
        subprocess.run(a, check=True, capture_output=True)
        sets.append({"name": "rendered distorted %d" % k, "files": manifest_frames(d),
                     "truth": {"f": (f + fy) / 2, "k1": k1, "k2": k2}, "size": (640, 480)})
    return sets


# ---------------------------------------------------------------------- main

def fmt_err(f, ref):
    if f is None or ref is None:
        return "—"
    return "%+.1f %%" % (100 * (f / ref - 1))


def main():
    results = []
    tmp = tempfile.mkdtemp(prefix="bench_real_")
    try:
        sets = []
        if not opts.get("--no-real"):
            if not os.path.isdir(REAL):
                print("(real sets skipped: %s is absent)" % REAL)
            else:
                refs = read_references(REAL)
                want = opts["--sets"].split(",") if opts.get("--sets") else None
                for name in sorted(os.listdir(REAL)):
                    d = os.path.join(REAL, name)
                    if not os.path.isdir(d) or (want and name not in want):
                        continue
                    files = sorted(f for f in glob.glob(os.path.join(d, "*")) if f.lower().endswith(IMG_EXT))
                    if len(files) < 2:
                        continue
                    im = cv2.imread(files[0], cv2.IMREAD_GRAYSCALE)
                    sets.append({"name": name, "files": files, "ref": refs.get(name),
                                 "size": (im.shape[1], im.shape[0])})
        if not opts.get("--no-rendered"):
            sets += rendered_sets(tmp)
        for s in sets:
            w, h = s["size"]
            files = s["files"]
            ref = s["ref"]["f"] if s.get("ref") else (s["truth"]["f"] if s.get("truth") else None)
            others = to_png(files, tempfile.mkdtemp(dir=tmp))
            row = {"set": s["name"], "frames": len(files), "size": [w, h], "ref": ref,
                   "ref_text": s["ref"]["text"] if s.get("ref") else ("truth" if s.get("truth") else None),
                   "truth": s.get("truth")}
            print("... %s (%d frames)" % (s["name"], len(files)), file=sys.stderr, flush=True)
            for tool, fn in (("ptcal", lambda: tool_ptcal(files, w, h)),
                             ("Hugin", lambda: tool_hugin(others, w, h, tmp)),
                             ("OpenCV", lambda: tool_opencv(others, w, h))):
                try:
                    row[tool] = fn()
                except Exception as e:  # a benchmark row, not the run, fails
                    row[tool] = {"error": "bench: %s: %s" % (type(e).__name__, e), "wall": 0.0, "cpu": 0.0}
            if s.get("ref") and s["ref"]["alt"]:
                row["alt_ref"] = s["ref"]["alt"]
            results.append(row)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if opts.get("--json"):
        with open(opts["--json"], "w") as fh:
            json.dump(results, fh, indent=1)
    print_table(results)


def print_table(results):
    print("\n## Real and rendered rotation sequences: ptcal, Hugin and OpenCV side by side\n")
    print("Reference: the README's focal length (AutoStitch or a rotation + radial fit; a range gives its "
          "middle) for real sets, the truth for rendered ones (fx, fy mean).  ptcal: `ptcal frames` on all "
          "frames in name order.  Hugin 2022.0: pto_gen -f %g, cpfind --multirow, cpclean, autooptimiser "
          "-a -m -l -s.  OpenCV %s: SIFT, BestOf2Nearest, HomographyBasedEstimator, BundleAdjusterRay "
          "(median of its per-camera focal lengths).  Time: wall s (CPU s).\n" % (HUGIN_FOV0, cv2.__version__))
    print("| set | frames | reference f (truth k1 k2) | tool | frames used | f | f error | distortion | time |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in results:
        for tool in ("ptcal", "Hugin", "OpenCV"):
            o = r[tool]
            t = "%.1f (%.1f)" % (o["wall"], o["cpu"])
            first = tool == "ptcal"
            tr = r.get("truth") or {}
            reft = ("%.1f" % r["ref"] if r["ref"] else "—") + (" (k1 %+.3f k2 %+.3f)" % (tr["k1"], tr.get("k2", 0))
                                                               if "k1" in tr else "")
            lead = "| %s | %s | %s |" % (r["set"] if first else "", r["frames"] if first else "",
                                         reft if first else "")
            if "error" in o:
                print("%s %s | 0 | — | — | failed: %s | %s |" % (lead, tool, o["error"].replace("|", "/"), t))
            else:
                err = fmt_err(o["f"], r["ref"])
                if r.get("alt_ref"):
                    err += " (%s vs %s)" % (", ".join(fmt_err(o["f"], a) for a in r["alt_ref"]),
                                            ", ".join("%.0f" % a for a in r["alt_ref"]))
                dist = o["dist"]
                if tool == "Hugin" and o.get("forced"):
                    dist += ", v b forced"
                print("%s %s | %s | %.1f | %s | %s | %s |" % (lead, tool, o["used"], o["f"], err, dist, t))
    print("\n### Focal-length error against the reference, and frames used\n")
    print("| set | reference f | ptcal | Hugin | OpenCV |")
    print("|---|---|---|---|---|")
    for r in results:
        cells = []
        for tool in ("ptcal", "Hugin", "OpenCV"):
            o = r[tool]
            cells.append("failed" if "error" in o else "%s, %s/%d" % (fmt_err(o["f"], r["ref"]), o["used"],
                                                                      r["frames"]))
        print("| %s | %s | %s |" % (r["set"], "%.1f" % r["ref"] if r["ref"] else "—", " | ".join(cells)))
    ok = [r for r in results if "error" not in r["ptcal"] and "error" not in r["Hugin"]]
    if ok:
        sp = [r["Hugin"]["wall"] / max(r["ptcal"]["wall"], 1e-9) for r in ok]
        print("\nHugin's wall time / ptcal's where both succeed: median %.1fx, least %.1fx (%d sets)"
              % (statistics.median(sp), min(sp), len(ok)))


if opts.get("--from-json"):
    # print the table of earlier runs (several: their rows in turn) without running anything
    print_table([r for f in opts["--from-json"].split(",") for r in json.load(open(f))])
else:
    main()
