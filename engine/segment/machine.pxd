# The C types of machine.py in the native build (Cython's augmenting .pxd: the code is the .py).
cimport cython
from libc.stdint cimport int16_t, int32_t, int64_t, uint8_t, uint16_t, uint32_t


# One SAMPLE_DTYPE record: ext/sample.h's pen_sample, the layout the ring and the decoder write
# (tests/test_dtypes.py pins the dtype to it).  ``feed`` reads a batch's records where they are:
# no buffer export per batch (NumPy's format string and Cython's check of it were most of a
# live wake's feed, docs/performance.md "What a live wake runs").
from intuos cimport pen_sample  # ext/intuos.pxd (setup.py puts ext/ on this module's include path)

ctypedef pen_sample Sample

cdef extern from *:
    """
    #include <numpy/ndarraytypes.h>
    #include "sample.h"
    /* The records of a 1-d, C-contiguous array of descr itself, read in place; NULL for any
       other object (the caller then makes a copy that is). */
    static const struct pen_sample *pw_records_in_place(PyObject *batch, PyObject *ndarray, PyObject *descr) {
        PyArrayObject *a = (PyArrayObject *)batch;
        if (!PyObject_TypeCheck(batch, (PyTypeObject *)ndarray) || PyArray_NDIM(a) != 1
            || (PyObject *)PyArray_DESCR(a) != descr || !PyArray_CHKFLAGS(a, NPY_ARRAY_C_CONTIGUOUS))
            return NULL;
        return (const struct pen_sample *)PyArray_DATA(a);
    }
    """
    const Sample *_records_in_place "pw_records_in_place"(object batch, object ndarray, object descr)

cdef object _NDARRAY, _SAMPLE_DTYPE
cdef int _NONE, _ENTER, _EXIT, _OTHER, _PEN, _AIRBRUSH, _ROTATION, _MOUSE4D, _MOUSE, _LENS
cdef int _UPPER, _LOWER, _LEFT, _TOUCH, _BY_TOUCH, _IMPLICIT
cdef double _TILT_FLOOR_MIN


cdef class Piece:
    cdef public int64_t serial, contact, start_ns, end_ns, ax, ay, seq
    cdef public bint slide, truncated, jump
    cdef public object first_heading, own_heading, fp, status
    cdef public list xs, ys, rotations
    cdef public double tilt_x, tilt_y
    cdef public int64_t tilts, pressure_peak, pressure_sum, pressures


cdef class Shown:
    cdef public int64_t x, y
    cdef public int pressure, tilt_x, tilt_y, distance, buttons


cdef class PenMachine:
    cdef public int64_t serial, t0_ns
    cdef public object segmenter, pen, state
    cdef public dict counts, headings
    cdef public double press_on, press_off, pressure_max, slide2, tilt_floor, counts_per_mm
    cdef public int64_t min_contact_ns
    cdef public bint backward, is_puck, confirmed, parked, upper, resync, touched
    cdef public int channel
    cdef public int64_t contact_id, contact_start, last_contact_ns, first_ns, last_ns, reports
    cdef public Piece piece
    cdef public Shown shown
    cdef public int64_t x, y
    cdef public int pressure, tilt_x_now, tilt_y_now, distance, buttons

    cdef record(self, Sample r)
    cdef enter(self, Sample r)
    cdef exit(self, int64_t t_ns, int flags)
    @cython.locals(kind=int, upper=bint, p=double, on=bint)
    cdef data(self, Sample r)
    @cython.locals(was=bint, now=bint, truncated=bint, t=int64_t, confirm=bint, piece=Piece, dx=int64_t,
                   dy=int64_t)
    cdef contact(self, Sample r, bint decides, bint on)
    cpdef go(self, str name)
    cdef identify(self, Sample r)
    @cython.locals(piece=Piece)
    cdef touch_down(self, Sample r, bint truncated)
    @cython.locals(piece=Piece, new=Piece)
    cdef Piece slide(self, Sample r)
    cdef confirm(self)
    @cython.locals(piece=Piece)
    cpdef end_contact(self, bint truncated, int64_t end_ns)
    @cython.locals(ux=double, uy=double)
    cdef keep(self, Piece piece, Sample r)
    @cython.locals(fx=double, fy=double, magnitude=double, scale=double)
    cdef (double, double) unit_tilt(self, int tilt_x, int tilt_y)
    @cython.locals(ux=double, uy=double)
    cdef sample_heading(self, Sample r)
    @cython.locals(start=double)
    cpdef open_footprint(self, Piece piece, str foot, int64_t seq)
    @cython.locals(cpm=double)
    cpdef close_piece(self, Piece piece)
    @cython.locals(shown=Shown)
    cpdef publish(self)


cpdef double seconds_since(int64_t t_ns, int64_t t0_ns)


@cython.locals(ordered=list, n=cython.Py_ssize_t, mid=cython.Py_ssize_t)
cdef double _median(list values)


@cython.locals(records="const Sample *", i=cython.Py_ssize_t, r=Sample, machine=PenMachine, serial=int64_t,
               touched=list, t_last=int64_t)
cpdef int64_t feed(segmenter, batch) except? -1
