/* Bare-metal start-up for the Cortex-M4F test image (fxtquad export-c --target cortex-m4f).
 * Vector table, reset handler (FPU on, .data copied, .bss zeroed, main called), and exit
 * through Arm semihosting (SYS_EXIT_EXTENDED) with main's return value. */
    .syntax unified
    .cpu cortex-m4
    .thumb

    .section .vectors, "a"
    .word __stack_top
    .word fq_reset
    .rept 14
    .word fq_fault
    .endr

    .section .text.fq_reset, "ax"
    .thumb_func
    .global fq_reset
fq_reset:
    ldr r0, =0xE000ED88          /* CPACR: full access to CP10 and CP11 (the FPU) */
    ldr r1, [r0]
    orr r1, r1, #(0xF << 20)
    str r1, [r0]
    dsb
    isb
    ldr r0, =__data_load
    ldr r1, =__data_start
    ldr r2, =__data_end
1:  cmp r1, r2
    ittt lo
    ldrlo r3, [r0], #4
    strlo r3, [r1], #4
    blo 1b
    ldr r1, =__bss_start
    ldr r2, =__bss_end
    movs r3, #0
2:  cmp r1, r2
    itt lo
    strlo r3, [r1], #4
    blo 2b
    bl main
    b fq_exit

    .thumb_func
    .global fq_fault
fq_fault:
    movs r0, #99
    /* fall through */
    .thumb_func
    .global fq_exit
fq_exit:                          /* r0: exit status */
    sub sp, sp, #8
    ldr r1, =0x20026             /* ADP_Stopped_ApplicationExit */
    str r1, [sp]
    str r0, [sp, #4]
    movs r0, #0x20               /* SYS_EXIT_EXTENDED */
    mov r1, sp
    bkpt 0xab
3:  b 3b
    .pool
