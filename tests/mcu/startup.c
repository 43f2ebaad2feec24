/* SPDX-License-Identifier: MIT */
/* Minimal Cortex-M4F start-up for the qemu mps2-an386 machine: vector
 * table, .data/.bss set-up, FPU enable, then newlib's _start (rdimon
 * semihosting: printf reaches the host, exit(n) becomes qemu's status). */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern void _start(void);

void reset_handler(void);
static void fault_handler(void)
{
    for (;;) {
    }
}

/* SysTick: a firmware that counts time defines its own */
__attribute__((weak)) void systick_handler(void) {}

__attribute__((section(".isr_vector"), used)) static const void *const vectors[16] = {
    &_estack, (void *)reset_handler, (void *)fault_handler, (void *)fault_handler,
    (void *)fault_handler, (void *)fault_handler, (void *)fault_handler, 0, 0, 0, 0,
    (void *)fault_handler, (void *)fault_handler, 0, (void *)fault_handler, (void *)systick_handler};

void reset_handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata)
        *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;)
        *dst++ = 0;
    /* CP10, CP11 full access */
    *(volatile uint32_t *)0xE000ED88 |= (0xFu << 20);
    __asm volatile("dsb\n\tisb");
    _start();
    for (;;) {
    }
}
