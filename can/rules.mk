# can/: the CAN protocol room (issue 8; issue 14 gave it its own room, can/README.md), shared by the
# robot (runtime/) and the simulator (sim/): the DBC, its C encoders/decoders, the SocketCAN socket,
# SecOC-style frame authentication and the key file + MAC it stands on. Included by the Makefile
# before runtime/rules.mk and sim/rules.mk, which compile CAN_SRC into their binaries. Also here:
# the host-side CAN test programs (tests/c/can_*.c) and the qemu guest that runs the CAN tests over
# a real kernel CAN stack (this machine's kernel has none). docs/can.md describes it all.
#
#   make can-host   host-side C tools and unit tests (sanitizers), part of `make test`
#   make qemu-can   the guest's kernel + initramfs, cached under build/qemu/
#   make hil-can    boot the guest and run every CAN test in it; exit 0 only on PASS verdicts

# The room's library: what runtime/ and sim/ compile (with -Ican), and its headers.
CAN_SRC    := can/can_proto.c can/can_sock.c can/can_secoc.c can/vf_key.c
CAN_HDR    := can/can_proto.h can/can_sock.h can/can_secoc.h can/vf_key.h

CAN_BUILD  := build/can
QEMU_BUILD := build/qemu
CAN_CC     ?= gcc
# -Igen/lcmtypes/c: vf_wire.h (the wire's constants, made by make lcmgen) for can_proto.h
CAN_CFLAGS := -std=c11 -Wall -Wextra -Werror -O2 -g -Ican -Igen/lcmtypes/c
CAN_SAN    := -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
CAN_PROTO  := can/can_proto.c can/can_proto.h $(LCMSTAMP)
CAN_SECOC  := can/can_secoc.c can/can_secoc.h can/vf_key.c can/vf_key.h
CAN_EMPTY  :=
CAN_SPACE  := $(CAN_EMPTY) $(CAN_EMPTY)
CAN_COMMA  := ,

.PHONY: can-host qemu-can hil-can

# --- host: codec front end and unit tests, built with ASan/UBSan --------------------------------
$(CAN_BUILD)/can_codec: tests/c/can_codec.c $(CAN_PROTO) $(CAN_SECOC) can/rules.mk
	@mkdir -p $(@D)
	$(CAN_CC) $(CAN_CFLAGS) $(CAN_SAN) tests/c/can_codec.c can/can_proto.c can/can_secoc.c can/vf_key.c -lsodium -o $@

$(CAN_BUILD)/can_exec_test: tests/c/can_exec_test.c runtime/can_exec.c runtime/can_exec.h runtime/transport.h $(CAN_PROTO) $(CAN_SECOC) $(LCMSTAMP) can/rules.mk
	@mkdir -p $(@D)
	$(CAN_CC) $(CAN_CFLAGS) -Iruntime -Igen/lcmtypes/c $(CAN_SAN) tests/c/can_exec_test.c runtime/can_exec.c can/can_proto.c can/can_secoc.c can/vf_key.c -lsodium -o $@

can-host: $(CAN_BUILD)/can_codec $(CAN_BUILD)/can_exec_test ## CAN: host-side codec tools and unit tests (ASan/UBSan)

TEST_DEPS += can-host

# --- guest tools: plain -O2 builds (the guest gets them with the libraries ldd lists) -----------
CAN_SOCK := can/can_sock.c can/can_sock.h
$(CAN_BUILD)/can_selftest: tests/c/can_selftest.c $(CAN_PROTO) $(CAN_SOCK) can/rules.mk
	@mkdir -p $(@D)
	$(CAN_CC) $(CAN_CFLAGS) tests/c/can_selftest.c can/can_sock.c can/can_proto.c -o $@

# Guest tools that speak LCM too (props_pub: perception's stand-in; rtt: the benchmark).
# liblcm of the .venv's lcm wheel, where Python says it is (runtime/rules.mk asks; any Python >= 3.11)
CAN_PYSITE   = $(VF_PYSITE)
CAN_LCM_CFLAGS = -std=c11 -Wall -Wextra -Werror -Wno-unused-parameter -O2 -g -Igen/lcmtypes/c \
                  -isystem $(CAN_PYSITE)/include
CAN_LCM_LIBS = $(CAN_PYSITE)/lib/liblcm.a $(shell pkg-config --libs glib-2.0 2>/dev/null || echo -lglib-2.0) -lpthread -lm
$(CAN_BUILD)/props_pub: tools/qemu/src/props_pub.c can/vf_key.c can/vf_key.h $(LCMSTAMP) can/rules.mk
	@mkdir -p $(@D)
	$(CAN_CC) $(CAN_LCM_CFLAGS) -Ican tools/qemu/src/props_pub.c can/vf_key.c gen/lcmtypes/c/vf_props_t.c gen/lcmtypes/c/vf_sim_truth_t.c \
	    $(CAN_LCM_LIBS) -lsodium -o $@
$(CAN_BUILD)/rtt: tools/qemu/src/rtt.c $(CAN_PROTO) $(CAN_SOCK) $(CAN_SECOC) $(LCMSTAMP) can/rules.mk
	@mkdir -p $(@D)
	$(CAN_CC) $(CAN_LCM_CFLAGS) tools/qemu/src/rtt.c can/can_proto.c can/can_sock.c can/can_secoc.c \
	    can/vf_key.c gen/lcmtypes/c/vf_arm_cmd_t.c gen/lcmtypes/c/vf_arm_status_t.c $(CAN_LCM_LIBS) -lsodium -o $@

# --- the guest: Debian's standard kernel (fetched, never installed) and a busybox initramfs -----
QEMU_KVER   := $(QEMU_BUILD)/kernel.version
QEMU_INITRD := $(QEMU_BUILD)/initramfs.cpio
CAN_MODULES := can can-raw can-dev vcan
HIL_CAN_TESTS ?= smoke peer episode session
# Guest time from executed instructions (8 ns each; real time while idle): the heartbeat rules
# have 500 ms deadlines, and on a loaded host a TCG guest's clock otherwise jumps whenever qemu
# is descheduled (seen here: 0.5 s gaps in a 100 ms heartbeat at load 8 on 2 cores). The bench
# runs without it, on the wall clock.
HIL_CAN_ICOUNT ?= shift=3,sleep=on
# Binaries the guest tests run: ours, the executor (runtime/rules.mk builds it with the SocketCAN
# backend; the counting build, so the tests see that nothing is allocated after start-up), can-utils (the independent peer), iproute2 (ip -d link).
CAN_EXEC := build/$(TASKNAME)/vf-exec-count  # vf-exec + the allocation counter (prints it at stop)
CAN_SIM := build/sim/vf-sim
CAN_GUEST_BINS := $(CAN_BUILD)/can_selftest $(CAN_BUILD)/props_pub $(CAN_BUILD)/rtt $(CAN_EXEC) $(CAN_SIM)
CAN_GUEST_TOOLS := /usr/bin/candump /usr/bin/cansend /usr/bin/cangen /sbin/ip
CAN_GUEST_FILES := $(wildcard tools/qemu/tests/*.sh) can/verifsa.dbc
CAN_GUEST_MODELS := sim/models/red_blocks.xml

$(QEMU_KVER): tools/qemu/fetch-kernel tools/qemu/extract-vmlinux.py | $(STAMP)
	tools/qemu/fetch-kernel

$(QEMU_INITRD): $(QEMU_KVER) tools/qemu/mkinitramfs.py tools/qemu/init $(CAN_GUEST_BINS) $(CAN_GUEST_FILES) $(CAN_GUEST_MODELS) can/rules.mk
	python3 tools/qemu/mkinitramfs.py --kernel-root $(QEMU_BUILD)/kernel --release $$(cat $(QEMU_KVER)) \
	    $(addprefix --module ,$(CAN_MODULES)) $(addprefix --bin ,$(CAN_GUEST_TOOLS) $(CAN_GUEST_BINS)) \
	    $(foreach f,$(CAN_GUEST_FILES),--file $(f):/tests/$(notdir $(f))) \
	    $(foreach f,$(CAN_GUEST_MODELS),--file $(f):/models/$(notdir $(f))) --init tools/qemu/init -o $@

# The executor in the guest runs TASK's generated table: made first if missing (a sub-make, so
# that this make sees the new file), as on a fresh machine where `make test` comes before `make gen`.
qemu-can: ## CAN: the qemu guest (Debian kernel + busybox initramfs), cached in build/qemu/
	@test -f gen/$(TASKNAME)/vf_table.c || $(MAKE) --no-print-directory gen TASK=$(TASK)
	@$(MAKE) --no-print-directory $(QEMU_INITRD)

# tests/test_can_hil.py boots the guest; make test builds it first (the tests build nothing).
TEST_DEPS += qemu-can

hil-can: qemu-can ## CAN: boot the guest, run the SocketCAN tests in it over vcan0; 0 only on PASS
	python3 tools/qemu/run.py --kernel $(QEMU_BUILD)/vmlinux --initrd $(QEMU_INITRD) \
	    --tests $(subst $(CAN_SPACE),$(CAN_COMMA),$(strip $(HIL_CAN_TESTS))) --out $(QEMU_BUILD)/hil \
	    --timeout 600 --test-timeout 180 --icount $(HIL_CAN_ICOUNT)

# `make bench`: bench/bench_can.py boots the guest with tools/qemu/tests/bench.sh.
BENCH_DEPS += qemu-can
