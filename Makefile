# verifsa: task text -> verified controller -> C executor on a (simulated) robot.
# `make help` lists the targets. Every target bootstraps what it needs (tools/bootstrap).

TASK     ?= tasks/red_blocks
TASKNAME := $(notdir $(abspath $(TASK)))
GEN      := gen/$(TASKNAME)
VENV     := .venv
PY       := $(VENV)/bin/python
STAMP    := $(VENV)/.bootstrap-stamp
LCMGEN   := $(VENV)/bin/lcm-gen
LCMTYPES := $(wildcard lcmtypes/*.lcm)
LCMSTAMP := gen/lcmtypes/.stamp
# This checkout's code first, whichever checkout the .venv's editable install points at.
export PYTHONPATH := $(CURDIR):$(CURDIR)/gen/lcmtypes/python

.PHONY: help bootstrap lcmgen gen run test replay bench clean format format-check
.DEFAULT_GOAL := help

help: ## list the targets
	@awk 'BEGIN {FS = ":.*## "} /^[a-zA-Z_-]+:.*## / {printf "  make %-25s %s\n", $$1, $$2}' $(MAKEFILE_LIST)
	@echo "  variables: TASK=$(TASK)  DURATION=<s> (make run)  LOG=<file> (make replay)  FUZZ_S=<s> (make fuzz)"
	@echo "  TARGET=aarch64|cortex-m3|cortex-m4 (make exec, runtime rules)"
	@echo "  make run VIEW=1: also the browser view; verifsa view LOG, verifsa export LOG --mcap OUT.mcap"

bootstrap: $(STAMP) ## install missing Debian packages and the pinned .venv (idempotent)

$(STAMP): requirements.txt pyproject.toml tools/bootstrap tools/apt-packages.txt
	tools/bootstrap

lcmgen: $(LCMSTAMP) ## generate C and Python message code from lcmtypes/*.lcm into gen/lcmtypes/

# Generated files depend on their sources and on the generator.
$(LCMSTAMP): $(LCMTYPES) $(STAMP)
	rm -rf gen/lcmtypes && mkdir -p gen/lcmtypes/c gen/lcmtypes/python
	$(LCMGEN) -c --c-cpath gen/lcmtypes/c --c-hpath gen/lcmtypes/c \
	          -p --ppath gen/lcmtypes/python $(LCMTYPES)
	touch $@

# Each room adds its own rules in its rules.mk, and its prerequisites of test and bench.
# can/ comes first: runtime/ and sim/ name its sources (CAN_SRC, CAN_HDR) in their rules.
TEST_DEPS  :=
BENCH_DEPS :=
include $(wildcard can/rules.mk synth/rules.mk runtime/rules.mk sim/rules.mk perception/rules.mk deploy/rules.mk runtime/target/rules.mk)
include $(wildcard tests/fuzz/rules.mk)

# One C style (issue 14): .clang-format, Debian bookworm's clang-format 14 (tools/apt-packages.txt),
# over every hand-written C source and header; not gen/ (generated, byte-identical to the generator).
FORMAT_SRC   := $(wildcard can/*.[ch] runtime/*.[ch] runtime/target/*.[ch] sim/*.[ch] tests/c/*.[ch] \
                  tests/fuzz/*.[ch] tools/qemu/src/*.[ch])
CLANG_FORMAT ?= clang-format
TEST_DEPS    += format-check

format: | $(STAMP) ## apply the C style (.clang-format) to every hand-written C file
	$(CLANG_FORMAT) -i $(FORMAT_SRC)

format-check: | $(STAMP) ## fail if a hand-written C file is not in the style of .clang-format (part of make test)
	$(CLANG_FORMAT) --dry-run -Werror $(FORMAT_SRC)

gen: $(LCMSTAMP) ## synthesize and verify TASK, write gen/<task>/ (exit 0 only if every spec holds)
	$(VENV)/bin/verifsa gen $(TASK)

test: $(LCMSTAMP) $(TEST_DEPS) ## every test: Python, generated-code C tests, integration
	$(PY) -m pytest -q --durations=15 tests

bench: $(LCMSTAMP) $(BENCH_DEPS) ## benchmarks: prints a table, writes bench/results.json (not part of test)
	$(PY) -m bench.run

clean: ## remove generated output, builds and logs (keeps .venv)
	rm -rf gen/lcmtypes $(filter-out gen/README.md,$(wildcard gen/*)) build logs
