/* ring.h — lock-free single-producer / single-consumer ring of struct pen_sample.
 *
 * Realtime rules: the producer side (pw_ring_push) runs on the reader thread, the
 * replay feeder or the benchmark producer: no malloc, no Python, no locks, never
 * blocks — when the ring is full the sample is dropped and counted.  The consumer
 * side (pw_ring_drain) runs on the consumer thread (asyncio, GIL released for the
 * copy).  Exactly one producer thread and one consumer thread at a time.
 *
 * Indices are free-running 64-bit counters (never wrap in practice: 2^64 samples);
 * slot = index & mask, capacity a power of two.  Memory orders (C11 <stdatomic.h>):
 *   producer: writes slots[head & mask], then store-release head;
 *             load-acquire tail before reusing a slot the consumer may still read.
 *   consumer: load-acquire head, copies slots, then store-release tail.
 * So a slot's bytes are visible to the consumer before its index, and the
 * producer never overwrites a slot before the consumer has finished copying it.
 * The two indices sit on separate cache lines to avoid false sharing.
 */
#ifndef PW_RING_H
#define PW_RING_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "sample.h"

#define PW_CACHELINE 64

struct pw_ring {
    /* Producer's cache line. */
    _Alignas(PW_CACHELINE) _Atomic uint64_t head; /* written by the producer (release), read by the consumer (acquire) */
    uint64_t tail_cache;                          /* producer-private copy of tail, refreshed when the ring looks full */
    _Atomic uint64_t dropped;                     /* producer: samples dropped because the ring was full (relaxed) */
    _Atomic uint64_t high_water;                  /* producer: most slots ever in use just after a push (relaxed) */
    /* Consumer's cache line. */
    _Alignas(PW_CACHELINE) _Atomic uint64_t tail; /* written by the consumer (release), read by the producer (acquire) */
    uint64_t head_cache;                          /* consumer-private copy of head */
    /* Read-only after pw_ring_init. */
    _Alignas(PW_CACHELINE) uint64_t capacity;
    uint64_t mask;
    struct pen_sample *slots; /* capacity records, owned by whoever called pw_ring_init */
};

/* size rounded up to a whole number of cache lines.  C11 7.22.3.1 requires the size
 * given to aligned_alloc to be a multiple of the alignment (glibc tolerates others, but
 * other C libraries may return NULL); 0 stays 0.  Returns 0 if the rounding overflows. */
static inline size_t pw_cacheline_size(size_t size)
{
    if (size > SIZE_MAX - (PW_CACHELINE - 1))
        return 0;
    return (size + PW_CACHELINE - 1) / PW_CACHELINE * PW_CACHELINE;
}

/* size bytes (at least 1 cache line) on a cache-line boundary, or NULL; release with free(). */
static inline void *pw_cacheline_alloc(size_t size)
{
    size_t rounded = pw_cacheline_size(size ? size : 1);
    return rounded ? aligned_alloc(PW_CACHELINE, rounded) : NULL;
}

/* capacity must be a power of two >= 2; slots must hold capacity records. */
static inline void pw_ring_init(struct pw_ring *r, struct pen_sample *slots, uint64_t capacity)
{
    atomic_init(&r->head, 0);
    atomic_init(&r->tail, 0);
    atomic_init(&r->dropped, 0);
    atomic_init(&r->high_water, 0);
    r->tail_cache = 0;
    r->head_cache = 0;
    r->capacity = capacity;
    r->mask = capacity - 1;
    r->slots = slots;
}

/* Producer: append up to n samples in order; those that do not fit are dropped
 * and counted.  Returns the number accepted.  Never blocks. */
static inline size_t pw_ring_push(struct pw_ring *r, const struct pen_sample *samples, size_t n)
{
    uint64_t head = atomic_load_explicit(&r->head, memory_order_relaxed); /* own index */
    uint64_t room = r->capacity - (head - r->tail_cache);
    if (room < n) {
        r->tail_cache = atomic_load_explicit(&r->tail, memory_order_acquire);
        room = r->capacity - (head - r->tail_cache);
    }
    size_t take = n < room ? n : (size_t)room;
    if (take) {
        uint64_t first = head & r->mask;
        uint64_t until_end = r->capacity - first;
        if (take <= until_end) {
            memcpy(&r->slots[first], samples, take * sizeof *samples);
        } else {
            memcpy(&r->slots[first], samples, until_end * sizeof *samples);
            memcpy(&r->slots[0], samples + until_end, (take - until_end) * sizeof *samples);
        }
        atomic_store_explicit(&r->head, head + take, memory_order_release);
        /* Occupancy after this push.  tail_cache may be stale (too small), so a
         * would-be new mark is confirmed with a fresh tail before it is stored:
         * the mark stays exact without loading tail on every push. */
        uint64_t used = head + take - r->tail_cache;
        uint64_t mark = atomic_load_explicit(&r->high_water, memory_order_relaxed);
        if (used > mark) {
            r->tail_cache = atomic_load_explicit(&r->tail, memory_order_acquire);
            used = head + take - r->tail_cache;
            if (used > mark)
                atomic_store_explicit(&r->high_water, used, memory_order_relaxed);
        }
    }
    if (take < n)
        atomic_store_explicit(&r->dropped,
                              atomic_load_explicit(&r->dropped, memory_order_relaxed) + (n - take),
                              memory_order_relaxed);
    return take;
}

/* Producer: free slots as the producer sees them (may under-report). */
static inline uint64_t pw_ring_room(struct pw_ring *r)
{
    uint64_t head = atomic_load_explicit(&r->head, memory_order_relaxed);
    r->tail_cache = atomic_load_explicit(&r->tail, memory_order_acquire);
    return r->capacity - (head - r->tail_cache);
}

/* Consumer: copy up to max_n samples, oldest first, into out; returns how many. */
static inline size_t pw_ring_drain(struct pw_ring *r, struct pen_sample *out, size_t max_n)
{
    uint64_t tail = atomic_load_explicit(&r->tail, memory_order_relaxed); /* own index */
    uint64_t avail = r->head_cache - tail;
    if (avail < max_n) {
        r->head_cache = atomic_load_explicit(&r->head, memory_order_acquire);
        avail = r->head_cache - tail;
    }
    size_t take = max_n < avail ? max_n : (size_t)avail;
    if (take) {
        uint64_t first = tail & r->mask;
        uint64_t until_end = r->capacity - first;
        if (take <= until_end) {
            memcpy(out, &r->slots[first], take * sizeof *out);
        } else {
            memcpy(out, &r->slots[first], until_end * sizeof *out);
            memcpy(out + until_end, &r->slots[0], (take - until_end) * sizeof *out);
        }
        atomic_store_explicit(&r->tail, tail + take, memory_order_release);
    }
    return take;
}

/* Plain snapshot of the counters for stats() on any thread. */
struct pw_ring_stats {
    uint64_t written;    /* samples accepted by pw_ring_push */
    uint64_t dropped;    /* samples refused because the ring was full */
    uint64_t high_water; /* most slots in use at a push */
    uint64_t size;       /* samples waiting now */
};

static inline void pw_ring_get_stats(struct pw_ring *r, struct pw_ring_stats *out)
{
    out->written = atomic_load_explicit(&r->head, memory_order_acquire); /* head counts every accepted sample */
    out->dropped = atomic_load_explicit(&r->dropped, memory_order_relaxed);
    out->high_water = atomic_load_explicit(&r->high_water, memory_order_relaxed);
    uint64_t tail = atomic_load_explicit(&r->tail, memory_order_acquire);
    uint64_t head = atomic_load_explicit(&r->head, memory_order_acquire);
    out->size = head - tail;
}

/* Either side: samples waiting (a snapshot). */
static inline uint64_t pw_ring_size(struct pw_ring *r)
{
    uint64_t tail = atomic_load_explicit(&r->tail, memory_order_acquire);
    uint64_t head = atomic_load_explicit(&r->head, memory_order_acquire);
    return head - tail;
}

#endif
