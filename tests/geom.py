# SPDX-License-Identifier: MIT
"""Ground truth for the Python tests, from the definitions: 3 x 3 products,
rotations (Rodrigues), K and its inverse, H = K R K^-1."""
import math


def mat(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def rot(axis, deg):
    n = math.sqrt(sum(v * v for v in axis))
    x, y, z = (v / n for v in axis)
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    t = 1 - c
    return [[t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c]]


def kmat(fx, fy, s, cx, cy):
    return [[fx, s, cx], [0, fy, cy], [0, 0, 1]]


def kinv(fx, fy, s, cx, cy):
    return [[1 / fx, -s / (fx * fy), (s * cy - cx * fy) / (fx * fy)], [0, 1 / fy, -cy / fy], [0, 0, 1]]


def conj(cam, r):
    """K R K^-1 for cam = (fx, fy, skew, cx, cy) and any 3 x 3 R."""
    return mat(mat(kmat(*cam), r), kinv(*cam))


def homog(cam, axis, deg):
    return conj(cam, rot(axis, deg))
