#!/bin/sh
# SPDX-License-Identifier: MIT
# Render the bundled recorded sequences in host/data from the photograph
# textures (reference data; `make data` runs this).  Usage:
#   host/tools/make_sequences.sh RENDER_BINARY
set -e
R=${1:-build/double/ptcal-render}
D=host/data
rm -rf "$D/seq_astronaut" "$D/seq_coffee" "$D/seq_webcam"
# a 320x240 camera with a little skew and an off-centre principal point;
# pan and tilt axes a few degrees off the camera axes; exposure changes
"$R" --texture "$D/textures/astronaut.pgm" --out "$D/seq_astronaut" --size 320x240 \
    --K 290,295,0.5,163,117 --pan-axis 0.03,1,-0.02 --tilt-axis 1,0.02,0.04 --noise 1 --seed 11 \
    --pose 0,0 --pose 9,0 --photometric 1.06,-4 --pose 0,7 --photometric 0.95,3 --pose -7,-5 --photometric 1.02,0
# a longer lens, square pixels, a different rig misalignment, vignetting
"$R" --texture "$D/textures/coffee.pgm" --out "$D/seq_coffee" --size 320x240 \
    --K 380,380,0,151.5,128.5 --pan-axis -0.04,1,0.03 --tilt-axis 1,-0.03,0.02 --noise 1.5 --vignette 0.15 \
    --tex-scale 0.9 --seed 12 \
    --pose 0,0 --pose 7,0 --photometric 0.97,2 --pose 0,-6 --photometric 1.04,-3 --pose -6,5
# a webcam-like lens: strong barrel distortion (k1 -0.25, k2 0.08), as cheap
# USB cameras have; the linear methods alone are far off here
"$R" --texture "$D/textures/astronaut.pgm" --out "$D/seq_webcam" --size 400x300 \
    --K 330,328,0,203,148 --dist -0.25,0.08 --pan-axis 0.02,1,-0.03 --tilt-axis 1,-0.02,0.03 --noise 1 --seed 13 \
    --pose 0,0 --pose 10,0 --photometric 1.03,-2 --pose 0,8 --pose -10,0 --photometric 0.98,1 --pose 0,-8
