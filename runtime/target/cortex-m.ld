/* runtime/target/cortex-m.ld: the bare-metal image for qemu-system-arm's MPS2 boards (issue 16):
 * code and constants in the 4 MiB at 0 (the table's static const data is flash), data, bss, heap
 * and stack in the 4 MiB SRAM at 0x20000000. QEMU loads every section at its address, so .data
 * needs no copy from flash here (on a real part it would get an LMA in FLASH and a copy loop).
 * Start-up is newlib's rdimon crt0 (_start: zeroes .bss, semihosting argv, calls main). */
MEMORY {
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(_start)
SECTIONS {
  .vectors : { LONG(ORIGIN(RAM) + LENGTH(RAM)); LONG(_start | 1); } > FLASH  /* initial SP, reset */
  .text : { *(.text*) *(.rodata*) KEEP(*(.init)) KEEP(*(.fini)) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  .preinit_array : { PROVIDE_HIDDEN(__preinit_array_start = .); KEEP(*(.preinit_array)) PROVIDE_HIDDEN(__preinit_array_end = .); } > FLASH
  .init_array : { PROVIDE_HIDDEN(__init_array_start = .); KEEP(*(.init_array*)) PROVIDE_HIDDEN(__init_array_end = .); } > FLASH
  .fini_array : { PROVIDE_HIDDEN(__fini_array_start = .); KEEP(*(.fini_array*)) PROVIDE_HIDDEN(__fini_array_end = .); } > FLASH
  .data : { *(.data*) . = ALIGN(4); } > RAM
  .bss : { __bss_start__ = .; *(.bss*) *(COMMON) . = ALIGN(4); __bss_end__ = .; } > RAM
  end = .; _end = .; __end__ = .;
  __stack = ORIGIN(RAM) + LENGTH(RAM);
}
