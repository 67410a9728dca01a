# cython: language_level=3, embedsignature=True
"""The keyframes JSON writer's row formatter: rows of floats, ints and strs as one text, natively.

>>> from penwalk._jsonfmt import format_rows
>>> format_rows(("[", ",", "]"), "rs", [(0.1 + 0.2, "null"), (-0.0, 7)], ";")
'[0.30000000000000004,null];[-0.0,7]'

Touches Python objects throughout (it keeps the GIL), so it is not in the realtime
extension: each float is written by ``PyOS_double_to_string(x, 'r', 0, Py_DTSF_ADD_DOT_0)``,
the very call behind ``float.__repr__`` (CPython's Objects/floatobject.c, float_repr), so
the text is ``repr``'s by construction.  The API documentation lives in engine/_jsonfmt.pyi.
"""

from libc.stdint cimport uint64_t
from libc.math cimport isfinite, signbit
from libc.stdio cimport snprintf
from libc.stdlib cimport free, malloc, realloc
from libc.string cimport memcpy, strlen

from cpython.conversion cimport Py_DTSF_ADD_DOT_0, PyOS_double_to_string
from cpython.float cimport PyFloat_AS_DOUBLE, PyFloat_CheckExact
from cpython.long cimport PyLong_AsLongLongAndOverflow, PyLong_CheckExact
from cpython.mem cimport PyMem_Free
from cpython.object cimport PyObject
from cpython.tuple cimport PyTuple_GET_ITEM, PyTuple_GET_SIZE
from cpython.unicode cimport PyUnicode_AsUTF8AndSize, PyUnicode_CheckExact, PyUnicode_DecodeASCII


cdef struct _TextBuf:
    char *data
    Py_ssize_t size
    Py_ssize_t cap


cdef int _reserve(_TextBuf *b, Py_ssize_t n) except -1:
    """Room for ``n`` more bytes (``b.data`` may move)."""
    cdef Py_ssize_t want
    cdef char *grown
    if b.size + n > b.cap:
        want = max(2 * b.cap, b.size + n, 4096)
        grown = <char *>realloc(b.data, want)
        if grown == NULL:
            raise MemoryError()
        b.data, b.cap = grown, want
    return 0


cdef int _put(_TextBuf *b, const char *s, Py_ssize_t n) except -1:
    """Append ``n`` bytes from ``s`` (which must not point into ``b``)."""
    _reserve(b, n)
    memcpy(b.data + b.size, s, n)
    b.size += n
    return 0


# Below 2**53 every integer is a double, so an integer-valued double's shortest round-trip
# digits are its integer's (trailing zeros aside): repr writes them with ".0" (fixed notation
# up to 1e16, CPython's Python/pystrtod.c format_float_short).  Zeros and whole numbers are
# most of a foot's tangents, and this skips dtoa's big-integer arithmetic for them.
cdef double _EXACT_INTEGERS = 9007199254740992.0  # 2**53


cdef int _put_float(_TextBuf *b, double x) except -1:
    """Write the finite ``x`` as ``repr(x)``."""
    cdef char *text
    cdef char digits[32]
    cdef Py_ssize_t n
    cdef long long whole
    if -_EXACT_INTEGERS < x < _EXACT_INTEGERS and x == <double><long long>x and not (x == 0.0 and signbit(x)):
        whole = <long long>x
        n = snprintf(digits, sizeof(digits), "%lld.0", whole)
        return _put(b, digits, n)
    text = PyOS_double_to_string(x, b"r", 0, Py_DTSF_ADD_DOT_0, NULL)
    try:
        _put(b, text, strlen(text))
    finally:
        PyMem_Free(text)
    return 0


cdef int _put_other(_TextBuf *b, object value, char conversion) except -1:
    """Write an int or (``%s``) an ASCII str as ``%r`` / ``%s`` would; 1 for any other kind (nothing written)."""
    cdef long long i
    cdef int overflow = 0
    cdef char digits[32]
    cdef Py_ssize_t n
    cdef const char *utf8
    if PyLong_CheckExact(value):  # not a bool (a subclass): %r and %s of an int are its decimal digits
        i = PyLong_AsLongLongAndOverflow(value, &overflow)
        if overflow:  # beyond 64 bits: rare, Python's own digits
            big = str(value).encode("ascii")
            _put(b, big, len(big))
            return 0
        n = snprintf(digits, sizeof(digits), "%lld", i)
        _put(b, digits, n)
        return 0
    if PyUnicode_CheckExact(value) and conversion == b"s" and (<str>value).isascii():
        utf8 = PyUnicode_AsUTF8AndSize(value, &n)
        _put(b, utf8, n)
        return 0
    return 1


cdef inline int _copy_span(_TextBuf *b, Py_ssize_t at, Py_ssize_t n) except -1:
    """Append the ``n`` bytes already written at offset ``at`` (``b.data`` may move: offsets, not pointers)."""
    _reserve(b, n)
    memcpy(b.data + b.size, b.data + at, n)
    b.size += n
    return 0


def format_rows(pieces, str conversions, rows, str sep):
    """Rows of values as ``sep.join(template % row for row in rows)`` (documented in _jsonfmt.pyi)."""
    cdef Py_ssize_t k = len(conversions)
    if len(pieces) != k + 1:
        raise ValueError(f"format_rows: {k} conversions need {k + 1} pieces, got {len(pieces)}")
    if not conversions.isascii() or any(ch not in "rs" for ch in conversions):
        raise ValueError(f"format_rows: conversions are 'r' or 's', got {conversions!r}")
    encoded = [p.encode("ascii") for p in pieces]  # a non-ASCII piece raises
    cdef bytes conv = conversions.encode("ascii")
    cdef bytes sep_bytes = sep.encode("ascii")
    cdef const char *cv = conv
    cdef const char **piece = <const char **>malloc((k + 1) * sizeof(char *))
    cdef Py_ssize_t *piece_len = <Py_ssize_t *>malloc((k + 1) * sizeof(Py_ssize_t))
    cdef PyObject **seen = <PyObject **>malloc((k + 1) * sizeof(PyObject *))
    cdef Py_ssize_t *span_at = <Py_ssize_t *>malloc((k + 1) * sizeof(Py_ssize_t))
    cdef Py_ssize_t *span_len = <Py_ssize_t *>malloc((k + 1) * sizeof(Py_ssize_t))
    cdef uint64_t *last_bits = <uint64_t *>malloc((k + 1) * sizeof(uint64_t))
    cdef bint *last_float = <bint *>malloc((k + 1) * sizeof(bint))
    cdef _TextBuf b
    b.data, b.size, b.cap = NULL, 0, 0
    cdef Py_ssize_t j, m, at
    cdef bint first = True
    cdef PyObject *item
    cdef bint done
    cdef double x
    cdef uint64_t bits
    try:
        if (piece == NULL or piece_len == NULL or seen == NULL or span_at == NULL or span_len == NULL
                or last_bits == NULL or last_float == NULL):
            raise MemoryError()
        for j in range(k + 1):
            piece[j] = encoded[j]
            piece_len[j] = len(encoded[j])
            last_float[j] = False
        for row in rows:
            if type(row) is not tuple or PyTuple_GET_SIZE(row) != k:
                return None
            if not first:
                _put(&b, sep_bytes, len(sep_bytes))
            first = False
            for j in range(k):
                _put(&b, piece[j], piece_len[j])
                item = PyTuple_GET_ITEM(row, j)
                at = b.size
                # The same object earlier in the row with the same conversion (a shared
                # tangent): its text again, not formatted twice.
                done = False
                for m in range(j):
                    if seen[m] == item and cv[m] == cv[j]:
                        _copy_span(&b, span_at[m], span_len[m])
                        done = True
                        break
                if PyFloat_CheckExact(<object>item) and cv[j] == b"r":
                    x = PyFloat_AS_DOUBLE(<object>item)
                    memcpy(&bits, &x, sizeof(bits))
                    if not done and last_float[j] and last_bits[j] == bits:
                        _copy_span(&b, span_at[j], span_len[j])  # the value of the row before: its text
                        done = True
                    if not done:
                        if not isfinite(x):
                            return None  # "nan" / "inf": not JSON, the caller's checked route decides
                        _put_float(&b, x)
                    last_float[j], last_bits[j] = True, bits
                else:
                    last_float[j] = False
                    if not done and _put_other(&b, <object>item, cv[j]):
                        return None
                seen[j], span_at[j], span_len[j] = item, at, b.size - at
            _put(&b, piece[k], piece_len[k])
        return PyUnicode_DecodeASCII(b.data, b.size, NULL) if b.size else ""
    finally:
        free(b.data)
        free(piece)
        free(piece_len)
        free(seen)
        free(span_at)
        free(span_len)
        free(last_bits)
        free(last_float)
