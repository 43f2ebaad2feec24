#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Grey textures for the renderer from photographs Debian's python3-skimage
ships (skimage.data), written as PGM to host/data/textures.

  astronaut.pgm  NASA photograph of Eileen Collins: public domain
                 (NASA Great Images; "no known copyright restrictions")
  coffee.pgm     coffee cup, courtesy of Pikolo Espresso Bar: CC0 by the
                 photographer, Rachel Michetti

Run once (needs python3-skimage, a development-time dependency only):
  /usr/bin/python3 host/tools/make_textures.py host/data/textures
"""
import os
import sys

import numpy as np
from skimage import data


def grey(rgb):
    g = 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]
    return np.clip(g + 0.5, 0, 255).astype(np.uint8)


def write_pgm(path, img):
    with open(path, "wb") as f:
        f.write(b"P5\n%d %d\n255\n" % (img.shape[1], img.shape[0]))
        f.write(img.tobytes())


def main(out):
    os.makedirs(out, exist_ok=True)
    write_pgm(os.path.join(out, "astronaut.pgm"), grey(data.astronaut()))
    write_pgm(os.path.join(out, "coffee.pgm"), grey(data.coffee()))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "data", "textures"))
