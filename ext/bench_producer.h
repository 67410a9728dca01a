/* bench_producer.h — a native producer thread for the ring's tests and benchmark.
 *
 * Realtime rules: the thread is a ring producer like the reader thread: no
 * Python, no locks, no malloc; it pushes pw_bench_sample(i) for i = 0..n-1, one
 * sample per push (the reader's pattern), dropping when full unless
 * wait_when_full is set (then it spins with sched_yield until there is room —
 * a test mode; the reader never waits).  With rate > 0 it offers that many
 * samples per second (spinning on CLOCK_MONOTONIC every 256 samples), so the
 * benchmark can show the losses at a given load.
 */
#ifndef PW_BENCH_PRODUCER_H
#define PW_BENCH_PRODUCER_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>

#include "ring.h"

struct pw_bench_producer {
    struct pw_ring *ring;
    uint64_t n;
    int wait_when_full;
    double rate;              /* samples/s to offer; 0 = as fast as possible */
    pthread_t thread;
    int started;
    _Atomic int done;         /* set (release) when the thread finished */
    _Atomic uint64_t pushed;  /* samples accepted */
    _Atomic uint64_t dropped; /* samples refused (wait_when_full = 0) */
    int64_t t_start_ns, t_end_ns; /* CLOCK_MONOTONIC around the push loop (read after done) */
};

/* Content of bench sample i, a pure function so the consumer can check it. */
static inline void pw_bench_sample(uint64_t i, struct pen_sample *s)
{
    memset(s, 0, sizeof *s);
    s->t_ns = (int64_t)i;
    s->serial = (uint32_t)(i * 2654435761u);
    s->tool_id = 0x852;
    s->x = (int32_t)(i % 30480u);
    s->y = (int32_t)((i / 7u) % 24060u);
    s->pressure = (int16_t)(i & 1023u);
    s->channel = (uint8_t)(i & 1u);
    s->kind = PW_KIND_PEN;
    s->tool_class = PW_TOOL_PEN;
    s->proximity = 1;
}

static inline int pw_bench_producer_done(struct pw_bench_producer *p)
{
    return atomic_load_explicit(&p->done, memory_order_acquire);
}
static inline uint64_t pw_bench_producer_pushed(struct pw_bench_producer *p)
{
    return atomic_load_explicit(&p->pushed, memory_order_relaxed);
}
static inline uint64_t pw_bench_producer_dropped(struct pw_bench_producer *p)
{
    return atomic_load_explicit(&p->dropped, memory_order_relaxed);
}

int pw_bench_producer_start(struct pw_bench_producer *p, struct pw_ring *ring, uint64_t n, int wait_when_full,
                            double rate);
void pw_bench_producer_join(struct pw_bench_producer *p);

#endif
