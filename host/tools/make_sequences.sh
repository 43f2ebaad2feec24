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
# hand-held (as a phone rotated by hand): 640x480 JPEG frames, rotations of
# 10-39 degrees with roll, the camera centre 1-5 cm off the rotation
# centre in front of a near object at 2 m (parallax), a moving disc, auto
# exposure (gain 0.5-2) through gamma and S-shaped tone curves, motion
# blur, vignetting and JPEG artefacts
rm -rf "$D/seq_handheld" "$D/seq_panorama"
"$R" --texture "$D/textures/astronaut.pgm" --out "$D/seq_handheld" --size 640x480 \
    --K 520,522,0,322,238 --tex-scale 0.7 --near 2,0.3,0.22,0.12,0.08 --mover 32 --jpeg 85 --noise 2 \
    --vignette 0.2 --seed 14 \
    --pose 0,0,0 \
    --pose 12,0,6 --centre 0.01,0.005,0 --photometric 0.8,5 --tone 0.9,0.2 \
    --pose -15,5,-10 --centre -0.02,0.01,0.01 --photometric 1.3,-5 --tone 1.2,0 --motion-blur 2,30 \
    --pose 3,14,18 --centre 0.015,-0.02,0 --photometric 0.6,10 --tone 0.8,0.4 \
    --pose 22,-8,-14 --centre 0.03,0,-0.01 --photometric 1.6,-10 --tone 1.1,0.3 --motion-blur 1,0 \
    --pose -24,-9,24 --centre -0.01,-0.03,0.02 --photometric 0.55,8 --tone 0.7,0.5 \
    --pose 30,6,-5 --centre 0.02,0.02,0 --photometric 1.9,-20 --tone 1.3,0.1 \
    --pose -9,-22,12 --centre 0,0.04,0 --photometric 0.7,0 --tone 1,0.6 \
    --pose 36,0,28 --centre -0.03,0.01,-0.02 --photometric 1.2,0 --tone 0.9,0 --motion-blur 2,90 \
    --pose -33,10,-22 --centre 0.05,-0.01,0 --photometric 0.5,12 --tone 1.4,0.2
# a panorama swept by hand (only neighbouring frames overlap the far ones;
# the reference is in the middle): 480x360 JPEG frames 24 degrees apart
"$R" --texture "$D/textures/coffee.pgm" --out "$D/seq_panorama" --size 480x360 \
    --K 420,420,0,241,178 --tex-scale 0.8 --jpeg 90 --noise 1.5 --seed 15 \
    --pose 0,0,0 \
    --pose 24,1,2 --centre 0.01,0,0 --photometric 0.9,4 --tone 1.1,0.1 \
    --pose 48,-1,-3 --centre 0.02,0.01,0 --photometric 0.75,6 --tone 1.2,0.2 \
    --pose -24,2,-2 --centre -0.01,0,0.01 --photometric 1.2,-4 --tone 0.9,0.1 \
    --pose -48,0,3 --centre -0.02,0.01,0 --photometric 1.4,-8 --tone 0.85,0.2
