#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""The core's two code shapes give one answer.  A speed build (PTCAL_SPEED:
shortcuts around the eigen-decomposition, lanes, a division-free cube root,
...) and a size build (-Os: the compact route a Cortex-M build runs) of the
same real type solve the same homography sets with `ptcal solve`: every
status must agree, and K and the diagnostics must agree to rounding.  The
sets are the bundled ones and rotations generated here around the
classification thresholds (angles near min_angle and near 180 degrees,
homographies stretched off the unit circle around rotation_tol, one axis),
for every method.  In float only the statuses of the generated sets are
compared (their conditioning, up to 1 / theta^2 ~ 1e5 near min_angle, turns
float rounding into visible differences); the bundled sets, values too.
Usage: test_shapes.py SPEED/ptcal SIZE/ptcal"""
import json
import os
import random
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from geom import conj, mat, rot  # noqa: E402

FAST, SMALL = sys.argv[1], sys.argv[2]
HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "host", "data")
VERSION = [subprocess.run([b, "--version"], capture_output=True, text=True, check=True).stdout for b in (FAST, SMALL)]
FLOAT = "float" in VERSION[0]
# the two builds must really be the two shapes, or the comparison proves nothing
if "speed shape" not in VERSION[0] or "size shape" not in VERSION[1]:
    sys.exit("shapes: %s is not a speed build or %s not a size build: %s" % (FAST, SMALL, VERSION))
TOL = 2e-4 if FLOAT else 1e-8  # relative, on K and the angles (as printed)
RE_ABS = 2e-6 if FLOAT else 1e-11  # absolute, on || Q^T Q - I || (printed to 6 digits; ~1e-12 is rounding)


def solve(binary, text, args):
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        f.write(text)
        name = f.name
    try:
        p = subprocess.run([binary, "solve"] + args + [name], capture_output=True, text=True)
    finally:
        os.unlink(name)
    if p.returncode != 0:
        return ("error", p.stderr.strip())
    return ("ok", json.loads(p.stdout))


def close(a, b, scale):
    return abs(a - b) <= TOL * max(scale, 1e-300)


def compare(label, text, args):
    a, b = solve(FAST, text, args), solve(SMALL, text, args)
    if a[0] != b[0]:
        return "%s %s: speed build %s, size build %s" % (label, args, a[1] if a[0] == "error" else "ok",
                                                        b[1] if b[0] == "error" else "ok")
    if a[0] == "error":
        return None if a[1] == b[1] else "%s %s: '%s' vs '%s'" % (label, args, a[1], b[1])
    if FLOAT and label.startswith("generated"):
        return None  # near the thresholds float rounding is amplified 1e4-fold: statuses only
    ja, jb = a[1], b[1]
    f = ja["fx"]
    for key in ("fx", "fy", "skew", "cx", "cy"):
        if not close(ja[key], jb[key], f):
            return "%s %s: %s %.17g vs %.17g" % (label, args, key, ja[key], jb[key])
    for ma, mb in zip(ja["homographies"], jb["homographies"]):
        if not close(ma["angle_deg"], mb["angle_deg"], 100.0) or \
                abs(ma["rotation_error"] - mb["rotation_error"]) > max(RE_ABS, 1e-5 * ma["rotation_error"]) or \
                ma["camera_axis"] != mb["camera_axis"]:
            return "%s %s: diagnostics %s vs %s" % (label, args, ma, mb)
    return None


def text_of(hs):
    return "".join(" ".join("%.17g" % v for row in h for v in row) + "\n" for h in hs)


def main():
    rng = random.Random(4)
    sets = []
    for name in sorted(os.listdir(DATA)):
        if name.endswith(".txt"):
            with open(os.path.join(DATA, name)) as f:
                sets.append((name, f.read()))
    cam = (820.0, 790.0, 1.5, 410.0, 260.0)
    for i in range(60):
        hs = []
        for j in range(2 + i % 3):
            kind = (i + j) % 5
            if kind == 0:  # near the stationary threshold (0.2 deg)
                deg = rng.uniform(0.18, 0.24)
            elif kind == 1:  # near half a turn
                deg = rng.uniform(178.5, 180.0)
            else:
                deg = rng.uniform(-40, 40)
            axis = [(1, 0, 0), (0, 1, 0), (0.3, 0.4, 0.87)][j % 3]
            axis = [v + rng.uniform(-0.05, 0.05) for v in axis]
            r = rot(axis, deg)
            if kind == 4:  # off the unit circle, around rotation_tol
                e = rng.uniform(0.0, 0.2)
                r = mat(r, [[1 + e, 0, 0], [0, 1, 0], [0, 0, 1 - 0.5 * e]])
            hs.append(conj(cam, r))
        if i % 7 == 3:  # all about one axis
            hs = [conj(cam, rot((0.02, 1, 0.01), d)) for d in (10, -15, 25)]
        sets.append(("generated %d" % i, text_of(hs)))
    argsets = [["--size", "752x582"], [], ["--method", "alg2", "--size", "752x582"],
               ["--method", "formula", "--size", "752x582"], ["--method", "alg1", "--size", "752x582"],
               ["--zero-skew", "--size", "752x582"], ["--square", "--size", "752x582"]]
    failures, runs, agreed_errors = [], 0, 0
    for label, text in sets:
        for args in argsets:
            runs += 1
            msg = compare(label, text, args)
            if msg:
                failures.append(msg)
            elif solve(FAST, text, args)[0] == "error":
                agreed_errors += 1
    for m in failures:
        print("FAIL", m)
    print("shapes: %d runs, %d agreed errors, %d disagreements" % (runs, agreed_errors, len(failures)))
    # the sample must reach both outcomes, or it tests nothing
    ok = not failures and 0 < agreed_errors < runs
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
