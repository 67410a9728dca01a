# cython: language_level=3, embedsignature=True
"""The ring's benchmark producer: a native thread pushing known samples into a ``penwalk._intuos.Ring``.

>>> from penwalk._intuos import Ring
>>> from penwalk._bench import Producer, bench_samples
>>> ring = Ring(1024)
>>> Producer(ring, 100, wait_when_full=True).join()["pushed"]
100
>>> bool((ring.drain() == bench_samples(0, 100)).all())
True

Used by tests/test_ring.py and ``penwalk.benchmarks.ring``; kept out of the realtime
extension, whose ring hands it the producer side (``Ring._native_producer``).  The
API documentation lives in engine/_bench.pyi.
"""

cimport cython
from libc.stdint cimport int64_t, uint64_t
from libc.stdlib cimport free, malloc
from libc.string cimport memset
from cpython.pycapsule cimport PyCapsule_GetPointer

import numpy as np

from penwalk._dtypes import SAMPLE_DTYPE


cdef extern from "ring.h":
    cdef struct pw_ring:
        pass


cdef extern from "bench_producer.h":
    cdef struct pw_bench_producer:
        int64_t t_start_ns
        int64_t t_end_ns
    int pw_bench_producer_start(pw_bench_producer *p, pw_ring *ring, uint64_t n, int wait_when_full,
                                double rate) nogil
    void pw_bench_producer_join(pw_bench_producer *p) nogil
    int pw_bench_producer_done(pw_bench_producer *p) nogil
    uint64_t pw_bench_producer_pushed(pw_bench_producer *p) nogil
    uint64_t pw_bench_producer_dropped(pw_bench_producer *p) nogil


@cython.no_gc_clear  # the thread writes the ring until __dealloc__ joins it: see Reader in ext/_intuos.pyx
cdef class Producer:
    """A native producer thread pushing bench_sample(i), i < n (see ext/bench_producer.h)."""

    cdef pw_bench_producer *p
    cdef object ring

    def __cinit__(self, ring, n, *, bint wait_when_full=False, double rate=0.0):
        if n < 0:
            raise ValueError(f"sample count must be >= 0, got {n}")
        if rate < 0:
            raise ValueError(f"rate must be >= 0 samples/s, got {rate}")
        self.p = <pw_bench_producer *>malloc(sizeof(pw_bench_producer))
        if self.p == NULL:
            raise MemoryError()
        memset(self.p, 0, sizeof(pw_bench_producer))
        capsule = ring._native_producer(self)
        self.ring = ring
        rc = pw_bench_producer_start(self.p, <pw_ring *>PyCapsule_GetPointer(capsule, b"penwalk._intuos.pw_ring"),
                                     n, wait_when_full, rate)
        if rc != 0:
            ring._native_producer_done(self)
            raise OSError(rc, "cannot start the producer thread")

    def __dealloc__(self):
        if self.p != NULL:
            with nogil:
                pw_bench_producer_join(self.p)
            free(self.p)

    @property
    def done(self):
        return bool(pw_bench_producer_done(self.p))

    def join(self):
        with nogil:
            pw_bench_producer_join(self.p)
        self.ring._native_producer_done(self)
        return {"pushed": pw_bench_producer_pushed(self.p), "dropped": pw_bench_producer_dropped(self.p),
                "seconds": (self.p.t_end_ns - self.p.t_start_ns) / 1e9}


def bench_samples(start, n):
    """The samples the benchmark producer pushes, indices start..start+n-1 (for checks)."""
    i = np.arange(start, start + n, dtype=np.uint64)
    out = np.zeros(n, SAMPLE_DTYPE)
    out["t_ns"] = i.astype(np.int64)
    out["serial"] = (i * np.uint64(2654435761)).astype(np.uint32)
    out["tool_id"] = 0x852
    out["x"] = (i % np.uint64(30480)).astype(np.int32)
    out["y"] = ((i // np.uint64(7)) % np.uint64(24060)).astype(np.int32)
    out["pressure"] = (i & np.uint64(1023)).astype(np.int16)
    out["channel"] = (i & np.uint64(1)).astype(np.uint8)
    out["kind"] = 3
    out["tool_class"] = 1
    out["proximity"] = 1
    return out
