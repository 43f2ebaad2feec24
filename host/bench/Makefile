# SPDX-License-Identifier: MIT
# Host benchmarks (not tests): ptcal against OpenCV 4.6 from Debian's
# libopencv-dev.  Called by the top-level `make bench`.
ROOT ?= ../..
B    ?= $(ROOT)/build/double
CXX  ?= g++
CXXFLAGS := -std=c++17 -O2 -Wall -Wextra -I$(ROOT)/include $(shell pkg-config --cflags opencv4)
LIBS := $(shell pkg-config --libs-only-L opencv4) -lopencv_stitching -lopencv_core -lm
ALIBS := $(shell pkg-config --libs-only-L opencv4) -lopencv_video -lopencv_calib3d -lopencv_features2d \
         -lopencv_imgcodecs -lopencv_imgproc -lopencv_flann -lopencv_core -lm

.PHONY: all run
all: run

$(B)/bench_calib: bench_calib.cpp seed_setup.hpp $(B)/libptcal.a
	$(CXX) $(CXXFLAGS) -o $@ $< $(B)/libptcal.a $(LIBS)

$(B)/bench_refine: bench_refine.cpp seed_setup.hpp $(B)/libptcal.a
	$(CXX) $(CXXFLAGS) -o $@ $< $(B)/libptcal.a $(LIBS)

$(B)/bench_align: bench_align.cpp $(B)/libptcal.a
	$(CXX) $(CXXFLAGS) -o $@ $< $(B)/libptcal.a $(ALIBS)

$(B)/bench_solve_matches: bench_solve_matches.cpp $(B)/libptcal.a
	$(CXX) -std=c++17 -O2 -Wall -Wextra -I$(ROOT)/include -o $@ $< $(B)/libptcal.a -lm

run: $(B)/bench_calib $(B)/bench_refine $(B)/bench_align $(B)/bench_solve_matches
	$(B)/bench_calib $(TRIALS)
	$(B)/bench_solve_matches $(B)/ptcal $(if $(MTRIALS),$(MTRIALS),40)
	$(B)/bench_refine $(RTRIALS)
	/usr/bin/python3 $(ROOT)/host/bench/bench_distorted.py $(B) $(ROOT)/host/data/textures $(DTRIALS)
	$(B)/bench_align $(ROOT)/host/data/textures/astronaut.pgm $(ATRIALS)
	/usr/bin/python3 $(ROOT)/host/bench/bench_handheld.py $(B) $(ROOT)/host/data/textures $(HSEQ)

# The anchors side by side (issue 21): ptcal frames, Hugin's command-line
# pipeline and OpenCV's stitching bundle adjustment on every real set in
# ../shared/data/real (skipped when absent) and on rendered sequences.
.PHONY: real
all: real
real:
	/usr/bin/python3 $(ROOT)/host/bench/bench_real.py $(B) $(ROOT)/../shared/data/real $(ROOT)/host/data/textures
