#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Benchmark (not a test): ptcal frames on rendered 640x480 sequences through
distorting lenses, the issue's set-up: f 480-700, k1 -0.3 .. -0.04, k2 0.25-0.4
|k1|, +-8-12 deg pan and +-6-9 deg tilt about axes a few degrees off, sensor
noise 1 grey level, small gain changes.  Prints focal, principal-point and
radial-displacement errors of the refinement, and the linear start's focal
error.  Usage: bench_distorted.py BUILD_DIR TEXTURE_DIR [trials]"""
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile

B, TEX = sys.argv[1], sys.argv[2]
N = int(sys.argv[3]) if len(sys.argv) > 3 and sys.argv[3] else 12
rnd = random.Random(21)
rows = []
with tempfile.TemporaryDirectory() as t:
    for k in range(N):
        f = rnd.uniform(480, 700)
        k1 = rnd.uniform(-0.3, -0.04)
        k2 = rnd.uniform(0.25, 0.4) * abs(k1)
        cx, cy = 319.5 + rnd.uniform(-8, 8), 239.5 + rnd.uniform(-8, 8)
        pan, tilt = rnd.uniform(8, 12), rnd.uniform(6, 9)
        ax = lambda: rnd.uniform(-0.05, 0.05)
        d = os.path.join(t, "s%d" % k)
        args = [os.path.join(B, "ptcal-render"), "--texture", os.path.join(TEX, rnd.choice(["astronaut.pgm", "coffee.pgm"])),
                "--out", d, "--size", "640x480", "--K", "%g,%g,0,%g,%g" % (f, f * rnd.uniform(0.99, 1.01), cx, cy),
                "--dist", "%g,%g" % (k1, k2), "--pan-axis", "%g,1,%g" % (ax(), ax()), "--tilt-axis", "1,%g,%g" % (ax(), ax()),
                "--noise", "1", "--seed", str(k + 1), "--tex-scale", "0.6", "--pose", "0,0",
                "--pose", "%g,0" % pan, "--photometric", "%g,%g" % (rnd.uniform(0.95, 1.05), rnd.uniform(-3, 3)),
                "--pose", "0,%g" % tilt, "--photometric", "%g,%g" % (rnd.uniform(0.95, 1.05), rnd.uniform(-3, 3)),
                "--pose", "%g,0" % -pan, "--pose", "0,%g" % -tilt]
        subprocess.run(args, check=True, capture_output=True)
        p = subprocess.run([os.path.join(B, "ptcal"), "frames", d], capture_output=True, text=True)
        if p.returncode != 0:
            rows.append(None)
            print("| %d | failed: %s (%s) |" % (k, p.stderr.strip(), " ".join(args[3:])))
            continue
        j = json.loads(p.stdout)
        tr = j["truth"]
        fe = 50 * (abs(j["fx"] / tr["fx"] - 1) + abs(j["fy"] / tr["fy"] - 1))
        pe = ((j["cx"] - tr["cx"]) ** 2 + (j["cy"] - tr["cy"]) ** 2) ** 0.5
        rmax = 400.0 / tr["fx"]
        disp = lambda a, b, r: tr["fx"] * r * (a * r * r + b * r ** 4)
        de = max(abs(disp(j["distortion"][0], j["distortion"][1], rmax * i / 100) - disp(k1, k2, rmax * i / 100))
                 for i in range(101))
        le = 50 * (abs(j["linear"]["fx"] / tr["fx"] - 1) + abs(j["linear"]["fy"] / tr["fy"] - 1))
        rows.append((f, k1, k2, fe, pe, de, le, j["rms_px"]))
print("\n## Distorted 640x480 sequences (%d, ptcal frames, refined with k1 k2, zero skew)\n" % N)
print("| f | k1 | k2 | focal err | pp err px | radial displacement err px (max over the image) | linear start focal err | RMS px |")
print("|---|---|---|---|---|---|---|---|")
for r in rows:
    if r:
        print("| %.0f | %.3f | %.3f | %.3f %% | %.2f | %.3f | %.1f %% | %.3f |" % r)
ok = [r for r in rows if r]
if ok:
    print("\nmedian focal error %.3f %%, worst radial displacement error %.3f px, failures %d of %d"
          % (statistics.median(r[3] for r in ok), max(r[5] for r in ok), len(rows) - len(ok), len(rows)))
