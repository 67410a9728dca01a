/* reader.h — the native reader thread: device fd -> decoder -> ring -> eventfd.
 *
 * Realtime rules: pw_reader_run's thread never touches Python and never takes a
 * lock; it does no malloc.  It waits in poll() on the device fd and a control
 * eventfd together (stop and feature-5 mailbox), so stop/join is clean even when
 * no report ever arrives.  Everything another thread reads is an atomic.
 *
 * Thread ownership:
 *   reader thread: dec, ring producer side, every counter below (stores relaxed),
 *                  state (release), err (before state), the mailbox's emptying.
 *   control thread (Python): start/stop, the mailbox's filling, the take_* exchanges.
 *   start/stop may come from several control threads at once (a user's stop() racing
 *   __dealloc__ or a second stop()): they serialise on `lifecycle`, a mutex the reader
 *   thread never takes, so the thread is created at most once and joined exactly once
 *   (pthread_join on a thread already joined is undefined, POSIX pthread_join).
 */
#ifndef PW_READER_H
#define PW_READER_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>

#include "parse_intuos.h"
#include "ring.h"

enum pw_reader_state {
    PW_READER_IDLE = 0,        /* created, not started */
    PW_READER_RUNNING = 1,     /* thread waiting for reports */
    PW_READER_DEVICE_LOST = 2, /* EOF or read error; err holds errno (0 for EOF); thread ended */
    PW_READER_STOPPED = 3      /* pw_reader_stop joined the thread (or it never ran) */
};

/* Mailbox states: one GET_FEATURE 5 reply handed in from another thread. */
enum pw_mailbox { PW_MAILBOX_EMPTY = 0, PW_MAILBOX_FULL = 1, PW_MAILBOX_FILLING = 2 };

#define PW_MAILBOX_SIZE 64
#define PW_READ_BUFFER 4096 /* larger than any HID report (kernel HID_MAX_BUFFER_SIZE) */

/* Reader counters, published after every report for stats() from other threads. */
struct pw_reader_counters {
    _Atomic uint64_t reads;            /* reports read (one read() each) */
    _Atomic uint64_t samples;          /* samples pushed into the ring */
    _Atomic uint64_t dropped;          /* samples the ring had no room for */
    _Atomic uint64_t wakeups;          /* eventfd writes to the consumer */
    _Atomic uint64_t wake_errors;      /* failed eventfd writes (never expected) */
    _Atomic uint64_t feature5_ioctls;  /* HIDIOCGFEATURE(5) replies fed to the decoder */
    _Atomic uint64_t feature5_failed;  /* HIDIOCGFEATURE(5) calls that failed */
    _Atomic uint64_t feature5_injected;/* mailbox replies applied */
    _Atomic uint64_t mode_lost;        /* boot-mouse reports that reset the decoder */
    _Atomic uint64_t raw_dropped;      /* raw reports the capture tee had no room for */
    _Atomic uint64_t decoder[PW_DECODER_NCOUNTERS]; /* struct pw_decoder_stats, same order */
};

struct pw_reader {
    int fd;      /* device fd (hidraw node or a SOCK_SEQPACKET socket); not owned */
    int ctl_fd;  /* eventfd: wakes the thread for stop or a mailbox delivery; owned */
    int wake_fd; /* eventfd: written after each published report, read by the consumer */
    int own_wake_fd; /* 1 if pw_reader_init created wake_fd (then destroy closes it) */
    int hidraw;  /* 1: the thread itself issues HIDIOCGFEATURE(5) when the decoder wants it */
    struct pw_ring *ring;  /* producer side used by the reader thread only */
    struct pw_ring *raw_ring; /* optional capture tee (slots hold struct pw_raw_report); reader thread produces */
    struct pw_decoder dec; /* reader thread only, after start */
    pthread_mutex_t lifecycle; /* control threads only: guards thread and thread_started */
    pthread_t thread;
    int thread_started; /* under lifecycle: 1 from a successful pthread_create until the join */

    _Atomic int state;       /* enum pw_reader_state; reader stores DEVICE_LOST with release */
    _Atomic int err;         /* errno of the failure that ended the thread, stored before state */
    _Atomic int stop;        /* control thread sets 1 (release), then writes ctl_fd */
    _Atomic unsigned feature5_wanted; /* channels waiting for a reply (OR by reader, exchange by Python) */
    _Atomic int mode_lost_flag;       /* reader sets 1 on a boot-mouse report; Python exchanges to 0 */

    /* Single-slot mailbox: a control thread claims it EMPTY -> FILLING (CAS, acquire),
     * writes mailbox/mailbox_len, then stores FULL (release); the reader loads FULL
     * (acquire), applies it, then stores EMPTY (release). */
    _Atomic int mailbox_state;
    uint8_t mailbox[PW_MAILBOX_SIZE];
    size_t mailbox_len;

    struct pw_reader_counters counters;
};

/* wake_fd < 0: create (and own) the consumer's eventfd; else write to the caller's.
 * Returns 0, or -errno if an eventfd could not be created. */
int pw_reader_init(struct pw_reader *r, int fd, struct pw_ring *ring, int hidraw, int wake_fd);
/* Before start: also push every report read, as struct pw_raw_report, into raw_ring
 * (the capture tee; NULL = none).  Never blocks: a full tee drops and counts. */
void pw_reader_set_raw_ring(struct pw_reader *r, struct pw_ring *raw_ring);
/* Returns 0, or an errno value from pthread_create (EINVAL if already started). */
int pw_reader_start(struct pw_reader *r);
/* Signals the thread and joins it (blocking; call without the GIL).  Idempotent and
 * safe from several threads at once: every call returns after the thread has ended. */
void pw_reader_stop(struct pw_reader *r);
/* Closes the eventfds and frees the lock; the thread must be stopped and no other
 * thread may still call into r. */
void pw_reader_destroy(struct pw_reader *r);
/* Hands a GET_FEATURE 5 reply to the thread.  0 = queued, -EBUSY = previous one
 * not applied yet, -EINVAL = too long. */
int pw_reader_inject_feature5(struct pw_reader *r, const uint8_t *reply, size_t len);
/* The same, but while the thread runs, waits up to timeout_ns for the previous
 * reply to be applied (control thread only; call without the GIL). */
int pw_reader_inject_feature5_wait(struct pw_reader *r, const uint8_t *reply, size_t len, int64_t timeout_ns);

/* Snapshot of struct pw_reader_counters as plain numbers, same field order. */
#define PW_READER_NCOUNTERS (10 + PW_DECODER_NCOUNTERS)
void pw_reader_get_counters(struct pw_reader *r, uint64_t out[PW_READER_NCOUNTERS]);
int pw_reader_state(struct pw_reader *r);
/* The consumer's side of a wake, in one call (its event loop thread, while wake_fd is
 * open): reads wake_fd (non-blocking; nothing to read is fine), stores the time of the
 * wake (CLOCK_MONOTONIC ns) in *wake_ns, and returns the state, loaded after the read:
 * a consumer that drains after this call has every sample pushed before an end it sees,
 * and if it sees none, a later end writes wake_fd again. */
int pw_reader_acknowledge_wake(struct pw_reader *r, int64_t *wake_ns);
int pw_reader_errno(struct pw_reader *r);
/* Channels whose GET_FEATURE 5 request Python must serve (non-hidraw fds); clears them. */
unsigned pw_reader_take_feature5_requests(struct pw_reader *r);
/* 1 once after a boot-mouse report (the device layer redoes the mode switch). */
int pw_reader_take_mode_lost(struct pw_reader *r);
/* Whether Python has upkeep to do: a GET_FEATURE 5 request waits, or the mode was lost (nothing cleared). */
int pw_reader_wants_service(struct pw_reader *r);

#endif
