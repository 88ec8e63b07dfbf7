# runtime/target/cortex-m.mk: the bare-metal Cortex-M targets (issue 16), included by cortex-m3.mk
# and cortex-m4.mk (they set CM_CPU, CM_MACHINE). The executor core, the table and the test driver
# tests/c/vf_check.c, built with Debian's gcc-arm-none-eabi and newlib (rdimon: semihosting for
# stdin, stdout and the exit status), run under qemu-system-arm on an MPS2 board. vf-exec itself
# (LCM, SocketCAN, POSIX) is for Linux targets only: `make TARGET=cortex-m3 exec` does not build.

VF_CC      := arm-none-eabi-gcc
# -Os: the size the figures are for; soft float (double is software on an M4F too: its FPU is single)
VF_ARCH    := -mcpu=$(CM_CPU) -mthumb -mfloat-abi=soft -Os -ffunction-sections -fdata-sections \
              --specs=rdimon.specs -T runtime/target/cortex-m.ld -Wl,--gc-sections
VF_LCM_INC := gen/lcmtypes/c
VF_LCM_LIB :=
VF_GLIB    :=
# No sanitizer runtime on bare metal: UBSan's checks trap (an undefined instruction: HardFault,
# QEMU stops with an error), so UB still cannot pass silently.
VF_SAN     := -fsanitize=undefined -fsanitize-undefined-trap-on-error
VF_RUN     := qemu-system-arm -M $(CM_MACHINE) -nographic -monitor none -serial none \
              -semihosting-config enable=on,target=native -kernel
VF_DEPS    := build/$(TARGET)/.deps

build/$(TARGET)/.deps: tools/target/install-deps
	tools/target/install-deps cortex-m
	@mkdir -p $(@D) && touch $@
