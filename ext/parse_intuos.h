/* parse_intuos.h — Wacom Intuos / Intuos2 report decoder (docs/protocol.md sections 3-7).
 *
 * Realtime rules: runs on the reader thread (ext/reader.c), on the replay feeder
 * and under the Python Decoder with the GIL released.  No malloc, no Python, no
 * locks, no I/O: a struct pw_decoder is plain data owned by exactly one thread at
 * a time.  The readable specification is engine/decode.py (ReferenceDecoder);
 * this code must stay bit-identical to it (tests/test_decoder.py).
 */
#ifndef PW_PARSE_INTUOS_H
#define PW_PARSE_INTUOS_H

#include <stddef.h>
#include <stdint.h>

#include "sample.h"

#define PW_REPORT_ID_BOOT_MOUSE 0x01
#define PW_REPORT_ID_TOOL 0x02
#define PW_REPORT_ID_CURRENT_TOOL 0x05 /* feature report 5: GET_FEATURE 5 recovery */
#define PW_TOOL_REPORT_LENGTH 10
#define PW_BOOT_MOUSE_REPORT_LENGTH 5
#define PW_FEATURE5_LENGTH 9
#define PW_TOUCH_PRESSURE 10 /* kernel BTN_TOUCH: pressure > 10 */

/* Counters, in the order of penwalk._dtypes.DECODER_COUNTERS (tests check it). */
struct pw_decoder_stats {
    uint64_t reports;            /* every report offered to pw_decode */
    uint64_t samples;            /* records produced */
    uint64_t err_length;         /* wrong length for its report id (or empty) */
    uint64_t err_report_id;      /* report id neither 1 nor 2 */
    uint64_t err_boot_mouse;     /* report 1: not (or no longer) in Wacom mode */
    uint64_t err_no_tool;        /* data on a channel with no known tool */
    uint64_t err_unknown_packet; /* report 2 whose d[1] matches no packet row */
    uint64_t ignored_exit;       /* exit on an empty channel */
    uint64_t ignored_in_range;   /* Intuos4+ "in range" packet */
    uint64_t unused_type;        /* data packet of a type Intuos1/2 do not use */
    uint64_t feature5_requests;  /* times a channel asked for GET_FEATURE 5 */
};
#define PW_DECODER_NCOUNTERS 11

/* The tool on one dual-track channel (docs/protocol.md section 7). */
struct pw_slot {
    uint32_t serial;
    uint32_t tool_id;
    uint8_t tool_class; /* enum pw_tool_class; PW_TOOL_NONE = empty slot */
    uint8_t tool_flags; /* PW_FLAG_ID_HIGH_BITS | PW_FLAG_UNKNOWN_TOOL */
};

struct pw_decoder {
    struct pw_slot slot[2];
    struct pw_decoder_stats stats;
    uint8_t feature5_pending; /* bit c: channel c has an outstanding GET_FEATURE 5 */
    uint8_t feature5_wanted;  /* bits not yet handed out by pw_take_feature5_requests */
    uint8_t mode_lost;        /* set by a boot-mouse report, cleared by pw_take_mode_lost */
};

void pw_decoder_init(struct pw_decoder *dec);

/* Decode one report (report-ID byte first).  Writes 0..2 records to out and
 * returns how many.  Never reads past report[len - 1]. */
int pw_decode(struct pw_decoder *dec, const uint8_t *report, size_t len, int64_t t_ns,
              struct pen_sample out[PW_MAX_SAMPLES_PER_REPORT]);

/* Decode n reports stored one per row of `stride` bytes (lengths[i] <= stride is
 * the caller's duty) into out, which has room for cap records.  Stops early when
 * out may be too small for the next report (2 * n records are always enough);
 * *consumed tells how many reports were decoded.  Returns the records written. */
size_t pw_decode_batch(struct pw_decoder *dec, const uint8_t *reports, size_t stride,
                       const uint16_t *lengths, const int64_t *times_ns, size_t n,
                       struct pen_sample *out, size_t cap, size_t *consumed);

/* Apply a GET_FEATURE 5 reply (05 + 8 bytes laid out like an enter packet). */
int pw_feed_feature5(struct pw_decoder *dec, const uint8_t *reply, size_t len, int64_t t_ns,
                     struct pen_sample out[PW_MAX_SAMPLES_PER_REPORT]);

/* Channels (bit mask) that newly need a GET_FEATURE 5 request; clears the mask. */
static inline unsigned pw_take_feature5_requests(struct pw_decoder *dec)
{
    unsigned wanted = dec->feature5_wanted;
    dec->feature5_wanted = 0;
    return wanted;
}

/* 1 once after a boot-mouse report showed the tablet left Wacom mode. */
static inline int pw_take_mode_lost(struct pw_decoder *dec)
{
    int lost = dec->mode_lost;
    dec->mode_lost = 0;
    return lost;
}

/* Class of a tool id by the kernel's rule (docs/protocol.md section 5); *known is
 * set to 0 for ids outside the docs/protocol.md table. */
uint8_t pw_classify_tool(uint32_t tool_id, int *known);

#endif
