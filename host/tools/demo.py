#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""make demo: K from every bundled recorded sequence (frames -> homographies
-> correspondences -> refined K and distortion) and every bundled homography
set, printed next to the truth with the error, then one simulated run of
the startup routine.  Usage: demo.py BUILD_DIR DATA_DIR"""
import glob
import json
import os
import re
import subprocess
import sys
import tempfile

B, DATA = sys.argv[1], sys.argv[2]
PTCAL = os.path.join(B, "ptcal")


def run(args):
    p = subprocess.run([PTCAL] + args, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit("demo: ptcal %s failed: %s" % (" ".join(args), p.stderr.strip()))
    return json.loads(p.stdout)


def show(j, t, extra=""):
    print("  truth:  fx %9.3f  fy %9.3f  skew %7.3f  cx %8.3f  cy %8.3f" % (t[0], t[1], t[2], t[3], t[4]))
    print("  ptcal:  fx %9.3f  fy %9.3f  skew %7.3f  cx %8.3f  cy %8.3f  %s" %
          (j["fx"], j["fy"], j["skew"], j["cx"], j["cy"], extra))
    print("  error:  fx %+8.3f %% fy %+8.3f %%             cx %+7.3f px cy %+7.3f px" %
          (100 * (j["fx"] / t[0] - 1), 100 * (j["fy"] / t[1] - 1), j["cx"] - t[3], j["cy"] - t[4]))


for d in sorted(glob.glob(os.path.join(DATA, "seq_*"))):
    j = run(["frames", d])
    t = j["truth"]
    print("== %s (frames: %d homographies, %d correspondences)" % (d, len(j["homographies"]), j["matches"]))
    show(j, [t[k] for k in ("fx", "fy", "skew", "cx", "cy")], "(zero skew, refined)")
    print("  lens:   k1 %.4f k2 %.4f (truth %.4f %.4f); reprojection RMS %.3f px; the linear start alone: fx %.1f (%+.1f %%)"
          % (j["distortion"][0], j["distortion"][1], t["distortion"][0], t["distortion"][1], j["rms_px"],
             j["linear"]["fx"], 100 * (j["linear"]["fx"] / t["fx"] - 1)))
for f in sorted(glob.glob(os.path.join(DATA, "*.txt"))):
    text = open(f).read()
    size = re.search(r"^# image (\d+x\d+)", text, re.M).group(1)
    fields = dict(kv.split("=") for kv in re.search(r"^# truth (.*)$", text, re.M).group(1).split())
    truth = [float(fields[k]) for k in ("fx", "fy", "skew", "cx", "cy")]
    j = run(["solve", "--size", size, f])
    print("== %s (homographies)" % f)
    show(j, truth, "(%s, rms rotation error %.2g)" % (j["method"], j["rms_rotation_error"]))
with tempfile.TemporaryDirectory() as t:
    out = os.path.join(t, "calib.yaml")
    j = run(["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", out, "--settle", "0", "--quiet",
             "--sim-K", "300,305,0,165,118", "--sim-dist", "-0.25,0.08"])
    print("== the startup routine on the simulated rig (a webcam-like lens, servo gains 1.07 and 0.95)")
    show(j, [300, 305, 0, 165, 118], "(%s)" % ("gate passed" if j["pass"] else "gate failed"))
    print("  lens:   k1 %.4f k2 %.4f (truth -0.25 0.08); servo gains %.4f %.4f; RMS %.3f px; written to calib.yaml"
          % (j["distortion"][0], j["distortion"][1], j["pan_gain"], j["tilt_gain"], j["rms_px"]))
