#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Every input bounded (issue 26, item 6; the probe's "Hangs" finding 7).

- `ptcal solve /dev/zero`, `solve < /dev/zero` and `solve --matches
  /dev/zero` end at once with an error naming the line (they used to spin
  forever), and a NUL byte in a solve line is an error naming that line
  (it used to end the line silently).
- A FIFO as DIR/manifest.txt (`frames DIR`, the `replay:` camera), as
  `--config` or as a frame file is refused as "not a regular file" at once
  (fopen used to block on the FIFO before the regular-file check).
- `point --calib` refuses a FIFO and a NUL byte (naming the line) likewise.
- Normal inputs still work: homographies and matches made here from a known
  K give that K back, `frames` on a bundled sequence gives its manifest's
  truth, and a regular `--config` file still configures `ptcal rig`.

Every run has a timeout of a few seconds, so a hang is a failure, not a
stuck suite.

usage: test_bounded.py PTCAL
"""
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

PTCAL = os.path.abspath(sys.argv[1])
HERE = os.path.dirname(os.path.abspath(__file__))
SEQ = os.path.join(HERE, "..", "host", "data", "seq_astronaut")
RIG = ["rig", "--camera", "sim", "--pan", "sim", "--tilt", "sim", "--quiet"]
TIMEOUT = 5

failed = 0
passed = 0


def check(cond, what):
    global failed, passed
    if cond:
        passed += 1
    else:
        failed += 1
        print("FAIL: " + what)


def run(args, stdin=None, data=None, timeout=TIMEOUT):
    """(exit status, stdout, stderr), or None after a timeout (a hang)."""
    try:
        r = subprocess.run([PTCAL] + args, stdin=stdin, input=data, capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    return r.returncode, r.stdout.decode(errors="replace"), r.stderr.decode(errors="replace")


def fails(args, needles, code, what, stdin=None, data=None):
    """The run ends within the timeout with exit status code and every needle
    on stderr."""
    r = run(args, stdin=stdin, data=data)
    if r is None:
        check(False, "%s: no exit within %d s (a hang)" % (what, TIMEOUT))
        return
    rc, _, err = r
    check(rc == code, "%s: exit %d, expected %d (%s)" % (what, rc, code, err.strip()))
    for n in needles:
        check(n in err, "%s: %r not in stderr %r" % (what, n, err.strip()))


# a known camera, and rotations about its axes
K = np.array([[800.0, 0.0, 320.0], [0.0, 790.0, 240.0], [0.0, 0.0, 1.0]])
TRUTH = {"fx": 800.0, "fy": 790.0, "cx": 320.0, "cy": 240.0}


def rot(axis, deg):
    t = math.radians(deg)
    c, s = math.cos(t), math.sin(t)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


POSES = [("y", 10), ("x", 8), ("y", -10), ("x", -8)]


def homographies():
    lines = []
    for ax, d in POSES:
        H = K @ rot(ax, d) @ np.linalg.inv(K)
        lines.append(" ".join("%.12g" % v for v in (H / H[2, 2]).ravel()))
    return "\n".join(lines) + "\n"


def matches():
    """"i x0 y0 xi yi" lines: a grid in the reference seen through each pose."""
    lines = []
    Ki = np.linalg.inv(K)
    for i, (ax, d) in enumerate(POSES, 1):
        H = K @ rot(ax, d) @ Ki
        for y in range(60, 440, 50):
            for x in range(60, 600, 60):
                p = H @ np.array([x, y, 1.0])
                xi, yi = p[0] / p[2], p[1] / p[2]
                if 0 <= xi < 640 and 0 <= yi < 480:
                    lines.append("%d %d %d %.9f %.9f" % (i, x, y, xi, yi))
    return "\n".join(lines) + "\n"


def k_close(out, truth, rel, what):
    try:
        j = json.loads(out)
    except ValueError:
        check(False, "%s: no JSON: %r" % (what, out[:200]))
        return
    for k, v in truth.items():
        check(abs(j[k] - v) <= rel * abs(v), "%s: %s %g, truth %g" % (what, k, j[k], v))


def main():
    t = tempfile.mkdtemp(prefix="ptcal-bounded.")
    try:
        # /dev/zero: an endless line of NULs
        fails(["solve", "/dev/zero"], ["/dev/zero:1:", "NUL"], 1, "solve /dev/zero")
        with open("/dev/zero", "rb") as z:
            fails(["solve"], ["<stdin>:1:", "NUL"], 1, "solve < /dev/zero", stdin=z)
        fails(["solve", "--matches", "--size", "640x480", "/dev/zero"], ["/dev/zero:1:", "NUL"], 1,
              "solve --matches /dev/zero")
        with open("/dev/zero", "rb") as z:
            fails(["solve", "--matches", "--size", "640x480"], ["<stdin>:1:", "NUL"], 1,
                  "solve --matches < /dev/zero", stdin=z)

        # a NUL inside a line names that line (it used to end the line)
        hs = homographies().split("\n")
        hs[1] = hs[1].replace(" ", "\0 ", 1)
        hfile = os.path.join(t, "nul.txt")
        with open(hfile, "wb") as f:
            f.write("\n".join(hs).encode())
        fails(["solve", hfile], [hfile + ":2:", "NUL"], 1, "solve: a NUL in line 2")
        ms = matches().split("\n")
        ms[2] = ms[2] + "\0 7"
        fails(["solve", "--matches", "--size", "640x480"], ["<stdin>:3:", "NUL"], 1, "solve --matches: a NUL in line 3",
              data="\n".join(ms).encode())

        # a line too long, and an endless stream of empty lines, both end
        fails(["solve"], ["<stdin>:1:", "longer than"], 1, "solve: a line of 1 MB", data=b"1" * (1 << 20))
        r = run(["solve"], data=b"\n" * 4000001, timeout=30)
        check(r is not None and r[0] == 1 and "more than 4000000 lines" in r[2],
              "solve: 4,000,001 empty lines: %r" % (r,))

        # a FIFO as manifest.txt, as --config, as a frame file
        fdir = os.path.join(t, "fifoseq")
        os.mkdir(fdir)
        os.mkfifo(os.path.join(fdir, "manifest.txt"))
        fails(["frames", fdir], [os.path.join(fdir, "manifest.txt"), "not a regular file"], 1, "frames: a FIFO manifest")
        out = os.path.join(t, "calib.yaml")
        fails(["rig", "--camera", "replay:" + fdir, "--pan", "replay", "--tilt", "replay", "--settle", "0", "--out", out],
              [os.path.join(fdir, "manifest.txt")], 1, "rig --camera replay: a FIFO manifest")
        cfifo = os.path.join(t, "rig.conf")
        os.mkfifo(cfifo)
        fails(RIG + ["--config", cfifo, "--out", out], ["--config", cfifo, "not a regular file"], 2,
              "rig: a FIFO --config")
        check(not os.path.exists(out), "rig with a FIFO --config wrote %s" % out)
        sdir = os.path.join(t, "seq")
        shutil.copytree(SEQ, sdir)
        os.remove(os.path.join(sdir, "frame01.pgm"))
        os.mkfifo(os.path.join(sdir, "frame01.pgm"))
        fails(["frames", sdir], ["frame01.pgm", "not a regular file"], 1, "frames: a FIFO frame file")

        # normal inputs still work, against independent truth
        r = run(["solve"], data=homographies().encode())
        check(r is not None and r[0] == 0, "solve homographies: %r" % (r,))
        if r and r[0] == 0:
            k_close(r[1], TRUTH, 1e-6, "solve homographies")
        hfile = os.path.join(t, "h.txt")
        with open(hfile, "w") as f:
            f.write(homographies())
        r = run(["solve", hfile])
        check(r is not None and r[0] == 0, "solve FILE: %r" % (r,))
        r = run(["solve", "--matches", "--size", "640x480"], data=matches().encode())
        check(r is not None and r[0] == 0, "solve --matches: %r" % (r,))
        if r and r[0] == 0:
            k_close(r[1], TRUTH, 1e-4, "solve --matches")
        r = run(["frames", SEQ], timeout=60)
        check(r is not None and r[0] == 0, "frames %s: %r" % (SEQ, r))
        if r and r[0] == 0:
            # the manifest's rendered truth: K 290 295 0.5 163 117
            k_close(r[1], {"fx": 290, "fy": 295, "cx": 163, "cy": 117}, 0.02, "frames seq_astronaut")
        conf = os.path.join(t, "ok.conf")
        with open(conf, "w") as f:
            f.write("# a regular config file\nsettle 0\n")
        r = run(RIG + ["--config", conf, "--out", out], timeout=60)
        check(r is not None and r[0] == 0 and os.path.exists(out), "rig --config FILE: %r" % (r,))

        # the calibration `point --calib` reads: a FIFO and a NUL are refused,
        # the file itself still aims
        if os.path.exists(out):
            pfifo = os.path.join(t, "calib.fifo")
            os.mkfifo(pfifo)
            fails(["point", "--calib", pfifo, "--from", "5,-3", "10", "200"], [pfifo, "not a regular file"], 1,
                  "point: a FIFO --calib")
            with open(out, "rb") as f:
                lines = f.read().split(b"\n")
            lines[3] += b"\0"
            nfile = os.path.join(t, "nul.yaml")
            with open(nfile, "wb") as f:
                f.write(b"\n".join(lines))
            fails(["point", "--calib", nfile, "--from", "5,-3", "10", "200"], [nfile + ":4:", "NUL"], 1,
                  "point: a NUL in the calibration's line 4")
            r = run(["point", "--calib", out, "--from", "5,-3", "10", "200"])
            check(r is not None and r[0] == 0 and "pan_deg" in r[1], "point --calib FILE: %r" % (r,))
    finally:
        shutil.rmtree(t, ignore_errors=True)
    print("test_bounded: %d passed, %d failed" % (passed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
