#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""CLI tests for `ptcal solve` and `ptcal align`: good input recovers the
true K (built here from its definition) or the true H (rendered by mkpair),
malformed input fails with one line on stderr and nothing on stdout.
Usage: test_cli.py PATH/TO/ptcal PATH/TO/mkpair"""
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from geom import homog  # noqa: E402

PTCAL = sys.argv[1] if len(sys.argv) > 1 else "build/double/ptcal"
MKPAIR = sys.argv[2] if len(sys.argv) > 2 else "build/double/tests/mkpair"
HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "host", "data")
FLOAT = "float" in subprocess.run([PTCAL, "--version"], capture_output=True, text=True).stdout
TOL = 2e-3 if FLOAT else 1e-7


def line(h):
    return " ".join("%.17g" % v for row in h for v in row)


def run(args, stdin=None):
    return subprocess.run([PTCAL] + args, input=stdin, capture_output=True, text=True)


CAM = (801.5, 776.25, 2.5, 402.0, 233.0)
GOOD = "# pan then tilt\n%s\n\n%s  # trailing comment\n" % (
    line(homog(CAM, (0.03, 1, 0.02), 15)), line(homog(CAM, (1, -0.02, 0.03), -11)))

tests = []
# the simulated rig, quick: no settle, no progress lines
SIM_RIG = ["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--settle", "0", "--quiet"]


def test(f):
    tests.append(f)
    return f


def check_k(out, cam, tol=TOL):
    j = json.loads(out)
    for key, want in zip(("fx", "fy", "skew", "cx", "cy"), cam):
        assert abs(j[key] - want) <= tol * cam[0], (key, j[key], want)
    k = j["K"]
    assert len(k) == 3 and all(len(r) == 3 for r in k)
    assert k[2] == [0, 0, 1] and k[1][0] == 0
    return j


@test
def solve_stdin_default():
    r = run(["solve", "--size", "800x480"], GOOD)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    j = check_k(r.stdout, CAM)
    assert j["method"] == "hartley"
    assert len(j["homographies"]) == 2
    h0 = j["homographies"][0]
    assert abs(h0["angle_deg"] - 15) < 1e-3 and h0["camera_axis"] == "y"
    assert h0["rotation_error"] < 1e-3
    assert j["homographies"][1]["camera_axis"] == "x"


@test
def solve_file_every_method():
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        f.write(GOOD)
        path = f.name
    try:
        for m in ("auto", "hartley", "alg2"):
            r = run(["solve", "--method", m, path])
            assert r.returncode == 0, (m, r.stderr)
            check_k(r.stdout, CAM)
    finally:
        os.unlink(path)


@test
def solve_known_axes():
    cam = (650.0, 640.0, 0.0, 300.0, 250.0)
    text = "%s\n%s\n" % (line(homog(cam, (0, 1, 0), 12)), line(homog(cam, (1, 0, 0), 9)))
    for m in ("formula", "alg1"):
        r = run(["solve", "--method", m, "--axes", "y,x", "--size", "640x480"], text)
        assert r.returncode == 0, (m, r.stderr)
        check_k(r.stdout, cam)


@test
def solve_constraints():
    cam = (700.0, 700.0, 0.0, 310.0, 245.0)
    one_pan = line(homog(cam, (0.02, 1, 0.03), 14)) + "\n"
    r = run(["solve"], one_pan)
    assert r.returncode != 0 and r.stdout == "" and "one axis" in r.stderr
    r = run(["solve", "--square", "--size", "640x480"], one_pan)
    assert r.returncode == 0, r.stderr
    j = check_k(r.stdout, cam, TOL * 10)
    assert j["skew"] == 0 and j["fx"] == j["fy"]
    r = run(["solve", "--zero-skew", "--pp", "310,245"], GOOD.replace("", ""))
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert j["cx"] == 310 and j["cy"] == 245 and j["skew"] == 0


@test
def bundled_exact_data():
    r = run(["solve", "--size", "752x582", os.path.join(DATA, "seed_exact_752x582.txt")])
    assert r.returncode == 0, r.stderr
    check_k(r.stdout, (931.954, 987.688, -0.98802, 386.005, 271.862), 1e-4 if FLOAT else 1e-8)


@test
def bundled_noisy_data_close():
    r = run(["solve", "--size", "640x480", os.path.join(DATA, "rig_vga_6poses.txt")])
    assert r.returncode == 0, r.stderr
    check_k(r.stdout, (612.0, 608.0, 0.0, 331.0, 236.0), 0.01)


def fails(args, stdin, needle, code=1):
    r = run(args, stdin)
    assert r.returncode == code, (args, r.returncode, r.stderr)
    assert r.stdout == "", r.stdout
    lines = r.stderr.strip().split("\n")
    assert len(lines) == 1 and lines[0].startswith("ptcal:"), r.stderr
    assert needle in lines[0], (needle, lines[0])


@test
def malformed_input():
    h = line(homog(CAM, (0, 1, 0), 10))
    fails(["solve"], "", "no homographies")
    fails(["solve"], "# only a comment\n", "no homographies")
    fails(["solve"], "1 2 3\n", "expected 9 numbers, found 3")
    fails(["solve"], h + " 7\n", "more than 9 numbers")
    fails(["solve"], "1 0 0 0 1 0 0 0 abc\n", "not a number")
    fails(["solve"], "1 0 0 0 1 0 0 0 nan\n", "not finite")
    fails(["solve"], "1 0 0 0 1 0 0 0 1e999\n", "out of range")
    fails(["solve"], (h + "\n") * 40, "more than 32 homographies")
    fails(["solve", "/nonexistent/file"], "", "cannot open /nonexistent/file: No such file or directory")


@test
def degenerate_motion():
    h = line(homog(CAM, (0, 1, 0), 10))
    fails(["solve"], h + "\n1 0 0 0 1 0 0 0 1\n", "homography 2: rotation too small")
    fails(["solve"], h + "\n1 2 3 2 4 6 0 0 1\n", "homography 2: singular")
    fails(["solve"], h + "\n1.3 0 5 0 1 2 0 0 0.769\n", "homography 2: not a rotation")
    fails(["solve"], h + "\n" + line(homog(CAM, (0, 1, 0), -20)) + "\n", "one axis")


@test
def usage_errors():
    fails(["solve", "--method", "opencv"], GOOD, "unknown method", 2)
    fails(["solve", "--size", "640"], GOOD, "--size", 2)
    fails(["solve", "--bogus"], GOOD, "unknown option", 2)
    fails(["solve", "--axes", "y"], GOOD, "names 1 axes for 2", 2)
    fails(["frobnicate"], "", "unknown command", 2)
    r = run(["--version"])
    assert r.returncode == 0 and r.stdout.startswith("ptcal ")


def corner_error(h, g, w=640, hh=480):
    e = 0
    for x, y in ((0, 0), (w - 1, 0), (0, hh - 1), (w - 1, hh - 1)):
        p = [(h[0] * x + h[1] * y + h[2]) / (h[6] * x + h[7] * y + h[8]),
             (h[3] * x + h[4] * y + h[5]) / (h[6] * x + h[7] * y + h[8])]
        q = [(g[0] * x + g[1] * y + g[2]) / (g[6] * x + g[7] * y + g[8]),
             (g[3] * x + g[4] * y + g[5]) / (g[6] * x + g[7] * y + g[8])]
        e += math.hypot(p[0] - q[0], p[1] - q[1])
    return e / 4


def make_pair(d, deg, gain=1.0, bias=0.0):
    out = subprocess.run([MKPAIR, d, str(deg), str(gain), str(bias)], capture_output=True, text=True, check=True)
    return [float(v) for v in out.stdout.split()]


@test
def align_pan_and_overlay():
    with tempfile.TemporaryDirectory() as d:
        truth = make_pair(d, 6)
        ov = os.path.join(d, "overlay.pgm")
        r = run(["align", os.path.join(d, "A.pgm"), os.path.join(d, "B.pgm"), "--overlay", ov])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert corner_error(j["H"], truth) < 0.05, corner_error(j["H"], truth)
        q = j["quality"]
        assert q["points"] > 1000 and 0.5 < q["overlap"] <= 1 and q["corner_sigma"] < 0.05
        with open(ov, "rb") as f:
            head = f.read(15)
        assert head.startswith(b"P5\n640 480\n255\n")
        assert os.path.getsize(ov) == 15 + 640 * 480


@test
def align_gain_change_and_guess():
    with tempfile.TemporaryDirectory() as d:
        truth = make_pair(d, 4, 1.2, -10)
        r = run(["align", os.path.join(d, "A.pgm"), os.path.join(d, "B.pgm")])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert corner_error(j["H"], truth) < 0.08
        assert abs(j["quality"]["gain"] - 1.2) < 0.05
        guess = ",".join("%.9g" % v for v in truth)
        r = run(["align", "--initial", guess, "--search", "0", os.path.join(d, "A.pgm"), os.path.join(d, "B.pgm")])
        assert r.returncode == 0, r.stderr
        assert corner_error(json.loads(r.stdout)["H"], truth) < 0.08


@test
def align_errors():
    with tempfile.TemporaryDirectory() as d:
        a, b = os.path.join(d, "A.pgm"), os.path.join(d, "B.pgm")
        make_pair(d, 3)
        small, blank, junk = (os.path.join(d, n) for n in ("small.pgm", "blank.pgm", "junk.pgm"))
        with open(small, "wb") as f:
            f.write(b"P5\n64 48\n255\n" + bytes(64 * 48))
        with open(blank, "wb") as f:
            f.write(b"P5\n640 480\n255\n" + bytes([128]) * (640 * 480))
        with open(junk, "wb") as f:
            f.write(b"P5\n640 480\n255\n" + bytes(100))
        fails(["align", a, small], "", "is 640x480 but")
        fails(["align", blank, blank], "", "no texture")
        fails(["align", a, junk], "", "junk.pgm: PGM data truncated")
        fails(["align", a, os.path.join(d, "missing.pgm")], "", "missing.pgm: cannot open")
        fails(["align", a], "", "expected exactly two images", 2)
        fails(["align", "--initial", "1,2,3", a, b], "", "--initial", 2)
        fails(["align", "--levels", "0", a, b], "", "--levels", 2)


def check_seq(j, tol_f, tol_pp):
    t = j["truth"]
    for k in ("fx", "fy"):
        assert abs(j[k] - t[k]) <= tol_f * t[k], (k, j[k], t[k])
    for k in ("cx", "cy"):
        assert abs(j[k] - t[k]) <= tol_pp, (k, j[k], t[k])


@test
def frames_bundled_sequences():
    # end to end: rendered photographs -> direct alignment -> K
    r = run(["frames", os.path.join(DATA, "seq_astronaut")])
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    check_seq(j, 0.005, 1.0)
    assert len(j["homographies"]) == 3 and j["reference"] == "ref.pgm"
    for h in j["homographies"]:
        assert h["quality"]["corner_sigma"] < 0.1 and h["rotation_error"] < 0.01
    r = run(["frames", os.path.join(DATA, "seq_coffee")])
    assert r.returncode == 0, r.stderr
    check_seq(json.loads(r.stdout), 0.015, 2.0)
    # square pixels (true for this camera) tighten it
    r = run(["frames", "--square", os.path.join(DATA, "seq_coffee")])
    assert r.returncode == 0, r.stderr
    check_seq(json.loads(r.stdout), 0.01, 2.0)


def project(cam, k1, k2, r, d):
    """Pixel of ray d in a camera rotated by r, through OpenCV's radial model."""
    x = [sum(r[i][j] * d[j] for j in range(3)) for i in range(3)]
    px, py = x[0] / x[2], x[1] / x[2]
    r2 = px * px + py * py
    g = 1 + k1 * r2 + k2 * r2 * r2
    fx, fy, sk, cx, cy = cam
    return fx * px * g + sk * py * g + cx, fy * py * g + cy


@test
def solve_robust_excludes_a_bad_homography():
    # four rotations of CAM and one that is none: the robust default keeps
    # the four and names the fifth; --strict fails on it
    hs = [homog(CAM, (0.03, 1, 0.02), 10), homog(CAM, (1, 0.02, -0.03), 8), homog(CAM, (0.2, 1, 0.1), 12),
          homog(CAM, (1, 0.2, 0.1), 9)]
    bad = [row[:] for row in homog(CAM, (0.1, 1, 0), 7)]
    bad[0][0] *= 1.3
    text = "".join(line(h) + "\n" for h in hs[:2] + [bad] + hs[2:])
    r = run(["solve", "--size", "800x466", "-"], text)
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert j["excluded"] == [2] and j["homographies"][2]["used"] is False
    assert "not a rotation" in j["homographies"][2]["reason"] and j["homographies"][0]["used"] is True
    assert abs(j["fx"] - CAM[0]) < 1e-4 * CAM[0]
    fails(["solve", "--strict", "--size", "800x466", "-"], text, "homography 3: not a rotation")


@test
def solve_matches():
    # matches of a known camera (pan, tilt, roll-ish axes, 1 px noise, a few
    # mismatches): the refined K and its sigma; with a lens, k1 k2 too
    import random
    from geom import rot
    rnd = random.Random(4)
    cam, w, h = (760.0, 752.0, 0.0, 371.0, 296.0), 752, 582
    rots = [rot((0.05, 1, 0.03), 9), rot((1, 0.04, -0.05), 7), rot((0.1, -1, 0.08), 6)]
    for k1, k2, dist in ((0, 0, "none"), (-0.2, 0.05, "k1k2")):
        lines = ["# frame x0 y0 xi yi"]
        for f, r in enumerate(rots, 1):
            for k in range(100):
                u, v = rnd.uniform(0, w - 1), rnd.uniform(0, h - 1)
                d = [(u - cam[3]) / cam[0], (v - cam[4]) / cam[1], 1]
                x0 = project(cam, k1, k2, rot((0, 1, 0), 0), d)
                xi = project(cam, k1, k2, r, d)
                if not (0 <= xi[0] < w and 0 <= xi[1] < h and 0 <= x0[0] < w and 0 <= x0[1] < h):
                    continue
                n = [rnd.gauss(0, 1) for _ in range(4)]
                if k % 25 == 0:
                    n[2] += 40  # a mismatch
                lines.append("%d %.6f %.6f %.6f %.6f" % (f, x0[0] + n[0], x0[1] + n[1], xi[0] + n[2], xi[1] + n[3]))
        r = run(["solve", "--matches", "--size", "%dx%d" % (w, h), "--zero-skew", "--distortion", dist],
                "\n".join(lines) + "\n")
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        for key, t in (("fx", cam[0]), ("fy", cam[1]), ("cx", cam[3]), ("cy", cam[4])):
            assert abs(j[key] - t) < 4 * j["sigma"][key] + 0.5, (dist, key, j[key], t, j["sigma"])
        assert j["skew"] == 0 and 0.8 < j["rms_px"] < 1.2 and j["inliers"] < j["matches"]
        assert abs(j["distortion"][0] - k1) < 0.02 and len(j["frames"]) == 3
    fails(["solve", "--matches", "--size", "752x582"], "1 10 20 30\n", "<stdin>:1: expected: FRAME X0 Y0 XI YI")
    fails(["solve", "--matches", "--size", "752x582"], "1 10 20 30 40 junk\n", "<stdin>:1: expected")
    fails(["solve", "--matches", "--size", "752x582"], "# c\n0 10 20 30 40\n", "<stdin>:2: expected")
    fails(["solve", "--matches", "--size", "752x582"], "1 10 nan 30 40\n", "<stdin>:1: expected")
    fails(["solve", "--matches", "--size", "752x582"], "1 10 20 30 40\n", "frame 1: a homography from 1 matches")
    fails(["solve", "--matches"], "1 10 20 30 40\n", "needs the image size", 2)
    fails(["solve", "--distortion", "k1"], "", "--distortion needs --matches", 2)


@test
def solve_matches_few_per_frame():
    # the seed's section 5.1 set-up (752x582, a realistic K with skew, a pan
    # and a tilt about axes up to 3 degrees off, 25-60 % of the field of
    # view) with 8 matches a frame: below RANSAC's 12 the homography is one
    # DLT over all of them ("fit": "dlt"); exact matches give K, noisy ones
    # a K near it
    import random
    from geom import rot
    rnd = random.Random(51)
    w, h = 752, 582

    def matches(cam, n, sigma, counts=None):
        fx, fy, sk, cx, cy = cam
        fov = (2 * math.atan(w / (2 * fx)), 2 * math.atan(h / (2 * fy)))
        lines = []
        for f, pan in ((1, True), (2, False)):
            off = [math.radians(3) * rnd.uniform(-1, 1) for _ in range(2)]
            axis = (off[0], 1, off[1]) if pan else (1, off[0], off[1])
            ang = math.degrees(fov[0 if pan else 1]) * rnd.uniform(0.25, 0.6) * rnd.choice((-1, 1))
            r, k = rot(axis, ang), 0
            while k < (counts[f - 1] if counts else n):
                u, v = rnd.uniform(0, w - 1), rnd.uniform(0, h - 1)
                y = (v - cy) / fy
                xi = project(cam, 0, 0, r, ((u - cx - sk * y) / fx, y, 1))
                if not (0 <= xi[0] <= w - 1 and 0 <= xi[1] <= h - 1):
                    continue
                e = [rnd.gauss(0, sigma) for _ in range(4)]
                lines.append("%d %.9f %.9f %.9f %.9f" % (f, u + e[0], v + e[1], xi[0] + e[2], xi[1] + e[3]))
                k += 1
        return "\n".join(lines) + "\n"

    def solve(text):
        r = run(["solve", "--matches", "--size", "%dx%d" % (w, h), "--distortion", "none"], text)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    for trial in range(3):
        f0 = rnd.uniform(600, 1200)
        cam = (f0, f0 * rnd.uniform(0.95, 1.05), rnd.uniform(-1, 1), (w - 1) / 2 + rnd.uniform(-20, 20),
               (h - 1) / 2 + rnd.uniform(-20, 20))
        j = solve(matches(cam, 8, 0))
        assert [fr["fit"] for fr in j["frames"]] == ["dlt", "dlt"] and j["matches"] == 16, j["frames"]
        for key, t in (("fx", cam[0]), ("fy", cam[1]), ("cx", cam[3]), ("cy", cam[4])):
            assert abs(j[key] - t) < 1e-4 * cam[0], ("exact", trial, key, j[key], t)
        j = solve(matches(cam, 8, 0.5))
        # 8 matches of 0.5 px: a few per cent either way (the ML limit's
        # spread); held to 3 of its own sigma, which must itself be small
        sig = j["sigma"]["fx"]
        assert sig < 0.08 * cam[0] and abs(j["fx"] - cam[0]) < 3 * sig, ("sigma 0.5", trial, j["fx"], cam[0], sig)
    # 4 (exactly determined) and 12 (RANSAC) in one set: each frame's fit named
    j = solve(matches(cam, 0, 0, counts=(4, 12)))
    assert [fr["fit"] for fr in j["frames"]] == ["dlt", "ransac"], j["frames"]
    assert abs(j["fx"] / cam[0] - 1) < 1e-4, (j["fx"], cam[0])
    # 4 points, 3 on a line: no homography, and the CLI says which frame
    fails(["solve", "--matches", "--size", "752x582"],
          "1 100 100 110 101\n1 200 150 210 151\n1 300 200 310 201\n1 500 60 510 61\n",
          "frame 1: a homography from 4 matches: ")


@test
def frames_distorted_sequences():
    # a webcam-like lens rendered by ptcal-render: K within 0.5 %, the
    # radial displacement within 0.5 px over the image
    render = os.path.join(os.path.dirname(PTCAL), "ptcal-render")
    with tempfile.TemporaryDirectory() as t:
        for k1, k2, f in ((-0.25, 0.08, 520), (-0.1, 0.03, 600)):
            d = os.path.join(t, "seq%g" % k1)
            p = subprocess.run([render, "--texture", os.path.join(DATA, "textures", "astronaut.pgm"), "--out", d,
                                "--size", "640x480", "--K", "%g,%g,0,322,236" % (f, f - 2), "--dist", "%g,%g" % (k1, k2),
                                "--noise", "1", "--seed", "5", "--pose", "0,0", "--pose", "10,0",
                                "--photometric", "1.04,-2", "--pose", "0,8", "--pose", "-10,0", "--pose", "0,-8"],
                               capture_output=True, text=True)
            assert p.returncode == 0, p.stderr
            r = run(["frames", d])
            assert r.returncode == 0, r.stderr
            j = json.loads(r.stdout)
            assert abs(j["fx"] / f - 1) < 0.005 and abs(j["fy"] / (f - 2) - 1) < 0.005, j
            # radial displacement f r (k1 r^2 + k2 r^4) over the half-diagonal
            worst = 0
            for i in range(51):
                rr = (400.0 / f) * i / 50
                disp = lambda a, b: f * rr * (a * rr ** 2 + b * rr ** 4)
                worst = max(worst, abs(disp(*j["distortion"][:2]) - disp(k1, k2)))
            assert worst < 0.5, (k1, worst, j["distortion"])
            assert j["rms_px"] < 0.2 and j["truth"]["distortion"][0] == k1
            # the report is well-formed SVG with the residuals, the curve, K +- sigma
            if k1 == -0.25:
                import xml.etree.ElementTree as ET
                svg = os.path.join(t, "report.svg")
                r = run(["frames", "--report", svg, d])
                assert r.returncode == 0, r.stderr
                root = ET.parse(svg).getroot()
                ns = "{http://www.w3.org/2000/svg}"
                assert root.tag == ns + "svg"
                assert len(root.findall(".//" + ns + "line")) > 100 and root.findall(".//" + ns + "polyline")
                txt = " ".join(e.text or "" for e in root.iter(ns + "text"))
                assert "fx = " in txt and "RMS reprojection error" in txt and "k1 = " in txt
            # switched off, the lens shows in the error and the focal length
            r = run(["frames", "--distortion", "none", d])
            assert r.returncode == 0, r.stderr
            assert json.loads(r.stdout)["rms_px"] > 2 * j["rms_px"]


@test
def frames_leave_out_and_chain():
    # a blank frame among good ones is left out and reported; --strict
    # fails on it.  A panorama whose far frames do not overlap the reference
    # enough is calibrated through the chain of neighbours.
    render = os.path.join(os.path.dirname(PTCAL), "ptcal-render")
    d = os.path.join(DATA, "seq_astronaut")
    with tempfile.TemporaryDirectory() as t:
        blank = os.path.join(t, "blank.pgm")
        with open(blank, "wb") as f:
            f.write(b"P5\n320 240\n255\n" + bytes([90]) * (320 * 240))
        files = [os.path.join(d, n) for n in ("ref.pgm", "frame01.pgm", "frame02.pgm")] + [blank] + \
            [os.path.join(d, "frame03.pgm")]
        r = run(["frames"] + files)
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        hs = {h["frame"]: h for h in j["homographies"]}
        assert hs["blank.pgm"]["used"] is False and hs["blank.pgm"]["reason"] == "no texture"
        assert all(hs[n]["used"] for n in ("frame01.pgm", "frame02.pgm", "frame03.pgm"))
        assert j["frames_used"] == 4 and abs(j["fx"] - 290) < 2
        fails(["frames", "--strict"] + files, "", "frame blank.pgm: aligning to ref.pgm: no texture")
        p = os.path.join(t, "pano")
        r2 = subprocess.run([render, "--texture", os.path.join(DATA, "textures", "astronaut.pgm"), "--out", p,
                             "--size", "320x240", "--K", "300,300,0,160,120", "--tex-scale", "0.45", "--noise", "1",
                             "--pose", "0,0", "--pose", "15,0", "--pose", "30,0", "--pose", "45,0", "--pose", "60,0",
                             "--pose", "0,10"],
                            capture_output=True, text=True)
        assert r2.returncode == 0, r2.stderr
        r = run(["frames", p])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        hs = {h["frame"]: h for h in j["homographies"]}
        # through a frame that overlaps it (the spanning tree's, not the chain's)
        assert hs["frame04.pgm"]["used"] and hs["frame04.pgm"]["linked_through"] in ("frame02.pgm", "frame03.pgm"), hs
        assert abs(j["fx"] / 300 - 1) < 0.01 and abs(j["fy"] / 300 - 1) < 0.01, j


@test
def frames_handheld_and_panorama():
    # the bundled hand-held sequence (JPEG, 10-39 degrees with roll, parallax,
    # tone curves, a moving object) and the panorama (only neighbours overlap
    # the far frames): every frame used, K within 1 % of the truth, the far
    # panorama frames linked through their neighbours
    for name, chained in (("seq_handheld", ()), ("seq_panorama", ("frame02.jpg", "frame04.jpg"))):
        r = run(["frames", os.path.join(DATA, name)])
        assert r.returncode == 0, (name, r.stderr)
        j = json.loads(r.stdout)
        t = j["truth"]
        assert j["frames_used"] == len(j["homographies"]) + 1, (name, j["homographies"])
        for k in ("fx", "fy"):
            assert abs(j[k] / t[k] - 1) < 0.01, (name, k, j[k], t[k])
        for k in ("cx", "cy"):
            assert abs(j[k] - t[k]) < 3, (name, k, j[k], t[k])
        hs = {h["frame"]: h for h in j["homographies"]}
        for f in chained:  # frame02 the graph may align to the reference directly; frame04 does not overlap it
            assert hs[f]["used"] and ("linked_through" in hs[f] or f == "frame02.jpg"), (name, hs[f])
    # every hand-held pair aligns directly, each H within 0.5 px of the truth
    # over the overlap (the true H of the background at infinity)
    d = os.path.join(DATA, "seq_handheld")
    truth = {}
    for line in open(os.path.join(d, "manifest.txt")):
        w = line.split()
        if w and w[0] == "H":
            truth[w[1]] = [float(x) for x in w[2:]]
    for f, ht in truth.items():
        r = run(["align", os.path.join(d, "ref.jpg"), os.path.join(d, f)])
        assert r.returncode == 0, (f, r.stderr)
        e = overlap_median_error(ht, json.loads(r.stdout)["H"], 640, 480, 12, 9)
        assert e < 0.5, (f, e)


# A rendered hand-held sequence (host/bench/bench_handheld.py's, seed 9)
# whose frame 14 (gain 2: a third of it saturated, an S-curve) the feature
# path once aligned to the near object's plane: 5 px off the background,
# returned as success with an overlap correlation of 0.53.
HANDHELD16 = [
    "0,0,0", None,
    "1.04047,10.0211,18.0765", "0.0082162,-0.0405871,-0.00334365", "0.971377,-6.80522", "1.2142,0.056836", "0,93.0132",
    "-19.5941,-9.51106,14.2703", "0.0456267,-0.0215799,0.00742736", "1.3126,-4.14559", "0.701043,0.48673", "0,53.7122",
    "15.0953,-9.77354,5.10978", "-0.00286903,0.0273277,-0.0234827", "1.33231,-2.51512", "0.763597,0.33025", "1,37.2944",
    "-8.61358,22.0715,14.5054", "0.0222165,-0.0281285,0.0164943", "1.24427,3.65598", "1.27405,0.214286", "2,136.567",
    "29.0967,17.436,20.9861", "-0.0106073,-0.00203161,-0.0176833", "1.31663,-4.16043", "1.3098,0.137687", "1,71.9381",
    "9.34025,21.4453,-19.1827", "0.024686,0.0252223,0.00334889", "1.79273,-5.8845", "1.29563,0.0844937", "1,173.584",
    "-22.4761,-14.2915,28.2335", "0.0287033,0.0289917,-0.0222953", "0.834262,-8.3021", "0.835469,0.106933", "1,22.8159",
    "-18.8836,0.679419,20.9676", "0.0465231,0.0208145,-0.0143156", "1.06434,4.11918", "0.736318,0.339942", "2,66.2907",
    "-13.4113,-19.3813,10.1476", "0.00230498,0.00547374,-0.0150925", "0.993351,-7.49181", "1.03652,0.268122", "1,70.8597",
    "-10.4275,-1.46941,-17.6861", "0.0241258,-0.0111303,-0.00597634", "1.76407,-2.14059", "0.944196,0.17401", "2,86.5378",
    "-12.2506,-2.96437,25.2856", "0.00629221,0.024391,0.022357", "1.60685,4.88013", "1.26921,0.41007", "1,86.7533",
    "-1.49385,16.1811,4.29309", "-0.0182114,0.0118657,0.00412083", "0.577862,-1.15165", "0.972898,0.353326", "0,15.8639",
    "-15.0216,-0.953183,-5.72438", "0.0165347,-0.0167143,-0.0151391", "1.81969,-5.12207", "0.802945,0.139947", "0,40.5209",
    "24.0679,-8.05576,-22.4389", "-0.00848354,0.0168157,0.0192357", "1.99945,-7.12726", "1.07611,0.4406", "0,9.54534",
    "12.7205,19.6391,16.0698", "0.0437631,0.00382882,-0.0245517", "0.546579,-1.68596", "1.29311,0.118383", "0,72.9554",
]


def overlap_median_error(ht, he, w, h, nx=32, ny=24):
    """The median over an nx x ny grid of the w x h frame, where the true H
    lands inside it, of |he x - ht x|; inf when none does."""
    errs = []
    for gy in range(ny):
        for gx in range(nx):
            x, y = gx * (w - 1) / (nx - 1), gy * (h - 1) / (ny - 1)
            zt = ht[6] * x + ht[7] * y + ht[8]
            if zt <= 0:
                continue
            ut, vt = (ht[0] * x + ht[1] * y + ht[2]) / zt, (ht[3] * x + ht[4] * y + ht[5]) / zt
            if not (0 <= ut <= w - 1 and 0 <= vt <= h - 1):
                continue
            ze = he[6] * x + he[7] * y + he[8]
            ue, ve = (he[0] * x + he[1] * y + he[2]) / ze, (he[3] * x + he[4] * y + he[5]) / ze
            errs.append(((ue - ut) ** 2 + (ve - vt) ** 2) ** 0.5)
    errs.sort()
    return errs[len(errs) // 2] if errs else math.inf


def render_handheld(d, seed, near, poses, texture="astronaut.pgm"):
    """ptcal-render's hand-held sequence (the bench's settings) into d; the
    manifest's true homographies by frame name."""
    render = os.path.join(os.path.dirname(PTCAL), "ptcal-render")
    args = [render, "--texture", os.path.join(DATA, "textures", texture), "--out", d, "--size",
            "1020x768", "--K", "800,803,0,512,381", "--tex-scale", "0.6", "--jpeg", "85", "--noise", "2",
            "--vignette", "0.2", "--seed", str(seed), "--near", "2,0.3,0.25," + near, "--mover", "50"]
    args += ["--pose", poses[0]]
    for i in range(2, len(poses), 5):
        pose, centre, photo, tone, blur = poses[i:i + 5]
        args += ["--pose", pose, "--centre", centre, "--photometric", photo, "--tone", tone, "--motion-blur", blur]
    r = subprocess.run(args, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    truth = {}
    for line in open(os.path.join(d, "manifest.txt")):
        w = line.split()
        if w and w[0] == "H":
            truth[w[1]] = [float(x) for x in w[2:]]
    return truth


@test
def align_refuses_a_near_object_lock():
    # the frame is refused (or, were it aligned, right): never a wrong H
    # as success; ptcal frames calibrates the sequence within 1 %
    with tempfile.TemporaryDirectory() as t:
        d = os.path.join(t, "hh")
        truth = render_handheld(d, 9, "0.1,0.1", HANDHELD16)
        r = run(["align", os.path.join(d, "ref.jpg"), os.path.join(d, "frame14.jpg")])
        if r.returncode == 0:
            e = overlap_median_error(truth["frame14.jpg"], json.loads(r.stdout)["H"], 1020, 768)
            assert e < 1, ("a wrong H reported as success", e)
        else:
            assert r.returncode == 1 and "ptcal" in r.stderr, (r.returncode, r.stderr)
        r = run(["frames", d])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        for k in ("fx", "fy"):
            assert abs(j[k] / j["truth"][k] - 1) < 0.01, (k, j[k], j["truth"][k])


# host/bench/bench_handheld.py's first hand-held sequence (seed 20), whose
# frame 10 (a 37 % overlap that the near object mostly fills) the aligner
# once refused although it had reached the true H: its convergence check
# re-estimated the robust scale, a new cost function whose optimum the near
# object's points half inside the blocks moved by 0.9 px.
HANDHELD_SEQ0 = [
    "0,0,0", None,
    "22.9621,-13.8441,16.5411", "-0.0274793,-0.0199834,0.0186777", "0.503663,6.42457", "1.25795,0.233967", "2,50.1166",
    "-16.6057,4.77555,0.272896", "0.00534974,0.04955,0.0146331", "1.18457,9.7792", "0.850716,0.080106", "0,110.257",
    "11.035,2.01295,0.893329", "-0.0033794,0.0417168,0.00646131", "1.01976,-0.0625313", "0.87326,0.00589701", "0,124.566",
    "-10.9311,9.36693,-29.7759", "0.0330048,-0.0345539,-0.01162", "1.69427,0.195816", "1.29301,0.319859", "0,133.519",
    "-12.3214,-2.60652,0.466334", "0.0371339,-0.0138736,0.0049092", "0.542804,-2.24736", "0.926125,0.0750999", "0,68.3003",
    "-33.2359,-16.8718,6.30338", "0.0137997,0.017645,-0.0174606", "0.920588,-5.20872", "0.981749,0.048352", "2,174.209",
    "-7.76454,-11.6019,-11.9748", "0.0374077,0.0162215,-0.0184192", "1.61345,8.89896", "1.33274,0.28486", "0,34.6434",
    "-35.8105,-9.77367,-19.1669", "0.0384057,0.0141572,0.00348471", "0.842399,-1.78089", "0.867642,0.0190286", "0,157.719",
    "-22.9635,-5.66869,-10.6702", "0.0251325,-0.0474803,-0.00639074", "0.521486,-7.54216", "1.377,0.32888", "1,94.2732",
    "-20.1899,24.0223,5.41746", "0.0183684,-0.0144586,0.000954924", "1.44442,8.18359", "0.805744,0.46671", "0,0.932196",
    "12.0972,-24.2087,-21.7942", "-0.00810963,0.0315256,-0.0242864", "1.19493,5.86047", "1.0591,0.362925", "0,35.7338",
    "8.96664,15.0976,-9.23631", "0.0448124,0.00733327,-0.0079966", "0.728524,9.04079", "1.01113,0.490197", "0,92.7941",
    "20.4067,-12.4121,14.566", "0.00806529,-0.00733505,0.0189094", "0.88472,8.45519", "0.748101,0.214998", "0,171.169",
    "6.04563,-13.1636,10.5883", "0.0217086,0.0129622,0.023578", "0.792984,-2.03449", "0.842038,0.025352", "1,38.3235",
    "20.1077,-25.2884,-23.2557", "0.0103779,-0.00208035,0.00473424", "1.24708,-3.86681", "1.37295,0.23292", "0,114.341",
]


# The bench's second hand-held sequence (seed 21, the coffee texture),
# whose frame 15 (40 % overlap, 40 deg, gain 1.36 through an S-curve) was
# refused: RANSAC's consensus (18 of 35 matches) mixed the near object with
# the background, and the fit from it went to the near object.  Matched
# again under that H, through a rotation, the fit reaches the background.
HANDHELD_SEQ1 = [
    "0,0,0", None,
    "1.96729,-17.807,18.9133", "0.0229989,-0.0386795,0.0206677", "1.52,7.55383", "1.06631,0.457818", "1,8.3974",
    "10.8208,1.1055,-14.8339", "-0.025143,-0.0312497,0.00335279", "0.527766,1.80776", "0.816208,0.338937", "0,55.9026",
    "-37.0454,-7.29183,18.6952", "0.0158026,0.0110751,-0.0154374", "1.10864,-9.20627", "1.26117,0.480035", "0,153.722",
    "-6.0913,7.8235,-10.9198", "-0.0387283,0.0126612,0.0148729", "0.772412,7.25618", "1.25799,0.064569", "2,158.872",
    "-14.2446,-5.68438,8.325", "0.0109334,-0.0403754,0.00805957", "1.20073,6.47771", "1.26246,0.163584", "2,129.969",
    "28.1729,-17.9528,-20.3093", "-0.0473298,0.0150807,-0.0142662", "1.09234,8.89609", "0.965524,0.126387", "2,118.304",
    "-9.53334,7.10937,-21.9767", "0.0162446,0.0330553,-0.00615731", "0.837086,0.790433", "0.85054,0.123705", "0,59.3734",
    "20.6775,9.30243,15.1639", "0.00790546,-0.0200306,-0.0211227", "1.44029,-7.37842", "0.793245,0.0653421", "1,163.151",
    "-6.27398,13.5629,19.9677", "0.0119923,-0.0312857,-0.00325933", "1.70272,-2.49252", "1.19762,0.0484039", "0,130.918",
    "15.258,-23.6738,10.4521", "-0.0129267,-0.0435788,0.000938812", "1.42891,-6.18324", "0.886366,0.26806", "0,161.386",
    "5.52752,10.0915,17.9722", "0.0144522,0.0220973,0.0248386", "1.83828,6.8605", "1.24398,0.19751", "1,115.421",
    "0.926101,-12.4046,15.4614", "0.0221295,-0.0055201,-0.00609098", "0.894741,-9.33322", "1.29102,0.271185", "0,98.6452",
    "-23.2692,17.1622,19.8384", "0.0419463,-0.0112568,-0.0181092", "1.4347,9.85898", "0.803592,0.356338", "0,148.558",
    "26.8685,21.062,-24.4914", "0.0487872,-0.0383244,-0.0161596", "1.1095,-1.07454", "1.22527,0.0952786", "0,39.0951",
    "30.1343,10.9038,-1.59584", "-0.0467442,-0.0186189,-0.00938847", "1.35613,-0.89965", "0.739742,0.497681", "2,159.966",
]


@test
def align_beside_a_near_object():
    with tempfile.TemporaryDirectory() as t:
        for seq, seed, near, tex, frame, tol in (
                (HANDHELD_SEQ0, 20, "-0.189666,-0.262881", "astronaut.pgm", "frame10.jpg", 0.3),
                (HANDHELD_SEQ1, 21, "0.249794,-0.152055", "coffee.pgm", "frame15.jpg", 0.6)):
            d = os.path.join(t, "hh%d" % seed)
            truth = render_handheld(d, seed, near, seq, tex)
            r = run(["align", os.path.join(d, "ref.jpg"), os.path.join(d, frame)])
            assert r.returncode == 0, (seed, r.stderr)
            e = overlap_median_error(truth[frame], json.loads(r.stdout)["H"], 1020, 768)
            assert e < tol, (seed, e)


@test
def strict_parsers_and_bounded_reads():
    # reliability: a config file's over-long value or line, a third token and
    # a NUL are errors that name the line (nothing cut or split silently); a
    # manifest's long comment never becomes a setting, non-finite numbers are
    # refused; FIFOs and devices are refused before any read; stdout on a
    # full disk is an error; out-of-range numbers are refused before a cast
    rig = SIM_RIG
    with tempfile.TemporaryDirectory() as t:
        cfg = os.path.join(t, "rig.conf")
        out = os.path.join(t, "calib.yaml")
        for body, needle in (("out " + "/".join(["d" * 50] * 6) + "/calib.yaml\n", "rig.conf:1: value longer than 255 bytes"),
                             ("# " + "x" * 1100 + " out /tmp/evil\n", "rig.conf:1: line longer than 1023 bytes"),
                             ("settle 0\nout a.yaml b.yaml\n", "rig.conf:2: expected 'key value', found more"),
                             ("settle 0\x00 out /tmp/evil\n", "rig.conf:1: a NUL byte"),
                             ("settle nan\n", "rig.conf:1:"), ("deadline 1e300\n", "rig.conf:1:"),
                             ("frames 2.5\n", "rig.conf:1:")):
            with open(cfg, "w") as f:
                f.write(body)
            fails(rig + ["--config", cfg, "--out", out], "", needle, 2)
            assert not os.path.exists(out)
        os.mkdir(os.path.join(t, "adir"))
        fails(rig + ["--config", os.path.join(t, "adir"), "--out", out], "", "not a regular file", 2)
        for v in ("nan", "inf", "1e300", "-1", "20000"):
            fails(rig + ["--settle", v, "--out", out], "", "--settle", 2)
        # a manifest whose long comment would have split into a K line
        d = os.path.join(DATA, "seq_astronaut")
        seq = os.path.join(t, "seq")
        shutil.copytree(d, seq)
        m = open(os.path.join(seq, "manifest.txt")).read()
        with open(os.path.join(seq, "manifest.txt"), "w") as f:
            f.write("# " + "y" * 1030 + "\n" + m)
        fails(["frames", seq], "", "manifest.txt:1: line longer than 1023 bytes")
        with open(os.path.join(seq, "manifest.txt"), "w") as f:
            f.write(m.replace("K 290 295 0.5 163 117", "K nan inf 0 163 117"))
        fails(["frames", seq], "", "expected: K fx fy skew cx cy (finite)")
        with open(os.path.join(seq, "manifest.txt"), "w") as f:
            f.write(m.replace("frame frame01.pgm pan 9 tilt 0", "frame frame01.pgm pan 9 tilt 0 junk"))
        fails(["frames", seq], "", "manifest.txt:")
        # FIFOs and devices are refused at once, never read
        fifo = os.path.join(t, "fifo.pgm")
        os.mkfifo(fifo)
        ref = os.path.join(d, "ref.pgm")
        fails(["align", fifo, ref], "", "not a regular file")
        fails(["align", "/dev/zero", ref], "", "not a regular file")
        # trailing junk and empty numbers are refused, not half-read
        seed = os.path.join(DATA, "seed_exact_752x582.txt")
        fails(["solve", "--size", "640x480junk", seed], "", "--size", 2)
        fails(["solve", "--pp", "1,2junk", seed], "", "--pp", 2)
        fails(["solve", "--min-angle", "", seed], "", "--min-angle", 2)
        for spec in ("maestro:/dev/null:0junk", "maestro:/dev/null:0:-5", "maestro:/dev/null:0:inf",
                     "pca9685:/dev/null:0x40:1x"):
            fails(["rig", "--camera", "harness:/nonexistent", "--pan", spec, "--tilt", "maestro:/dev/null:1",
                   "--out", out], "", "unsupported axis", 2)
        # untrusted bytes in a message are escaped: a name cannot drive the terminal
        r = run(["align", "\x1b[2Jevil\x07", ref])
        assert r.returncode == 1 and "\x1b" not in r.stderr and "\x07" not in r.stderr, repr(r.stderr)
        assert "\\x1b[2Jevil\\x07" in r.stderr, repr(r.stderr)
        # stdout on a full disk: exit 1, said on stderr
        with open("/dev/full", "w") as full:
            r = subprocess.run([PTCAL, "align", ref, os.path.join(d, "frame01.pgm")], stdout=full,
                               stderr=subprocess.PIPE, text=True)
        assert r.returncode == 1 and "writing the output" in r.stderr, (r.returncode, r.stderr)


@test
def rig_method():
    # ptcal rig --method: the linear start the plan uses (the known-axis
    # methods take pan as the camera's y axis); the JSON says which
    with tempfile.TemporaryDirectory() as t:
        out = os.path.join(t, "calib.yaml")
        for m in ("hartley", "alg2", "formula", "alg1"):
            r = run(SIM_RIG + ["--track", "0", "--distortion", "none", "--method", m, "--out", out])
            assert r.returncode == 0, (m, r.stderr)
            j = json.loads(r.stdout)
            assert j["method"] == m and abs(j["fx"] / 300 - 1) < 0.01 and abs(j["fy"] / 305 - 1) < 0.01, (m, j)
        fails(["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--method", "bogus", "--out", out], "",
              "bad value for --method", 2)
        # the files are written before the JSON: a failing write prints no
        # "pass": true, only the error
        fails(SIM_RIG + ["--out", os.path.join(t, "missing", "c.yaml")], "", "cannot write", 1)


@test
def json_common_fields():
    # solve, frames and rig print the same core fields, K as a 3x3 row list
    common = {"fx", "fy", "skew", "cx", "cy", "K", "method", "width", "height", "rms_rotation_error"}
    with tempfile.TemporaryDirectory() as t:
        outs = [run(["solve", "--size", "752x582", os.path.join(DATA, "seed_exact_752x582.txt")]),
                run(["frames", os.path.join(DATA, "seq_astronaut")]),
                run(SIM_RIG + ["--out", os.path.join(t, "c.yaml")])]
        for r in outs:
            assert r.returncode == 0, r.stderr
            j = json.loads(r.stdout)
            assert common <= set(j), sorted(common - set(j))
            assert len(j["K"]) == 3 and all(len(row) == 3 for row in j["K"]) and j["K"][2] == [0, 0, 1]
            assert j["K"][0][0] == j["fx"] and j["width"] > 0 and j["rms_rotation_error"] >= 0
        j = json.loads(run(["solve", os.path.join(DATA, "seed_exact_752x582.txt")]).stdout)
        assert j["width"] is None and j["height"] is None


def jpeg_with_orientation(data, orient):
    """The JPEG bytes with an EXIF APP1 segment giving the orientation."""
    import struct
    tiff = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 1) + \
        struct.pack("<HHIHH", 0x0112, 3, 1, orient, 0) + struct.pack("<I", 0)
    app1 = b"Exif\x00\x00" + tiff
    return data[:2] + b"\xff\xe1" + struct.pack(">H", len(app1) + 2) + app1 + data[2:]


@test
def frames_png_and_jpeg():
    # the images people have: colour PNG, 16-bit PNG and JPEG frames give the
    # K the PGMs give; a JPEG stored rotated (EXIF orientation 6) is refused
    import cv2
    import numpy as np
    d = os.path.join(DATA, "seq_astronaut")
    names = ("ref", "frame01", "frame02", "frame03")
    with tempfile.TemporaryDirectory() as t:
        files = []
        for k, n in enumerate(names):
            g = cv2.imread(os.path.join(d, n + ".pgm"), cv2.IMREAD_GRAYSCALE)
            if k == 0:
                path = os.path.join(t, n + ".png")
                cv2.imwrite(path, cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))
            elif k == 1:
                path = os.path.join(t, n + ".png")
                cv2.imwrite(path, g.astype(np.uint16) * 257)
            else:
                path = os.path.join(t, n + ".jpg")
                cv2.imwrite(path, cv2.cvtColor(g, cv2.COLOR_GRAY2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
            files.append(path)
        r = run(["frames"] + files)
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert abs(j["fx"] - 290) < 3 and abs(j["fy"] - 295) < 3 and abs(j["cx"] - 163) < 2, j
        rot = os.path.join(t, "rotated.jpg")
        with open(rot, "wb") as f:
            f.write(jpeg_with_orientation(open(files[2], "rb").read(), 6))
        fails(["frames", files[0], files[1], rot], "", "EXIF orientation 6")
        upright = os.path.join(t, "upright.jpg")
        with open(upright, "wb") as f:
            f.write(jpeg_with_orientation(open(files[2], "rb").read(), 1))
        r = run(["align", files[0], upright])
        assert r.returncode == 0, r.stderr
        with open(os.path.join(t, "cut.png"), "wb") as f:
            f.write(open(files[0], "rb").read()[:200])
        fails(["align", files[0], os.path.join(t, "cut.png")], "", "PNG")
        # a JPEG cut short: libjpeg would fill the rest with grey and go on;
        # here it is corrupt, not a frame
        data = open(files[2], "rb").read()
        with open(os.path.join(t, "cut.jpg"), "wb") as f:
            f.write(data[:len(data) // 2])
        fails(["align", files[0], os.path.join(t, "cut.jpg")], "", "corrupt JPEG: Premature end of JPEG file")
        # an EXIF IFD offset near 2^32 (wraps a 32-bit bound check)
        bad = jpeg_with_orientation(data, 1)
        k = bad.index(b"Exif\0\0") + 6
        le = bad[k:k + 1] == b"I"
        bad = bad[:k + 4] + ((0xFFFFFFFF).to_bytes(4, "little" if le else "big")) + bad[k + 8:]
        with open(os.path.join(t, "ifd.jpg"), "wb") as f:
            f.write(bad)
        r = run(["align", files[0], os.path.join(t, "ifd.jpg")])
        assert r.returncode == 0, r.stderr


@test
def frames_file_list_and_guess():
    d = os.path.join(DATA, "seq_astronaut")
    files = [os.path.join(d, n) for n in ("ref.pgm", "frame01.pgm", "frame02.pgm", "frame03.pgm")]
    r = run(["frames"] + files)
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert "truth" not in j
    assert abs(j["fx"] - 290) < 2 and abs(j["cy"] - 117) < 1.5
    r = run(["frames", "--nominal-f", "320", d])
    assert r.returncode == 0, r.stderr
    check_seq(json.loads(r.stdout), 0.005, 1.0)


@test
def frames_errors():
    d = os.path.join(DATA, "seq_astronaut")
    with tempfile.TemporaryDirectory() as t:
        blank = os.path.join(t, "blank.pgm")
        with open(blank, "wb") as f:
            f.write(b"P5\n320 240\n255\n" + bytes([90]) * (320 * 240))
        fails(["frames", "--strict", os.path.join(d, "ref.pgm"), blank], "",
              "frame blank.pgm: aligning to ref.pgm: no texture")
        fails(["frames", os.path.join(d, "ref.pgm"), blank], "", "no frame could be linked to ref.pgm (frame blank.pgm: no texture)")
        fails(["frames", os.path.join(d, "ref.pgm"), os.path.join(t, "nope.pgm")], "", "frame nope.pgm: cannot open")
        with open(os.path.join(t, "manifest.txt"), "w") as f:
            f.write("ptcal-sequence 1\nframe ref.pgm\n")
        fails(["frames", t], "", "needs a reference and at least one more frame")
        with open(os.path.join(t, "manifest.txt"), "w") as f:
            f.write("hello\n")
        fails(["frames", t], "", "not a ptcal sequence manifest")
        fails(["frames", os.path.join(d, "ref.pgm")], "", "expected a sequence directory", 2)


def read_opencv_yaml(path):
    import cv2  # Debian's python3-opencv
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    k = fs.getNode("camera_matrix").mat()
    d = fs.getNode("distortion_coefficients").mat()
    w, h = int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real())
    fs.release()
    return k, d, w, h


@test
def rig_sim_writes_opencv_and_ros_yaml():
    with tempfile.TemporaryDirectory() as t:
        out, ros = os.path.join(t, "calib.yaml"), os.path.join(t, "camera_info.yaml")
        old = os.umask(0o022)  # the usual umask: readable by the camera node's user
        try:
            r = run(["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", out, "--ros", ros,
                     "--settle", "0", "--quiet"])
        finally:
            os.umask(old)
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert j["pass"] is True
        for f in (out, ros):
            assert os.stat(f).st_mode & 0o777 == 0o644, oct(os.stat(f).st_mode)
        # the simulated rig's truth: K (300, 305, 0.3, 165, 118), servo gains 1.07 / 0.95
        assert abs(j["pan_gain"] - 1.07) < 0.01 and abs(j["tilt_gain"] - 0.95) < 0.01
        k, d, w, h = read_opencv_yaml(out)
        # no lens distortion: the estimate is near zero (k1, k2 within 0.01)
        assert (w, h) == (320, 240) and d.shape == (1, 5) and abs(d).max() < 0.01 and not d[0][2:].any()
        assert abs(k[0][0] - 300) < 1.5 and abs(k[1][1] - 305) < 1.5
        assert abs(k[0][2] - 165) < 1 and abs(k[1][2] - 118) < 1 and k[2][2] == 1
        # the file holds what was printed
        assert abs(k[0][0] - j["fx"]) < 1e-4 and abs(k[1][2] - j["cy"]) < 1e-4
        import yaml
        info = yaml.safe_load(open(ros))
        assert info["image_width"] == 320 and info["distortion_model"] == "plumb_bob"
        assert abs(info["camera_matrix"]["data"][0] - j["fx"]) < 1e-4
        assert len(info["projection_matrix"]["data"]) == 12
        assert not [n for n in os.listdir(t) if ".tmp." in n]
        # zero skew by default in what is written; --free-skew estimates the
        # simulated 0.3, and --zero-skew (later wins) sets it back to 0
        assert k[0][1] == 0 and j["skew"] == 0
        free = json.loads(run(SIM_RIG + ["--out", out, "--free-skew"]).stdout)
        assert free["skew"] != 0 and abs(free["skew"] - 0.3) < 1.0, free["skew"]
        k2 = read_opencv_yaml(out)[0]
        assert abs(k2[0][1] - free["skew"]) < 1e-4
        again = json.loads(run(SIM_RIG + ["--out", out, "--free-skew", "--zero-skew"]).stdout)
        assert again["skew"] == 0 and read_opencv_yaml(out)[0][0][1] == 0


@test
def atomic_write_rules():
    # a symlinked --out writes its target and stays a link; a dangling one is
    # an error; a 250-byte name is written; the temporaries a dead process
    # left are removed, a live one's are not
    with tempfile.TemporaryDirectory() as t:
        real = os.path.join(t, "real")
        os.mkdir(real)
        target = os.path.join(real, "calib.yaml")
        open(target, "w").write("old\n")
        link = os.path.join(t, "calib.yaml")
        os.symlink(target, link)
        r = run(SIM_RIG + ["--out", link])
        assert r.returncode == 0, r.stderr
        assert os.path.islink(link) and os.readlink(link) == target
        assert open(target).read().startswith("%YAML:1.0")
        assert sorted(os.listdir(real)) == ["calib.yaml"] and sorted(os.listdir(t)) == ["calib.yaml", "real"]
        dangling = os.path.join(t, "dangling.yaml")
        os.symlink(os.path.join(t, "nowhere", "x.yaml"), dangling)
        fails(SIM_RIG + ["--out", dangling], "", "cannot write %s" % dangling)
        assert not os.path.exists(os.path.join(t, "nowhere"))
        longname = os.path.join(t, "c" * 245 + ".yaml")
        r = run(SIM_RIG + ["--out", longname])
        assert r.returncode == 0, r.stderr
        assert open(longname).read().startswith("%YAML:1.0")
        dead = os.path.join(real, ".ptcal-tmp-4194400-0badf00d")  # above any pid_max
        alive = os.path.join(real, ".ptcal-tmp-%d-0badf00d" % os.getpid())
        for f in (dead, alive):
            open(f, "w").write("half a file")
        r = run(SIM_RIG + ["--out", target])
        assert r.returncode == 0, r.stderr
        assert not os.path.exists(dead) and os.path.exists(alive)


@test
def rig_sim_distorting_lens():
    # a webcam-like lens: K and distortion recovered and written; without the
    # distortion model the gate fails and the previous file stays
    with tempfile.TemporaryDirectory() as t:
        out, ros = os.path.join(t, "calib.yaml"), os.path.join(t, "camera_info.yaml")
        base = ["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", out, "--ros", ros,
                "--settle", "0", "--quiet", "--sim-K", "300,305,0,165,118"]
        r = run(base + ["--sim-dist", "-0.25,0.08"])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert j["pass"] and j["refined"]
        assert abs(j["fx"] - 300) < 1.5 and abs(j["fy"] - 305) < 1.5, j
        assert abs(j["distortion"][0] + 0.25) < 0.01 and abs(j["distortion"][1] - 0.08) < 0.02, j
        assert abs(j["pan_gain"] - 1.07) < 0.01 and abs(j["tilt_gain"] - 0.95) < 0.01
        assert j["rms_px"] < 0.1 and 0 < j["sigma"]["fx"] < 1.5
        k, d, w, h = read_opencv_yaml(out)
        assert abs(d[0][0] - j["distortion"][0]) < 1e-8 and abs(d[0][1] - j["distortion"][1]) < 1e-8
        import yaml
        info = yaml.safe_load(open(ros))
        assert abs(info["distortion_coefficients"]["data"][0] - j["distortion"][0]) < 1e-8
        before = open(out).read()
        import xml.etree.ElementTree as ET
        svg = os.path.join(t, "rig.svg")
        r = run(base + ["--sim-dist", "-0.25,0.08", "--report", svg])
        assert r.returncode == 0, r.stderr
        root = ET.parse(svg).getroot()
        assert root.tag.endswith("svg") and "fx = " in ET.tostring(root, encoding="unicode")
        before = open(out).read()
        r = run(base + ["--sim-dist", "-0.1,0.03", "--distortion", "none"])
        assert r.returncode == 1 and "unmodelled-distortion" in r.stderr, (r.returncode, r.stderr)
        assert open(out).read() == before


@test
def rig_failures_leave_the_previous_file():
    with tempfile.TemporaryDirectory() as t:
        out, ros = os.path.join(t, "calib.yaml"), os.path.join(t, "camera_info.yaml")
        for p in (out, ros):
            with open(p, "w") as f:
                f.write("previous calibration\n")
        base = ["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", out, "--ros", ros,
                "--settle", "0", "--quiet"]
        for extra, needle in ((["--sim-fail", "grab:6"], "no such device"),
                              (["--sim-fail", "wait"], "timed out"),
                              (["--sim-gains", "0.5,0.95"], "failed the gate ( servo-gain)"),
                              (["--deadline", "1", "--settle", "5"], "timed out")):
            r = run(base + extra)
            assert r.returncode == 1, (extra, r.returncode, r.stderr)
            assert needle in r.stderr and "left as it was" in r.stderr, (extra, r.stderr)
            for p in (out, ros):
                assert open(p).read() == "previous calibration\n", (extra, p)
        assert sorted(os.listdir(t)) == ["calib.yaml", "camera_info.yaml"]
        fails(["rig", "--camera", "usb:0", "--pan", "maestro:/dev/null:0", "--tilt", "maestro:/dev/null:1",
               "--out", out], "", "unsupported camera", 2)
        fails(["rig", "--camera", "sim", "--pan", "maestro:/dev/null:0", "--tilt", "sim", "--out", out], "",
              "sim must be used for the camera and both axes", 2)
        # a V4L2 camera that is not there (no /dev/video* on this machine):
        # the camera is opened first (its size is known before streaming)
        fails(["rig", "--camera", "v4l2:/dev/video-none", "--pan", "maestro:/dev/null:0", "--tilt",
               "maestro:/dev/null:1", "--out", out], "", "/dev/video-none: no such device")
        # a Maestro port that is not a tty
        fails(["rig", "--camera", "harness:/nonexistent.sock", "--pan", "maestro:/dev/null:0", "--tilt",
               "maestro:/dev/null:1", "--out", out], "", "/dev/null: device error")
        fails(["rig", "--camera", "sim"], "", "are required", 2)


@test
def maestro_emulator_speaks_the_protocol():
    # the emulator the driver tests use, checked independently with pyserial
    import serial
    emu = os.path.join(HERE, "..", "host", "harness", "maestro_emu.py")
    p = subprocess.Popen(["/usr/bin/python3", emu], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        s = serial.Serial(p.stdout.readline().strip(), 9600, timeout=0.5)
        s.write(bytes([0x84, 0x00, 0x70, 0x2E]))  # set target: 1500 us on channel 0
        s.write(bytes([0x90, 0x00]))
        assert s.read(2) == bytes([0x70, 0x17])  # 6000 quarter-us, little-endian
        s.write(bytes([0x87, 0x01, 0x04, 0x00, 0x84, 0x01, 0x40, 0x3E, 0x93]))  # slow, then move ch 1
        assert s.read(1) == b"\x01"  # moving
        s.write(bytes([0xA1]))
        assert s.read(2) == b"\x00\x00"
        s.write(bytes([0x90, 0x30]))  # channel 48 does not exist: no reply, an error flag
        assert s.read(2) == b""
        s.write(bytes([0xA1]))
        assert s.read(2) == bytes([0x40, 0x00])
        s.close()
    finally:
        p.stdin.close()
        p.wait(timeout=5)


class RigEmulator:
    """host/harness/rig_emu.py: a Maestro on a pty plus a camera socket."""

    def __init__(self, tmp, *args):
        self.truth_path = os.path.join(tmp, "truth.json")
        emu = os.path.join(HERE, "..", "host", "harness", "rig_emu.py")
        tex = os.path.join(DATA, "textures", "astronaut.pgm")
        self.p = subprocess.Popen(["/usr/bin/python3", emu, "--texture", tex, "--truth", self.truth_path] + list(args),
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.pty = self.p.stdout.readline().strip()
        self.sock = self.p.stdout.readline().strip()
        self.truth = json.load(open(self.truth_path))

    def rig_args(self, out):
        return ["rig", "--camera", "harness:" + self.sock, "--pan", "maestro:%s:0" % self.pty,
                "--tilt", "maestro:%s:1" % self.pty, "--out", out, "--settle", "0", "--quiet"]

    def close(self):
        self.p.stdin.close()
        self.p.wait(timeout=10)


@test
def rig_end_to_end_serial_driver_and_rig_emulator():
    with tempfile.TemporaryDirectory() as t:
        emu = RigEmulator(t)
        try:
            out = os.path.join(t, "calib.yaml")
            r = run(emu.rig_args(out))
            assert r.returncode == 0, r.stderr
        finally:
            emu.close()
        j, tr = json.loads(r.stdout), emu.truth
        assert j["pass"] is True
        for k in ("fx", "fy"):
            assert abs(j[k] - tr[k]) < 0.005 * tr[k], (k, j[k], tr[k])
        for k in ("cx", "cy"):
            assert abs(j[k] - tr[k]) < 1.0, (k, j[k], tr[k])
        assert abs(j["pan_gain"] - tr["pan_gain"]) < 0.005 and abs(j["tilt_gain"] - tr["tilt_gain"]) < 0.005
        kk, _, w, h = read_opencv_yaml(out)
        assert (w, h) == (320, 240)
        assert abs(kk[0][0] - j["fx"]) < 1e-4 and abs(kk[1][1] - j["fy"]) < 1e-4 and abs(kk[0][2] - j["cx"]) < 1e-4


@test
def rig_end_to_end_failures_keep_the_file():
    for args, needle in ((["--servo-mode", "silent"], "timed out"),
                         (["--camera-fail-after", "5"], "no such device"),
                         (["--gains", "0.5,0.96"], "failed the gate")):
        with tempfile.TemporaryDirectory() as t:
            out = os.path.join(t, "calib.yaml")
            with open(out, "wb") as f:
                f.write(b"%YAML:1.0\nprevious: 1\n")
            emu = RigEmulator(t, *args)
            try:
                r = run(emu.rig_args(out))
            finally:
                emu.close()
            assert r.returncode == 1 and needle in r.stderr, (args, r.returncode, r.stderr)
            assert open(out, "rb").read() == b"%YAML:1.0\nprevious: 1\n", args
            assert [n for n in os.listdir(t) if ".tmp." in n] == []


@test
def record_all_or_nothing():
    # a camera that changes its frame size mid-run is a device error (it
    # read past its buffer before), and a failed re-record leaves the
    # previous sequence byte-identical, with nothing staged left behind
    with tempfile.TemporaryDirectory() as t:
        seq = os.path.join(t, "seq")
        base = ["record", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", seq, "--settle", "0",
                "--quiet", "--sim-size", "64x64"]
        r = run(base)
        assert r.returncode == 0, r.stderr
        before = {n: open(os.path.join(seq, n), "rb").read() for n in os.listdir(seq)}
        assert sorted(before) == ["frame01.pgm", "frame02.pgm", "frame03.pgm", "frame04.pgm", "manifest.txt",
                                  "ref.pgm"]
        r = run(base + ["--sim-fail", "shrink:6", "--sim-K", "70,70,0,31.5,31.5"])
        assert r.returncode == 1 and "device error" in r.stderr, (r.returncode, r.stderr)
        assert {n: open(os.path.join(seq, n), "rb").read() for n in os.listdir(seq)} == before
        assert sorted(os.listdir(t)) == ["seq"], os.listdir(t)
        # a good re-record (another camera: the reference view is K-independent,
        # the rotated frames are not) replaces it whole
        r = run(base + ["--sim-K", "70,70,0,31.5,31.5"])
        assert r.returncode == 0, r.stderr
        assert open(os.path.join(seq, "frame01.pgm"), "rb").read() != before["frame01.pgm"]
        assert sorted(os.listdir(t)) == ["seq"], os.listdir(t)
        assert oct(os.stat(seq).st_mode & 0o777) != "0o700"


@test
def rig_square_pixels_and_camera_name():
    # a square-pixel camera: --square makes fx = fy exactly, near the truth;
    # the ROS file carries the camera name given
    with tempfile.TemporaryDirectory() as t:
        out, ros = os.path.join(t, "calib.yaml"), os.path.join(t, "camera_info.yaml")
        base = ["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", out, "--ros", ros,
                "--settle", "0", "--quiet", "--sim-K", "300,300,0,165,118"]
        r = run(base + ["--square", "--camera-name", "rig_0/left"])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert j["fx"] == j["fy"] and abs(j["fx"] - 300) < 1.5, (j["fx"], j["fy"])
        import yaml
        info = yaml.safe_load(open(ros))
        assert info["camera_name"] == "rig_0/left"
        k = info["camera_matrix"]["data"]
        assert k[0] == k[4] and k[1] == 0
        before = open(ros, "rb").read()
        # a name the YAML would need quoting for is refused; the files stay
        fails(base + ["--camera-name", "left: cam"], "", "--camera-name", 2)
        assert open(ros, "rb").read() == before


@test
def replay_of_a_missing_sequence_says_why():
    with tempfile.TemporaryDirectory() as t:
        fails(["rig", "--camera", "replay:" + os.path.join(t, "none"), "--pan", "replay", "--tilt", "replay",
               "--out", os.path.join(t, "c.yaml"), "--quiet"], "",
              "cannot read the recorded sequence (No such file or directory)")
        assert os.listdir(t) == []


@test
def help_for_every_command():
    r = run(["--help"])
    assert r.returncode == 0 and r.stderr == ""
    for cmd in ("solve", "align", "frames", "rig", "record"):
        assert "\n  %s " % cmd in r.stdout, cmd
        h, h2 = run(["help", cmd]), run([cmd, "--help"])
        assert h.returncode == 0 and h.stdout == h2.stdout and h.stdout.startswith("usage: ptcal %s" % cmd), cmd
    assert run(["help"]).stdout == r.stdout
    fails(["help", "nope"], "", "unknown command 'nope'", 2)


@test
def getopt_conventions():
    # --opt=value, --opt value, unique abbreviations, -h, and -- before an
    # argument that starts with a dash: the same answers
    with tempfile.TemporaryDirectory() as t:
        f = os.path.join(t, "h.txt")
        open(f, "w").write(GOOD)
        dash = os.path.join(t, "-h.txt")
        open(dash, "w").write(GOOD)
        ref = json.loads(run(["solve", "--method", "hartley", "--size", "800x480", f]).stdout)
        for args in (["--method=hartley", "--size=800x480", f], ["--meth", "hartley", "--si=800x480", f],
                     [f, "--method=hartley", "--size", "800x480"], ["--method=hartley", "--size=800x480", "--", dash]):
            r = run(["solve"] + args)
            assert r.returncode == 0, (args, r.stderr)
            j = json.loads(r.stdout)
            assert j["fx"] == ref["fx"] and j["width"] == 800 and j["method"] == "hartley", args
        for cmd in ("solve", "align", "frames", "rig", "record"):
            h = run([cmd, "-h"])
            assert h.returncode == 0 and h.stdout.startswith("usage: ptcal %s" % cmd), cmd
        fails(["solve", "--method"], GOOD, "option '--method' needs a value", 2)
        fails(["solve", "--strict=yes"], GOOD, "option '--strict' takes no value", 2)
        fails(["solve", "--s", "1"], GOOD, "option '--s' is ambiguous", 2)
        fails(["solve", "-x"], GOOD, "unknown option '-x'", 2)
        fails(["align", "--levels=0", f, f], "", "--levels: expected 1..", 2)
        fails(["frames", "--bogus=1", f, f], "", "unknown option '--bogus'", 2)
        fails(SIM_RIG + ["--out", os.path.join(t, "c.yaml"), "extra"], "", "unexpected argument 'extra'", 2)
        fails(["record", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", os.path.join(t, "s"),
               "--ros", "x"], "", "unknown option '--ros'", 2)
        # a config file holds the same long names: a flag with a value or a
        # setting without one is an error naming the line
        cfg = os.path.join(t, "rig.conf")
        for text, needle in (("quiet yes\n", "rig.conf:1: quiet takes no value"),
                             ("# c\nsettle\n", "rig.conf:2: settle needs a value"),
                             ("help\n", "rig.conf:1: unknown key 'help'")):
            open(cfg, "w").write(text)
            fails(SIM_RIG + ["--config", cfg, "--out", os.path.join(t, "c.yaml")], "", needle, 2)
        assert not os.path.exists(os.path.join(t, "c.yaml"))


@test
def example_configs_are_valid():
    # every key of the startup kit's configs is one ptcal rig takes: the
    # devices swapped for the simulated rig (later options win), the rest kept
    ex = os.path.join(HERE, "..", "examples")
    with tempfile.TemporaryDirectory() as t:
        for name, cam in (("maestro-uvc.conf", "webcam"), ("pi-pca9685.conf", "picam")):
            out, ros = os.path.join(t, name + ".yaml"), os.path.join(t, name + ".ros.yaml")
            r = run(["rig", "--config", os.path.join(ex, name), "--camera", "sim", "--pan", "sim", "--tilt", "sim",
                     "--out", out, "--ros", ros, "--settle", "0", "--quiet"])
            assert r.returncode == 0, (name, r.stderr)
            assert "camera_name: %s\n" % cam in open(ros).read(), name
    unit = open(os.path.join(ex, "ptcal-calibrate.service")).read()
    for key in ("Type=oneshot", "Before=camera.service", "ExecStart=/usr/local/bin/ptcal rig --config /etc/ptcal/rig.conf",
                "WantedBy=multi-user.target"):
        assert key in unit, key


@test
def example_program_without_its_devices():
    # the startup kit's C program (make examples): without a camera it says
    # which device is missing, exits 1 and writes nothing
    prog = os.path.join(os.path.dirname(PTCAL), "examples", "rig_startup")
    with tempfile.TemporaryDirectory() as t:
        out = os.path.join(t, "calib.yaml")
        r = subprocess.run([prog, os.path.join(t, "video9"), os.path.join(t, "ttyACM9"), out],
                           capture_output=True, text=True)
        assert r.returncode == 1 and "video9" in r.stderr and "no such device" in r.stderr, r.stderr
        assert os.listdir(t) == []
        r = subprocess.run([prog], capture_output=True, text=True)
        assert r.returncode == 2 and r.stderr.startswith("usage: rig_startup")


@test
def json_names_escaped():
    # a file name with a quote and a backslash (and a tab, where no manifest
    # token has to hold it) stays valid JSON and comes back as it was
    import shutil
    odd = 'f"1\\.pgm'
    with tempfile.TemporaryDirectory() as t:
        seq = os.path.join(t, "s")
        shutil.copytree(os.path.join(DATA, "seq_webcam"), seq)
        os.rename(os.path.join(seq, "frame01.pgm"), os.path.join(seq, odd))
        man = os.path.join(seq, "manifest.txt")
        text = open(man).read()
        assert "frame frame01.pgm " in text
        open(man, "w").write(text.replace("frame frame01.pgm ", "frame %s " % odd))
        r = run(["frames", seq])
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["homographies"][0]["frame"] == odd
        d = os.path.join(t, "p")
        os.mkdir(d)
        make_pair(d, 4)
        ov = os.path.join(d, odd + "\t")
        r = run(["align", os.path.join(d, "A.pgm"), os.path.join(d, "B.pgm"), "--overlay", ov])
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["overlay"] == ov and os.path.exists(ov)
        out = os.path.join(t, 'r"ec\\\t')
        r = run(["record", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", out, "--settle", "0",
                 "--quiet", "--sim-size", "64x64"])
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["recorded"] == out and os.path.isdir(out)


def strict_json(raw):
    # RFC 8259 as the writer promises it: UTF-8 text, no NaN/Infinity
    def refuse(c):
        raise ValueError("non-JSON constant " + c)
    return json.loads(raw.decode("utf-8", errors="strict"), parse_constant=refuse)


@test
def every_output_is_strict_json():
    # each command's whole stdout is one RFC 8259 document, also with a
    # file name that is not UTF-8 (each bad byte becomes U+FFFD; test_json
    # covers the non-finite numbers, written as null)
    with tempfile.TemporaryDirectory() as t:
        d = os.path.join(t, "p")
        os.mkdir(d)
        make_pair(d, 4)
        ov = os.path.join(d, "ov").encode() + b"\xff\xc3.pgm"
        outs = []
        def go(args, stdin=None):
            r = subprocess.run([PTCAL.encode()] + [a if isinstance(a, bytes) else a.encode() for a in args],
                               input=stdin, capture_output=True)
            assert r.returncode == 0, (args, r.stderr)
            outs.append(strict_json(r.stdout))
            return outs[-1]
        j = go(["align", os.path.join(d, "A.pgm"), os.path.join(d, "B.pgm"), b"--overlay", ov])
        assert j["overlay"] == os.path.join(d, "ov\ufffd\ufffd.pgm"), j["overlay"]
        assert os.path.exists(ov)
        go(["solve", "-"], GOOD.encode())
        go(["frames", os.path.join(DATA, "seq_webcam")])
        go(SIM_RIG + ["--out", os.path.join(t, "c.yaml")])
        go(["record", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--out", os.path.join(t, "seq"),
            "--settle", "0", "--quiet", "--sim-size", "64x64"])
        # the common camera fields, with the same names in every command
        for o in outs[1:4]:
            for k in ("fx", "fy", "skew", "cx", "cy", "K", "distortion", "width", "height", "method",
                      "rms_rotation_error"):
                assert k in o, k
        assert outs[1]["distortion"] is None and outs[2]["distortion"][2:] == [0, 0, 0]


@test
def record_then_frames_and_replay_with_a_config_file():
    with tempfile.TemporaryDirectory() as t:
        emu = RigEmulator(t)
        seq = os.path.join(t, "seq")
        cfg = os.path.join(t, "rig.conf")
        with open(cfg, "w") as f:
            f.write("# a small rig config\ncamera harness:%s\npan maestro:%s:0\ntilt maestro:%s:1\n"
                    "settle 0\nframes 2\nquiet\n" % (emu.sock, emu.pty, emu.pty))
        try:
            r = run(["record", "--config", cfg, "--out", seq])
            assert r.returncode == 0, r.stderr
        finally:
            emu.close()
        assert json.loads(r.stdout)["frames"] == 5
        names = sorted(os.listdir(seq))
        assert names == ["frame01.pgm", "frame02.pgm", "frame03.pgm", "frame04.pgm", "manifest.txt", "ref.pgm"]
        tr = emu.truth
        # the recorded sequence through ptcal frames ...
        r = run(["frames", seq])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert abs(j["fx"] - tr["fx"]) < 0.005 * tr["fx"] and abs(j["cy"] - tr["cy"]) < 1.0
        # ... and the startup routine itself, replayed
        out = os.path.join(t, "calib.yaml")
        r = run(["rig", "--camera", "replay:" + seq, "--pan", "replay", "--tilt", "replay", "--out", out,
                 "--settle", "0", "--quiet"])
        assert r.returncode == 0, r.stderr
        j2 = json.loads(r.stdout)
        assert j2["pass"] is True and abs(j2["fx"] - tr["fx"]) < 0.005 * tr["fx"]
        assert abs(j2["pan_gain"] - tr["pan_gain"]) < 0.005
        # a replay that lacks a pose the plan asks for is a clear failure
        r = run(["rig", "--camera", "replay:" + seq, "--pan", "replay", "--tilt", "replay", "--out", out,
                 "--settle", "0", "--quiet", "--pan-deg", "5"])
        assert r.returncode == 1 and "device error" in r.stderr, r.stderr
        # the replay reads the manifest as strictly as ptcal frames: a
        # long comment's tail, or a non-finite pose, names its line (it
        # was skipped, and the replay went on without that frame)
        man = os.path.join(seq, "manifest.txt")
        good = open(man).read()
        for bad, needle in (("# " + "x" * 1100 + "\n", "manifest.txt:1: line longer than"),
                            ("frame frame01.pgm pan nan tilt 0\n", "manifest.txt:1: a field's value is not a finite")):
            open(man, "w").write(bad + good)
            r = run(["rig", "--camera", "replay:" + seq, "--pan", "replay", "--tilt", "replay", "--out", out,
                     "--settle", "0", "--quiet"])
            assert r.returncode == 1 and needle in r.stderr, r.stderr
        open(man, "w").write(good)
        with open(cfg, "w") as f:
            f.write("bogus 1\n")
        fails(["record", "--config", cfg, "--out", seq], "", "unknown key 'bogus'", 2)


# ---- the calibration flags: one parser (host/cli/calflags.c) behind frames, rig and solve ----
# Each command must accept the same spellings of --method and --distortion
# and refuse the same ones (exit 2, one line, nothing on stdout), and give
# --zero-skew, --free-skew and --square the same meaning: checked on what
# each command's JSON reports of the calibration it made.
CAL_METHODS = ("auto", "hartley", "formula", "alg1", "alg2")
CAL_BAD_METHODS = ("bogus", "Hartley", "HARTLEY", "", " hartley", "hartley ", "alg", "alg12")
CAL_DISTORTIONS = ("none", "k1", "k1k2")
CAL_BAD_DISTORTIONS = ("K1", "k2", "", "k1k2k3", "none ", "k1,k2", "0")
CAL_SEQ = os.path.join(DATA, "seq_coffee")  # rendered: K 380 380 0 151.5 128.5, no lens
# two rotations about the camera's y and x axes, with a skewed K (exact)
CAL_CAM = (650.0, 640.0, 3.0, 300.0, 250.0)
CAL_HS = "%s\n%s\n" % (line(homog(CAL_CAM, (0, 1, 0), 12)), line(homog(CAL_CAM, (1, 0, 0), 9)))
CAL_SQUARE_SIM = ["--sim-K", "300,300,0,165,118"]  # square pixels, so that --square passes the gate


def cal_run(cmd, flags, t):
    """One calibration by cmd ("frames", "solve" or "rig") with flags: the
    completed process."""
    if cmd == "frames":
        return run(["frames"] + flags + [CAL_SEQ])
    if cmd == "solve":
        return run(["solve", "--size", "640x480", "--axes", "y,x"] + flags, CAL_HS)
    return run(SIM_RIG + ["--out", os.path.join(t, "calib.yaml")] + flags)


def cal_json(cmd, flags, t):
    r = cal_run(cmd, flags, t)
    assert r.returncode == 0, (cmd, flags, r.returncode, r.stderr)
    return json.loads(r.stdout)


def cal_bad(cmd, flags, t, needle):
    r = cal_run(cmd, flags, t)
    assert r.returncode == 2 and r.stdout == "", (cmd, flags, r.returncode, r.stdout)
    lines = r.stderr.strip().split("\n")
    assert len(lines) == 1 and needle in lines[0], (cmd, flags, r.stderr)


@test
def calibration_flags_methods_alike():
    with tempfile.TemporaryDirectory() as t:
        for m in CAL_METHODS:
            for cmd, extra in (("frames", ["--linear"]), ("solve", []), ("rig", ["--track", "0", "--distortion", "none"])):
                for spelling in (["--method", m], ["--method=" + m]):
                    j = cal_json(cmd, extra + spelling, t)
                    # auto picks one of the methods and says which
                    assert j["method"] == m if m != "auto" else j["method"] in CAL_METHODS[1:], (cmd, m, j["method"])
                if cmd == "solve" and m != "auto":
                    check_k(json.dumps(j), CAL_CAM, max(TOL, 1e-4))  # the method named was the one that solved
        for m in CAL_BAD_METHODS:
            cal_bad("frames", ["--linear", "--method", m], t, "--method: unknown method '%s'" % m)
            cal_bad("solve", ["--method", m], t, "--method: unknown method '%s'" % m)
            cal_bad("rig", ["--method", m], t, "rig: bad value for --method")
            cal_bad("rig", ["--method=" + m], t, "rig: bad value for --method")
        # a config file's key goes through the same parser, its line named
        cfg = os.path.join(t, "rig.conf")
        for m in ("Hartley", "bogus"):
            with open(cfg, "w") as f:
                f.write("method %s\n" % m)
            cal_bad("rig", ["--config", cfg], t, "rig.conf:1: rig: bad value for --method")
        with open(cfg, "w") as f:
            f.write("method alg2\ntrack 0\ndistortion none\n")
        assert cal_json("rig", ["--config", cfg], t)["method"] == "alg2"


@test
def calibration_flags_distortion_alike():
    with tempfile.TemporaryDirectory() as t:
        for d in CAL_DISTORTIONS:
            j = cal_json("frames", ["--distortion", d], t)
            assert j["distortion_model"] == d and j["refined"], (d, j["distortion_model"])
            # the model's free terms: k2 only with k1k2, nothing with none
            assert (j["distortion"][0] == 0) == (d == "none") and (j["distortion"][1] == 0) == (d != "k1k2"), (d, j)
            j = cal_json("rig", ["--distortion=" + d], t)
            assert (j["distortion"][0] == 0) == (d == "none") and (j["distortion"][1] == 0) == (d != "k1k2"), (d, j)
            # solve: a lens model only from point matches
            cal_bad("solve", ["--distortion", d], t, "--distortion needs --matches")
        # solve --matches: the model asked for is the one fitted
        rnd = __import__("random").Random(7)
        rows = []
        for f, (axis, deg) in enumerate((((0, 1, 0), 8), ((1, 0, 0), 6), ((0.1, 1, 0.1), -7)), 1):
            h = homog(CAL_CAM, axis, deg)
            for _ in range(80):
                u, v = rnd.uniform(100, 540), rnd.uniform(80, 400)
                w = h[2][0] * u + h[2][1] * v + h[2][2]
                rows.append("%d %.6f %.6f %.6f %.6f" % (f, u, v, (h[0][0] * u + h[0][1] * v + h[0][2]) / w,
                                                        (h[1][0] * u + h[1][1] * v + h[1][2]) / w))
        matches = "\n".join(rows) + "\n"
        for d in CAL_DISTORTIONS:
            r = run(["solve", "--matches", "--size", "640x480", "--distortion", d], matches)
            assert r.returncode == 0, (d, r.stderr)
            assert json.loads(r.stdout)["distortion_model"] == d
        for d in CAL_BAD_DISTORTIONS:
            cal_bad("frames", ["--distortion", d], t, "--distortion: expected none, k1 or k1k2")
            cal_bad("rig", ["--distortion", d], t, "rig: bad value for --distortion")
            r = run(["solve", "--matches", "--size", "640x480", "--distortion", d], matches)
            assert r.returncode == 2 and r.stdout == "" and "--distortion: expected none, k1 or k1k2" in r.stderr, \
                (d, r.returncode, r.stderr)


@test
def calibration_flags_constraints_alike():
    with tempfile.TemporaryDirectory() as t:
        # solve: free by default (the skew of CAL_CAM found), --zero-skew and
        # --square constrain, and the JSON says so
        j = cal_json("solve", [], t)
        assert abs(j["skew"] - CAL_CAM[2]) < 1e-3 and not j["constraints"]["zero_skew"]
        j = cal_json("solve", ["--zero-skew"], t)
        assert j["skew"] == 0 and j["fx"] != j["fy"] and j["constraints"]["zero_skew"]
        assert not j["constraints"]["square_pixels"]
        j = cal_json("solve", ["--square"], t)
        assert j["skew"] == 0 and j["fx"] == j["fy"] and j["constraints"]["zero_skew"]
        assert j["constraints"]["square_pixels"]
        # solve has no --free-skew: free skew is its default
        cal_bad("solve", ["--free-skew"], t, "unknown option '--free-skew'")
        # frames and rig: zero skew by default and with --zero-skew, estimated
        # with --free-skew; --square (either side of --free-skew) fx = fy, skew 0
        for cmd, extra in (("frames", []), ("rig", [])):
            for flags in ([], ["--zero-skew"], ["--free-skew", "--zero-skew"]):
                j = cal_json(cmd, extra + flags, t)
                assert j["skew"] == 0 and j["fx"] != j["fy"], (cmd, flags, j["skew"])
            j = cal_json(cmd, extra + ["--free-skew"], t)
            assert j["skew"] != 0 and abs(j["skew"]) < 2, (cmd, j["skew"])
            sq = CAL_SQUARE_SIM if cmd == "rig" else []
            for flags in (["--square"], ["--square", "--free-skew"], ["--free-skew", "--square"]):
                j = cal_json(cmd, sq + flags, t)
                assert j["skew"] == 0 and j["fx"] == j["fy"], (cmd, flags, j["fx"], j["fy"], j["skew"])
            # the flags take no value
            r = cal_run(cmd, ["--square=1"], t)
            assert r.returncode == 2 and "option '--square' takes no value" in r.stderr, (cmd, r.stderr)
# ---- end of the calibration flags ----


# ---- ptcal frames: the graph of frames and starts that survive one-axis motion (issue 21) ----
# Sequences rendered here by ptcal-render with a known K (320 x 240,
# f = 300, the principal point off the centre); every figure is checked
# against that truth.
GRAPH_K = "300,300,0,162,118"


def render_seq(d, poses, seed=3, texture="astronaut.pgm"):
    render = os.path.join(os.path.dirname(PTCAL), "ptcal-render")
    args = [render, "--texture", os.path.join(DATA, "textures", texture), "--out", d, "--size", "320x240",
            "--K", GRAPH_K, "--tex-scale", "0.45", "--noise", "1", "--seed", str(seed)]
    for p in poses:
        args += ["--pose", p]
    r = subprocess.run(args, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def check_graph_json(j, names):
    """The graph's JSON: every pair names two frames, says whether it was
    used and, if not, why; the components list every frame once."""
    for p in j["pairs"]:
        assert p["a"] in names and p["b"] in names and p["a"] != p["b"], p
        assert isinstance(p["used"], bool) and (p["used"] or p["reason"]), p
    listed = [f for c in j["components"] for f in c]
    assert sorted(listed) == sorted(names), (listed, names)
    assert len(j["components"][0]) >= max(len(c) for c in j["components"])


@test
def frames_graph_one_axis_pan():
    # a pan about one axis: the linear methods cannot separate the
    # intrinsics (it used to fail: "all rotations about one axis"); the
    # start is the per-pair focal median, square pixels are assumed and
    # said so, and f comes within 1 % of the truth
    with tempfile.TemporaryDirectory() as t:
        render_seq(t, ["%d,0" % (12 * i) for i in range(6)])
        r = run(["frames", t])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert j["frames_used"] == 6, j["homographies"]
        assert "square pixels" in j["assumed"] and j["fx"] == j["fy"], j["assumed"]
        assert abs(j["fx"] / 300 - 1) < 0.01, j["fx"]
        assert abs(j["cx"] - 162) < 3, j["cx"]
        assert j["start"]["source"] == "focal median" and abs(j["start"]["fx"] / 300 - 1) < 0.1, j["start"]
        assert j["axis_spread_deg"] < 5, j["axis_spread_deg"]
        check_graph_json(j, ["ref.pgm"] + ["frame%02d.pgm" % i for i in range(1, 6)])


@test
def frames_graph_focal_prior():
    # --focal-prior F starts the refinement there (10 % off here), the
    # refinement still decides; a bad value is a usage error
    with tempfile.TemporaryDirectory() as t:
        render_seq(t, ["%d,0" % (12 * i) for i in range(6)])
        r = run(["frames", "--focal-prior", "330", t])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert j["start"]["source"] == "focal prior" and j["start"]["fx"] == 330, j["start"]
        assert abs(j["fx"] / 300 - 1) < 0.01, j["fx"]
        for bad in ("0", "-5", "abc", "nan", "inf", ""):
            fails(["frames", "--focal-prior", bad, t], "", "--focal-prior: expected a focal length in pixels", 2)


@test
def frames_graph_out_of_order():
    # two rows of six, the files in an order that is not the capture order:
    # neighbours in the given order mostly do not overlap, the thumbnails'
    # similarity and the predicted overlap find the pairs that do (it used
    # to use 7 of the 12 frames)
    with tempfile.TemporaryDirectory() as t:
        render_seq(t, ["%d,%d" % (20 * i, 18 * r) for r in range(2) for i in range(6)], seed=4)
        order = ["ref", "frame09", "frame03", "frame11", "frame06", "frame01", "frame10", "frame04", "frame08",
                 "frame02", "frame07", "frame05"]
        files = [os.path.join(t, n + ".pgm") for n in order]
        r = run(["frames"] + files)
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert j["frames_used"] == 12 and all(h["used"] for h in j["homographies"]), j["homographies"]
        for k in ("fx", "fy"):
            assert abs(j[k] / 300 - 1) < 0.01, (k, j[k])
        assert abs(j["cx"] - 162) < 2 and abs(j["cy"] - 118) < 2, j
        check_graph_json(j, [n + ".pgm" for n in order])
        assert len(j["components"]) == 1
        assert any(p["used"] and "similar" in p["from"] and "order" not in p["from"] for p in j["pairs"])


@test
def frames_graph_chain_gap():
    # a pan with a 36 degree step (frame02 -> frame03) the aligner cannot
    # cross from its own search: it used to drop frame03 and frame04; the
    # thumbnails' shift starts that link.  Two frames of another scene align
    # with each other only: a component of their own, left out and said so.
    with tempfile.TemporaryDirectory() as t:
        render_seq(os.path.join(t, "a"), ["0,0", "15,0", "30,0", "66,2", "81,2", "0,15"], seed=6)
        render_seq(os.path.join(t, "b"), ["0,0", "10,0"], seed=7, texture="coffee.pgm")
        names = ["ref", "frame01", "frame02", "frame03", "frame04", "frame05"]
        files = [os.path.join(t, "a", n + ".pgm") for n in names]
        other = [os.path.join(t, "other%d.pgm" % i) for i in range(2)]
        shutil.copy(os.path.join(t, "b", "ref.pgm"), other[0])
        shutil.copy(os.path.join(t, "b", "frame01.pgm"), other[1])
        r = run(["frames"] + files + other)
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        hs = {h["frame"]: h for h in j["homographies"]}
        assert j["frames_used"] == 6 and all(hs[n + ".pgm"]["used"] for n in names[1:]), hs
        assert hs["frame03.pgm"]["linked_through"] == "frame02.pgm", hs["frame03.pgm"]
        for k in ("fx", "fy"):
            assert abs(j[k] / 300 - 1) < 0.01, (k, j[k])
        check_graph_json(j, [n + ".pgm" for n in names] + ["other0.pgm", "other1.pgm"])
        assert sorted(j["components"][1]) == ["other0.pgm", "other1.pgm"], j["components"]
        for o in ("other0.pgm", "other1.pgm"):
            assert not hs[o]["used"] and "another component" in hs[o]["reason"], hs[o]
        p = [p for p in j["pairs"] if {p["a"], p["b"]} == {"other0.pgm", "other1.pgm"}]
        assert p and not p[0]["used"] and "another component" in p[0]["reason"], p


def _rot(axis, ang):
    import numpy as np
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    x = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(ang) * x + (1 - np.cos(ang)) * x @ x


@test
def point_and_fov_aim_the_simulated_rig():
    # ptcal rig on the simulated rig writes the ptcal_rig section (OpenCV
    # reads it); ptcal point's commands, applied to the simulation's truth
    # (ports/sim/simrig.h: R = Rot(pan_axis, 1.07 p) Rot(tilt_axis, 0.95 t),
    # K 300 305 0.3 165 118, no lens), land pixels near all four corners on
    # the target; ptcal fov is the pinhole's; the errors have their statuses.
    import numpy as np
    import cv2
    with tempfile.TemporaryDirectory() as t:
        out = os.path.join(t, "calib.yaml")
        r = run(SIM_RIG + ["--out", out])
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        assert j["stacking"] == "tilt_on_pan" and abs(j["fov_deg"]["horizontal"] - 56.15) < 0.3, j["fov_deg"]
        fs = cv2.FileStorage(out, cv2.FILE_STORAGE_READ)
        rig = fs.getNode("ptcal_rig")
        assert rig.isMap() and rig.getNode("stacking").string() == "tilt_on_pan"
        assert abs(rig.getNode("pan_gain").real() - 1.07) < 0.01 and abs(rig.getNode("tilt_gain").real() - 0.95) < 0.01
        assert abs(rig.getNode("pan_axis").at(1).real() - 0.9993) < 0.001
        assert rig.getNode("plan").getNode("pan_deg").real() == 8 and rig.getNode("calibrated_utc").string()
        fs.release()
        K = np.array([[300, 0.3, 165], [0, 305, 118], [0, 0, 1.0]])
        pa, ta = [0.03, 1, -0.02], [1, 0.02, 0.035]
        def land(x, y, p, q):
            R = _rot(pa, np.radians(1.07 * p)) @ _rot(ta, np.radians(0.95 * q))
            v = K @ R.T @ np.linalg.solve(K, [x, y, 1.0])
            return v[:2] / v[2]
        worst = 0
        for x, y in ((5, 5), (315, 5), (5, 235), (315, 235), (100, 180)):
            r = run(["point", "--calib", out, "--to", "160,120", str(x), str(y)])
            assert r.returncode == 0, r.stderr
            c = json.loads(r.stdout)
            assert set(c) == {"pan_deg", "tilt_deg"}
            assert max(abs(c["pan_deg"]), abs(c["tilt_deg"])) > 5  # a real move, both axes at the corners
            worst = max(worst, np.hypot(*(land(x, y, c["pan_deg"], c["tilt_deg"]) - [160, 120])))
        assert worst < 0.5, worst
        # from a current pose, absolute: what (10, 200) shows at (5, -3) goes to the principal point
        r = run(["point", "--calib", out, "--from", "5,-3", "--absolute", "10", "200"])
        c = json.loads(r.stdout)
        R0 = _rot(pa, np.radians(1.07 * 5)) @ _rot(ta, np.radians(0.95 * -3))
        R1 = _rot(pa, np.radians(1.07 * c["pan_deg"])) @ _rot(ta, np.radians(0.95 * c["tilt_deg"]))
        v = K @ R1.T @ R0 @ np.linalg.solve(K, [10, 200, 1.0])
        assert np.hypot(v[0] / v[2] - j["cx"], v[1] / v[2] - j["cy"]) < 0.5, (c, v)
        rel = json.loads(run(["point", "--calib", out, "--from", "5,-3", "10", "200"]).stdout)
        assert abs(rel["pan_deg"] + 5 - c["pan_deg"]) < 1e-5 and abs(rel["tilt_deg"] - 3 - c["tilt_deg"]) < 1e-5
        f = json.loads(run(["fov", "--calib", out]).stdout)
        assert abs(f["horizontal_deg"] - np.degrees(np.arctan(165 / 300) + np.arctan(155 / 300))) < 0.3, f
        assert f["width"] == 320 and f["height"] == 240
        # a calibration from elsewhere (OpenCV's own file): nominal axes, gains 1
        other = os.path.join(t, "opencv.yaml")
        fs = cv2.FileStorage(other, cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("camera_matrix", np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]]))
        fs.write("distortion_coefficients", np.zeros((1, 5)))
        fs.release()
        c = json.loads(run(["point", "--calib", other, "820", "240"]).stdout)
        assert abs(c["pan_deg"] - 45) < 1e-6 and abs(c["tilt_deg"]) < 1e-6, c
        fs = cv2.FileStorage(other, cv2.FILE_STORAGE_WRITE)
        fs.write("camera_matrix", np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]]))
        fs.write("distortion_coefficients", np.array([[-0.2, 0, 0.001, 0, 0]]))
        fs.release()
        fails(["point", "--calib", other, "1", "2"], "", "distortion beyond k1 k2")
        fails(["fov", "--calib", other.replace("opencv", "missing")], "", "cannot read")
        # a pixel past the lens's fold: no ray, out of reach
        lens = os.path.join(t, "lens.yaml")
        with open(lens, "w") as fh:
            fh.write("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
                     "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0., 320., 0., 500.,\n       240., 0., 0., 1. ]\n"
                     "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                     "   data: [ -0.2, 0., 0., 0., 0. ]\nptcal_rig:\n   stacking: pan_on_tilt\n   tilt_min: -5\n   tilt_max: 5\n")
        fails(["point", "--calib", lens, "820", "240"], "", "out of reach")
        fails(["point", "--calib", lens, "320", "0"], "", "out of reach")  # the tilt limits
        assert run(["point", "--calib", lens, "320", "250"]).returncode == 0
        fails(["point", "--calib", out, "1"], "", "expected the pixel X Y", 2)
        fails(["point", "1", "2"], "", "--calib FILE is required", 2)
        fails(["point", "--calib", out, "--to", "1", "1", "2"], "", "--to expects U,V", 2)
        fails(["point", "--calib", out, "--from", "1,x", "1", "2"], "", "--from expects P,T", 2)
        fails(["fov", "--calib", out, "extra"], "", "unexpected argument", 2)
        # --move: the command goes to the axes through the Maestro driver (its
        # emulator logs the targets: 1500 us + 10 us a degree, quarter-us units)
        emu = os.path.join(HERE, "..", "host", "harness", "maestro_emu.py")
        log = os.path.join(t, "maestro.log")
        p = subprocess.Popen(["/usr/bin/python3", emu, "--log", log], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
        try:
            pty = p.stdout.readline().strip()
            r = run(["point", "--calib", out, "--from", "2,1", "--move", "--pan", "maestro:%s:0" % pty, "--tilt",
                     "maestro:%s:1" % pty, "40", "200"])
            assert r.returncode == 0, r.stderr
            c = json.loads(r.stdout)
            assert c["moved"] is True
            rel = json.loads(run(["point", "--calib", out, "--from", "2,1", "40", "200"]).stdout)
            assert abs(c["pan_deg"] - 2 - rel["pan_deg"]) < 1e-6 and abs(c["tilt_deg"] - 1 - rel["tilt_deg"]) < 1e-6
            # out of the servo's range (50 degrees): refused, exit 1
            fails(["point", "--calib", out, "--from", "45,0", "--move", "--pan", "maestro:%s:0" % pty, "--tilt",
                   "maestro:%s:1" % pty, "300", "120"], "", "outside the axis's range")
        finally:
            p.stdin.close()
            p.wait(timeout=10)
        targets = {}
        for line in open(log):
            b = bytes.fromhex(line.strip())
            if b[0] == 0x84:
                targets.setdefault(b[1], []).append(((b[2] | b[3] << 7) / 4 - 1500) / 10)
        assert abs(targets[0][0] - c["pan_deg"]) < 0.03 and abs(targets[1][0] - c["tilt_deg"]) < 0.03, (targets, c)
        fails(["point", "--calib", out, "--move", "--pan", "sim", "1", "2"], "", "--move takes --pan SPEC", 2)
        fails(["point", "--calib", out, "--move", "--pan", "sim", "--tilt", "maestro:/dev/null:1", "1", "2"], "",
              "sim must be used for both axes", 2)
        r = run(["point", "--calib", out, "--move", "--pan", "sim", "--tilt", "sim", "1", "2"])
        assert r.returncode == 0 and json.loads(r.stdout)["moved"] is True, r.stderr


def main():
    passed = failed = 0
    only = os.environ.get("CLI_ONLY")  # a name: run that test alone
    for t in tests:
        if only and t.__name__ != only:
            continue
        try:
            t()
            passed += 1
            print("[ OK ] cli %s" % t.__name__)
        except Exception as e:  # report every failure, keep going
            failed += 1
            print("[FAIL] cli %s: %r" % (t.__name__, e))
    print("cli: %d passed, %d failed" % (passed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
