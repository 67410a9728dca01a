/* parse_intuos.c — Wacom Intuos / Intuos2 report decoder (docs/protocol.md sections 3-7).
 *
 * Realtime rules: called on the reader thread, on the replay feeder and under the
 * Python Decoder with the GIL released.  No malloc, no Python, no locks, no I/O.
 * Every branch mirrors engine/decode.py (ReferenceDecoder), the readable spec; the
 * differential tests in tests/test_decoder.py hold the two bit-identical.
 */
#include "parse_intuos.h"

#include <string.h>

#if defined(__x86_64__) && defined(__SSE2__)
#include <emmintrin.h>
/* Streaming (non-temporal) stores for decode_array's output: it is written once
 * and read later, and skipping the read-for-ownership of each line roughly halves
 * the memory traffic (measured by penwalk.benchmarks.decode). */
#define PW_STORE64(p, v) _mm_stream_si64((long long *)(void *)(p), (long long)(v))
#define PW_STORE_FENCE() _mm_sfence()
#else
#define PW_STORE64(p, v)         \
    do {                         \
        uint64_t pw_v_ = (v);    \
        memcpy((p), &pw_v_, 8);  \
    } while (0)
#define PW_STORE_FENCE() ((void)0)
#endif

void pw_decoder_init(struct pw_decoder *dec)
{
    memset(dec, 0, sizeof *dec);
}

uint8_t pw_classify_tool(uint32_t tool_id, int *known)
{
    /* docs/protocol.md section 5: exact matches first (0x09C has bit 3 set but is a
     * mouse), then eraser by bit 3 (kernel wacom_intuos_get_tool_type). */
    *known = 1;
    switch (tool_id) {
    case 0x007: return PW_TOOL_MOUSE2D;
    case 0x094: case 0x09C: return PW_TOOL_MOUSE4D;
    case 0x096: return PW_TOOL_LENS;
    case 0x812: case 0x012: return PW_TOOL_PENCIL;
    case 0x832: case 0x032: return PW_TOOL_BRUSH;
    case 0x912: case 0xD12: case 0x112: return PW_TOOL_AIRBRUSH;
    case 0x822: case 0x82A: case 0x852: case 0x85A: case 0x842: case 0x84A:
    case 0x022: case 0x91A: case 0xD1A: case 0x0FA:
        break; /* known pens and erasers: classed by bit 3 below */
    default:
        *known = 0;
    }
    return (tool_id & 0x008) ? PW_TOOL_ERASER : PW_TOOL_PEN;
}

/* A record that carries only the tool's identity (enter and exit). */
static inline void identity_record(struct pen_sample *s, const struct pw_slot *slot, int64_t t_ns,
                                   unsigned channel, uint8_t kind, uint8_t proximity, uint8_t flags)
{
    memset(s, 0, sizeof *s);
    s->t_ns = t_ns;
    s->serial = slot->serial;
    s->tool_id = slot->tool_id;
    s->channel = (uint8_t)channel;
    s->kind = kind;
    s->tool_class = slot->tool_class;
    s->proximity = proximity;
    s->flags = flags;
}

/* Enter packet or GET_FEATURE 5 reply (docs/protocol.md 4.1); d has at least 9 bytes. */
static int enter(struct pw_decoder *dec, const uint8_t *d, int64_t t_ns, uint8_t extra_flags,
                 struct pen_sample *out)
{
    unsigned channel = d[1] & 1u;
    struct pw_slot *slot = &dec->slot[channel];
    int n = 0;
    if (slot->tool_class != PW_TOOL_NONE) /* replaced tool: implicit exit first (section 7) */
        identity_record(&out[n++], slot, t_ns, channel, PW_KIND_EXIT, 0,
                        (uint8_t)(slot->tool_flags | PW_FLAG_IMPLICIT));
    uint32_t tool_id = ((uint32_t)d[2] << 4) | ((uint32_t)d[3] >> 4) | (((uint32_t)d[7] & 0x0Fu) << 16) |
                       (((uint32_t)d[8] & 0xF0u) << 8);
    uint32_t serial = (((uint32_t)d[3] & 0x0Fu) << 28) | ((uint32_t)d[4] << 20) | ((uint32_t)d[5] << 12) |
                      ((uint32_t)d[6] << 4) | ((uint32_t)d[7] >> 4);
    int known;
    uint8_t tool_class = pw_classify_tool(tool_id, &known);
    uint8_t tool_flags = 0;
    if (tool_id > 0xFFFu)
        tool_flags |= PW_FLAG_ID_HIGH_BITS;
    if (!known)
        tool_flags |= PW_FLAG_UNKNOWN_TOOL;
    slot->serial = serial;
    slot->tool_id = tool_id;
    slot->tool_class = tool_class;
    slot->tool_flags = tool_flags;
    dec->feature5_pending &= (uint8_t)~(1u << channel);
    dec->feature5_wanted &= (uint8_t)~(1u << channel);
    identity_record(&out[n++], slot, t_ns, channel, PW_KIND_ENTER, 1, (uint8_t)(tool_flags | extra_flags));
    return n;
}

/* Data packet on an occupied channel (docs/protocol.md 4.3-4.7). */
static inline void data_record(struct pw_decoder *dec, const uint8_t *d, unsigned channel,
                               const struct pw_slot *slot, int64_t t_ns, struct pen_sample *out)
{
    unsigned d1 = d[1];
    unsigned ptype = (d1 >> 1) & 0x0Fu;
    /* 10-bit quantity of d[6..7]: pressure, wheel, throttle or rotation magnitude. */
    int ten_bit = (int)(((unsigned)d[6] << 2) | ((unsigned)d[7] >> 6));
    struct pen_sample s;
    memset(&s, 0, sizeof s);
    s.t_ns = t_ns;
    s.serial = slot->serial;
    s.tool_id = slot->tool_id;
    s.x = (int32_t)(((unsigned)d[2] << 8) | d[3]);
    s.y = (int32_t)(((unsigned)d[4] << 8) | d[5]);
    s.channel = (uint8_t)channel;
    s.tool_class = slot->tool_class;
    s.distance = (uint8_t)(d[9] >> 3);
    s.proximity = (d1 & 0x40u) ? 1 : 0;
    s.flags = slot->tool_flags;
    if (ptype <= 3) { /* general pen packet (4.4) */
        s.kind = PW_KIND_PEN;
        s.pressure = (int16_t)ten_bit;
        s.tilt_x = (int16_t)(((((unsigned)d[7] & 0x3Fu) << 1) | ((unsigned)d[8] >> 7)) - 64);
        s.tilt_y = (int16_t)((int)(d[8] & 0x7Fu) - 64);
        s.buttons = (uint16_t)(((d1 & 0x02u) ? PW_BTN_LOWER : 0) | ((d1 & 0x04u) ? PW_BTN_UPPER : 0));
        if (ten_bit > PW_TOUCH_PRESSURE)
            s.flags |= PW_FLAG_TOUCH;
    } else if (ptype == 0x0A) { /* airbrush packet 2 (4.5): no pressure, no switches */
        s.kind = PW_KIND_AIRBRUSH;
        s.wheel = (int16_t)ten_bit;
        s.tilt_x = (int16_t)(((((unsigned)d[7] & 0x3Fu) << 1) | ((unsigned)d[8] >> 7)) - 64);
        s.tilt_y = (int16_t)((int)(d[8] & 0x7Fu) - 64);
    } else if (ptype == 4) { /* 4D mouse packet 1 (4.6): bits 4, 5 -> EXTRA, SIDE */
        unsigned b = d[8];
        s.kind = PW_KIND_MOUSE4D;
        s.buttons = (uint16_t)((b & 0x07u) | ((b >> 1) & 0x18u));
        s.wheel = (int16_t)((b & 0x08u) ? -ten_bit : ten_bit);
    } else if (ptype == 5) { /* 4D mouse packet 2 (4.6): sign in d[7] bit 5 */
        s.kind = PW_KIND_ROTATION;
        s.rotation = (int16_t)((d[7] & 0x20u) ? ten_bit : -ten_bit);
    } else if (ptype == 8) { /* 2D mouse or lens cursor (4.7), by the channel's tool */
        unsigned b = d[8];
        if (slot->tool_class == PW_TOOL_LENS) {
            s.kind = PW_KIND_LENS;
            s.buttons = (uint16_t)(b & 0x1Fu);
        } else {
            s.kind = PW_KIND_MOUSE;
            s.buttons = (uint16_t)((b >> 2) & 0x07u);
            s.wheel = (int16_t)((int)(b & 1u) - (int)((b >> 1) & 1u));
        }
    } else {
        s.kind = PW_KIND_OTHER;
        dec->stats.unused_type++;
    }
    *out = s;
}

static inline int decode_one(struct pw_decoder *dec, const uint8_t *d, size_t len, int64_t t_ns,
                             struct pen_sample *out)
{
    struct pw_decoder_stats *st = &dec->stats;
    st->reports++;
    if (len == 0) {
        st->err_length++;
        return 0;
    }
    if (d[0] == PW_REPORT_ID_BOOT_MOUSE) {
        if (len != PW_BOOT_MOUSE_REPORT_LENGTH) {
            st->err_length++;
            return 0;
        }
        /* Boot-mouse mode (not switched, or the tablet reset): forget both tools
         * and let the device layer redo the mode switch (docs/protocol.md section 7). */
        st->err_boot_mouse++;
        dec->mode_lost = 1;
        int n = 0;
        for (unsigned c = 0; c < 2; c++) {
            struct pw_slot *slot = &dec->slot[c];
            if (slot->tool_class != PW_TOOL_NONE)
                identity_record(&out[n++], slot, t_ns, c, PW_KIND_EXIT, 0,
                                (uint8_t)(slot->tool_flags | PW_FLAG_IMPLICIT));
            memset(slot, 0, sizeof *slot);
        }
        /* A reset also voids outstanding GET_FEATURE 5 requests: after the new mode
         * switch, data on a still-present tool must be able to ask again (section 2). */
        dec->feature5_pending = 0;
        dec->feature5_wanted = 0;
        st->samples += (uint64_t)n;
        return n;
    }
    if (d[0] != PW_REPORT_ID_TOOL) {
        st->err_report_id++;
        return 0;
    }
    if (len != PW_TOOL_REPORT_LENGTH) {
        st->err_length++;
        return 0;
    }
    unsigned d1 = d[1];
    unsigned channel = d1 & 1u;
    struct pw_slot *slot = &dec->slot[channel];
    int n;
    /* Classification order of docs/protocol.md section 3 (kernel wacom_intuos_inout,
     * then wacom_intuos_general).  Data packets first only as a fast path: the
     * tests below are disjoint, so the order does not change the result. */
    if ((d1 & 0xA0u) == 0xA0u) {
        if (slot->tool_class == PW_TOOL_NONE) {
            st->err_no_tool++;
            unsigned bit = 1u << channel;
            if (!(dec->feature5_pending & bit)) { /* one outstanding request per channel */
                dec->feature5_pending |= (uint8_t)bit;
                dec->feature5_wanted |= (uint8_t)bit;
                st->feature5_requests++;
            }
            return 0;
        }
        data_record(dec, d, channel, slot, t_ns, out);
        n = 1;
    } else if ((d1 & 0xFCu) == 0xC0u) {
        n = enter(dec, d, t_ns, 0, out);
    } else if ((d1 & 0xFEu) == 0x80u) {
        if (slot->tool_class == PW_TOOL_NONE) {
            st->ignored_exit++;
            return 0;
        }
        identity_record(out, slot, t_ns, channel, PW_KIND_EXIT, 0, slot->tool_flags);
        memset(slot, 0, sizeof *slot);
        n = 1;
    } else if ((d1 & 0xFEu) == 0x20u) {
        st->ignored_in_range++;
        return 0;
    } else {
        st->err_unknown_packet++;
        return 0;
    }
    st->samples += (uint64_t)n;
    return n;
}

int pw_decode(struct pw_decoder *dec, const uint8_t *report, size_t len, int64_t t_ns,
              struct pen_sample out[PW_MAX_SAMPLES_PER_REPORT])
{
    return decode_one(dec, report, len, t_ns, out);
}

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
#define PW_FAST_PEN 1
#else
#define PW_FAST_PEN 0
#endif

#if PW_FAST_PEN
/* Fast path of pw_decode_batch: a run of general pen packets (types 0-3: d[1] bits
 * 7 and 5 set, bits 4 and 3 clear) on occupied channels.  Such packets change no
 * decoder state, so the slots' parts of the record are computed once per run and
 * each record is written as six little-endian 64-bit words in the struct pen_sample
 * layout of sample.h.  Same result as decode_one + data_record (the differential
 * tests compare pw_decode_batch with the reference decoder). */
static size_t fast_pen_run(const struct pw_decoder *dec, const uint8_t *reports, size_t stride,
                           const uint16_t *lengths, const int64_t *times_ns, size_t i, size_t n,
                           struct pen_sample *out)
{
    uint64_t w1[2], w4[2], w5[2];
    unsigned occupied = 0;
    for (unsigned c = 0; c < 2; c++) {
        const struct pw_slot *slot = &dec->slot[c];
        occupied |= (slot->tool_class != PW_TOOL_NONE) << c;
        w1[c] = (uint64_t)slot->serial | ((uint64_t)slot->tool_id << 32);
        w4[c] = ((uint64_t)c << 32) | ((uint64_t)PW_KIND_PEN << 40) | ((uint64_t)slot->tool_class << 48);
        w5[c] = (uint64_t)slot->tool_flags << 8;
    }
    size_t start = i;
    char *o = (char *)out;
    for (; i < n; i++, o += sizeof(struct pen_sample)) {
        const uint8_t *d = reports + i * stride;
        unsigned d1 = d[1];
        unsigned c = d1 & 1u;
        if (lengths[i] != PW_TOOL_REPORT_LENGTH || d[0] != PW_REPORT_ID_TOOL || (d1 & 0xB8u) != 0xA0u ||
            !((occupied >> c) & 1u))
            break;
        uint64_t ten_bit = ((uint64_t)d[6] << 2) | ((uint64_t)d[7] >> 6);
        uint64_t tilt_x = (uint16_t)(((((unsigned)d[7] & 0x3Fu) << 1) | ((unsigned)d[8] >> 7)) - 64);
        uint64_t tilt_y = (uint16_t)((int)(d[8] & 0x7Fu) - 64);
        uint64_t buttons = (d1 >> 1) & 3u; /* d1 bit 1 -> LOWER (bit 0), bit 2 -> UPPER (bit 1) */
        uint64_t touch = ten_bit > PW_TOUCH_PRESSURE ? (uint64_t)PW_FLAG_TOUCH << 8 : 0;
        uint64_t w0 = (uint64_t)times_ns[i];
        uint64_t w2 = (((uint64_t)d[2] << 8) | d[3]) | ((((uint64_t)d[4] << 8) | d[5]) << 32);
        uint64_t w3 = ten_bit | (tilt_x << 16) | (tilt_y << 32); /* wheel 0 */
        uint64_t w4c = w4[c] | (buttons << 16) | ((uint64_t)(d[9] >> 3) << 56); /* rotation 0 */
        uint64_t w5c = w5[c] | ((d1 >> 6) & 1u) | touch; /* proximity, flags, reserved 0 */
        PW_STORE64(o, w0);
        PW_STORE64(o + 8, w1[c]);
        PW_STORE64(o + 16, w2);
        PW_STORE64(o + 24, w3);
        PW_STORE64(o + 32, w4c);
        PW_STORE64(o + 40, w5c);
    }
    PW_STORE_FENCE(); /* order the streaming stores before anything that publishes out */
    return i - start;
}
_Static_assert(sizeof(struct pen_sample) == 6 * sizeof(uint64_t), "fast_pen_run writes six words");
_Static_assert(offsetof(struct pen_sample, pressure) == 24 && offsetof(struct pen_sample, rotation) == 32 &&
                   offsetof(struct pen_sample, channel) == 36 && offsetof(struct pen_sample, proximity) == 40,
               "fast_pen_run follows the sample.h layout");
#endif

size_t pw_decode_batch(struct pw_decoder *dec, const uint8_t *reports, size_t stride,
                       const uint16_t *lengths, const int64_t *times_ns, size_t n,
                       struct pen_sample *out, size_t cap, size_t *consumed)
{
    size_t written = 0;
    size_t i = 0;
    while (i < n) {
#if PW_FAST_PEN
        size_t limit = n - i < cap - written ? n : i + (cap - written); /* one record per fast report */
        size_t run = fast_pen_run(dec, reports, stride, lengths, times_ns, i, limit, out + written);
        dec->stats.reports += run;
        dec->stats.samples += run;
        written += run;
        i += run;
        if (i == n)
            break;
#endif
        if (cap - written < PW_MAX_SAMPLES_PER_REPORT)
            break; /* the caller grows out and calls again from *consumed */
        written += (size_t)decode_one(dec, reports + i * stride, lengths[i], times_ns[i], out + written);
        i++;
    }
    *consumed = i;
    return written;
}

int pw_feed_feature5(struct pw_decoder *dec, const uint8_t *reply, size_t len, int64_t t_ns,
                     struct pen_sample out[PW_MAX_SAMPLES_PER_REPORT])
{
    if (len != PW_FEATURE5_LENGTH || reply[0] != PW_REPORT_ID_CURRENT_TOOL) {
        if (len > 0 && reply[0] == PW_REPORT_ID_CURRENT_TOOL)
            dec->stats.err_length++;
        else
            dec->stats.err_report_id++;
        return 0;
    }
    /* Laid out like an enter packet (IW 4.18 wacom_intuos_schedule_prox_event feeds
     * it to the enter parser); d[9] is not used by the enter formulas. */
    uint8_t d[PW_TOOL_REPORT_LENGTH] = {0};
    memcpy(d, reply, PW_FEATURE5_LENGTH);
    uint32_t tool_id = ((uint32_t)d[2] << 4) | ((uint32_t)d[3] >> 4) | (((uint32_t)d[7] & 0x0Fu) << 16) |
                       (((uint32_t)d[8] & 0xF0u) << 8);
    if (tool_id == 0) {
        /* "No tool": that channel's request is answered, so it is no longer
         * outstanding and the next data packet may ask again (docs/protocol.md section 2). */
        dec->stats.err_no_tool++;
        dec->feature5_pending &= (uint8_t)~(1u << (d[1] & 1u));
        return 0;
    }
    int n = enter(dec, d, t_ns, PW_FLAG_FEATURE5, out);
    dec->stats.samples += (uint64_t)n;
    return n;
}
