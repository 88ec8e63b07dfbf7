# runtime/: the C executor (issue 4). Included by the Makefile.
#
#   make exec [TASK=tasks/red_blocks]     build/<task>/vf-exec with the table of gen/<task>/
#   make build/<task>/vf-exec             the same, by path
#   make build/<task>/vf-exec-count       + the allocation counter (tests: no allocation after start-up)
#   make build/<task>/vf-check            table + core + executor driven over stdin, ASan/UBSan (tests)
#   make runtime-flags                    the compiler and linker flags below, for the tests
#   make TARGET=aarch64 exec              the same rules cross-built into build/aarch64/<task>/
#                                         (runtime/target/aarch64.mk: compiler, liblcm, glib, qemu)
#
# The table comes from `make gen` (synth/codegen.py writes gen/<task>/vf_table.{c,h}); it is
# remade when any file of its task package or of the generator is newer (below).

# TARGET empty: this machine, into build/<task>/; else runtime/target/$(TARGET).mk sets VF_CC,
# VF_ARCH, VF_LCM_INC, VF_LCM_LIB, VF_GLIB, VF_SAN, VF_RUN (how to run a binary here) and VF_DEPS,
# into build/$(TARGET)/.
TARGET     ?=
VF_OUT     := build$(if $(TARGET),/$(TARGET))
ifneq ($(TARGET),)
include runtime/target/$(TARGET).mk
endif
VF_CC      ?= gcc
# liblcm and its headers come with the lcm wheel in the .venv: Python says where, asked once and
# only when needed (on a fresh machine the bootstrap makes the .venv first).
VF_PYSITE   = $(or $(VF_PYSITE_),$(eval VF_PYSITE_ := $(shell $(PY) -c 'import sysconfig; print(sysconfig.get_path("platlib"))'))$(VF_PYSITE_))
VF_LCM_INC ?= $(VF_PYSITE)/include
VF_LCM_LIB ?= $(VF_PYSITE)/lib/liblcm.a
VF_GLIB    ?= $(shell pkg-config --libs glib-2.0 2>/dev/null || echo -lglib-2.0)
VF_RUN     ?=
VF_DEPS    ?=
VF_ARCH    ?=
VF_WARN    := -Wall -Wextra -Werror -Wshadow -Wconversion
# LCM's headers and lcm-gen's are third-party code: -isystem keeps -Wconversion on ours only
VF_CFLAGS   = -std=c11 $(VF_WARN) -O2 -g $(VF_ARCH) -Iruntime -Ican -isystem gen/lcmtypes/c -isystem $(VF_LCM_INC)
# lcm-gen's C is not -Wconversion clean; it gets the same standard and -Werror without it
VF_GEN_CFLAGS = -std=c11 -Wall -Wextra -Werror -Wno-unused-parameter -O2 -g -Igen/lcmtypes/c -I$(VF_LCM_INC)
# libsodium (can/vf_key.c: HMAC-SHA-256 of the message tags, docs/runtime.md "Security model")
VF_SODIUM  ?= $(shell pkg-config --libs libsodium 2>/dev/null || echo -lsodium)
VF_LDLIBS   = $(VF_LCM_LIB) $(VF_GLIB) $(VF_SODIUM) -lpthread -lm
VF_SAN     ?= -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer

VF_CORE_SRC := runtime/vf_core.c runtime/vf_exec.c runtime/vf_drift.c runtime/transport.c
VF_LCM_SRC  := runtime/vf_lcm.c runtime/vf_main.c runtime/vf_inputs.c can/vf_key.c
VF_HDRS     := $(wildcard runtime/vf_*.h) runtime/transport.h $(CAN_HDR)
VF_MSG_SRC   = $(wildcard gen/lcmtypes/c/vf_*_t.c)
# SocketCAN backend (runtime/can_*.c over the can/ room's library, CAN_SRC of can/rules.mk): the file that
# defines `const vftBackend vft_can` (transport.h) makes --can IFACE work; without it vf-exec
# builds and says "built without SocketCAN". Add new CAN sources to this list.
# can/can_secoc.c: the SecOC-style frame authentication (--key; it uses can/vf_key.c of VF_LCM_SRC, libsodium).
VF_CAN_SRC  ?= $(if $(wildcard runtime/can_transport.c),runtime/can_transport.c runtime/can_exec.c $(filter-out can/vf_key.c,$(CAN_SRC)))

.PHONY: exec runtime-flags gen-inputs

exec: $(VF_OUT)/$(TASKNAME)/vf-exec ## build the C executor for TASK (build/<task>/vf-exec; TARGET=aarch64: build/aarch64/<task>/)

# A table is remade (verifsa gen) when any of its inputs is newer (issue 25, item 5): any file of
# its task package (task.yaml, the model, the transcript, the calibration, ...) or of the generator
# (VF_GEN_SRC = synth/codegen.py's GENERATOR_SOURCES; tests/test_codegen.py compares the lists).
# One rule per task package under tasks/, and one for TASK wherever it is (a TASK outside tasks/
# whose folder name is not one of theirs). The table records the SHA-256 of each input, and
# vf-exec --task-dir (make run) refuses it when one differs. touch: gen leaves an unchanged file's
# time as it was, and make must not remake it again.
VF_GEN_SRC  := $(sort $(wildcard synth/*.py synth/*/*.py synth/*/*/*.py core/*.py core/*/*.py) \
                 runtime/vf_core.h runtime/transport.h $(wildcard lcmtypes/*.lcm))
VF_TASKDIRS := $(patsubst %/task.yaml,%,$(wildcard tasks/*/task.yaml))
VF_TASKDIRS += $(if $(filter $(TASKNAME),$(notdir $(VF_TASKDIRS))),,$(patsubst %/,%,$(TASK)))
# (A pattern rule whose stem is the '.' of the file names: a pattern rule's targets are made
# together by one run of the recipe, in make -n too, where 4.3's `&:` is not.)
define VF_GEN_RULE
gen/$(notdir $(1))/vf_table%c gen/$(notdir $(1))/vf_table%h: $(wildcard $(1)/*) $(VF_GEN_SRC) | $(LCMSTAMP)
	$(VENV)/bin/verifsa gen $(1) && touch gen/$(notdir $(1))/vf_table.c gen/$(notdir $(1))/vf_table.h
endef
$(foreach d,$(VF_TASKDIRS),$(eval $(call VF_GEN_RULE,$(d))))
# other tables (gen/<task>.L<k>/ of deploy/leveltable.py): made by their writer
gen/%/vf_table.c gen/%/vf_table.h:
	@echo "runtime: no table in gen/$*/: run 'make gen TASK=tasks/$*' first" >&2; exit 1

# What the tests use, built once before pytest (make test; tests/README.md "Tests in parallel"):
# every shipped task's table and executor, the counting executor the CAN guest runs, and the
# message library of the generated-code tests (tests/runtime_support.py). Tests bring them up to
# date under a lock (tests/conftest.py make()), so a file run alone builds what it needs, and
# parallel workers never build the same file at once.
VF_TEST_TASKS := $(notdir $(patsubst %/task.yaml,%,$(wildcard tasks/*/task.yaml)))
TEST_DEPS += $(foreach t,$(VF_TEST_TASKS),gen/$(t)/vf_table.c $(VF_OUT)/$(t)/vf-exec) \
             $(VF_OUT)/red_blocks/vf-exec-count $(VF_OUT)/_test/msgs.a

gen-inputs: ## print the generator's sources a table depends on (VF_GEN_SRC; tests compare it with synth/codegen.py)
	@echo $(VF_GEN_SRC)

$(VF_OUT)/%/msgs.a: $(LCMSTAMP) runtime/rules.mk | $(VF_DEPS)
	@mkdir -p $(@D)/msgs
	cd $(@D)/msgs && rm -f *.o && $(VF_CC) $(foreach f,$(VF_GEN_CFLAGS),$(if $(filter -I%,$(f)),-I$(abspath $(f:-I%=%)),$(f))) -c $(addprefix $(CURDIR)/,$(VF_MSG_SRC))
	ar rcs $@ $(@D)/msgs/*.o

$(VF_OUT)/%/vf-exec: gen/%/vf_table.c gen/%/vf_table.h $(VF_CORE_SRC) $(VF_LCM_SRC) $(VF_HDRS) $(VF_CAN_SRC) $(VF_OUT)/%/msgs.a runtime/rules.mk
	$(VF_CC) $(VF_CFLAGS) -Igen/$* $(VF_CORE_SRC) $(VF_LCM_SRC) $(VF_CAN_SRC) gen/$*/vf_table.c $(VF_OUT)/$*/msgs.a $(VF_LDLIBS) -o $@

$(VF_OUT)/%/vf-exec-count: gen/%/vf_table.c gen/%/vf_table.h $(VF_CORE_SRC) $(VF_LCM_SRC) $(VF_HDRS) $(VF_CAN_SRC) runtime/vf_alloc.c $(VF_OUT)/%/msgs.a runtime/rules.mk
	$(VF_CC) $(VF_CFLAGS) -Igen/$* $(VF_CORE_SRC) $(VF_LCM_SRC) $(VF_CAN_SRC) runtime/vf_alloc.c gen/$*/vf_table.c $(VF_OUT)/$*/msgs.a $(VF_LDLIBS) -o $@

$(VF_OUT)/%/vf-check: gen/%/vf_table.c gen/%/vf_table.h $(VF_CORE_SRC) $(VF_HDRS) tests/c/vf_check.c runtime/rules.mk | $(VF_DEPS)
	@mkdir -p $(@D)
	$(VF_CC) $(VF_CFLAGS) $(VF_SAN) -Igen/$* $(VF_CORE_SRC) tests/c/vf_check.c gen/$*/vf_table.c -lm -o $@

runtime-flags: | $(VF_DEPS)
runtime-flags: ## print the executor's compiler and linker flags (used by the tests)
	@echo 'CC=$(VF_CC)'
	@echo 'CFLAGS=$(VF_CFLAGS)'
	@echo 'GEN_CFLAGS=$(VF_GEN_CFLAGS)'
	@echo 'LDLIBS=$(VF_LDLIBS)'
	@echo 'SAN=$(VF_SAN)'
	@echo 'CORE_SRC=$(VF_CORE_SRC)'
	@echo 'LCM_SRC=$(VF_LCM_SRC)'
	@echo 'MSG_SRC=$(VF_MSG_SRC)'
	@echo 'CAN_SRC=$(VF_CAN_SRC)'
	@echo 'OUT=$(VF_OUT)'
	@echo 'RUN=$(VF_RUN)'
