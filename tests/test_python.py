#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""The Python binding (host/python/ptcal) against independent truth: the
bundled hand-held sequence's true homographies (rendered), K from them,
and every error path raising ptcal.Error.  Usage: test_python.py BUILD_DIR"""
import os
import sys

import numpy as np

B = sys.argv[1]
sys.path.insert(0, os.path.join(B, "python"))
import cv2  # noqa: E402
import ptcal  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
SEQ = os.path.join(HERE, "..", "host", "data", "seq_handheld")
failed = 0


def test(fn):
    global failed
    try:
        fn()
        print("[ OK ] python", fn.__name__)
    except Exception as e:  # report and go on
        failed += 1
        print("[FAIL] python %s: %r" % (fn.__name__, e))
    return fn


def manifest():
    k, hs = None, {}
    for line in open(os.path.join(SEQ, "manifest.txt")):
        w = line.split()
        if w and w[0] == "K":
            k = [float(x) for x in w[1:6]]
        elif w and w[0] == "H" and w[1] != "ref.jpg":
            hs[w[1]] = np.array([float(x) for x in w[2:]]).reshape(3, 3)
    return k, hs


def overlap_error(ht, he, w, h):
    xs, ys = np.meshgrid(np.linspace(0, w - 1, 16), np.linspace(0, h - 1, 12))
    p = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
    qt = ht @ p
    ok = qt[2] > 0
    qt = qt[:2] / qt[2]
    ok &= (qt[0] >= 0) & (qt[0] <= w - 1) & (qt[1] >= 0) & (qt[1] <= h - 1)
    qe = he @ p
    qe = qe[:2] / qe[2]
    return float(np.median(np.hypot(*(qe - qt))[ok]))


@test
def build_info():
    i = ptcal.build_info()
    assert i["real_type"] in ("float", "double") and i["real_size"] in (4, 8) and i["version"] == ptcal.version()


@test
def align_handheld_against_truth():
    _, hs = manifest()
    a = cv2.imread(os.path.join(SEQ, "ref.jpg"), cv2.IMREAD_GRAYSCALE)
    for name in ("frame03.jpg", "frame06.jpg", "frame09.jpg"):
        b = cv2.imread(os.path.join(SEQ, name), cv2.IMREAD_GRAYSCALE)
        H, q = ptcal.align(a, b)
        assert H.shape == (3, 3) and abs(H[2, 2] - 1) < 1e-6, H
        e = overlap_error(hs[name], H, a.shape[1], a.shape[0])
        assert e < 0.5, (name, e, q)
        assert q["ncc"] >= 0.5 and 0 < q["overlap"] <= 1, q
        # colour input gives the same H (converted to grey)
        if name == "frame03.jpg":
            Hc, _ = ptcal.align(cv2.cvtColor(a, cv2.COLOR_GRAY2BGR), cv2.cvtColor(b, cv2.COLOR_GRAY2BGR))
            assert np.allclose(Hc, H, atol=1e-6), (Hc, H)
        # tracked patches obey the true H to a pixel (parallax aside)
        p = ptcal.track(a, b, H)
        assert len(p) >= 30, len(p)
        ht = hs[name]
        q2 = ht @ np.vstack([p[:, 0], p[:, 1], np.ones(len(p))])
        d = np.hypot(q2[0] / q2[2] - p[:, 2], q2[1] / q2[2] - p[:, 3])
        assert np.median(d) < 0.5, np.median(d)


@test
def calibrate_robust_from_true_homographies():
    k, hs = manifest()
    good = list(hs.values())
    r = ptcal.calibrate(good, 640, 480, zero_skew=True)
    assert abs(r["fx"] / k[0] - 1) < 1e-3 and abs(r["fy"] / k[1] - 1) < 1e-3, r
    assert abs(r["cx"] - k[3]) < 0.5 and abs(r["cy"] - k[4]) < 0.5 and r["excluded"] == [], r
    # a homography of another camera among them: left out, named, K unchanged
    bad = good[2].copy()
    bad[0, 1] += 0.3
    r2 = ptcal.calibrate(good[:4] + [bad] + good[4:], 640, 480, zero_skew=True)
    assert r2["excluded"] == [4], r2["excluded"]
    assert abs(r2["fx"] / k[0] - 1) < 2e-3, r2


@test
def errors_raise():
    a = np.zeros((120, 160), np.uint8)
    b = np.zeros((100, 160), np.uint8)
    for fn, args, status in ((ptcal.align, (a, b), "PTCAL_ERR_SIZE"), (ptcal.align, (a, a), "PTCAL_ERR_NO_TEXTURE"),
                             (ptcal.calibrate, ([np.eye(3) * 2], 160, 120), None)):
        try:
            fn(*args)
        except ptcal.Error as e:
            assert status is None or e.status == getattr(ptcal.lib, status), (e.status, status)
            assert str(e)
        else:
            raise AssertionError("no error from %s" % fn.__name__)
    for bad in (np.full((3, 3), np.nan), np.eye(2)):
        try:
            ptcal.calibrate([bad], 160, 120)
        except ValueError:
            pass
        else:
            raise AssertionError("accepted %r" % bad)


@test
def aim_loads_and_points():
    # a model by hand with a closed-form aim (pan about y, tilt about x,
    # gains 1.04 and 0.96: centring the ray (dx, dy, 1) takes pan
    # atan(dx) / 1.04 and tilt -atan2(dy, hypot(dx, 1)) / 0.96), and the
    # same model through a file: scalars, arrays, the inverse, the fov
    import tempfile
    K = np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]])
    with tempfile.TemporaryDirectory() as t:
        path = os.path.join(t, "calib.yaml")
        fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("camera_matrix", K)
        fs.write("distortion_coefficients", np.zeros((1, 5)))
        fs.release()
        with open(path, "a") as f:
            f.write("ptcal_rig:\n   stacking: tilt_on_pan\n   pan_axis: [ 0, 1, 0 ]\n   tilt_axis: [ 1, 0, 0 ]\n"
                    "   pan_gain: 1.04\n   tilt_gain: 0.96\n   pan_zero: 0.\n   tilt_zero: 0.\n")
        for m in (ptcal.load(path), ptcal.Model(K, 640, 480, pan_gain=1.04, tilt_gain=0.96)):
            xs, ys = np.array([0.0, 639, 100, 600]), np.array([0.0, 479, 300, 100])
            p, q = m.point(xs, ys)
            dx, dy = (xs - 320) / 500, (ys - 240) / 500
            tol = 1e-3 if ptcal.build_info()["real_type"] == "float" else 1e-9
            assert np.allclose(p, np.degrees(np.arctan(dx)) / 1.04, atol=tol), p
            assert np.allclose(q, -np.degrees(np.arctan2(dy, np.hypot(dx, 1))) / 0.96, atol=tol), q
            u, v = m.project(p, q, xs, ys)
            assert np.allclose(u, 320, atol=1e-2) and np.allclose(v, 240, atol=1e-2)
            p1, q1 = m.point(820, 240)
            assert abs(p1 - 45 / 1.04) < tol and abs(q1) < tol
            h, vv, d = m.fov()
            assert abs(h - 2 * np.degrees(np.arctan(320 / 500))) < 1e-3 and abs(vv - 2 * np.degrees(np.arctan(240 / 500))) < 1e-3
    # out of reach: non-orthogonal axes 45 degrees apart cannot centre a ray 50 degrees down
    m = ptcal.Model(np.array([[200, 0, 320], [0, 200, 240], [0, 0, 1.0]]), 640, 480, tilt_axis=(1, 1, 0))
    try:
        m.point(320, 479)
    except ptcal.Error as e:
        assert e.status == ptcal.lib.PTCAL_ERR_UNREACHABLE
    else:
        raise AssertionError("reached the unreachable")
    p, q = m.point([320, 320], [479, 400])
    assert np.isnan(p[0]) and np.isfinite(p[1])
    try:
        ptcal.Model(np.eye(3), pan_gain=0)
    except ptcal.Error as e:
        assert e.status == ptcal.lib.PTCAL_ERR_ARG
    else:
        raise AssertionError("accepted a zero gain")


print("python: %d failed" % failed)
sys.exit(1 if failed else 0)
