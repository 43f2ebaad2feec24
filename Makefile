# SPDX-License-Identifier: MIT
# ptcal - build, test, install.
#
#   make                 libptcal.a, libptcal.so (versioned) and the ptcal CLI (build/double)
#   make REAL=float      the same with the float core (build/float)
#   make SHAPE=size      the core's size shape on the host (default: speed,
#                        or size when OPT has -Os; the Cortex-M build is size)
#   make test            every test: double, float, ASan+UBSan, CLI, core checks
#   make cross CROSS_COMPILE=arm-none-eabi-   the core alone for Cortex-M4F
#   make install PREFIX=/usr/local DESTDIR=   headers, libraries, ptcal.pc, CLI
#   make bench           host benchmarks against OpenCV (installs libopencv-dev)

REAL ?= double
ifeq ($(REAL),float)
  REALDEF := -DPTCAL_REAL_FLOAT=1
else ifeq ($(REAL),double)
  REALDEF :=
else
  $(error REAL must be double or float)
endif

VERSION := 0.1.0
SOVER   := 0
PREFIX  ?= /usr/local
DESTDIR ?=

CC      ?= cc
OPT     ?= -O2
# The core's hot paths are small fixed-size loops: -O3 where the rest is -O2.
CORE_OPT ?= $(patsubst -O2,-O3,$(OPT))
SAN     ?=
B       ?= build/$(REAL)$(if $(SAN),-san)
WARN    := -Wall -Wextra -Werror -Wshadow -Wcast-qual
# The core's shape (src/base/real.h): speed unrolls and specialises the hot
# path, size keeps one compact copy of each step.
SHAPE   ?= $(if $(findstring -Os,$(OPT)),size,speed)
ifeq ($(SHAPE),speed)
  SHAPEDEF := -DPTCAL_SPEED=1
else ifeq ($(SHAPE),size)
  SHAPEDEF := -DPTCAL_SPEED=0
else
  $(error SHAPE must be speed or size)
endif
CORE_CFLAGS := -std=c99 $(WARN) $(CORE_OPT) -fno-math-errno $(REALDEF) $(SHAPEDEF) -Iinclude -Isrc -fPIC $(SAN)
HOST_CFLAGS := -std=c11 $(WARN) $(OPT) $(REALDEF) -Iinclude -Ihost -D_POSIX_C_SOURCE=200809L $(SAN)
LDLIBS  := -lm

# layers.txt: begin (sh host/tools/layers.sh --update writes this block)
# The layer map, generated from host/tools/layers.txt (make check holds every
# #include "..." to it): each folder <- the folders it may include from.
#   include/        <- (only itself)
#   src/base/       <- include/
#   src/linalg/     <- include/ src/base/
#   src/lens/       <- include/ src/base/
#   src/calib/      <- include/ src/base/ src/linalg/
#   src/consensus/  <- include/ src/base/ src/linalg/ src/calib/
#   src/align/      <- include/ src/base/ src/linalg/
#   src/refine/     <- include/ src/base/ src/linalg/ src/calib/ src/lens/
#   src/point/      <- include/ src/base/ src/lens/
#   src/rig/        <- include/ src/base/ src/linalg/ src/lens/ src/calib/ src/consensus/ src/align/ src/refine/
#   drivers/        <- include/
#   host/util/      <- (only itself)
#   host/io/        <- include/
#   ports/          <- include/ host/util/ host/io/
#   host/cli/       <- include/ drivers/ host/util/ host/io/ ports/
#   host/tools/     <- include/ host/util/ host/io/
#   host/harness/   <- (only itself)
#   host/bench/     <- include/
#   host/python/    <- include/
#   host/data/      <- (only itself)
#   examples/       <- include/ drivers/
#   tests/          <- any folder
#   docs/           <- (only itself)
#   .ci/            <- (only itself)
#   mk/             <- (only itself)
# layers.txt: end
CORE_SRC := $(wildcard src/*/*.c)
CORE_OBJ := $(patsubst src/%.c,$(B)/core/%.o,$(CORE_SRC))
include mk/style.mk
CLI_SRC  := $(wildcard host/cli/*.c)
CLI_OBJ  := $(patsubst host/cli/%.c,$(B)/cli/%.o,$(CLI_SRC))
# The host's file readers (PGM/PNG/JPEG frames, the sequence manifest, strict
# text lines, number lists): an archive the CLI, the ports and the tools link.
IO_SRC   := $(wildcard host/io/*.c)
IO_OBJ   := $(patsubst host/io/%.c,$(B)/io/%.o,$(IO_SRC))
IO_HDRS  := $(wildcard host/io/*.h)
# The non-hardware ports (replay, the rig emulator's camera; the simulated
# rig is header-only), beside drivers/.
PORT_SRC := $(wildcard ports/*.c)
PORT_OBJ := $(patsubst ports/%.c,$(B)/ports/%.o,$(PORT_SRC))
HDRS     := $(wildcard include/ptcal/*.h) $(wildcard src/*/*.h)

TESTS    := test_linalg test_calib test_focal test_align test_track test_refine test_rig test_point
TEST_BIN := $(addprefix $(B)/tests/,$(TESTS))
PY       := /usr/bin/python3
# where the Python binding installs: Debian's python3 searches
# $(PREFIX)/lib/python3.N/dist-packages for /usr/local
PYVER    := $(shell $(PY) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null || echo 3)
PYDIR    ?= $(PREFIX)/lib/python$(PYVER)/dist-packages

.PHONY: fuzz all lib cli examples python test test-one test-cli test-python test-shapes test-mcu test-arm64 check cross install uninstall bench mcu-scenes clean deps demo data

all: lib cli $(B)/libptcal_drivers.so.$(VERSION)

lib: $(B)/libptcal.a $(B)/libptcal.so.$(VERSION)

# Drivers (host/Linux): serial servo controllers, ...
# The stepper's GPIO layer for the libgpiod that pkg-config finds: from 2.0
# the v2 API (gpio_v2.c, Debian 13), else v1 (gpio_v1.c, Debian 12).
GPIOD_MAJOR := $(firstword $(subst ., ,$(shell pkg-config --modversion libgpiod 2>/dev/null)))
GPIOD_API := $(if $(filter-out 0 1,$(GPIOD_MAJOR)),2,1)
DRV_SRC := $(filter-out drivers/gpio_v$(if $(filter 2,$(GPIOD_API)),1,2).c,$(wildcard drivers/*.c))
DRV_OBJ := $(patsubst drivers/%.c,$(B)/drivers/%.o,$(DRV_SRC))
$(B)/drivers/%.o: drivers/%.c $(wildcard drivers/*.h) $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -fPIC -Idrivers -c $< -o $@
$(B)/libptcal_drivers.a: $(DRV_OBJ)
	rm -f $@
	$(AR) rcs $@ $^
# ... and shared, so that `pkg-config --libs ptcal-drivers` links as a user
# writes it (its own dependencies recorded in the library)
$(B)/libptcal_drivers.so.$(VERSION): $(DRV_OBJ) $(B)/libptcal.so.$(VERSION) host/ptcal.map
	$(CC) -shared -Wl,-soname,libptcal_drivers.so.$(SOVER) -Wl,--version-script=host/ptcal.map $(SAN) -o $@ \
	    $(DRV_OBJ) -L$(B) -lptcal -lv4l2 -lgpiod $(LDLIBS)
	ln -sf libptcal_drivers.so.$(VERSION) $(B)/libptcal_drivers.so.$(SOVER)
	ln -sf libptcal_drivers.so.$(SOVER) $(B)/libptcal_drivers.so

# examples/: the startup kit's C program (the configs and the unit are text)
examples: $(B)/examples/rig_startup
$(B)/examples/rig_startup: examples/rig_startup.c $(HDRS) $(wildcard drivers/*.h) $(B)/libptcal_drivers.a $(B)/libptcal.a
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Idrivers -o $@ $< $(B)/libptcal_drivers.a $(B)/libptcal.a -lv4l2 -lgpiod $(LDLIBS)
$(B)/tests/test_maestro: tests/test_maestro.c tests/testutil.h $(B)/libptcal_drivers.a $(B)/libptcal.a
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Itests -Idrivers -o $@ $< $(B)/libptcal_drivers.a $(B)/libptcal.a -lcmocka $(LDLIBS)
cli: $(B)/ptcal $(B)/ptcal-render

# The Python binding (host/python/ptcal) beside this build's libptcal.so:
# its declarations are the public headers through the preprocessor, for
# this build's real type (PYTHONPATH=$(B)/python).
python: $(B)/python/ptcal/__init__.py $(B)/python/ptcal/_cdef.h lib
$(B)/python/ptcal/__init__.py: host/python/ptcal/__init__.py
	@mkdir -p $(dir $@)
	cp $< $@
$(B)/python/ptcal/_cdef.h: $(wildcard include/ptcal/*.h) host/python/stub/stddef.h
	@mkdir -p $(dir $@)
	$(CC) -E -P -nostdinc -Ihost/python/stub -Iinclude $(REALDEF) include/ptcal/ptcal.h | grep -v __attribute__ > $@.tmp
	mv $@.tmp $@

$(B)/ptcal-render: host/tools/render.c $(B)/libptcal_io.a $(IO_HDRS) $(HDRS) $(wildcard host/util/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Ihost/io -o $@ host/tools/render.c $(B)/libptcal_io.a -ljpeg -lm

$(B)/io/%.o: host/io/%.c $(IO_HDRS) $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Ihost/io -c $< -o $@
$(B)/libptcal_io.a: $(IO_OBJ)
	rm -f $@
	$(AR) rcs $@ $^

$(B)/core/%.o: src/%.c $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CORE_CFLAGS) -c $< -o $@

$(B)/libptcal.a: $(CORE_OBJ)
	rm -f $@
	$(AR) rcs $@ $^

$(B)/libptcal.so.$(VERSION): $(CORE_OBJ) host/ptcal.map
	$(CC) -shared -Wl,-soname,libptcal.so.$(SOVER) -Wl,--version-script=host/ptcal.map $(SAN) -o $@ $(CORE_OBJ) $(LDLIBS)
	ln -sf libptcal.so.$(VERSION) $(B)/libptcal.so.$(SOVER)
	ln -sf libptcal.so.$(SOVER) $(B)/libptcal.so

$(B)/cli/%.o: host/cli/%.c $(HDRS) $(wildcard host/cli/*.h host/util/*.h) $(IO_HDRS) $(wildcard ports/*.h ports/sim/*.h) \
              $(wildcard drivers/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Iports -Iports/sim -Idrivers -Ihost/io -Ihost/cli -c $< -o $@
$(B)/ports/%.o: ports/%.c $(HDRS) $(wildcard ports/*.h) $(IO_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Iports -Ihost/io -c $< -o $@

$(B)/ptcal: $(CLI_OBJ) $(PORT_OBJ) $(B)/libptcal_io.a $(B)/libptcal_drivers.a $(B)/libptcal.a
	$(CC) $(SAN) -o $@ $(CLI_OBJ) $(PORT_OBJ) $(B)/libptcal_io.a $(B)/libptcal_drivers.a $(B)/libptcal.a \
	    -lv4l2 -lgpiod -lpng -ljpeg $(LDLIBS)

$(B)/tests/%: tests/%.c tests/testutil.h ports/sim/texture.h ports/sim/simrig.h $(B)/libptcal.a
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) $(SHAPEDEF) -Isrc -Itests -Iports/sim -o $@ $< $(B)/libptcal.a -lcmocka $(LDLIBS)

# One configuration's unit tests.
V4L2_WRAP := -Wl,--wrap=v4l2_open,--wrap=v4l2_ioctl,--wrap=v4l2_mmap,--wrap=v4l2_munmap,--wrap=v4l2_close
$(B)/tests/test_v4l2: tests/test_v4l2.c tests/testutil.h $(B)/drivers/v4l2cam.o $(B)/drivers/errmap.o $(B)/libptcal.a
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Itests -Idrivers -o $@ $< $(B)/drivers/v4l2cam.o $(B)/drivers/errmap.o $(B)/libptcal.a $(V4L2_WRAP) -lcmocka $(LDLIBS)

GPIOD_WRAP := -Wl,--wrap=gpiod_line_find,--wrap=gpiod_line_request_output,--wrap=gpiod_line_set_value \
              -Wl,--wrap=gpiod_line_get_value,--wrap=gpiod_line_request_falling_edge_events_flags \
              -Wl,--wrap=gpiod_line_event_wait,--wrap=gpiod_line_event_read,--wrap=gpiod_line_release \
              -Wl,--wrap=gpiod_line_close_chip
# the stepper against a simulated motor: under v1 through gpio_v1.c with
# libgpiod's calls wrapped; under v2 the test stands in for gpio_line.h
STEPPER_MOCK := $(if $(filter 1,$(GPIOD_API)),$(B)/drivers/gpio_v1.o,)
$(B)/tests/test_stepper: tests/test_stepper.c tests/testutil.h $(B)/drivers/stepper.o $(STEPPER_MOCK) $(B)/drivers/errmap.o $(B)/libptcal.a
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) $(if $(STEPPER_MOCK),,-DTEST_GPIO_LAYER) -Itests -Idrivers -o $@ $< $(B)/drivers/stepper.o \
	    $(STEPPER_MOCK) $(B)/drivers/errmap.o $(B)/libptcal.a $(if $(STEPPER_MOCK),$(GPIOD_WRAP)) -lcmocka $(LDLIBS)

$(B)/tests/test_pca9685: tests/test_pca9685.c tests/testutil.h $(B)/libptcal_drivers.a $(B)/libptcal.a
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Itests -Idrivers -o $@ $< $(B)/libptcal_drivers.a $(B)/libptcal.a -lcmocka $(LDLIBS)

DRV_TESTS := $(B)/tests/test_maestro $(B)/tests/test_v4l2 $(B)/tests/test_stepper $(B)/tests/test_pca9685
test-one: $(TEST_BIN) $(DRV_TESTS)
	@set -e; for t in $(TEST_BIN) $(DRV_TESTS); do echo "== $$t"; $$t; done

# CLI tests against one configuration's binary.
$(B)/tests/mkpair: tests/mkpair.c ports/sim/texture.h $(HDRS) $(B)/libptcal.a
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Iports/sim -o $@ $< $(B)/libptcal.a -lm
$(B)/tests/test_pgm: tests/test_pgm.c host/io/pgm.c host/io/pgm.h
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Ihost/io -o $@ tests/test_pgm.c host/io/pgm.c -lcmocka
$(B)/tests/test_json: tests/test_json.c tests/json_check.h host/cli/json.c host/cli/json.h $(HDRS) $(B)/libptcal.a
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -Ihost/cli -Itests -o $@ tests/test_json.c host/cli/json.c $(B)/libptcal.a -lcmocka -lm
$(B)/tests/faultfs.so: tests/fault/faultfs.c
	@mkdir -p $(dir $@)
	$(CC) -shared -fPIC -O1 $(WARN) -o $@ $< -ldl
test-cli: $(B)/ptcal $(B)/ptcal-render $(B)/tests/mkpair $(B)/tests/test_pgm $(B)/tests/test_json $(B)/examples/rig_startup \
          $(B)/tests/faultfs.so
	$(B)/tests/test_pgm
	$(B)/tests/test_json
	$(PY) tests/test_cli.py $(B)/ptcal $(B)/tests/mkpair
	$(PY) tests/test_faults.py $(B)/ptcal $(B)/tests/faultfs.so
	$(PY) tests/test_safety.py $(B)/ptcal
	$(PY) tests/test_bounded.py $(B)/ptcal

# libFuzzer harnesses (tests/fuzz/): clang with ASan, UBSan and
# float-cast-overflow; `make fuzz FUZZ_SECONDS=N` runs each for N seconds.
FUZZ_SECONDS ?= 10
FUZZ_CC      ?= clang
FB           := build/fuzz
FUZZ_OPT     := -O1
FUZZ_FLAGS   = -g $(FUZZ_OPT) -fsanitize=fuzzer,address,undefined,float-cast-overflow -fno-sanitize-recover=all \
                -D_POSIX_C_SOURCE=200809L -Iinclude -Isrc -Ihost/io -Ihost -Itests -Iports -Iports/sim -Idrivers
# the harnesses of the CLI's own files (json, solve, matches, options)
FUZZ_CLI_I   := -Ihost/cli
FUZZERS      := calibrate align refine rig pgm image lines manifest json solve matches options camera
FUZZ_CORE    := $(patsubst src/%.c,$(FB)/core/%.o,$(CORE_SRC))
# clang's optimiser takes two minutes over the PSD null vector's unrolled
# eliminations with the sanitizers on: that one file unoptimised
$(FB)/core/linalg/symnull.o: FUZZ_OPT := -O0
# the refinement's normal-equation loops are three quarters compare
# tracing (a loop counter per multiply-add, no branch an input steers):
# edges only there, so the matches harness runs 5x faster
FUZZ_COV     :=
$(FB)/core/refine/refine.o $(FB)/core/refine/model.o $(FB)/core/refine/fit.o: FUZZ_COV := -fno-sanitize-coverage=trace-cmp
$(FB)/core/%.o: src/%.c $(HDRS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(subst fuzzer,fuzzer-no-link,$(FUZZ_FLAGS)) $(FUZZ_COV) -c $< -o $@
$(FB)/fuzz_calibrate $(FB)/fuzz_align $(FB)/fuzz_refine: $(FB)/fuzz_%: tests/fuzz/fuzz_%.c $(FUZZ_CORE)
	$(FUZZ_CC) $(FUZZ_FLAGS) -o $@ $< $(FUZZ_CORE) -lm
$(FB)/fuzz_pgm: tests/fuzz/fuzz_pgm.c host/io/pgm.c host/io/pgm.h
	@mkdir -p $(FB)
	$(FUZZ_CC) $(FUZZ_FLAGS) -o $@ $< host/io/pgm.c
$(FB)/fuzz_lines: tests/fuzz/fuzz_lines.c host/io/lines.c host/io/lines.h host/io/numlist.c host/io/numlist.h
	@mkdir -p $(FB)
	$(FUZZ_CC) $(FUZZ_FLAGS) -o $@ $< host/io/lines.c host/io/numlist.c
$(FB)/fuzz_rig: tests/fuzz/fuzz_rig.c ports/sim/simrig.h $(FUZZ_CORE)
	$(FUZZ_CC) $(FUZZ_FLAGS) -o $@ $< $(FUZZ_CORE) -lm
$(FB)/fuzz_image: tests/fuzz/fuzz_image.c host/io/image.c host/io/image.h host/io/pgm.c host/io/pgm.h
	@mkdir -p $(FB)
	$(FUZZ_CC) $(FUZZ_FLAGS) -o $@ $< host/io/image.c host/io/pgm.c -lpng -ljpeg
$(FB)/fuzz_json: tests/fuzz/fuzz_json.c host/cli/json.c host/cli/json.h tests/json_check.h $(FUZZ_CORE)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(FUZZ_CLI_I) -o $@ $< host/cli/json.c $(FUZZ_CORE) -lm
$(FB)/fuzz_camera: tests/fuzz/fuzz_camera.c ports/harness_cam.c ports/harness_cam.h $(FUZZ_CORE)
	$(FUZZ_CC) $(FUZZ_FLAGS) -o $@ $< ports/harness_cam.c $(FUZZ_CORE) -lm
# the CLI's own files behind `ptcal solve` and the rig options
FUZZ_CLI := host/cli/json.c host/cli/opts.c host/cli/calflags.c host/cli/refine_host.c host/cli/report.c host/cli/atomic.c \
            host/io/numlist.c host/io/lines.c
$(FB)/fuzz_solve: tests/fuzz/fuzz_solve.c host/cli/solve_cmd.c host/cli/matches.c $(FUZZ_CLI) $(FUZZ_CORE) \
                  $(wildcard host/cli/*.h) $(IO_HDRS)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(FUZZ_CLI_I) -o $@ $< host/cli/solve_cmd.c host/cli/matches.c $(FUZZ_CLI) $(FUZZ_CORE) -lm
$(FB)/fuzz_manifest: tests/fuzz/fuzz_manifest.c host/io/manifest.c host/io/manifest.h host/io/lines.c $(FUZZ_CORE)
	$(FUZZ_CC) $(FUZZ_FLAGS) -o $@ $< host/io/manifest.c host/io/lines.c $(FUZZ_CORE) -lm
$(FB)/fuzz_matches: tests/fuzz/fuzz_solve.c host/cli/solve_cmd.c host/cli/matches.c $(FUZZ_CLI) $(FUZZ_CORE) \
                    $(wildcard host/cli/*.h) $(IO_HDRS)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(FUZZ_CLI_I) -DFUZZ_MATCHES=1 -o $@ $< host/cli/solve_cmd.c host/cli/matches.c $(FUZZ_CLI) \
	    $(FUZZ_CORE) -lm
$(FB)/fuzz_options: tests/fuzz/fuzz_options.c host/cli/rig_opts.c $(FUZZ_CLI) $(FUZZ_CORE) $(wildcard host/cli/*.h) \
                    $(IO_HDRS)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(FUZZ_CLI_I) -o $@ $< host/cli/rig_opts.c $(FUZZ_CLI) $(FUZZ_CORE) -lm
fuzz: $(addprefix $(FB)/fuzz_,$(FUZZERS))
	@sh tests/fuzz/run.sh $(FB) $(FUZZ_SECONDS) $(FUZZERS)

# The Python binding against the bundled data's truth (tests/test_python.py).
test-python: python
	$(PY) tests/test_python.py $(B)

# A speed build's and a size build's `ptcal solve` agree (tests/test_shapes.py).
test-shapes:
	$(MAKE) --no-print-directory REAL=$(REAL) OPT=-Os B=build/$(REAL)-os build/$(REAL)-os/ptcal
	$(MAKE) --no-print-directory REAL=$(REAL) B=build/$(REAL) build/$(REAL)/ptcal
	$(PY) tests/test_shapes.py build/$(REAL)/ptcal build/$(REAL)-os/ptcal

test:
	$(MAKE) --no-print-directory REAL=double test-one test-cli test-python
	$(MAKE) --no-print-directory REAL=float test-one test-cli test-python
	$(MAKE) --no-print-directory REAL=double OPT="-O1 -g" \
	    SAN="-fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer" test-one test-cli
	@# the size-build shapes of the core (PTCAL_SPEED off, as on a Cortex-M) on the host
	@# too, and the two shapes' answers compared
	$(MAKE) --no-print-directory REAL=float OPT=-Os B=build/float-os test-one
	$(MAKE) --no-print-directory REAL=double OPT=-Os B=build/double-os test-one
	$(MAKE) --no-print-directory REAL=float test-shapes
	$(MAKE) --no-print-directory REAL=double test-shapes
	$(MAKE) --no-print-directory check
	@# every libFuzzer harness for FUZZ_SECONDS (10) each
	@if command -v $(FUZZ_CC) >/dev/null; then $(MAKE) --no-print-directory fuzz; \
	else echo "fuzz: skipped ($(FUZZ_CC) missing; host/install-deps.sh installs it)"; fi
	@if command -v qemu-system-arm >/dev/null && command -v arm-none-eabi-gcc >/dev/null; then \
	    $(MAKE) --no-print-directory test-mcu; \
	else echo "test-mcu: skipped (qemu-system-arm or arm-none-eabi-gcc missing; host/install-deps.sh installs them)"; fi
	@if command -v aarch64-linux-gnu-gcc >/dev/null; then $(MAKE) --no-print-directory test-arm64; \
	else echo "test-arm64: skipped (aarch64-linux-gnu-gcc missing; host/install-deps.sh installs it)"; fi
	sh tests/test_install.sh

# The Raspberry Pi build: core, drivers and CLI for arm64 (Debian's cross
# compiler, multiarch libraries), run under qemu-user against the truth.
test-arm64:
	sh tests/test_arm64.sh build/arm64

# The core must not allocate or do I/O; report the Cortex-M4F footprint.
check: lib
	@sh tests/test_check_core.sh
	@sh host/tools/layers.sh --check
	@sh host/tools/check_layers.sh
	@sh tests/test_layers.sh
	@CLANG_FORMAT=$(CLANG_FORMAT) sh host/tools/check_format.sh
	@sh tests/test_format.sh
	@sh tests/test_spdx.sh
	@sh tests/test_abi.sh $(B)/libptcal.a $(REAL)
	@sh host/tools/check_core.sh $(B)/libptcal.a
	@if command -v arm-none-eabi-gcc >/dev/null; then \
	    $(MAKE) --no-print-directory cross REAL=float CROSS_COMPILE=arm-none-eabi- && \
	    $(MAKE) --no-print-directory cross REAL=double CROSS_COMPILE=arm-none-eabi- ; \
	else echo "check: arm-none-eabi-gcc not found, Cortex-M build skipped"; fi
	@# Cortex-M0+, M7 (float and double) and, where installed, RISC-V rv32imafc;
	@# no double-precision helper in any float build
	@sh tests/test_cross_targets.sh build/cross-targets

# Core alone for a Cortex-M4F, with per-function stack usage and call graph.
CROSS_COMPILE ?= arm-none-eabi-
XB := build/cross-$(REAL)
MCU_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os
XSHAPE  ?= size
XCFLAGS := -std=c99 $(WARN) $(MCU_FLAGS) $(REALDEF) -DPTCAL_SPEED=$(if $(filter speed,$(XSHAPE)),1,0) \
           -I$(CURDIR)/include -I$(CURDIR)/src -ffunction-sections -fdata-sections -fno-math-errno \
           -fstack-usage -fcallgraph-info=su
XOBJ := $(patsubst src/%.c,$(XB)/%.o,$(CORE_SRC))
$(XB)/%.o: src/%.c $(HDRS)
	@mkdir -p $(dir $@)
	cd $(dir $@) && $(CROSS_COMPILE)gcc $(XCFLAGS) -c $(CURDIR)/$< -o $(notdir $@)
$(XB)/libptcal.a: $(XOBJ)
	rm -f $@
	$(CROSS_COMPILE)ar rcs $@ $^
# Targets for the float build's calibration core (linalg and calib; the base
# layer's status strings and build record serve every subsystem and are
# reported apart: a firmware linking only ptcal_calibrate with
# --gc-sections does not pull them in): .text <= 16 KiB, worst stack of
# ptcal_calibrate <= 2 KiB.
XLIMITS := $(if $(filter float,$(REAL)),--limit 2048,)
XTEXT   := $(if $(filter float,$(REAL)),16384,0)
XALIGN  := $(filter $(XB)/align/%,$(XOBJ))
XRIG    := $(filter $(XB)/rig/%,$(XOBJ))
XBASE   := $(filter $(XB)/base/%,$(XOBJ))
# the calibration core's budget is ptcal_calibrate's: the panorama start's
# focal estimator (calib/focal.c) and the aligner's n x n Cholesky
# (linalg/spd.c), which it does not call, are reported apart
XFOCAL  := $(filter $(XB)/calib/focal.o $(XB)/linalg/spd.o,$(XOBJ))
XCALIB  := $(filter-out $(XFOCAL),$(filter $(XB)/linalg/% $(XB)/calib/%,$(XOBJ)))
XREFINE := $(filter $(XB)/refine/%,$(XOBJ))
XLENS   := $(filter $(XB)/lens/%,$(XOBJ))
XCONS   := $(filter $(XB)/consensus/%,$(XOBJ))
# aiming (src/point): .text <= 3 KiB (float), stack of ptcal_point <= 512 B
XPOINT  := $(filter $(XB)/point/%,$(XOBJ))
XPTEXT  := $(if $(filter float,$(REAL)),3072,0)
XPLIMIT := $(if $(filter float,$(REAL)),--limit 512,)
# the refinement (src/refine; the lens helpers of src/lens apart): .text
# <= 8 KiB, stack of ptcal_refine <= 2 KiB (float)
XRTEXT  := $(if $(filter float,$(REAL)),8192,0)
cross: $(XB)/libptcal.a
	@$(CROSS_COMPILE)size -t $(XCALIB) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): calibration core .text %d bytes (%.1f KiB), .data %d, .bss %d\n", $$1, $$1/1024, $$2, $$3; \
	    if ($(XTEXT) > 0 && $$1 > $(XTEXT)) { print "cross: calibration .text exceeds $(XTEXT) bytes"; exit 1 } }'
	@$(CROSS_COMPILE)size -t $(XFOCAL) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): focal from single homographies, n x n Cholesky (calib/focal.c, linalg/spd.c) .text %d bytes\n", $$1}'
	@$(CROSS_COMPILE)size -t $(XBASE) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): base (statuses, build record) .text %d bytes\n", $$1}'
	@$(CROSS_COMPILE)size -t $(XCONS) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): robust solve (consensus) .text %d bytes\n", $$1}'
	@$(CROSS_COMPILE)size -t $(XLENS) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): lens model (distort, undistort) .text %d bytes\n", $$1}'
	@$(CROSS_COMPILE)size -t $(XREFINE) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): refinement .text %d bytes (%.1f KiB)\n", $$1, $$1/1024; \
	    if ($(XRTEXT) > 0 && $$1 > $(XRTEXT)) { print "cross: refinement .text exceeds $(XRTEXT) bytes"; exit 1 } }'
	@$(PY) host/tools/stack_usage.py $(XB) --entry ptcal_refine --label "$(REAL)" $(XLIMITS) --brief
	@$(CROSS_COMPILE)size -t $(XALIGN) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): image aligner .text %d bytes (%.1f KiB)\n", $$1, $$1/1024}'
	@$(CROSS_COMPILE)size -t $(XRIG) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): startup routine .text %d bytes (%.1f KiB)\n", $$1, $$1/1024}'
	@$(PY) host/tools/stack_usage.py $(XB) --entry ptcal_calibrate --label "$(REAL)" $(XLIMITS)
	@$(PY) host/tools/stack_usage.py $(XB) --entry ptcal_align --label "$(REAL)" --brief
	@$(PY) host/tools/stack_usage.py $(XB) --entry ptcal_rig_calibrate --label "$(REAL)" --brief
	@$(CROSS_COMPILE)size -t $(XPOINT) | tail -1 | awk '{printf "cross ($(REAL), Cortex-M4F -Os): aiming (point) .text %d bytes (%.1f KiB)\n", $$1, $$1/1024; \
	    if ($(XPTEXT) > 0 && $$1 > $(XPTEXT)) { print "cross: aiming .text exceeds $(XPTEXT) bytes"; exit 1 } }'
	@$(PY) host/tools/stack_usage.py $(XB) --entry ptcal_point --label "$(REAL)" $(XPLIMIT) --brief
	@$(PY) host/tools/stack_usage.py $(XB) --entry ptcal_project --label "$(REAL)" $(XPLIMIT) --brief
	@$(PY) host/tools/stack_usage.py $(XB) --entry ptcal_fov --label "$(REAL)" $(XPLIMIT) --brief

# The float core on an emulated Cortex-M4F (qemu mps2-an386, semihosting).
MCU_ELF := build/mcu/ptcal_mcu.elf
$(MCU_ELF): tests/mcu/mcu_main.c tests/mcu/startup.c tests/mcu/mps2.ld ports/sim/texture.h build/cross-float/libptcal.a
	@mkdir -p build/mcu
	$(CROSS_COMPILE)gcc $(MCU_FLAGS) -DPTCAL_REAL_FLOAT=1 -std=c99 $(WARN) -Iinclude --specs=rdimon.specs \
	    -T tests/mcu/mps2.ld -o $@ tests/mcu/startup.c tests/mcu/mcu_main.c build/cross-float/libptcal.a -lm
# The whole startup routine on the emulated M4F against a rig simulated in
# the firmware (tests/mcu/mcu_rig.c): instructions by -icount, workspace,
# stack, K; fails above the budgets of issue 12.
MCU_RIG_ELF := build/mcu/ptcal_mcu_rig.elf
ICOUNT_SHIFT := 3
build/mcu/texture_flash.h: tests/mcu/gen_texture.py host/data/textures/astronaut.pgm
	@mkdir -p build/mcu
	$(PY) tests/mcu/gen_texture.py host/data/textures/astronaut.pgm 512 512 > $@
$(MCU_RIG_ELF): tests/mcu/mcu_rig.c tests/mcu/startup.c tests/mcu/mps2.ld build/mcu/texture_flash.h build/cross-float/libptcal.a \
                FORCE
	$(CROSS_COMPILE)gcc $(MCU_FLAGS) -DPTCAL_REAL_FLOAT=1 -DICOUNT_SHIFT=$(ICOUNT_SHIFT) -std=c99 $(WARN) -Iinclude \
	    -Ibuild/mcu --specs=rdimon.specs -T tests/mcu/mps2.ld -o $@ tests/mcu/startup.c tests/mcu/mcu_rig.c \
	    build/cross-float/libptcal.a -lm
test-mcu:
	$(MAKE) --no-print-directory REAL=float CROSS_COMPILE=$(CROSS_COMPILE) build/cross-float/libptcal.a
	$(MAKE) --no-print-directory CROSS_COMPILE=$(CROSS_COMPILE) $(MCU_ELF) $(MCU_RIG_ELF)
	timeout 120 qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none \
	    -semihosting-config enable=on,target=native -kernel $(MCU_ELF)
	timeout 600 qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none -icount shift=$(ICOUNT_SHIFT) \
	    -semihosting-config enable=on,target=native -kernel $(MCU_RIG_ELF)

install: all python
	install -d $(DESTDIR)$(PREFIX)/include/ptcal $(DESTDIR)$(PREFIX)/lib/pkgconfig $(DESTDIR)$(PREFIX)/bin
	install -m 644 include/ptcal/*.h $(DESTDIR)$(PREFIX)/include/ptcal/
	install -m 644 $(B)/libptcal.a $(DESTDIR)$(PREFIX)/lib/
	install -m 755 $(B)/libptcal.so.$(VERSION) $(DESTDIR)$(PREFIX)/lib/
	ln -sf libptcal.so.$(VERSION) $(DESTDIR)$(PREFIX)/lib/libptcal.so.$(SOVER)
	ln -sf libptcal.so.$(SOVER) $(DESTDIR)$(PREFIX)/lib/libptcal.so
	install -m 755 $(B)/ptcal $(B)/ptcal-render $(DESTDIR)$(PREFIX)/bin/
	install -d $(DESTDIR)$(PREFIX)/share/doc/ptcal $(DESTDIR)$(PREFIX)/share/man/man1
	install -m 644 LICENSE $(DESTDIR)$(PREFIX)/share/doc/ptcal/
	install -m 644 docs/ptcal.1 $(DESTDIR)$(PREFIX)/share/man/man1/
	install -d $(DESTDIR)$(PREFIX)/include/ptcal/drivers
	install -m 644 drivers/*.h $(DESTDIR)$(PREFIX)/include/ptcal/drivers/
	install -m 644 $(B)/libptcal_drivers.a $(DESTDIR)$(PREFIX)/lib/
	install -m 755 $(B)/libptcal_drivers.so.$(VERSION) $(DESTDIR)$(PREFIX)/lib/
	ln -sf libptcal_drivers.so.$(VERSION) $(DESTDIR)$(PREFIX)/lib/libptcal_drivers.so.$(SOVER)
	ln -sf libptcal_drivers.so.$(SOVER) $(DESTDIR)$(PREFIX)/lib/libptcal_drivers.so
	@# the Python binding, for this build's real type, where Debian's python3 looks
	install -d $(DESTDIR)$(PYDIR)/ptcal
	install -m 644 $(B)/python/ptcal/__init__.py $(B)/python/ptcal/_cdef.h $(DESTDIR)$(PYDIR)/ptcal/
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|$(VERSION)|g' \
	    -e 's|@CFLAGS@|$(REALDEF)|g' host/ptcal-drivers.pc.in > $(DESTDIR)$(PREFIX)/lib/pkgconfig/ptcal-drivers.pc
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|$(VERSION)|g' \
	    -e 's|@CFLAGS@|$(REALDEF)|g' host/ptcal.pc.in > $(DESTDIR)$(PREFIX)/lib/pkgconfig/ptcal.pc
	@# the loader's cache, so that programs find libptcal.so.0 at once; a
	@# staged install (DESTDIR) leaves that to the package's own scripts
	@if [ -z "$(DESTDIR)" ] && command -v ldconfig >/dev/null; then ldconfig; \
	else echo "install: DESTDIR set: run ldconfig on the target after installing"; fi

uninstall:
	rm -rf $(DESTDIR)$(PREFIX)/include/ptcal
	rm -rf $(DESTDIR)$(PYDIR)/ptcal
	rm -f $(DESTDIR)$(PREFIX)/lib/libptcal.* $(DESTDIR)$(PREFIX)/lib/libptcal_drivers.* \
	    $(DESTDIR)$(PREFIX)/lib/pkgconfig/ptcal.pc $(DESTDIR)$(PREFIX)/lib/pkgconfig/ptcal-drivers.pc \
	    $(DESTDIR)$(PREFIX)/bin/ptcal $(DESTDIR)$(PREFIX)/bin/ptcal-render
	rm -rf $(DESTDIR)$(PREFIX)/share/doc/ptcal
	rm -f $(DESTDIR)$(PREFIX)/share/man/man1/ptcal.1

bench: lib cli python
	sh host/install-deps.sh --bench
	$(MAKE) --no-print-directory -C host/bench ROOT=$(CURDIR) B=$(CURDIR)/$(B) TRIALS=$(TRIALS) ATRIALS=$(ATRIALS) \
	    HSEQ=$(HSEQ)
	$(MAKE) --no-print-directory mcu-scenes

# The firmware's rig and routine (tests/mcu/mcu_rig.c) built for the host
# and run over MCU_SCENES placements of its scene: the focal error's
# distribution at 160x120 and 320x240 (a benchmark, not a test).
MCU_SCENES ?= 30
mcu-scenes: build/mcu/texture_flash.h
	$(MAKE) --no-print-directory REAL=float B=build/float build/float/libptcal.a
	$(CC) -O2 -std=c99 $(WARN) -DMCU_HOST -DPTCAL_REAL_FLOAT=1 -Iinclude -Ibuild/mcu -o build/float/mcu_scenes \
	    tests/mcu/mcu_rig.c build/float/libptcal.a -lm
	build/float/mcu_scenes 160 120 $(MCU_SCENES) | tail -1
	build/float/mcu_scenes 320 240 $(MCU_SCENES) | tail -1

# The main job on bundled data: K from each bundled recorded sequence
# (frames -> homographies -> K) and from each bundled homography set,
# printed next to the truth recorded with it.
demo: cli
	@$(PY) host/tools/demo.py $(B) host/data

# Regenerate the bundled reference data (homography sets, sequences).
data: $(B)/ptcal-render
	$(PY) host/tools/make_homographies.py host/data
	sh host/tools/make_sequences.sh $(B)/ptcal-render

deps:
	sh host/install-deps.sh

clean:
	rm -rf build

FORCE:
