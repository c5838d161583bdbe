/* Bare-metal start of the Cortex-M4F test image on QEMU's MPS2 AN386 board (embedded/mps2_an386.ld):
 * the vector table, the FPU switched on before any float instruction, .bss cleared, newlib's
 * semihosting handles opened (stdin, stdout and the exit status go through the debugger
 * interface QEMU emulates), then main and exit. Used by embedded/build.py only.
 */
#include <stdlib.h>

extern int main(void);
extern void initialise_monitor_handles(void);
extern unsigned long __bss_start__, __bss_end__, __stack_top;

void Reset_Handler(void);

static void fault(void)
{
    for (;;) {
    }
}

/* Initial stack pointer, then reset, NMI, hard fault, memory, bus and usage faults, ... */
__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))&__stack_top, Reset_Handler, fault, fault, fault, fault, fault, 0, 0, 0, 0,
    fault, fault, 0, fault, fault,
};

void Reset_Handler(void)
{
    unsigned long *p;
    /* CPACR: full access to coprocessors 10 and 11 (the single-precision FPU) */
    *(volatile unsigned long *)0xE000ED88UL |= 0xFUL << 20;
    __asm volatile("dsb\n\tisb");
    for (p = &__bss_start__; p < &__bss_end__; ++p) {
        *p = 0;
    }
    initialise_monitor_handles();
    exit(main());
}
