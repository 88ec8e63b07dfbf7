# tests/fuzz/: libFuzzer harnesses (issue 15; tests/fuzz/README.md). Included by the Makefile.
#
#   make fuzz [FUZZ_S=60]        build every harness into build/fuzz/, run each for FUZZ_S seconds
#   make fuzz-build              build them only
#   make build/fuzz/fuzz_<name>  one harness (names: FUZZ_HARNESSES)
#
# Debian's clang 14 with libclang-rt-14-dev (libFuzzer), AddressSanitizer + UBSan, every runtime
# source instrumented. The executor harness is built once per task of FUZZ_TASKS against its real
# table from `make gen` (made first if gen/ has none); the table checker's harness mutates the
# tables of FUZZ_TABLE_TASKS. Seeds: tests/fuzz/corpus/<name>/ (tests/fuzz/make_corpus.py).

FUZZ_S          ?= 60
FUZZ_CC         ?= clang
FUZZ_TASKS      ?= red_blocks cross_road
FUZZ_TABLE_TASKS ?= red_blocks cross_road parcel_sort
FUZZ_DIR        := build/fuzz
FUZZ_HARNESSES  := $(addprefix exec_,$(FUZZ_TASKS)) can_codec can_exec table
FUZZ_BINS       := $(addprefix $(FUZZ_DIR)/fuzz_,$(FUZZ_HARNESSES))
FUZZ_SAN        := -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
FUZZ_CFLAGS     := -std=c11 -Wall -Wextra -Werror $(FUZZ_SAN) -Iruntime -Ican -Itests/fuzz -isystem gen/lcmtypes/c
FUZZ_HDRS       := $(wildcard tests/fuzz/*.h) runtime/vf_core.h runtime/vf_exec.h runtime/transport.h $(LCMSTAMP)
# The tables that exist when make starts: a regenerated table rebuilds the harnesses; missing ones
# are made by the stamp's sub-make (a prerequisite naming them would stop at runtime/rules.mk's
# "run make gen first" rule before the sub-make ran).
FUZZ_GEN        := $(wildcard gen/*/vf_table.c gen/*/vf_table.h)

.PHONY: fuzz fuzz-build

fuzz-build: $(FUZZ_BINS) ## build the libFuzzer harnesses into build/fuzz/ (clang, ASan + UBSan)

TEST_DEPS += fuzz-build  # tests/test_fuzz.py runs each harness for a few seconds

fuzz: fuzz-build ## run each libFuzzer harness for FUZZ_S seconds (default 60) from its seed corpus
	$(PY) tests/fuzz/run.py --seconds $(FUZZ_S) $(FUZZ_HARNESSES)

# A table for each task named, from `make gen` (a sub-make, as qemu-can does, if gen/ has none).
$(FUZZ_DIR)/tables.stamp: tests/fuzz/rules.mk
	@for t in $(sort $(FUZZ_TASKS) $(FUZZ_TABLE_TASKS)); do \
	  test -f gen/$$t/vf_table.c || $(MAKE) --no-print-directory gen TASK=tasks/$$t || exit 1; done
	@mkdir -p $(@D) && touch $@

# The executor's input side against TASK's table: LCM decode (vf_lcm.c) + vfe_* + the reference.
$(FUZZ_DIR)/fuzz_exec_%: tests/fuzz/fuzz_exec.c $(FUZZ_HDRS) $(VF_CORE_SRC) runtime/vf_lcm.c runtime/vf_lcm.h can/vf_key.c can/vf_key.h $(LCMSTAMP) $(FUZZ_DIR)/tables.stamp $(FUZZ_GEN)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -Wno-unused-parameter -Igen/$* -isystem gen/lcmtypes/c -isystem $(VF_LCM_INC) \
	    tests/fuzz/fuzz_exec.c $(VF_CORE_SRC) runtime/vf_lcm.c can/vf_key.c gen/$*/vf_table.c \
	    gen/lcmtypes/c/vf_props_t.c gen/lcmtypes/c/vf_arm_status_t.c gen/lcmtypes/c/vf_arm_cmd_t.c \
	    gen/lcmtypes/c/vf_action_t.c gen/lcmtypes/c/vf_exec_status_t.c $(VF_LDLIBS) -o $@

$(FUZZ_DIR)/fuzz_can_codec: tests/fuzz/fuzz_can_codec.c $(FUZZ_HDRS) $(CAN_PROTO) $(CAN_SECOC)
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) tests/fuzz/fuzz_can_codec.c can/can_proto.c can/can_secoc.c can/vf_key.c -lsodium -o $@

$(FUZZ_DIR)/fuzz_can_exec: tests/fuzz/fuzz_can_exec.c $(FUZZ_HDRS) runtime/can_exec.c runtime/can_exec.h $(CAN_PROTO) $(CAN_SECOC)
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) tests/fuzz/fuzz_can_exec.c runtime/can_exec.c can/can_proto.c can/can_secoc.c can/vf_key.c -lsodium -o $@

# The checker on mutated tables: each task's table renamed vf_table_<task>, compiled on its own.
$(FUZZ_DIR)/table_%.o: $(FUZZ_DIR)/tables.stamp $(FUZZ_GEN) runtime/vf_core.h
	$(FUZZ_CC) $(FUZZ_CFLAGS) -Igen/$* -Dvf_table=vf_table_$* -c gen/$*/vf_table.c -o $@

$(FUZZ_DIR)/fuzz_table: tests/fuzz/fuzz_table.c $(FUZZ_HDRS) runtime/vf_core.c $(foreach t,$(FUZZ_TABLE_TASKS),$(FUZZ_DIR)/table_$(t).o)
	$(FUZZ_CC) $(FUZZ_CFLAGS) '-DFZ_TABLE_LIST=$(foreach t,$(FUZZ_TABLE_TASKS),X($(t)))' \
	    tests/fuzz/fuzz_table.c runtime/vf_core.c $(filter %.o,$^) -o $@
