# SocketCAN (issue 8): the DBC's C encoders/decoders, the CAN backends, and the qemu guest that runs
# them over a real kernel CAN stack (this machine's kernel has none). docs/can.md describes it all.
#
#   make can-host   host-side C tools and unit tests (sanitizers), part of `make test`
#   make qemu-can   the guest's kernel + initramfs, cached under build/qemu/
#   make hil-can    boot the guest and run every CAN test in it; exit 0 only on PASS verdicts

CAN_BUILD  := build/can
QEMU_BUILD := build/qemu
CAN_CC     ?= gcc
CAN_CFLAGS := -std=c11 -Wall -Wextra -Werror -O2 -g
CAN_SAN    := -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
CAN_PROTO  := runtime/can_proto.c runtime/can_proto.h

.PHONY: can-host qemu-can hil-can

# --- host: codec front end and unit tests, built with ASan/UBSan --------------------------------
$(CAN_BUILD)/can_codec: runtime/can_codec.c $(CAN_PROTO) deploy/can/rules.mk
	@mkdir -p $(@D)
	$(CAN_CC) $(CAN_CFLAGS) $(CAN_SAN) runtime/can_codec.c runtime/can_proto.c -o $@

can-host: $(CAN_BUILD)/can_codec ## CAN: host-side codec tools and unit tests (ASan/UBSan)

TEST_DEPS += can-host
