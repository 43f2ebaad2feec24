#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Failure analysis (not a test) of the real rotation sequences in
../shared/data/real, read in place: for every neighbour pair in file-name
order, and the last frame against the first (the loop of a 360-degree pan),

  - `ptcal align A B`: its status, path and NCC;
  - an independent homography, OpenCV SIFT + ratio test + RANSAC (3 px);
  - the overlap (the fraction of A's pixels that land in B under the
    homography), the two homographies' disagreement over the overlap;
  - the focal length from each homography alone (Shum-Szeliski, as
    OpenCV's focalsFromHomography: square pixels, principal point at the
    centre, f^2 from the orthogonality of R's rows and of its columns; the
    geometric mean of the two when both exist);
  - the pan step (the rotation angle of K^-1 H K with the reference f);

then per set the medians against the reference, the total turn of the
chain and whether name order is capture order (every frame's two strongest
SIFT partners over all pairs, against its name neighbours).

Usage: real_pairs.py BUILD_DIR [REAL_DIR] [--sets a,b] [--json OUT.json]
"""
import glob
import json
import os
import re
import statistics
import subprocess
import sys

import numpy as np
import cv2

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
argv = sys.argv[1:]
opts = {}
pos = []
i = 0
while i < len(argv):
    if argv[i] in ("--sets", "--json"):
        opts[argv[i]] = argv[i + 1]
        i += 2
    else:
        pos.append(argv[i])
        i += 1
B = pos[0] if pos else "build/double"
ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
REAL = pos[1] if len(pos) > 1 else os.path.join(ROOT, "..", "shared", "data", "real")
PTCAL = os.path.join(B, "ptcal")
IMG_EXT = (".jpg", ".jpeg", ".png", ".pgm")
MIN_INLIERS = 20


def read_references(real):
    refs = {}
    try:
        text = open(os.path.join(real, "README.md")).read()
    except OSError:
        return refs
    for line in text.splitlines():
        cols = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cols) < 5 or not cols[0].startswith("`"):
            continue
        name, ref = cols[0].strip("`").split("/")[0], cols[4]
        nums = [float(x) for x in re.findall(r"\d+(?:\.\d+)?", ref.split("(")[0])]
        alt = [float(x) for x in re.findall(r"~(\d+(?:\.\d+)?)", ref)]
        if re.match(r"\s*\d+\s*[–-]\s*\d+", ref) and len(nums) >= 2:
            refs[name] = (nums[0] + nums[1]) / 2
        elif alt:
            refs[name] = alt[0]
        elif nums:
            refs[name] = nums[0]
    return refs


def centred(h, w, hh):
    t = np.array([[1, 0, (w - 1) / 2], [0, 1, (hh - 1) / 2], [0, 0, 1.0]])
    return np.linalg.inv(t) @ h @ t


def shum_szeliski(h, w, hh):
    """f from one homography (OpenCV's focalsFromHomography on the centred H)."""
    h = centred(h, w, hh).ravel()
    fs = []
    # columns 0 and 1 of R orthogonal and of equal norm
    d1, d2 = h[6] * h[7], (h[7] - h[6]) * (h[7] + h[6])
    v1 = -(h[0] * h[1] + h[3] * h[4]) / d1 if d1 else -1
    v2 = (h[0] ** 2 + h[3] ** 2 - h[1] ** 2 - h[4] ** 2) / d2 if d2 else -1
    if v1 < v2:
        v1, v2 = v2, v1
    if v1 > 0 and v2 > 0:
        fs.append(np.sqrt(v1 if abs(d1) > abs(d2) else v2))
    elif v1 > 0:
        fs.append(np.sqrt(v1))
    # rows 0 and 1
    d1, d2 = h[0] * h[3] + h[1] * h[4], h[0] ** 2 + h[1] ** 2 - h[3] ** 2 - h[4] ** 2
    v1 = -h[2] * h[5] / d1 if d1 else -1
    v2 = (h[5] ** 2 - h[2] ** 2) / d2 if d2 else -1
    if v1 < v2:
        v1, v2 = v2, v1
    if v1 > 0 and v2 > 0:
        fs.append(np.sqrt(v1 if abs(d1) > abs(d2) else v2))
    elif v1 > 0:
        fs.append(np.sqrt(v1))
    if not fs:
        return None
    return float(np.sqrt(fs[0] * fs[1])) if len(fs) == 2 else float(fs[0])


def rotation_fit(h, w, hh):
    """f that makes K^-1 H K closest to a rotation (|M^T M - I|, det M = 1),
    square pixels, centred principal point: a 1-D search over all of H."""
    hc = centred(h, w, hh)

    def cost(f):
        k = np.diag([f, f, 1.0])
        m = np.linalg.inv(k) @ hc @ k
        dt = np.linalg.det(m)
        if dt <= 0:
            return 1e9
        m = m / np.cbrt(dt)
        return float(np.linalg.norm(m.T @ m - np.eye(3)))
    fs = np.exp(np.linspace(np.log(0.2 * max(w, hh)), np.log(8 * max(w, hh)), 200))
    c = [cost(f) for f in fs]
    i = int(np.argmin(c))
    lo, hi = fs[max(i - 1, 0)], fs[min(i + 1, len(fs) - 1)]
    for _ in range(40):
        m1, m2 = lo + (hi - lo) * 0.382, lo + (hi - lo) * 0.618
        if cost(m1) < cost(m2):
            hi = m2
        else:
            lo = m1
    f = (lo + hi) / 2
    return None if i in (0, len(fs) - 1) else float(f)


def rotation_angle(h, f, w, hh):
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (hh - 1) / 2], [0, 0, 1.0]])
    r = np.linalg.inv(k) @ h @ k
    u, _, vt = np.linalg.svd(r)
    r = u @ vt
    if np.linalg.det(r) < 0:
        r = -r
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))


def closure_focal(shifts):
    """f at which the steps of a closed chain (neighbours and the loop pair)
    add up to one turn, each step atan(|centre shift| / f): meaningful only
    for a 360-degree pan."""
    if not shifts or any(x is None for x in shifts):
        return None

    def turn(f):
        return sum(np.degrees(np.arctan(np.hypot(*x) / f)) for x in shifts)
    lo, hi = 10.0, 1e5
    if turn(lo) < 360 or turn(hi) > 360:
        return None
    for _ in range(100):
        m = (lo + hi) / 2
        lo, hi = (m, hi) if turn(m) > 360 else (lo, m)
    return float((lo + hi) / 2)


def grid(w, hh, n=32):
    xs, ys = np.meshgrid(np.linspace(0, w - 1, n), np.linspace(0, hh - 1, n))
    return np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])


def overlap(h, w, hh):
    p = grid(w, hh)
    q = h @ p
    ok = q[2] > 0
    q = q[:2] / np.where(q[2] == 0, 1, q[2])
    ok &= (q[0] >= 0) & (q[0] <= w - 1) & (q[1] >= 0) & (q[1] <= hh - 1)
    return float(ok.mean()), ok


def disagreement(h1, h2, w, hh):
    _, ok = overlap(h2, w, hh)
    if not ok.any():
        return None
    p = grid(w, hh)
    a, b = h1 @ p, h2 @ p
    d = np.hypot(*(a[:2] / a[2] - b[:2] / b[2]))
    return float(np.median(d[ok]))


def ptcal_align(a, b, initial=None):
    ini = [] if initial is None else ["--initial", ",".join("%.12g" % x for x in (initial / initial[2, 2]).ravel())]
    r = subprocess.run([PTCAL, "align"] + ini + [a, b], capture_output=True, text=True, timeout=300)
    if r.returncode:
        msg = (r.stderr.strip().splitlines() or ["exit %d" % r.returncode])[-1]
        for f in (a, b):
            msg = msg.replace(f, os.path.basename(f))
        return {"ok": False, "status": msg.split(": ")[-1], "rc": r.returncode}
    j = json.loads(r.stdout)
    q = j["quality"]
    return {"ok": True, "H": np.array(j["H"]).reshape(3, 3), "path": q.get("path"), "ncc": q.get("ncc"),
            "inliers": q.get("inliers"), "points": q.get("points")}


class Sift:
    def __init__(self, files):
        self.det = cv2.SIFT_create()
        self.bf = cv2.BFMatcher(cv2.NORM_L2)
        self.kd = [self.det.detectAndCompute(cv2.imread(f, cv2.IMREAD_GRAYSCALE), None) for f in files]
        self.cache = {}

    def h(self, i, j):
        if (i, j) in self.cache:
            return self.cache[(i, j)]
        (ka, da), (kb, db) = self.kd[i], self.kd[j]
        res = (None, 0)
        if da is not None and db is not None and len(ka) >= 8 and len(kb) >= 8:
            good = [m[0] for m in self.bf.knnMatch(da, db, k=2)
                    if len(m) == 2 and m[0].distance < 0.75 * m[1].distance]
            if len(good) >= 8:
                pa = np.float32([ka[m.queryIdx].pt for m in good])
                pb = np.float32([kb[m.trainIdx].pt for m in good])
                h, mask = cv2.findHomography(pa, pb, cv2.RANSAC, 3.0)
                if h is not None and mask is not None:
                    res = (h / h[2, 2], int(mask.sum()))
        self.cache[(i, j)] = res
        return res


def fmt(x, f="%.0f"):
    return "—" if x is None else f % x


def analyse(name, files, ref):
    n = len(files)
    im = cv2.imread(files[0], cv2.IMREAD_GRAYSCALE)
    hh, w = im.shape
    sift = Sift(files)
    pairs = [(i, i + 1) for i in range(n - 1)] + [(n - 1, 0)]
    rows = []
    for a, b in pairs:
        p = ptcal_align(files[a], files[b])
        rev = None
        if not p["ok"]:
            # the same pair the other way round (ptcal frames aligns the reference to each frame)
            q = ptcal_align(files[b], files[a])
            rev = "ok" if q["ok"] else q["status"]
        hs, ninl = sift.h(a, b)
        sift_ok = hs is not None and ninl >= MIN_INLIERS
        seeded = None
        if not p["ok"] and sift_ok:
            # is it the start or the direct fit? the same pair from SIFT's H
            q = ptcal_align(files[a], files[b], hs)
            seeded = ("ok %.1f px" % disagreement(q["H"], hs, w, hh)) if q["ok"] else q["status"]
        r = {"a": a, "b": b, "seeded": seeded, "A": os.path.basename(files[a]), "B": os.path.basename(files[b]),
             "ptcal": "ok" if p["ok"] else p["status"], "reverse": rev, "path": p.get("path"), "ncc": p.get("ncc"),
             "sift_inliers": ninl, "sift_ok": sift_ok}
        hv = hs if sift_ok else (p["H"] if p["ok"] else None)
        r["overlap"] = overlap(hv, w, hh)[0] if hv is not None else None
        r["f_ptcal"] = shum_szeliski(p["H"], w, hh) if p["ok"] else None
        r["f_sift"] = shum_szeliski(hs, w, hh) if sift_ok else None
        r["f_sift_inv"] = shum_szeliski(np.linalg.inv(hs), w, hh) if sift_ok else None
        r["f_fit"] = rotation_fit(hs, w, hh) if sift_ok else None
        r["disagree_px"] = disagreement(p["H"], hs, w, hh) if p["ok"] and sift_ok else None
        r["f_fit_ptcal"] = rotation_fit(p["H"], w, hh) if p["ok"] else None
        r["_h"] = hv
        if hv is not None:
            c = hv @ np.array([(w - 1) / 2, (hh - 1) / 2, 1.0])
            r["shift"] = [float(c[0] / c[2] - (w - 1) / 2), float(c[1] / c[2] - (hh - 1) / 2)]
        rows.append(r)
    ff0 = [r["f_fit"] for r in rows if r["f_fit"]]
    fr = ref or (statistics.median(ff0) if ff0 else None)
    for r in rows:
        hv = r.pop("_h")
        r["angle"] = rotation_angle(hv, fr, w, hh) if hv is not None and fr else None
    # all pairs by SIFT: is name order capture order?
    strength = np.zeros((n, n), int)
    for a in range(n):
        for b in range(a + 1, n):
            hs, ninl = sift.h(a, b)
            if hs is not None and ninl >= MIN_INLIERS and overlap(hs, w, hh)[0] > 0.05:
                strength[a, b] = strength[b, a] = ninl
    adj = {(a, (a + 1) % n) for a in range(n)} | {((a + 1) % n, a) for a in range(n)}
    strong_far = []
    weak_neigh = [(a, b) for a, b in pairs if strength[a, b] < MIN_INLIERS]
    neigh_min = min([strength[a, b] for a, b in pairs[:-1]] or [0])
    for a in range(n):
        for b in range(a + 1, n):
            if (a, b) not in adj and strength[a, b] >= max(MIN_INLIERS, neigh_min):
                strong_far.append((a, b, int(strength[a, b])))
    best = []
    for a in range(n):
        order = [int(x) for x in np.argsort(-strength[a]) if strength[a, x] > 0][:2]
        best.append(order)
    not_neigh = [a for a in range(n) if best[a] and any(b not in ((a - 1) % n, (a + 1) % n) for b in best[a])]
    fp = [r["f_ptcal"] for r in rows if r["f_ptcal"]]
    fs = [r["f_sift"] for r in rows if r["f_sift"]]
    fi = [r["f_sift_inv"] for r in rows if r["f_sift_inv"]]
    ff = [r["f_fit"] for r in rows if r["f_fit"]]
    fpf = [r["f_fit_ptcal"] for r in rows if r["f_fit_ptcal"]]
    summary = {
        "set": name, "frames": n, "size": [w, hh], "ref": ref,
        "ptcal_ok": sum(r["ptcal"] == "ok" for r in rows[:-1]), "neighbour_pairs": n - 1,
        "loop_ptcal": rows[-1]["ptcal"], "loop_sift_inliers": rows[-1]["sift_inliers"],
        "loop_overlap": rows[-1]["overlap"],
        "sift_ok": sum(r["sift_ok"] for r in rows[:-1]),
        "f_ptcal_median": statistics.median(fp) if fp else None, "f_ptcal_n": len(fp),
        "f_sift_median": statistics.median(fs) if fs else None, "f_sift_n": len(fs),
        "f_sift_inv_median": statistics.median(fi) if fi else None,
        "f_fit_median": statistics.median(ff) if ff else None, "f_fit_n": len(ff),
        "f_fit_ptcal_median": statistics.median(fpf) if fpf else None, "f_fit_ptcal_n": len(fpf),
        "closure_f": closure_focal([r.get("shift") for r in rows]) if rows[-1]["sift_ok"] else None,
        "seeded_ok": sum(bool(r["seeded"]) and r["seeded"].startswith("ok") for r in rows[:-1]),
        "seeded_tried": sum(r["seeded"] is not None for r in rows[:-1]),
        "reverse_ok": sum(r["reverse"] == "ok" for r in rows[:-1]),
        "turn_chain": sum(r["angle"] for r in rows[:-1] if r["angle"] is not None),
        "chain_gaps": sum(r["angle"] is None for r in rows[:-1]),
        "strong_non_neighbours": strong_far, "weak_neighbours": weak_neigh,
        "best_partners_not_neighbours": not_neigh, "best_partners": best,
        "statuses": sorted({r["ptcal"] for r in rows if r["ptcal"] != "ok"}),
        "ptcal_wrong": [(r["a"], r["b"], r["disagree_px"]) for r in rows
                        if r["disagree_px"] is not None and r["disagree_px"] > 3],
    }
    return rows, summary


def err(f, ref):
    return "—" if f is None or not ref else "%+.1f %%" % (100 * (f / ref - 1))


def main():
    if not os.path.isdir(REAL):
        print("(no real sets: %s is absent)" % REAL)
        return
    refs = read_references(REAL)
    want = opts["--sets"].split(",") if "--sets" in opts else None
    out = []
    for name in sorted(os.listdir(REAL)):
        d = os.path.join(REAL, name)
        if not os.path.isdir(d) or (want and name not in want):
            continue
        files = sorted(f for f in glob.glob(os.path.join(d, "*")) if f.lower().endswith(IMG_EXT))
        if len(files) < 2:
            continue
        print("... %s" % name, file=sys.stderr, flush=True)
        rows, s = analyse(name, files, refs.get(name))
        out.append({"summary": s, "pairs": rows})
        print("\n### %s (%d frames %dx%d, reference f %s)\n" % (name, s["frames"], s["size"][0], s["size"][1],
                                                                fmt(s["ref"], "%.1f")))
        print("| pair | ptcal align | path | NCC | SIFT inliers | overlap | ptcal vs SIFT px | f (ptcal H) "
              "| f (SIFT H) | f (SIFT H^-1) | f (rotation fit, SIFT H) | f (rotation fit, ptcal H) | step deg | centre shift px |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            print("| %s-%s | %s | %s | %s | %d%s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
                r["A"], r["B"], r["ptcal"] + ("" if r["reverse"] is None else " (B→A: %s)" % r["reverse"])
                + ("" if r["seeded"] is None else "; from SIFT's H: %s" % r["seeded"]), r["path"] or "", fmt(r["ncc"], "%.2f"), r["sift_inliers"],
                "" if r["sift_ok"] else " (no)", fmt(None if r["overlap"] is None else 100 * r["overlap"], "%.0f %%"),
                fmt(r["disagree_px"], "%.1f"), fmt(r["f_ptcal"]), fmt(r["f_sift"]), fmt(r["f_sift_inv"]), fmt(r["f_fit"]), fmt(r["f_fit_ptcal"]), fmt(r["angle"], "%.1f"),
                "—" if "shift" not in r else "%+.0f,%+.0f" % tuple(r["shift"])))
        print("\nptcal aligns %d of %d neighbour pairs (SIFT verifies %d); loop pair %s-%s: ptcal %s, SIFT %d "
              "inliers, overlap %s.  Failed pairs aligned the other way round: %d; from SIFT's H (--initial): %d of %d.  Per-pair f median (Shum-Szeliski): "
              "ptcal H %s (%s, %d pairs), SIFT H %s (%s, %d pairs), SIFT H^-1 %s (%s); rotation fit on SIFT H %s "
              "(%s, %d pairs), on ptcal H %s (%s, %d pairs).  "
              "Chain turn %.0f deg (%d gaps; steps from the reference f, else the rotation-fit median); "
              "the f that closes the chain and loop pair to 360 deg: %s (%s).  Strong non-neighbour pairs: %s.  Frames whose two strongest "
              "partners are not both name neighbours: %s." % (
                  s["ptcal_ok"], s["neighbour_pairs"], s["sift_ok"], rows[-1]["A"], rows[-1]["B"],
                  s["loop_ptcal"], s["loop_sift_inliers"],
                  fmt(None if s["loop_overlap"] is None else 100 * s["loop_overlap"], "%.0f %%"), s["reverse_ok"], s["seeded_ok"], s["seeded_tried"],
                  fmt(s["f_ptcal_median"], "%.1f"), err(s["f_ptcal_median"], s["ref"]), s["f_ptcal_n"],
                  fmt(s["f_sift_median"], "%.1f"), err(s["f_sift_median"], s["ref"]), s["f_sift_n"],
                  fmt(s["f_sift_inv_median"], "%.1f"), err(s["f_sift_inv_median"], s["ref"]),
                  fmt(s["f_fit_median"], "%.1f"), err(s["f_fit_median"], s["ref"]), s["f_fit_n"],
                  fmt(s["f_fit_ptcal_median"], "%.1f"), err(s["f_fit_ptcal_median"], s["ref"]), s["f_fit_ptcal_n"],
                  s["turn_chain"], s["chain_gaps"], fmt(s["closure_f"], "%.1f"), err(s["closure_f"], s["ref"]),
                  ", ".join("%d-%d (%d)" % x for x in s["strong_non_neighbours"]) or "none",
                  ", ".join("%d→%s" % (a, s["best_partners"][a]) for a in s["best_partners_not_neighbours"])
                  or "none"))
    print("\n### Summary\n")
    print("| set | frames | ref f | ptcal align: neighbours ok | failed ones aligned from SIFT's H | SIFT: neighbours ok | loop pair (ptcal / SIFT "
          "inliers) | Shum-Szeliski median (SIFT H) | rotation fit median | 360-deg closure f | failure statuses |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for o in out:
        s = o["summary"]
        print("| %s | %d | %s | %d/%d | %d/%d | %d/%d | %s / %d | %s (%s) | %s (%s) | %s (%s) | %s |" % (
            s["set"], s["frames"], fmt(s["ref"], "%.1f"), s["ptcal_ok"], s["neighbour_pairs"], s["seeded_ok"],
            s["seeded_tried"], s["sift_ok"], s["neighbour_pairs"], s["loop_ptcal"], s["loop_sift_inliers"], fmt(s["f_sift_median"], "%.0f"),
            err(s["f_sift_median"], s["ref"]), fmt(s["f_fit_median"], "%.0f"), err(s["f_fit_median"], s["ref"]),
            fmt(s["closure_f"], "%.0f"), err(s["closure_f"], s["ref"]), "; ".join(s["statuses"]) or "—"))
    if "--json" in opts:
        with open(opts["--json"], "w") as fh:
            json.dump(out, fh, indent=1, default=float)


main()
