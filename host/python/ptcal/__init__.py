# SPDX-License-Identifier: MIT
"""Python binding of libptcal (cffi, ABI mode): numpy in, numpy out.

    import numpy as np, cv2, ptcal
    a = cv2.imread("ref.jpg", cv2.IMREAD_GRAYSCALE)
    b = cv2.imread("frame01.jpg", cv2.IMREAD_GRAYSCALE)
    H, q = ptcal.align(a, b)                   # x_b ~ H x_a, q: quality dict
    r = ptcal.calibrate([H1, H2, H3], a.shape[1], a.shape[0])
    r["K"], r["excluded"]

    model = ptcal.load("calib.yaml")            # ptcal rig's file (or OpenCV's)
    pan, tilt = model.point(812, 143)          # centre what pixel (812, 143) shows
    u, v = model.project(pan, tilt, 812, 143)  # where it lands (arrays too)
    h, v, d = model.fov()

Every failure raises ptcal.Error (its .status is the library's
ptcal_status, its message ptcal_strerror's).  The declarations come from
the public headers run through the C preprocessor at build time (_cdef.h,
`make python`); the library is found through $PTCAL_LIBRARY, then beside
this package (a build tree), then the system's loader (an installed
libptcal.so.0).  The real type (float or double) is read from the library
itself, so one binding serves both builds.
"""
import os

import cffi
import numpy as np

__all__ = ["Error", "align", "track", "calibrate", "build_info", "version", "Model", "load"]

_here = os.path.dirname(os.path.abspath(__file__))
ffi = cffi.FFI()
with open(os.path.join(_here, "_cdef.h")) as _f:
    ffi.cdef(_f.read())


def _load():
    cands = []
    if os.environ.get("PTCAL_LIBRARY"):
        cands.append(os.environ["PTCAL_LIBRARY"])
    cands += [os.path.join(_here, "..", "..", "libptcal.so"), "libptcal.so.0"]
    err = None
    for c in cands:
        try:
            return ffi.dlopen(c)
        except OSError as e:  # not there: try the next
            err = e
    raise OSError("ptcal: cannot load libptcal (%s); set PTCAL_LIBRARY" % err)


lib = _load()
_info = lib.ptcal_build_info()
_real = ffi.string(_info.real_type).decode()
if ffi.sizeof("ptcal_real") != _info.real_size:
    raise ImportError("ptcal: the binding's declarations are for %d-byte reals, the library's are %s"
                      % (ffi.sizeof("ptcal_real"), _real))
_np_real = np.float32 if _real == "float" else np.float64


class Error(Exception):
    """A ptcal_status other than PTCAL_OK."""

    def __init__(self, status, what):
        self.status = int(status)
        super().__init__("%s: %s" % (what, ffi.string(lib.ptcal_strerror(status)).decode()))


def _check(st, what):
    if st != lib.PTCAL_OK:
        raise Error(st, what)


def version():
    return ffi.string(lib.ptcal_version()).decode()


def build_info():
    i = _info
    return {"version": version(), "real_type": _real, "real_size": int(i.real_size),
            "shape": ffi.string(i.shape).decode(), "max_homographies": int(i.max_homographies)}


def _grey(img, what):
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        # colour as OpenCV loads it (BGR), to grey with the Rec. 601 weights
        c = a.astype(np.int64) if a.dtype.kind in "ui" else np.rint(np.clip(a, 0, 255)).astype(np.int64)
        if a.dtype == np.uint16:
            c >>= 8
        a = ((299 * c[..., 2] + 587 * c[..., 1] + 114 * c[..., 0] + 500) // 1000).astype(np.uint8)
    if a.ndim != 2:
        raise ValueError("%s: a grey (H x W) or colour (H x W x 3) image, not shape %s" % (what, a.shape))
    if a.dtype == np.uint16:
        a = (a >> 8)
    elif a.dtype != np.uint8:
        if not np.all(np.isfinite(a)):
            raise ValueError("%s: non-finite pixels" % what)
        a = np.clip(np.rint(a), 0, 255)
    return np.ascontiguousarray(a, dtype=np.uint8)


def _image(a):
    img = ffi.new("ptcal_image *")
    img.width, img.height, img.stride = a.shape[1], a.shape[0], a.strides[0]
    img.data = ffi.cast("const unsigned char *", ffi.from_buffer(a))
    return img


def _mat(h, what, shape=(3, 3)):
    m = np.asarray(h, dtype=np.float64)
    if m.shape != shape:
        raise ValueError("%s: shape %s, not %s" % (what, m.shape, shape))
    if not np.all(np.isfinite(m)):
        raise ValueError("%s: non-finite entries" % what)
    return np.ascontiguousarray(m, dtype=_np_real)


def align(a, b, initial=None, max_points=0, search=None, fallback=True, photometric=True):
    """The homography x_b ~ H x_a between two views, and its quality.

    a, b: grey uint8 images of one size (colour and 16-bit are converted).
    initial: an optional 3x3 start, e.g. K R_commanded K^-1.
    Returns (H as a 3x3 float64 array with H[2,2] = 1, quality dict)."""
    a, b = _grey(a, "a"), _grey(b, "b")
    if a.shape != b.shape:
        raise Error(lib.PTCAL_ERR_SIZE, "align: %dx%d against %dx%d" % (a.shape[1], a.shape[0], b.shape[1], b.shape[0]))
    o = ffi.new("ptcal_align_options *")
    lib.ptcal_align_options_default(o)
    o.max_points = int(max_points)
    if search is not None:
        o.search = int(search)
    o.fallback = 1 if fallback else 0
    o.photometric = 1 if photometric else 0
    if initial is not None:
        h0 = _mat(initial, "initial")
        hbuf = ffi.from_buffer("ptcal_real[]", h0)
        o.initial = hbuf
    n = lib.ptcal_align_workspace_size(a.shape[1], a.shape[0], o.max_points)
    if n == 0:
        raise Error(lib.PTCAL_ERR_ARG, "align: %dx%d frames" % (a.shape[1], a.shape[0]))
    work = np.empty(n // 8 + 1, dtype=np.float64)  # 8-aligned
    h = ffi.new("ptcal_real[9]")
    q = ffi.new("ptcal_align_quality *")
    ia, ib = _image(a), _image(b)
    _check(lib.ptcal_align(ia, ib, o, ffi.from_buffer(work), work.nbytes, h, q), "align")
    H = np.array([h[i] for i in range(9)], dtype=np.float64).reshape(3, 3)
    qd = {k: float(getattr(q, k)) for k in ("rms", "overlap", "gain", "bias", "corner_sigma", "ncc")}
    qd.update({k: int(getattr(q, k)) for k in ("points", "inliers", "iterations", "levels", "feature_matches",
                                                "feature_inliers")})
    qd["path"] = "features" if q.path else "direct"
    return H, qd


def track(a, b, H, max_points=300):
    """Patches of a found in b sub-pixel under the aligned H: an N x 4
    array of (xa, ya, xb, yb)."""
    a, b = _grey(a, "a"), _grey(b, "b")
    if a.shape != b.shape:
        raise Error(lib.PTCAL_ERR_SIZE, "track: the images differ in size")
    h = _mat(H, "H")
    o = ffi.new("ptcal_track_options *")
    lib.ptcal_track_options_default(o)
    o.max_points = int(max_points)
    n = lib.ptcal_track_workspace_size(a.shape[1], a.shape[0], o.radius)
    if n == 0:
        raise Error(lib.PTCAL_ERR_ARG, "track: %dx%d frames" % (a.shape[1], a.shape[0]))
    work = np.empty(n // 8 + 1, dtype=np.float64)
    pts = np.empty((o.max_points, 4), dtype=_np_real)
    cnt = ffi.new("int *")
    _check(lib.ptcal_track(_image(a), _image(b), ffi.from_buffer("ptcal_real[]", h), o, ffi.from_buffer(work),
                           work.nbytes, ffi.from_buffer("ptcal_real[]", pts), o.max_points, cnt), "track")
    return pts[:cnt[0]].astype(np.float64)


_methods = {"auto": 0, "hartley": 1, "formula": 2, "alg1": 3, "alg2": 4}


def calibrate(hs, width, height, method="auto", robust=None, zero_skew=False, square=False):
    """K from homographies of one rotating camera (each 3x3, reference ->
    frame).  robust (default: with three or more) leaves out the ones the
    others disagree with.  Returns a dict: K (3x3), fx, fy, skew, cx, cy,
    method, excluded (indices), motions (angle in degrees, axis, status)."""
    hs = [_mat(h, "homography %d" % i) for i, h in enumerate(hs)]
    if not 1 <= len(hs) <= _info.max_homographies:
        raise Error(lib.PTCAL_ERR_ARG, "calibrate: %d homographies (1 to %d)" % (len(hs), _info.max_homographies))
    if method not in _methods:
        raise ValueError("calibrate: method %r (one of %s)" % (method, ", ".join(_methods)))
    flat = np.ascontiguousarray(np.stack(hs).reshape(-1), dtype=_np_real)
    o = ffi.new("ptcal_options *")
    lib.ptcal_options_default(o)
    o.method = _methods[method]
    # PTCAL_ZERO_SKEW = 1, PTCAL_SQUARE_PIXEL = 2 (macros: not in the declarations)
    o.constraints = (1 if zero_skew else 0) | (2 if square else 0)
    o.width, o.height = float(width), float(height)
    r = ffi.new("ptcal_result *")
    rob = len(hs) >= 3 if robust is None else bool(robust)
    fn = lib.ptcal_calibrate_robust if rob else lib.ptcal_calibrate
    _check(fn(ffi.from_buffer("ptcal_real[]", flat), len(hs), o, r), "calibrate")
    K = np.array([r.K[i] for i in range(9)], dtype=np.float64).reshape(3, 3)
    mot = [{"angle_deg": float(r.motion[i].angle) * 180 / np.pi, "axis": [float(r.motion[i].axis[k]) for k in range(3)],
            "status": int(r.motion[i].status)} for i in range(r.n)]
    return {"K": K, "fx": float(r.fx), "fy": float(r.fy), "skew": float(r.skew), "cx": float(r.cx),
            "cy": float(r.cy), "method": ffi.string(lib.ptcal_method_name(r.method)).decode(),
            "excluded": [i for i in range(r.n) if r.excluded >> i & 1], "motions": mot}


# ---- aiming (ptcal/point.h) ----

TILT_ON_PAN, PAN_ON_TILT = 0, 1  # ptcal_rig_model.stacking (macros: not in the declarations)


class Model:
    """The calibrated rig (ptcal_rig_model): K, the lens k1 k2, the axes in
    the home camera's frame, the servo gains, the zeros, the stacking.
    Conventions as include/ptcal/point.h: degrees as commanded, a positive
    pan turns the view right, a positive tilt up; commands relative to the
    current pose `current` = (pan, tilt) the pixel was seen at.

    By hand: Model(K, width, height, k1=0, k2=0, pan_axis=(0, 1, 0),
    tilt_axis=(1, 0, 0), pan_gain=1, tilt_gain=1, pan_zero=0, tilt_zero=0,
    stacking="tilt_on_pan", pan_limits=None, tilt_limits=None)."""

    def __init__(self, K, width=0, height=0, k1=0.0, k2=0.0, pan_axis=(0, 1, 0), tilt_axis=(1, 0, 0), pan_gain=1.0,
                 tilt_gain=1.0, pan_zero=0.0, tilt_zero=0.0, stacking="tilt_on_pan", pan_limits=None,
                 tilt_limits=None):
        if stacking not in ("tilt_on_pan", "pan_on_tilt"):
            raise ValueError("stacking: tilt_on_pan or pan_on_tilt, not %r" % (stacking,))
        k = _mat(K, "K")
        m = ffi.new("ptcal_rig_model *")
        for i in range(9):
            m.K[i] = k.reshape(-1)[i]
        m.k1, m.k2, m.width, m.height = float(k1), float(k2), int(width), int(height)
        for i in range(3):
            m.pan_axis[i], m.tilt_axis[i] = float(pan_axis[i]), float(tilt_axis[i])
        m.pan_gain, m.tilt_gain, m.pan_zero, m.tilt_zero = float(pan_gain), float(tilt_gain), float(pan_zero), \
            float(tilt_zero)
        m.stacking = TILT_ON_PAN if stacking == "tilt_on_pan" else PAN_ON_TILT
        if pan_limits is not None:
            m.pan_min, m.pan_max = float(pan_limits[0]), float(pan_limits[1])
        if tilt_limits is not None:
            m.tilt_min, m.tilt_max = float(tilt_limits[0]), float(tilt_limits[1])
        _check(lib.ptcal_rig_model_check(m), "Model")
        self._m = m

    @property
    def K(self):
        return np.array([self._m.K[i] for i in range(9)], dtype=np.float64).reshape(3, 3)

    def _each(self, fn, args, what):
        # scalars: a tuple of floats, or ptcal.Error; arrays (broadcast): two
        # arrays, NaN where the call fails (out of reach, out of view)
        arrs = np.broadcast_arrays(*[np.asarray(a, dtype=np.float64) for a in args])
        out = ffi.new("ptcal_real[2]")
        if arrs[0].ndim == 0:
            _check(fn(self._m, *[float(a) for a in arrs], out, out + 1), what)
            return float(out[0]), float(out[1])
        r0, r1 = np.full(arrs[0].shape, np.nan), np.full(arrs[0].shape, np.nan)
        for idx in np.ndindex(arrs[0].shape):
            if fn(self._m, *[float(a[idx]) for a in arrs], out, out + 1) == lib.PTCAL_OK:
                r0[idx], r1[idx] = out[0], out[1]
        return r0, r1

    def point(self, x, y, to=None, current=(0.0, 0.0)):
        """The (pan, tilt) move, degrees, that brings what pixel (x, y)
        shows now to pixel `to` (default the principal point)."""
        u, v = (self._m.K[2], self._m.K[5]) if to is None else to
        return self._each(lib.ptcal_point, (current[0], current[1], x, y, u, v), "point")

    def project(self, pan, tilt, x, y, current=(0.0, 0.0)):
        """Where what pixel (x, y) shows now lands after the (pan, tilt)
        move: (u, v)."""
        return self._each(lib.ptcal_project, (current[0], current[1], pan, tilt, x, y), "project")

    def fov(self):
        """(horizontal, vertical, diagonal) field of view through the lens, degrees."""
        f = ffi.new("ptcal_real[3]")
        _check(lib.ptcal_fov(self._m, f, f + 1, f + 2), "fov")
        return float(f[0]), float(f[1]), float(f[2])


def _yaml_list(text, start):
    i = text.index("[", start)
    j = text.index("]", i)
    return [float(x) for x in text[i + 1:j].replace(",", " ").split()]


def load(path):
    """A Model from an OpenCV FileStorage YAML: ptcal rig's (its ptcal_rig
    section gives the axes, gains, zeros, stacking and limits) or any file
    with camera_matrix and distortion_coefficients (then nominal axes and
    gains 1).  Raises ValueError for a file that is no such calibration."""
    import re
    text = open(path).read()
    top = {}  # top-level key -> offset of its value
    sect = {}  # ptcal_rig's keys -> their values' offsets
    cur = None
    pos = 0
    for line in text.splitlines(True):
        m = re.match(r"( *)([A-Za-z_][A-Za-z0-9_]*):", line)
        if m:
            if not m.group(1):
                cur = m.group(2)
                top[cur] = pos + m.end()
            elif cur == "ptcal_rig" and len(m.group(1)) == 3:
                sect[m.group(2)] = pos + m.end()
            elif m.group(2) == "data" and cur in ("camera_matrix", "distortion_coefficients"):
                top[cur + ".data"] = pos + m.end()
        pos += len(line)

    def num(off):
        return float(re.match(r"\s*([-+0-9.eE]+)", text[off:]).group(1))

    if "camera_matrix.data" not in top:
        raise ValueError("%s: no camera_matrix" % path)
    K = _yaml_list(text, top["camera_matrix.data"])
    d = _yaml_list(text, top["distortion_coefficients.data"]) if "distortion_coefficients.data" in top else [0, 0]
    if len(K) != 9 or len(d) < 2:
        raise ValueError("%s: camera_matrix of 9 and distortion_coefficients of at least 2 numbers expected" % path)
    if any(d[2:]):
        raise ValueError("%s: distortion beyond k1 k2 (p1 p2 k3 ...) is not modelled" % path)
    kw = {"width": int(num(top["image_width"])) if "image_width" in top else 0,
          "height": int(num(top["image_height"])) if "image_height" in top else 0, "k1": d[0], "k2": d[1]}
    for key, name in (("pan_axis", "pan_axis"), ("tilt_axis", "tilt_axis")):
        if key in sect:
            kw[name] = _yaml_list(text, sect[key])
        elif key in top:
            kw[name] = _yaml_list(text, top[key])
    for key, old in (("pan_gain", "pan_servo_gain"), ("tilt_gain", "tilt_servo_gain")):
        if key in sect:
            kw[key] = num(sect[key])
        elif old in top:
            kw[key] = num(top[old])
    for key in ("pan_zero", "tilt_zero"):
        if key in sect:
            kw[key] = num(sect[key])
    for ax in ("pan", "tilt"):
        if ax + "_min" in sect and ax + "_max" in sect:
            kw[ax + "_limits"] = (num(sect[ax + "_min"]), num(sect[ax + "_max"]))
    if "stacking" in sect:
        kw["stacking"] = text[sect["stacking"]:].split()[0]
    return Model(np.array(K).reshape(3, 3), **kw)
