/* SPDX-License-Identifier: MIT */
/* One workspace description per subsystem: a slice allocator that runs
 * twice over the same sequence of take() calls, once without a buffer to
 * total the size (the size query) and once with the caller's buffer to carve
 * it, so the layout is written once.  Offsets are aligned from the start of
 * the workspace (whose own alignment the caller guarantees, 8 bytes), so the
 * total does not depend on where the buffer lies.  Sizes saturate at
 * SIZE_MAX (size_t is 32 bits on a Cortex-M); ptcal__arena_size() turns that
 * into 0, the queries' "invalid" answer.  Not installed. */
#ifndef PTCAL_BASE_ARENA_H
#define PTCAL_BASE_ARENA_H

#include <stddef.h>
#include <stdint.h>
#include "base/real.h"

typedef struct ptcal__arena {
    unsigned char *base; /* NULL in the sizing pass */
    size_t used;         /* bytes so far, SIZE_MAX once too large */
    size_t cap;          /* the buffer's size (SIZE_MAX in the sizing pass) */
} ptcal__arena;

/* The sizing pass: take() returns NULL and only counts. */
static inline ptcal__arena ptcal__arena_sizing(void)
{
    ptcal__arena a;
    a.base = NULL;
    a.used = 0;
    a.cap = SIZE_MAX;
    return a;
}

/* The carving pass over buf (cap bytes, 8-aligned). */
static inline ptcal__arena ptcal__arena_carving(void *buf, size_t cap)
{
    ptcal__arena a;
    a.base = (unsigned char *)buf;
    a.used = 0;
    a.cap = cap;
    return a;
}

/* n bytes at the next multiple of align (a power of two, at most 8).  In
 * the carving pass, a pointer into the buffer, or NULL when the slice does
 * not fit (the arena is then full and every later take fails too); in the
 * sizing pass, NULL. */
static inline void *ptcal__take(ptcal__arena *a, size_t n, size_t align)
{
    const size_t mask = align - 1u;
    size_t at = a->used > SIZE_MAX - mask ? SIZE_MAX : (a->used + mask) & ~mask;
    size_t end = ptcal__sz_add(at, n);
    a->used = end;
    if (!a->base || end > a->cap)
        return NULL;
    return a->base + at;
}

/* The total after the takes: 0 when it overflowed (the "invalid" answer). */
static inline size_t ptcal__arena_size(const ptcal__arena *a) { return ptcal__sz_done(a->used); }

/* 1 when the carving pass fitted every slice in its buffer. */
static inline int ptcal__arena_fits(const ptcal__arena *a) { return a->used != SIZE_MAX && a->used <= a->cap; }

#endif
