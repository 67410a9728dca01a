/* reader.c — the native reader thread: device fd -> decoder -> ring -> eventfd.
 *
 * Realtime rules: reader_main runs on its own pthread and never touches Python,
 * never takes a lock and never allocates; its only system calls are poll(), read(),
 * write() on the eventfds, clock_gettime() and, for a hidraw node, the
 * HIDIOCGFEATURE ioctl of the GET_FEATURE 5 recovery (docs/protocol.md section 2).
 * A failure never aborts the process: it sets state DEVICE_LOST with errno kept,
 * wakes the consumer once more, and ends the thread.
 */
#define _GNU_SOURCE
#include "reader.h"

#include <errno.h>
#include <linux/hidraw.h>
#include <poll.h>
#include <signal.h>
#include <string.h>
#include <sys/eventfd.h>
#include <sys/ioctl.h>
#include <time.h>
#include <unistd.h>

static int64_t monotonic_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

#define RELAXED_ADD(field, n) \
    atomic_store_explicit(&(field), atomic_load_explicit(&(field), memory_order_relaxed) + (n), memory_order_relaxed)

int pw_reader_init(struct pw_reader *r, int fd, struct pw_ring *ring, int hidraw, int wake_fd)
{
    memset(r, 0, sizeof *r);
    r->fd = fd;
    r->ring = ring;
    r->hidraw = hidraw ? 1 : 0;
    r->ctl_fd = -1;
    r->wake_fd = -1;
    pw_decoder_init(&r->dec);
    atomic_init(&r->state, PW_READER_IDLE);
    atomic_init(&r->err, 0);
    atomic_init(&r->stop, 0);
    atomic_init(&r->feature5_wanted, 0u);
    atomic_init(&r->mode_lost_flag, 0);
    atomic_init(&r->mailbox_state, PW_MAILBOX_EMPTY);
    int rc = pthread_mutex_init(&r->lifecycle, NULL);
    if (rc != 0)
        return -rc;
    r->ctl_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (r->ctl_fd < 0) {
        int e = errno;
        pthread_mutex_destroy(&r->lifecycle);
        return -e;
    }
    /* Non-blocking so the consumer's read() after a spurious readiness never hangs;
     * the reader's write() cannot block either (the count saturates at 2^64 - 2). */
    if (wake_fd >= 0) {
        r->wake_fd = wake_fd;
        return 0;
    }
    r->own_wake_fd = 1;
    r->wake_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (r->wake_fd < 0) {
        int e = errno;
        close(r->ctl_fd);
        r->ctl_fd = -1;
        pthread_mutex_destroy(&r->lifecycle);
        return -e;
    }
    return 0;
}

/* One eventfd write per published report: the consumer reads the count, then
 * drains everything, so nothing published before the write can be missed. */
static void wake_consumer(struct pw_reader *r)
{
    uint64_t one = 1;
    for (;;) {
        ssize_t n = write(r->wake_fd, &one, sizeof one);
        if (n == (ssize_t)sizeof one) {
            RELAXED_ADD(r->counters.wakeups, 1);
            return;
        }
        if (n < 0 && errno == EINTR)
            continue;
        RELAXED_ADD(r->counters.wake_errors, 1);
        return;
    }
}

static void publish_decoder_counters(struct pw_reader *r)
{
    const uint64_t *src = (const uint64_t *)&r->dec.stats;
    for (int i = 0; i < PW_DECODER_NCOUNTERS; i++)
        atomic_store_explicit(&r->counters.decoder[i], src[i], memory_order_relaxed);
}

static size_t push(struct pw_reader *r, const struct pen_sample *s, int n)
{
    if (n <= 0)
        return 0;
    size_t ok = pw_ring_push(r->ring, s, (size_t)n);
    RELAXED_ADD(r->counters.samples, ok);
    if (ok < (size_t)n)
        RELAXED_ADD(r->counters.dropped, (size_t)n - ok);
    return ok;
}

/* Apply a reply handed in through the mailbox, if there is one.  Returns 1 if
 * the consumer has something new (a sample). */
static int apply_mailbox(struct pw_reader *r)
{
    if (atomic_load_explicit(&r->mailbox_state, memory_order_acquire) != PW_MAILBOX_FULL)
        return 0;
    struct pen_sample out[PW_MAX_SAMPLES_PER_REPORT];
    int n = pw_feed_feature5(&r->dec, r->mailbox, r->mailbox_len, monotonic_ns(), out);
    atomic_store_explicit(&r->mailbox_state, PW_MAILBOX_EMPTY, memory_order_release);
    RELAXED_ADD(r->counters.feature5_injected, 1);
    size_t ok = push(r, out, n);
    publish_decoder_counters(r);
    return ok > 0;
}

/* GET_FEATURE 5 on a hidraw node, as the kernel does (IW 4.18 wacom_wac.c
 * wacom_intuos_schedule_prox_event): buf[0] = report id, reply fed to the enter
 * parser.  If the channel is still empty afterwards (call failed, or the reply
 * described the other channel / no tool), re-arm it so the next data packet on
 * it asks again, like the kernel, which asks on every such packet. */
static int feature5_ioctl(struct pw_reader *r, unsigned wanted)
{
    int news = 0;
    for (unsigned c = 0; c < 2; c++) {
        if (!(wanted & (1u << c)))
            continue;
        uint8_t buf[PW_FEATURE5_LENGTH] = {PW_REPORT_ID_CURRENT_TOOL};
        int rc = ioctl(r->fd, HIDIOCGFEATURE(PW_FEATURE5_LENGTH), buf);
        if (rc < 0) {
            RELAXED_ADD(r->counters.feature5_failed, 1);
        } else {
            struct pen_sample out[PW_MAX_SAMPLES_PER_REPORT];
            int n = pw_feed_feature5(&r->dec, buf, (size_t)rc, monotonic_ns(), out);
            RELAXED_ADD(r->counters.feature5_ioctls, 1);
            news |= push(r, out, n) > 0;
        }
        if (r->dec.slot[c].tool_class == PW_TOOL_NONE)
            r->dec.feature5_pending &= (uint8_t)~(1u << c);
    }
    return news;
}

void pw_reader_set_raw_ring(struct pw_reader *r, struct pw_ring *raw_ring)
{
    r->raw_ring = raw_ring;
}

/* The capture tee: the report as read, with the samples' own stamp, so a replay of
 * the capture reproduces the take.  Built on the stack; the ring copies it. */
static int tee_raw(struct pw_reader *r, const uint8_t *buf, size_t len, int64_t t_ns)
{
    struct pw_raw_report raw;
    memset(&raw, 0, sizeof raw);
    raw.t_ns = t_ns;
    raw.len = (uint8_t)(len < PW_RAW_REPORT_MAX ? len : PW_RAW_REPORT_MAX);
    raw.truncated = len > PW_RAW_REPORT_MAX;
    memcpy(raw.data, buf, raw.len);
    struct pen_sample slot; /* same size and alignment; the ring only copies bytes */
    memcpy(&slot, &raw, sizeof slot);
    if (pw_ring_push(r->raw_ring, &slot, 1) == 1)
        return 1;
    RELAXED_ADD(r->counters.raw_dropped, 1);
    return 0;
}

static void handle_report(struct pw_reader *r, const uint8_t *buf, size_t len, int64_t t_ns)
{
    struct pen_sample out[PW_MAX_SAMPLES_PER_REPORT];
    int news = apply_mailbox(r); /* a waiting reply goes before the next decode */
    if (r->raw_ring != NULL)
        news |= tee_raw(r, buf, len, t_ns);
    int n = pw_decode(&r->dec, buf, len, t_ns, out);
    RELAXED_ADD(r->counters.reads, 1);
    news |= push(r, out, n) > 0;
    if (pw_take_mode_lost(&r->dec)) {
        RELAXED_ADD(r->counters.mode_lost, 1);
        atomic_store_explicit(&r->mode_lost_flag, 1, memory_order_release);
        news = 1;
    }
    unsigned wanted = pw_take_feature5_requests(&r->dec);
    if (wanted) {
        if (r->hidraw) {
            news |= feature5_ioctl(r, wanted);
        } else {
            atomic_fetch_or_explicit(&r->feature5_wanted, wanted, memory_order_release);
            news = 1;
        }
    }
    publish_decoder_counters(r);
    if (news)
        wake_consumer(r);
}

static void device_lost(struct pw_reader *r, int err)
{
    atomic_store_explicit(&r->err, err, memory_order_relaxed);
    atomic_store_explicit(&r->state, PW_READER_DEVICE_LOST, memory_order_release);
    wake_consumer(r); /* so the consumer notices even with nothing left to drain */
}

static void *reader_main(void *arg)
{
    struct pw_reader *r = arg;
    uint8_t buf[PW_READ_BUFFER];
    struct pollfd pfd[2] = {{.fd = r->fd, .events = POLLIN}, {.fd = r->ctl_fd, .events = POLLIN}};
    if (apply_mailbox(r)) /* a reply injected before start */
        wake_consumer(r);
    for (;;) {
        if (atomic_load_explicit(&r->stop, memory_order_acquire))
            return NULL;
        int rc = poll(pfd, 2, -1);
        if (rc < 0) {
            if (errno == EINTR)
                continue;
            device_lost(r, errno);
            return NULL;
        }
        if (pfd[1].revents) {
            uint64_t count;
            if (read(r->ctl_fd, &count, sizeof count) < 0 && errno != EAGAIN && errno != EINTR) {
                device_lost(r, errno);
                return NULL;
            }
            if (atomic_load_explicit(&r->stop, memory_order_acquire))
                return NULL;
            if (apply_mailbox(r))
                wake_consumer(r);
        }
        if (pfd[0].revents) {
            /* Any event (POLLIN, POLLHUP, POLLERR, POLLNVAL): read tells which. One
             * read() is one report on hidraw and on a SOCK_SEQPACKET socket. */
            ssize_t n = read(r->fd, buf, sizeof buf);
            int64_t t_ns = monotonic_ns();
            if (n < 0) {
                if (errno == EINTR || errno == EAGAIN)
                    continue;
                device_lost(r, errno);
                return NULL;
            }
            if (n == 0) { /* EOF: the peer closed (or the node went away) */
                device_lost(r, 0);
                return NULL;
            }
            handle_report(r, buf, (size_t)n, t_ns);
        }
    }
}

int pw_reader_start(struct pw_reader *r)
{
    pthread_mutex_lock(&r->lifecycle);
    int expected = PW_READER_IDLE;
    if (r->thread_started || !atomic_compare_exchange_strong(&r->state, &expected, PW_READER_RUNNING)) {
        pthread_mutex_unlock(&r->lifecycle);
        return EINVAL;
    }
    /* Signals (Ctrl-C) belong to Python's main thread: the new thread starts with
     * all of them blocked (it inherits this mask), so poll() is never interrupted. */
    sigset_t all, old;
    sigfillset(&all);
    pthread_sigmask(SIG_BLOCK, &all, &old);
    int rc = pthread_create(&r->thread, NULL, reader_main, r);
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    if (rc != 0)
        atomic_store(&r->state, PW_READER_IDLE);
    else
        r->thread_started = 1;
    pthread_mutex_unlock(&r->lifecycle);
    return rc;
}

void pw_reader_stop(struct pw_reader *r)
{
    /* The first caller joins; a concurrent caller waits on the lock until the join is
     * done and then finds nothing left to do, so no caller returns while the thread runs. */
    pthread_mutex_lock(&r->lifecycle);
    atomic_store_explicit(&r->stop, 1, memory_order_release);
    if (r->thread_started) {
        uint64_t one = 1;
        while (write(r->ctl_fd, &one, sizeof one) < 0 && errno == EINTR) {
        }
        pthread_join(r->thread, NULL);
        r->thread_started = 0;
    }
    /* A reader that lost its device keeps that state (and errno) for the caller. */
    int expected = PW_READER_RUNNING;
    if (!atomic_compare_exchange_strong(&r->state, &expected, PW_READER_STOPPED)) {
        expected = PW_READER_IDLE;
        atomic_compare_exchange_strong(&r->state, &expected, PW_READER_STOPPED);
    }
    pthread_mutex_unlock(&r->lifecycle);
}

void pw_reader_destroy(struct pw_reader *r)
{
    if (r->ctl_fd >= 0)
        close(r->ctl_fd);
    if (r->wake_fd >= 0 && r->own_wake_fd)
        close(r->wake_fd);
    r->ctl_fd = r->wake_fd = -1;
    pthread_mutex_destroy(&r->lifecycle);
}

int pw_reader_inject_feature5_wait(struct pw_reader *r, const uint8_t *reply, size_t len, int64_t timeout_ns)
{
    /* Two channels may ask at once: wait for the thread to take the previous reply
     * (it is woken at once, so this is short), but only while it runs. */
    int64_t deadline = monotonic_ns() + timeout_ns;
    for (;;) {
        int rc = pw_reader_inject_feature5(r, reply, len);
        if (rc != -EBUSY || atomic_load_explicit(&r->state, memory_order_acquire) != PW_READER_RUNNING ||
            monotonic_ns() >= deadline)
            return rc;
        struct timespec pause = {0, 50000}; /* 50 us */
        nanosleep(&pause, NULL);
    }
}

int pw_reader_inject_feature5(struct pw_reader *r, const uint8_t *reply, size_t len)
{
    if (len > PW_MAILBOX_SIZE)
        return -EINVAL;
    /* Claim the slot (EMPTY -> FILLING) so two control threads cannot both write it. */
    int expected = PW_MAILBOX_EMPTY;
    if (!atomic_compare_exchange_strong_explicit(&r->mailbox_state, &expected, PW_MAILBOX_FILLING,
                                                 memory_order_acquire, memory_order_relaxed))
        return -EBUSY;
    memcpy(r->mailbox, reply, len);
    r->mailbox_len = len;
    atomic_store_explicit(&r->mailbox_state, PW_MAILBOX_FULL, memory_order_release);
    uint64_t one = 1;
    while (write(r->ctl_fd, &one, sizeof one) < 0 && errno == EINTR) {
    }
    return 0;
}

void pw_reader_get_counters(struct pw_reader *r, uint64_t out[PW_READER_NCOUNTERS])
{
    _Atomic uint64_t *src = &r->counters.reads;
    for (int i = 0; i < PW_READER_NCOUNTERS; i++)
        out[i] = atomic_load_explicit(&src[i], memory_order_relaxed);
}

int pw_reader_state(struct pw_reader *r)
{
    return atomic_load_explicit(&r->state, memory_order_acquire);
}

int pw_reader_acknowledge_wake(struct pw_reader *r, int64_t *wake_ns)
{
    uint64_t count;
    *wake_ns = monotonic_ns();
    /* eventfd(2): a read returns the counter and resets it, or fails with EAGAIN when it
     * is 0 (EFD_NONBLOCK); either way the fd is no longer readable until the next write. */
    if (r->wake_fd >= 0)
        (void)!read(r->wake_fd, &count, sizeof count);
    return atomic_load_explicit(&r->state, memory_order_acquire);
}

int pw_reader_errno(struct pw_reader *r)
{
    (void)atomic_load_explicit(&r->state, memory_order_acquire); /* err was stored before state */
    return atomic_load_explicit(&r->err, memory_order_relaxed);
}

unsigned pw_reader_take_feature5_requests(struct pw_reader *r)
{
    return atomic_exchange_explicit(&r->feature5_wanted, 0u, memory_order_acq_rel);
}

int pw_reader_take_mode_lost(struct pw_reader *r)
{
    return atomic_exchange_explicit(&r->mode_lost_flag, 0, memory_order_acq_rel);
}

int pw_reader_wants_service(struct pw_reader *r)
{
    return atomic_load_explicit(&r->feature5_wanted, memory_order_acquire) != 0
           || atomic_load_explicit(&r->mode_lost_flag, memory_order_acquire) != 0;
}

_Static_assert(sizeof(struct pw_reader_counters) == PW_READER_NCOUNTERS * sizeof(uint64_t),
               "pw_reader_get_counters reads the counters as one array");
_Static_assert(sizeof(struct pw_decoder_stats) == PW_DECODER_NCOUNTERS * sizeof(uint64_t),
               "publish_decoder_counters reads the decoder stats as one array");
