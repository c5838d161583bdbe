/* QEMU's MPS2 AN386 (Cortex-M4F): 4 MB SSRAM1 at 0 for code and constants, 4 MB SSRAM2/3 at
 * 0x20000000 for data, bss, heap and stack. QEMU loads each segment where it is linked, so .data
 * needs no copy. For embedded/m4f_startup.c. */
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    DATA (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(Reset_Handler)
SECTIONS
{
    .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) KEEP(*(.init)) KEEP(*(.fini)) } > CODE
    .ARM.exidx : { *(.ARM.exidx*) } > CODE
    .data : { *(.data*) } > DATA
    .bss (NOLOAD) : { __bss_start__ = .; *(.bss*) *(COMMON) . = ALIGN(4); __bss_end__ = .; } > DATA
    end = .;
    __end__ = .;
    __stack_top = ORIGIN(DATA) + LENGTH(DATA);
}
