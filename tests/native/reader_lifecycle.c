/* reader_lifecycle.c — a C driver for the reader's lifecycle and the ring's allocation.
 *
 * Built and run by tests/test_native_lifecycle.py, once plainly and (opt-in, pytest -m tsan)
 * with -fsanitize=thread, which reports any data race or double pthread_join it sees and
 * then exits non-zero.  Runs on a SOCK_SEQPACKET socketpair standing in for hidraw.
 *
 * usage: reader_lifecycle alloc
 *        reader_lifecycle stop-race ROUNDS THREADS
 * Prints one "ok ..." line and exits 0, or names the failed check and exits 1.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "reader.h"
#include "ring.h"

#define CHECK(cond)                                                              \
    do {                                                                         \
        if (!(cond)) {                                                           \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
            exit(1);                                                             \
        }                                                                        \
    } while (0)

#define MAX_THREADS 32
#define RING_CAPACITY 64

/* An enter and a pen packet of channel 0 (the same bytes tests/test_reader.py sends). */
static const uint8_t ENTER0[10] = {0x02, 0xc2, 0x85, 0x21, 0x23, 0x45, 0x67, 0x80, 0x00, 0x00};
static const uint8_t PEN0[10] = {0x02, 0xe0, 0x27, 0xb0, 0x1f, 0xb8, 0x80, 0x16, 0x63, 0x00};

static int check_alloc(void)
{
    /* Sizes round up to whole cache lines; an overflowing size is refused. */
    CHECK(pw_cacheline_size(0) == 0);
    CHECK(pw_cacheline_size(1) == 64);
    CHECK(pw_cacheline_size(64) == 64);
    CHECK(pw_cacheline_size(65) == 128);
    CHECK(pw_cacheline_size(2 * sizeof(struct pen_sample)) == 128); /* the smallest ring: 96 bytes */
    CHECK(pw_cacheline_size(SIZE_MAX) == 0);
    CHECK(pw_cacheline_size(SIZE_MAX - 62) == 0);
    CHECK(pw_cacheline_size(SIZE_MAX - 63) == SIZE_MAX - 63);
    size_t sizes[] = {0, 1, 47, 48, 63, 96, 144, 3 * 48 + 1, sizeof(struct pw_ring), 1000};
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
        unsigned char *p = pw_cacheline_alloc(sizes[i]);
        CHECK(p != NULL);
        CHECK(((uintptr_t)p % PW_CACHELINE) == 0);
        memset(p, 0xA5, pw_cacheline_size(sizes[i] ? sizes[i] : 1)); /* every rounded byte is ours */
        free(p);
    }
    /* A ring on the smallest allocation works across wraparound. */
    struct pw_ring *ring = pw_cacheline_alloc(sizeof *ring);
    struct pen_sample *slots = pw_cacheline_alloc(2 * sizeof *slots);
    CHECK(ring != NULL && slots != NULL);
    pw_ring_init(ring, slots, 2);
    for (int64_t i = 0; i < 7; i++) {
        struct pen_sample in = {.t_ns = i}, out;
        CHECK(pw_ring_push(ring, &in, 1) == 1);
        CHECK(pw_ring_drain(ring, &out, 1) == 1 && out.t_ns == i);
    }
    free(slots);
    free(ring);
    printf("ok alloc\n");
    return 0;
}

struct racer {
    struct pw_reader *reader;
    pthread_barrier_t *barrier;
    int starter; /* this thread calls start (racing the others' stop) instead of stop */
    int start_rc;
};

static void *race(void *arg)
{
    struct racer *me = arg;
    pthread_barrier_wait(me->barrier);
    if (me->starter) {
        me->start_rc = pw_reader_start(me->reader);
    } else {
        pw_reader_stop(me->reader);
        /* Every stop returns only after the thread has ended. */
        CHECK(pw_reader_state(me->reader) != PW_READER_RUNNING);
    }
    return NULL;
}

/* threads threads stop one reader at the same moment; with `starter`, one more starts it. */
static void one_round(struct pw_ring *ring, int threads, int starter, int started_before)
{
    int sv[2];
    CHECK(socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv) == 0);
    struct pw_reader reader;
    CHECK(pw_reader_init(&reader, sv[0], ring, 0, -1) == 0);
    if (started_before) {
        CHECK(pw_reader_start(&reader) == 0);
        CHECK(write(sv[1], ENTER0, sizeof ENTER0) == sizeof ENTER0);
        for (int i = 0; i < 8; i++) /* keep the thread busy while the stops arrive */
            CHECK(write(sv[1], PEN0, sizeof PEN0) == sizeof PEN0);
    }
    int n = threads + (starter ? 1 : 0);
    pthread_barrier_t barrier;
    CHECK(pthread_barrier_init(&barrier, NULL, (unsigned)n) == 0);
    struct racer racers[MAX_THREADS + 1];
    pthread_t tids[MAX_THREADS + 1];
    for (int i = 0; i < n; i++) {
        racers[i] = (struct racer){.reader = &reader, .barrier = &barrier, .starter = starter && i == 0};
        CHECK(pthread_create(&tids[i], NULL, race, &racers[i]) == 0);
    }
    for (int i = 0; i < n; i++)
        CHECK(pthread_join(tids[i], NULL) == 0);
    if (starter) /* started before every stop (then joined by one), or refused after them */
        CHECK(racers[0].start_rc == 0 || racers[0].start_rc == EINVAL);
    pw_reader_stop(&reader); /* once more, from this thread: still a no-op */
    CHECK(pw_reader_state(&reader) == PW_READER_STOPPED);
    CHECK(pw_reader_start(&reader) == EINVAL); /* a reader starts at most once */
    pw_reader_destroy(&reader);
    struct pen_sample sink[RING_CAPACITY];
    while (pw_ring_drain(ring, sink, RING_CAPACITY)) { /* the consumer's side, after the producer ended */
    }
    pthread_barrier_destroy(&barrier);
    close(sv[0]);
    close(sv[1]);
}

static int stop_race(int rounds, int threads)
{
    CHECK(threads >= 1 && threads <= MAX_THREADS && rounds >= 1);
    struct pw_ring *ring = pw_cacheline_alloc(sizeof *ring);
    struct pen_sample *slots = pw_cacheline_alloc(RING_CAPACITY * sizeof *slots);
    CHECK(ring != NULL && slots != NULL);
    for (int i = 0; i < rounds; i++) {
        pw_ring_init(ring, slots, RING_CAPACITY); /* a fresh ring: each reader is its producer */
        one_round(ring, threads, 0, 1); /* running reader, concurrent stops */
        pw_ring_init(ring, slots, RING_CAPACITY);
        one_round(ring, threads, 0, 0); /* never started, concurrent stops */
        pw_ring_init(ring, slots, RING_CAPACITY);
        one_round(ring, threads, 1, 0); /* a start racing the stops */
    }
    free(slots);
    free(ring);
    printf("ok stop-race rounds=%d threads=%d\n", rounds, threads);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 2 && strcmp(argv[1], "alloc") == 0)
        return check_alloc();
    if (argc == 4 && strcmp(argv[1], "stop-race") == 0)
        return stop_race(atoi(argv[2]), atoi(argv[3]));
    fprintf(stderr, "usage: %s alloc | stop-race ROUNDS THREADS\n", argv[0]);
    return 2;
}
