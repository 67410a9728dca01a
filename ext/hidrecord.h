/* hidrecord.h — fast parser of hid-recorder `E:` lines (docs/protocol.md section 8).
 *
 * Realtime rules: runs on the replay path with the GIL released; no malloc, no
 * Python, no locks.  Pure function of its input buffer.
 *
 * Form of an event line: `E: <sec>.<usec> <len> <b0> ... <blen-1>`; sec is
 * decimal, unpadded (C hid-recorder) or zero-padded (hid-tools); usec exactly 6
 * digits; len decimal and equal to the number of bytes; bytes two hex digits each;
 * single or repeated spaces between fields; trailing spaces and a CR are allowed.
 */
#ifndef PW_HIDRECORD_H
#define PW_HIDRECORD_H

#include <stddef.h>
#include <stdint.h>

#define PW_HIDRECORD_MAX_REPORT 64 /* bytes per report row in the output */

struct pw_hidrecord_result {
    size_t events;     /* rows written */
    size_t consumed;   /* bytes of complete lines consumed (events, comments, blanks) */
    long error_line;   /* 1-based line number of a malformed E: line, or 0 */
    char reason[120];  /* why that line is malformed (empty when error_line == 0) */
};

/* Upper bound of the events in buf: its complete lines that start with "E:". */
size_t pw_hidrecord_max_events(const char *buf, size_t len);

/* Parse complete lines of buf (each ends in '\n'; a trailing partial line is left
 * unconsumed).  Skips `#` (after optional blanks) and blank lines, stops before the first line that is
 * neither nor an `E:` line, or at a malformed `E:` line (then error_line/reason
 * are set and consumed stops before it).  Times must not decrease within buf.
 * reports has cap rows of PW_HIDRECORD_MAX_REPORT bytes (zero-filled past len). */
void pw_hidrecord_parse(const char *buf, size_t len, long first_line, int64_t *times_ns, uint8_t *reports,
                        uint16_t *lengths, size_t cap, struct pw_hidrecord_result *res);

/* The longest line pw_hidrecord_format_raw writes: "E: " + 10 digits of seconds (a
 * relative time below 2^63 ns) + ".usec " + a 2-digit length + 64 " xx" + "\n" = 216. */
#define PW_HIDRECORD_LINE_MAX 224

/* Format n raw reports as the `E:` lines penwalk.capture.CaptureWriter.write writes
 * (`E: <sec>.<usec> <len> <xx> ...\n`, seconds unpadded, bytes lowercase hex).  Record i
 * is the `stride` bytes at records + i * stride: int64 t_ns at 0, uint8 len at 8, the
 * bytes at 10 (struct pw_raw_report of sample.h when stride is its size).  Each time is
 * written relative to t0_ns, truncated to microseconds, and never before *last_rel_ns: a
 * time that goes back is written as the previous one and counted in *clamped.
 * *last_rel_ns is updated.  out holds n * PW_HIDRECORD_LINE_MAX bytes.
 * Returns the bytes written, or -1 if a record's len exceeds PW_HIDRECORD_MAX_REPORT or
 * stride - 10, or t_ns - t0_ns overflows (nothing is then updated). */
long pw_hidrecord_format_raw(const uint8_t *records, size_t n, size_t stride, int64_t t0_ns, int64_t *last_rel_ns,
                             size_t *clamped, char *out);

#endif
