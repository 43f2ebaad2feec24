/* SPDX-License-Identifier: MIT */
/* The routine's clock on a POSIX host (see posix_clock.h). */
#include "posix_clock.h"

#include <errno.h>
#include <time.h>

static long mono_ms(void *ctx)
{
    (void)ctx;
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)t.tv_sec * 1000 + t.tv_nsec / 1000000;
}

static void sleep_ms(void *ctx, int ms)
{
    (void)ctx;
    struct timespec t = {ms / 1000, (long)(ms % 1000) * 1000000L};
    while (nanosleep(&t, &t) != 0 && errno == EINTR) {
    }
}

const ptcal_clock_ops ptcal_posix_clock_ops = {.now_ms = mono_ms, .sleep_ms = sleep_ms};
