# runtime/target/cortex-m4.mk: `make TARGET=cortex-m4 ...`, an ARM Cortex-M4 on QEMU's MPS2 AN386.
CM_CPU     := cortex-m4
CM_MACHINE := mps2-an386
include runtime/target/cortex-m.mk
