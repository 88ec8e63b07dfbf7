# runtime/target/cortex-m3.mk: `make TARGET=cortex-m3 ...`, an ARM Cortex-M3 on QEMU's MPS2 AN385.
CM_CPU     := cortex-m3
CM_MACHINE := mps2-an385
include runtime/target/cortex-m.mk
