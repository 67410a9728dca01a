# The C types of livefeed.py in the native build (Cython's augmenting .pxd: the code is the .py).
cimport cython
from libc.stdint cimport int64_t


cdef class LiveFeed:
    cdef public object segmenter, live_status, engine, _dropped_of, deferred_error, _note
    cdef public int64_t samples_seen, dropped, _t0, _unsettled
    cdef public double now, _end_s, _status_published
    cdef public bint live, full_frame
    cdef public list _frames

    @cython.locals(n=cython.Py_ssize_t, t_last=int64_t, now=double)
    cpdef feed(self, batch, dropped_total=*, t0_ns=*)
