#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Generate the bundled homography sets in host/data (reference data).

Each file: a header of '#' comments with the true K and the motions, then
one homography per line (9 numbers, row-major, x_i ~ H x_0, OpenCV pixel
convention).  Noisy sets estimate H by a normalised DLT from point matches
with Gaussian noise on the second image, as in the seed's section 5.1.

Usage: /usr/bin/python3 host/tools/make_homographies.py OUTDIR
"""
import math
import os
import sys

import numpy as np


def rot(axis, deg):
    a = np.asarray(axis, float)
    a /= np.linalg.norm(a)
    t = math.radians(deg)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * k @ k


def dlt(x0, x1):
    """Normalised DLT (Hartley): H with x1 ~ H x0."""
    def norm(p):
        c = p.mean(axis=0)
        s = math.sqrt(2) / np.mean(np.linalg.norm(p - c, axis=1))
        return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1]])
    t0, t1 = norm(x0), norm(x1)
    a = []
    for (u, v), (u2, v2) in zip(x0, x1):
        p = t0 @ [u, v, 1]
        q = t1 @ [u2, v2, 1]
        a.append([0, 0, 0, -q[2] * p[0], -q[2] * p[1], -q[2] * p[2], q[1] * p[0], q[1] * p[1], q[1] * p[2]])
        a.append([q[2] * p[0], q[2] * p[1], q[2] * p[2], 0, 0, 0, -q[0] * p[0], -q[0] * p[1], -q[0] * p[2]])
    _, _, vt = np.linalg.svd(np.asarray(a))
    h = vt[-1].reshape(3, 3)
    h = np.linalg.inv(t1) @ h @ t0
    return h / h[2, 2]


def matches(k, r, w, h, n, sigma, rng):
    hh = k @ r @ np.linalg.inv(k)
    x0, x1 = [], []
    while len(x0) < n:
        p = np.array([rng.uniform(0, w - 1), rng.uniform(0, h - 1), 1.0])
        q = hh @ p
        q = q[:2] / q[2]
        if 0 <= q[0] < w and 0 <= q[1] < h:
            x0.append(p[:2])
            x1.append(q + rng.normal(0, sigma, 2))
    return np.asarray(x0), np.asarray(x1)


def write(path, k, w, h, motions, hs, note):
    with open(path, "w") as f:
        f.write("# ptcal homography set: %s\n" % note)
        f.write("# image %dx%d\n" % (w, h))
        f.write("# truth fx=%.6f fy=%.6f skew=%.6f cx=%.6f cy=%.6f\n"
                % (k[0, 0], k[1, 1], k[0, 1], k[0, 2], k[1, 2]))
        for (axis, deg) in motions:
            f.write("# motion axis=(%.4f,%.4f,%.4f) angle=%.3f deg\n" % (axis[0], axis[1], axis[2], deg))
        for hh in hs:
            f.write(" ".join("%.17g" % v for v in hh.ravel()) + "\n")


def main(out):
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(20261213)
    w, h = 752, 582
    k = np.array([[931.954, -0.98802, 386.005], [0, 987.688, 271.862], [0, 0, 1]])
    motions = [((0.05, 1.0, -0.03), 20.0), ((1.0, -0.04, 0.02), -14.0)]
    exact = [k @ rot(a, d) @ np.linalg.inv(k) for a, d in motions]
    write(os.path.join(out, "seed_exact_752x582.txt"), k, w, h, motions, exact,
          "seed section 5.1 camera, pan and tilt, exact")
    noisy = [dlt(*matches(k, rot(a, d), w, h, 100, 0.5, rng)) for a, d in motions]
    write(os.path.join(out, "seed_noisy_752x582.txt"), k, w, h, motions, noisy,
          "same motions, 100 matches per pair, sigma 0.5 px, normalised DLT")
    k2 = np.array([[612.0, 0.0, 331.0], [0, 608.0, 236.0], [0, 0, 1]])
    motions2 = [((0.02, 1.0, 0.04), 8.0 + 4 * i) if i % 2 == 0 else ((1.0, 0.03, -0.05), -6.0 - 3 * i)
                for i in range(6)]
    hs2 = [dlt(*matches(k2, rot(a, d), 640, 480, 200, 0.3, rng)) for a, d in motions2]
    write(os.path.join(out, "rig_vga_6poses.txt"), k2, 640, 480, motions2, hs2,
          "VGA hobby rig, 3 pans and 3 tilts, 200 matches, sigma 0.3 px")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "data"))
