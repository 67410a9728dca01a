# cython: language_level=3
# intuos.pxd — C declarations of ext/ for _intuos.pyx (the one place for cdef extern).
#
# Realtime rules: nothing here runs; it only names the C structs and functions.  The
# functions marked nogil never touch Python (no malloc, no locks on the reader path).

from libc.stdint cimport int64_t, uint8_t, uint16_t, uint32_t, uint64_t, int16_t, int32_t


cdef extern from "sample.h":
    cdef struct pen_sample:
        int64_t t_ns
        uint32_t serial
        uint32_t tool_id
        int32_t x
        int32_t y
        int16_t pressure
        int16_t tilt_x
        int16_t tilt_y
        int16_t wheel
        int16_t rotation
        uint16_t buttons
        uint8_t channel
        uint8_t kind
        uint8_t tool_class
        uint8_t distance
        uint8_t proximity
        uint8_t flags
        uint8_t reserved[6]
    enum:
        PW_SAMPLE_SIZE
        PW_MAX_SAMPLES_PER_REPORT


cdef extern from "parse_intuos.h":
    cdef struct pw_decoder_stats:
        uint64_t reports
        uint64_t samples
        uint64_t err_length
        uint64_t err_report_id
        uint64_t err_boot_mouse
        uint64_t err_no_tool
        uint64_t err_unknown_packet
        uint64_t ignored_exit
        uint64_t ignored_in_range
        uint64_t unused_type
        uint64_t feature5_requests
    enum:
        PW_DECODER_NCOUNTERS
    cdef struct pw_slot:
        uint32_t serial
        uint32_t tool_id
        uint8_t tool_class
        uint8_t tool_flags
    cdef struct pw_decoder:
        pw_slot slot[2]
        pw_decoder_stats stats
        uint8_t feature5_pending
        uint8_t feature5_wanted
        uint8_t mode_lost
    void pw_decoder_init(pw_decoder *dec) nogil
    int pw_decode(pw_decoder *dec, const uint8_t *report, size_t length, int64_t t_ns, pen_sample *out) nogil
    size_t pw_decode_batch(pw_decoder *dec, const uint8_t *reports, size_t stride, const uint16_t *lengths,
                           const int64_t *times_ns, size_t n, pen_sample *out, size_t cap,
                           size_t *consumed) nogil
    int pw_feed_feature5(pw_decoder *dec, const uint8_t *reply, size_t length, int64_t t_ns, pen_sample *out) nogil
    unsigned pw_take_feature5_requests(pw_decoder *dec) nogil
    int pw_take_mode_lost(pw_decoder *dec) nogil


cdef extern from "ring.h":
    cdef struct pw_ring:
        uint64_t capacity
        uint64_t mask
    cdef struct pw_ring_stats:
        uint64_t written
        uint64_t dropped
        uint64_t high_water
        uint64_t size
    void pw_ring_init(pw_ring *r, pen_sample *slots, uint64_t capacity) nogil
    size_t pw_ring_push(pw_ring *r, const pen_sample *samples, size_t n) nogil
    uint64_t pw_ring_room(pw_ring *r) nogil
    size_t pw_ring_drain(pw_ring *r, pen_sample *out, size_t max_n) nogil
    size_t pw_cacheline_size(size_t size) nogil
    void *pw_cacheline_alloc(size_t size) nogil
    uint64_t pw_ring_size(pw_ring *r) nogil
    void pw_ring_get_stats(pw_ring *r, pw_ring_stats *out) nogil


cdef extern from "reader.h":
    cdef struct pw_reader:
        int fd
        int ctl_fd
        int wake_fd
        int hidraw
    enum:
        PW_READER_IDLE
        PW_READER_RUNNING
        PW_READER_DEVICE_LOST
        PW_READER_STOPPED
        PW_READER_NCOUNTERS
    int pw_reader_init(pw_reader *r, int fd, pw_ring *ring, int hidraw, int wake_fd) nogil
    void pw_reader_set_raw_ring(pw_reader *r, pw_ring *raw_ring) nogil
    int pw_reader_start(pw_reader *r) nogil
    void pw_reader_stop(pw_reader *r) nogil
    void pw_reader_destroy(pw_reader *r) nogil
    int pw_reader_inject_feature5(pw_reader *r, const uint8_t *reply, size_t length) nogil
    int pw_reader_inject_feature5_wait(pw_reader *r, const uint8_t *reply, size_t length, int64_t timeout_ns) nogil
    void pw_reader_get_counters(pw_reader *r, uint64_t *out) nogil
    int pw_reader_state(pw_reader *r) nogil
    int pw_reader_acknowledge_wake(pw_reader *r, int64_t *wake_ns) nogil
    int pw_reader_errno(pw_reader *r) nogil
    unsigned pw_reader_take_feature5_requests(pw_reader *r) nogil
    int pw_reader_take_mode_lost(pw_reader *r) nogil
    int pw_reader_wants_service(pw_reader *r) nogil


cdef extern from "hidrecord.h":
    enum:
        PW_HIDRECORD_MAX_REPORT
    cdef struct pw_hidrecord_result:
        size_t events
        size_t consumed
        long error_line
        char reason[120]
    size_t pw_hidrecord_max_events(const char *buf, size_t length) nogil
    void pw_hidrecord_parse(const char *buf, size_t length, long first_line, int64_t *times_ns, uint8_t *reports,
                            uint16_t *lengths, size_t cap, pw_hidrecord_result *res) nogil
    enum:
        PW_HIDRECORD_LINE_MAX
    long pw_hidrecord_format_raw(const uint8_t *records, size_t n, size_t stride, int64_t t0_ns,
                                 int64_t *last_rel_ns, size_t *clamped, char *out) nogil


cdef extern from "unistd.h":
    ssize_t c_write "write"(int fd, const void *buf, size_t count) nogil

