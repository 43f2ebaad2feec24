# SPDX-License-Identifier: MIT
# Formatting and lint, included by the Makefile after CORE_SRC and
# CORE_CFLAGS are set.
#   make fmt          format every C source in place (.clang-format)
#   make fmt-check    list the files that differ from it, fail if any
#   make lint         clang-tidy (.clang-tidy) over the core with the core's
#                     flags; REAL=float SHAPE=size lints the other branches
# clang-format and clang-tidy 14 come with host/install-deps.sh.
CLANG_FORMAT ?= clang-format
CLANG_TIDY   ?= clang-tidy

.PHONY: fmt fmt-check lint

fmt:
	$(CLANG_FORMAT) --style=file -i $$(sh host/tools/check_format.sh --list)

fmt-check:
	@CLANG_FORMAT=$(CLANG_FORMAT) sh host/tools/check_format.sh

# Findings are reported, not fatal: fix them, or say why not with a
# NOLINT(check-name) comment and its reason.  (clang's count of the
# diagnostics the check list suppresses is dropped.)
lint:
	@echo "lint: clang-tidy over $(words $(CORE_SRC)) core files"
	@$(CLANG_TIDY) --quiet $(CORE_SRC) -- $(CORE_CFLAGS) 2>&1 | grep -v '^[0-9]* warnings\{0,1\} generated\.$$' || true
