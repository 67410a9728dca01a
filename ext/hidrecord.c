/* hidrecord.c — fast parser of hid-recorder `E:` lines (docs/protocol.md section 8).
 *
 * Realtime rules: replay path, GIL released; no malloc, no Python, no locks.
 * Format facts from bentiss/hid-tools hidtools/hidraw.py (zero-padded seconds) and
 * bentiss/hid-replay src/hid-recorder.c (unpadded seconds), per docs/protocol.md 8.
 */
#include "hidrecord.h"

#include <stdio.h>
#include <string.h>

size_t pw_hidrecord_max_events(const char *buf, size_t len)
{
    /* Complete lines that start with "E:": exactly the lines pw_hidrecord_parse may turn into
     * rows, so a block of comments or blank lines does not size the output arrays. */
    size_t n = 0;
    const char *p = buf, *end = buf + len;
    while (p < end) {
        const char *nl = memchr(p, '\n', (size_t)(end - p));
        if (nl == NULL)
            break;
        if (nl - p >= 2 && p[0] == 'E' && p[1] == ':')
            n++;
        p = nl + 1;
    }
    return n;
}

/* One more than the value of a hex digit (either case), 0 for any other byte (so the
 * table needs no initialiser for them). */
static const uint8_t HEX_PLUS_ONE[256] = {
    ['0'] = 1, ['1'] = 2, ['2'] = 3, ['3'] = 4, ['4'] = 5, ['5'] = 6, ['6'] = 7, ['7'] = 8, ['8'] = 9, ['9'] = 10,
    ['a'] = 11, ['b'] = 12, ['c'] = 13, ['d'] = 14, ['e'] = 15, ['f'] = 16,
    ['A'] = 11, ['B'] = 12, ['C'] = 13, ['D'] = 14, ['E'] = 15, ['F'] = 16,
};

/* The value of a hex digit, or -1. */
static inline int hexval(unsigned char c) { return (int)HEX_PLUS_ONE[c] - 1; }

/* The bytes of a line in the layout every writer uses (hid-recorder, hid-tools, penwalk):
 * exactly " hh" n times up to the end of the line.  Checked as a whole, without a branch
 * per byte (this loop is most of a replay's parsing time); returns 0 when the line has
 * another layout or a bad digit, and the general loop then parses it (and names the fault). */
static inline int parse_canonical_bytes(const char *p, const char *end, long n, uint8_t *row)
{
    if (end - p != 3 * n)
        return 0;
    const unsigned char *q = (const unsigned char *)p;
    unsigned bad = 0;
    for (long i = 0; i < n; i++, q += 3) {
        unsigned hi = HEX_PLUS_ONE[q[1]], lo = HEX_PLUS_ONE[q[2]];
        bad |= (unsigned)(q[0] != ' ') | (unsigned)(hi == 0) | (unsigned)(lo == 0);
        row[i] = (uint8_t)((hi - 1) << 4 | (lo - 1));
    }
    return !bad;
}

static inline int is_space(char c) { return c == ' ' || c == '\t'; }

/* Parse one E: line [p, end) (no newline, CR stripped).  Returns NULL on
 * success or a printf-style reason with its integer argument in *arg. */
static const char *parse_event(const char *p, const char *end, int64_t *t_ns, uint8_t *row, uint16_t *length,
                               long *arg)
{
    p += 2; /* "E:" */
    if (p >= end || !is_space(*p))
        return "expected a space after 'E:'";
    while (p < end && is_space(*p))
        p++;
    /* <sec>.<usec> */
    uint64_t sec = 0;
    const char *digits = p;
    while (p < end && *p >= '0' && *p <= '9') {
        sec = sec * 10 + (uint64_t)(*p - '0');
        if (sec > 9000000000ull) /* keeps sec * 1e9 inside int64 */
            return "timestamp seconds too large";
        p++;
    }
    if (p == digits || p >= end || *p != '.')
        return "bad timestamp (expected <sec>.<usec>)";
    p++;
    uint64_t usec = 0;
    for (int i = 0; i < 6; i++, p++) {
        if (p >= end || *p < '0' || *p > '9')
            return "bad timestamp (usec must be 6 digits)";
        usec = usec * 10 + (uint64_t)(*p - '0');
    }
    if (p < end && !is_space(*p))
        return "bad timestamp (usec must be 6 digits)";
    *t_ns = (int64_t)(sec * 1000000000ull + usec * 1000ull);
    /* <len> */
    while (p < end && is_space(*p))
        p++;
    long n = 0;
    digits = p;
    while (p < end && *p >= '0' && *p <= '9') {
        n = n * 10 + (*p - '0');
        if (n > 100000)
            break;
        p++;
    }
    if (p == digits || (p < end && !is_space(*p)))
        return "bad report length (expected a decimal number)";
    if (n > PW_HIDRECORD_MAX_REPORT) {
        *arg = n;
        return "report length %ld exceeds 64 bytes";
    }
    /* <b0> ... */
    if (parse_canonical_bytes(p, end, n, row)) {
        *length = (uint16_t)n;
        return NULL;
    }
    long count = 0; /* the general loop rewrites row from its start */
    for (;;) {
        while (p < end && is_space(*p))
            p++;
        if (p >= end)
            break;
        if (end - p < 2 || (end - p > 2 && !is_space(p[2]))) {
            *arg = count + 1;
            return "byte %ld is not two hex digits";
        }
        int hi = hexval((unsigned char)p[0]), lo = hexval((unsigned char)p[1]);
        if (hi < 0 || lo < 0) {
            *arg = count + 1;
            return "byte %ld is not two hex digits";
        }
        if (count >= n) {
            *arg = n;
            return "more bytes than the length %ld";
        }
        row[count++] = (uint8_t)(hi << 4 | lo);
        p += 2;
    }
    if (count != n) {
        *arg = n;
        return count < n ? "fewer bytes than the length %ld" : "more bytes than the length %ld";
    }
    *length = (uint16_t)n;
    return NULL;
}

void pw_hidrecord_parse(const char *buf, size_t len, long first_line, int64_t *times_ns, uint8_t *reports,
                        uint16_t *lengths, size_t cap, struct pw_hidrecord_result *res)
{
    const char *p = buf, *end = buf + len;
    long line = first_line;
    size_t n = 0;
    int64_t last_t = INT64_MIN;
    res->events = 0;
    res->consumed = 0;
    res->error_line = 0;
    res->reason[0] = '\0';
    while (p < end) {
        const char *nl = memchr(p, '\n', (size_t)(end - p));
        if (nl == NULL)
            break; /* partial line: the caller brings the rest in the next chunk */
        const char *eol = nl;
        if (eol > p && eol[-1] == '\r')
            eol--;
        const char *q = p;
        while (q < eol && is_space(*q))
            q++;
        if (q == eol || *q == '#') {
            /* blank line, or a comment after optional spaces / tabs (hid-tools' replay strips lines) */
        } else if (eol - p >= 2 && p[0] == 'E' && p[1] == ':') {
            if (n >= cap)
                break; /* cannot happen with cap = pw_hidrecord_max_events(); stop cleanly */
            uint8_t *row = reports + n * PW_HIDRECORD_MAX_REPORT;
            memset(row, 0, PW_HIDRECORD_MAX_REPORT);
            long arg = 0;
            const char *why = parse_event(p, eol, &times_ns[n], row, &lengths[n], &arg);
            if (why == NULL && times_ns[n] < last_t) {
                why = "time goes backwards";
            }
            if (why != NULL) {
                res->error_line = line;
                snprintf(res->reason, sizeof res->reason, why, arg);
                break;
            }
            last_t = times_ns[n];
            n++;
        } else {
            break; /* a header or D: line: the caller's pure-Python reader handles it */
        }
        p = nl + 1;
        line++;
        res->consumed = (size_t)(p - buf);
    }
    res->events = n;
}

/* Writes v in decimal (no padding) at out; returns the digits written. */
static inline size_t put_decimal(char *out, uint64_t v)
{
    char tmp[20];
    size_t k = 0;
    do {
        tmp[k++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    for (size_t i = 0; i < k; i++)
        out[i] = tmp[k - 1 - i];
    return k;
}

long pw_hidrecord_format_raw(const uint8_t *records, size_t n, size_t stride, int64_t t0_ns, int64_t *last_rel_ns,
                             size_t *clamped, char *out)
{
    static const char HEX[] = "0123456789abcdef";
    size_t max_len = stride > 10 ? stride - 10 : 0;
    if (max_len > PW_HIDRECORD_MAX_REPORT)
        max_len = PW_HIDRECORD_MAX_REPORT;
    int64_t last = *last_rel_ns;
    size_t steps_back = 0;
    char *o = out;
    for (size_t i = 0; i < n; i++) {
        const uint8_t *rec = records + i * stride;
        int64_t t_ns, rel;
        memcpy(&t_ns, rec, sizeof t_ns);
        size_t len = rec[8];
        if (len > max_len || __builtin_sub_overflow(t_ns, t0_ns, &rel))
            return -1;
        if (rel < last) { /* a clock step back must not make the capture unreadable */
            rel = last;
            steps_back++;
        }
        last = rel;
        uint64_t us = (uint64_t)rel / 1000; /* rel >= last >= 0 */
        memcpy(o, "E: ", 3);
        o += 3;
        o += put_decimal(o, us / 1000000);
        uint64_t usec = us % 1000000;
        *o++ = '.';
        for (int d = 5; d >= 0; d--) {
            o[d] = (char)('0' + usec % 10);
            usec /= 10;
        }
        o += 6;
        *o++ = ' ';
        o += put_decimal(o, len);
        *o++ = ' ';
        const uint8_t *data = rec + 10;
        for (size_t k = 0; k < len; k++) {
            o[0] = HEX[data[k] >> 4];
            o[1] = HEX[data[k] & 15];
            o[2] = ' ';
            o += 3;
        }
        if (len)
            o[-1] = '\n'; /* in place of the space after the last byte */
        else
            *o++ = '\n'; /* an empty report keeps the space after its length, as CaptureWriter.write */
    }
    *last_rel_ns = last;
    *clamped += steps_back;
    return (long)(o - out);
}
