/* QEMU mps2-an386 (Cortex-M4 with FPU): ZBT SSRAM1 (4 MiB) at 0 holds code and the
 * vector table, SSRAM2/3 (4 MiB) at 0x20000000 data, bss and the stack. The harness and
 * start-up code come first, so that [__law_start, __law_end) holds only the law and the
 * library routines it calls: the range the instruction trace is filtered to. */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(fq_reset)
SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *startup.o(.text .text.*)
        *fq_m4f_main.o(.text .text.*)
        . = ALIGN(4);
        __law_start = .;
        *(.text .text.*)
        . = ALIGN(4);
        __law_end = .;
    } > FLASH
    .rodata : { *(.rodata .rodata.*) . = ALIGN(4); } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    __data_load = LOADADDR(.data);
    .data : { __data_start = .; *(.data .data.*) . = ALIGN(4); __data_end = .; } > RAM AT > FLASH
    .bss (NOLOAD) : { __bss_start = .; *(.bss .bss.* COMMON) . = ALIGN(4); __bss_end = .; } > RAM
    __stack_limit = ORIGIN(RAM) + LENGTH(RAM) - 0x10000;
    __stack_top = ORIGIN(RAM) + LENGTH(RAM);
    /DISCARD/ : { *(.ARM.attributes.discard) }
}
