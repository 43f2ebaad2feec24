#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Rig emulator: a Maestro emulator whose virtual servos drive a virtual
camera.  The camera renders the view for the servos' current positions from
a texture, with a known K, rig axes a few degrees off the camera axes and
servo gains that are not exactly nominal, and serves it to ptcal's
"harness:" camera backend over a Unix socket (send b"G", receive one P5 PGM).

Prints two lines: the Maestro pty path, then the camera socket path; serves
until stdin closes.  The truth it renders with is written as JSON to --truth.

Usage: rig_emu.py --texture T.pgm --truth OUT.json [--servo-mode M]
                  [--gains PAN,TILT] [--K fx,fy,skew,cx,cy] [--size WxH]
                  [--camera-fail-after N]
"""
import argparse
import json
import math
import os
import select
import socket
import sys
import tempfile
import tty

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from maestro_emu import Maestro  # noqa: E402


def read_pgm(path):
    with open(path, "rb") as f:
        data = f.read()
    parts = data.split(maxsplit=4)
    assert parts[0] == b"P5"
    w, h, mv = int(parts[1]), int(parts[2]), int(parts[3])
    raw = parts[4][: w * h]
    return np.frombuffer(raw, dtype=np.uint8).reshape(h, w).astype(np.float64) * (255.0 / mv)


def rot(axis, deg):
    a = np.asarray(axis, float)
    a /= np.linalg.norm(a)
    t = math.radians(deg)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * k @ k


class Camera:
    def __init__(self, tex, k, w, h, pan_axis, tilt_axis, gains, seed=3):
        self.tex, self.k, self.w, self.h = tex, k, w, h
        self.pan_axis, self.tilt_axis, self.gains = pan_axis, tilt_axis, gains
        self.rng = np.random.default_rng(seed)
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
        self.pix = np.stack([xs.ravel(), ys.ravel(), np.ones(w * h)])

    def render(self, pan_deg, tilt_deg):
        r = rot(self.pan_axis, self.gains[0] * pan_deg) @ rot(self.tilt_axis, self.gains[1] * tilt_deg)
        kk = np.array([[self.k[0], self.k[2], self.k[3]], [0, self.k[1], self.k[4]], [0, 0, 1]])
        d = r @ np.linalg.inv(kk) @ self.pix          # rays in the reference camera
        th, tw = self.tex.shape
        f = self.k[0]
        u = (tw - 1) / 2 + f * d[0] / d[2]
        v = (th - 1) / 2 + f * d[1] / d[2]
        # mirror beyond the edges, bilinear
        u = np.abs(np.mod(u, 2 * (tw - 1)))
        u = np.where(u > tw - 1, 2 * (tw - 1) - u, u)
        v = np.abs(np.mod(v, 2 * (th - 1)))
        v = np.where(v > th - 1, 2 * (th - 1) - v, v)
        x0 = np.clip(np.floor(u).astype(int), 0, tw - 2)
        y0 = np.clip(np.floor(v).astype(int), 0, th - 2)
        fx, fy = u - x0, v - y0
        t = self.tex
        val = (t[y0, x0] * (1 - fx) + t[y0, x0 + 1] * fx) * (1 - fy) + (t[y0 + 1, x0] * (1 - fx) + t[y0 + 1, x0 + 1] * fx) * fy
        val = val + self.rng.normal(0, 1.0, val.shape)
        img = np.clip(val + 0.5, 0, 255).astype(np.uint8).reshape(self.h, self.w)
        return b"P5\n%d %d\n255\n" % (self.w, self.h) + img.tobytes()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--texture", required=True)
    ap.add_argument("--truth", required=True)
    ap.add_argument("--servo-mode", default="normal", choices=["normal", "silent", "garbage", "slow"])
    ap.add_argument("--gains", default="1.06,0.96")
    ap.add_argument("--K", default="300,305,0.4,164,117")
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--camera-fail-after", type=int, default=0)
    args = ap.parse_args()
    gains = [float(g) for g in args.gains.split(",")]
    k = [float(v) for v in args.K.split(",")]
    w, h = (int(v) for v in args.size.split("x"))
    pan_axis, tilt_axis = [0.035, 1.0, -0.02], [1.0, -0.025, 0.03]
    with open(args.truth, "w") as f:
        json.dump({"fx": k[0], "fy": k[1], "skew": k[2], "cx": k[3], "cy": k[4], "pan_gain": gains[0],
                   "tilt_gain": gains[1], "pan_axis": pan_axis, "tilt_axis": tilt_axis}, f)
    cam = Camera(read_pgm(args.texture), k, w, h, pan_axis, tilt_axis, gains)
    master, slave = os.openpty()
    tty.setraw(slave)
    sockdir = tempfile.mkdtemp(prefix="ptcal_rig_")
    sockpath = os.path.join(sockdir, "camera.sock")
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(sockpath)
    srv.listen(1)
    print(os.ttyname(slave), flush=True)
    print(sockpath, flush=True)
    m = Maestro(6, args.servo_mode)
    pending, clients, frames = b"", [], 0
    try:
        while True:
            r, _, _ = select.select([master, sys.stdin, srv] + clients, [], [], 0.005)
            m.step()
            if sys.stdin in r and not sys.stdin.readline():
                break
            if master in r:
                pending, reply = m.handle(pending + os.read(master, 256))
                if reply:
                    os.write(master, reply)
            if srv in r:
                c, _ = srv.accept()
                clients.append(c)
            for c in [c for c in clients if c in r]:
                req = c.recv(16)
                if not req or (args.camera_fail_after and frames >= args.camera_fail_after):
                    clients.remove(c)
                    c.close()  # unplugged
                    continue
                for _ in req:
                    frames += 1
                    pan = (m.pos[0] / 4.0 - 1500.0) / 10.0    # the servo's commanded-to-degree map
                    tilt = (m.pos[1] / 4.0 - 1500.0) / 10.0
                    c.sendall(cam.render(pan, tilt))
    finally:
        srv.close()
        os.unlink(sockpath)
        os.rmdir(sockdir)


if __name__ == "__main__":
    main()
