/* bench_producer.c — native ring producer thread for tests/test_ring.py and
 * penwalk.benchmarks.ring.  Realtime rules as the reader: no Python, no locks,
 * no malloc on the producer thread. */
#define _GNU_SOURCE
#include "bench_producer.h"

#include <sched.h>
#include <signal.h>
#include <string.h>
#include <time.h>

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static void *producer_main(void *arg)
{
    struct pw_bench_producer *p = arg;
    struct pen_sample s;
    uint64_t pushed = 0, dropped = 0;
    p->t_start_ns = now_ns();
    double ns_per_sample = p->rate > 0 ? 1e9 / p->rate : 0;
    for (uint64_t i = 0; i < p->n; i++) {
        if (ns_per_sample > 0 && (i & 255u) == 0) {
            int64_t due = p->t_start_ns + (int64_t)((double)i * ns_per_sample);
            while (now_ns() < due) {
            }
        }
        pw_bench_sample(i, &s);
        if (p->wait_when_full) {
            while (pw_ring_room(p->ring) == 0)
                sched_yield();
        }
        if (pw_ring_push(p->ring, &s, 1))
            pushed++;
        else
            dropped++;
        if ((i & 4095u) == 0) { /* progress visible to the consumer's checks */
            atomic_store_explicit(&p->pushed, pushed, memory_order_relaxed);
            atomic_store_explicit(&p->dropped, dropped, memory_order_relaxed);
        }
    }
    p->t_end_ns = now_ns();
    atomic_store_explicit(&p->pushed, pushed, memory_order_relaxed);
    atomic_store_explicit(&p->dropped, dropped, memory_order_relaxed);
    atomic_store_explicit(&p->done, 1, memory_order_release);
    return NULL;
}

int pw_bench_producer_start(struct pw_bench_producer *p, struct pw_ring *ring, uint64_t n, int wait_when_full,
                            double rate)
{
    memset(p, 0, sizeof *p);
    p->ring = ring;
    p->n = n;
    p->wait_when_full = wait_when_full;
    p->rate = rate;
    atomic_init(&p->done, 0);
    atomic_init(&p->pushed, 0);
    atomic_init(&p->dropped, 0);
    sigset_t all, old; /* the thread starts with every signal blocked: they are Python's */
    sigfillset(&all);
    pthread_sigmask(SIG_BLOCK, &all, &old);
    int rc = pthread_create(&p->thread, NULL, producer_main, p);
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    if (rc == 0)
        p->started = 1;
    return rc;
}

void pw_bench_producer_join(struct pw_bench_producer *p)
{
    if (p->started) {
        pthread_join(p->thread, NULL);
        p->started = 0;
    }
}
