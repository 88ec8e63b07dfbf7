# runtime/target/aarch64.mk: `make TARGET=aarch64 ...` (issue 16), included by runtime/rules.mk.
# The executor for 64-bit ARM Linux (Jetson, Raspberry Pi class): Debian's cross gcc, the lcm 1.5.3
# wheel for manylinux_2_28_aarch64 from PyPI (its liblcm.a and headers; pinned by sha256), and
# Debian's arm64 glib (multiarch). Binaries run here under qemu-aarch64-static (VF_RUN) on the
# multiarch arm64 libraries (libc6, glib, the sanitizer runtimes: tools/target/install-deps), as on
# an arm64 Debian: `-L /`. (Not the cross toolchain's sysroot /usr/aarch64-linux-gnu: its ld.so with
# qemu 7.2 hangs in the first pthread_create.)

A64_DIR    := build/aarch64
A64_LCM    := $(A64_DIR)/lcm

VF_CC      := aarch64-linux-gnu-gcc
VF_LCM_INC := $(A64_LCM)/include
VF_LCM_LIB := $(A64_LCM)/lib/liblcm.a
VF_GLIB    := -lglib-2.0
# libsodium for the message tags (can/vf_key.c): Debian's arm64 package (multiarch), as glib
VF_SODIUM  := -lsodium
# ASan's leak checker needs ptrace, which qemu-user lacks (ASan reads its options from the host
# process's environment, so qemu's -E does not reach it); every other check stays on
VF_RUN     := env ASAN_OPTIONS=detect_leaks=0 qemu-aarch64-static -L /
VF_DEPS    := $(A64_LCM)/.stamp

# The Debian packages (tools/target/install-deps), then the wheel, fetched and checked.
$(A64_LCM)/.stamp: runtime/target/aarch64.mk tools/target/fetch_lcm_wheel.py tools/target/install-deps | $(STAMP)
	tools/target/install-deps aarch64
	$(PY) tools/target/fetch_lcm_wheel.py --out $(A64_LCM)
	touch $@
