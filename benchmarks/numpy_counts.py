"""
What one call costs in numpy terms: the numpy/LAPACK calls it makes and the arrays it allocates.

`count(fn)` runs ``fn()`` once and returns a `Counts`:

- ``calls``: C functions and methods of numpy and scipy called from Python, counted with
  ``sys.setprofile`` ("c_call" events whose function lives in numpy or scipy, or is a
  method of an ndarray, e.g. ``np.empty``, ``a.copy()``, ``a.tolist()``, ``a.any()``,
  ``dpotrf``). Operators (``a @ b``, ``a + b``, ``a[i]``) and ufunc calls are not
  function calls to the profiler and are not in this figure; their temporaries are in
  the next one.
- ``allocations``: array data buffers numpy allocated (every new array that owns its data,
  operators' results included; views allocate none), counted by a numpy memory handler
  (``PyDataMem_SetHandler``, numpy ≥ 1.22) installed around the call, which delegates to
  the C library and counts. ``peak_bytes``: the most memory the call had allocated at once
  above what was live before it, numpy's data included (tracemalloc).

The handler is set through numpy's C-API table with ctypes, only for the duration of one
counted call, in the calling context (numpy keeps it in a context variable); arrays keep the
handler that allocated them, so arrays made before or after are unaffected.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
import sys
import tracemalloc

import numpy as np

_MALLOC = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t)
_CALLOC = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
_REALLOC = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t)
_FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t)
_SET_HANDLER = 304  # PyDataMem_SetHandler's index in numpy's C-API table (__multiarray_api.h)


class _Allocator(ctypes.Structure):
    _fields_ = [
        ('ctx', ctypes.c_void_p),
        ('malloc', _MALLOC),
        ('calloc', _CALLOC),
        ('realloc', _REALLOC),
        ('free', _FREE),
    ]


class _Handler(ctypes.Structure):
    _fields_ = [
        ('name', ctypes.c_char * 127),
        ('version', ctypes.c_uint8),
        ('allocator', _Allocator),
    ]


@dataclass(frozen=True)
class Counts:
    """numpy/scipy C calls, numpy data allocations and peak extra memory [B] of one call."""

    calls: int
    allocations: int
    peak_bytes: int


class _CountingHandler:
    """A numpy memory handler that counts allocations and delegates to the C library."""

    def __init__(self) -> None:
        libc = ctypes.CDLL(None)
        for name, res, args in (
            ('malloc', ctypes.c_void_p, [ctypes.c_size_t]),
            ('calloc', ctypes.c_void_p, [ctypes.c_size_t, ctypes.c_size_t]),
            ('realloc', ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_size_t]),
            ('free', None, [ctypes.c_void_p]),
        ):
            fn = getattr(libc, name)
            fn.restype, fn.argtypes = res, args
        self.allocations = 0

        def _malloc(ctx, size):
            self.allocations += 1
            return libc.malloc(size)

        def _calloc(ctx, nelem, elsize):
            self.allocations += 1
            return libc.calloc(nelem, elsize)

        def _realloc(ctx, ptr, size):
            self.allocations += 1
            return libc.realloc(ptr, size)

        def _free(ctx, ptr, size):
            libc.free(ptr)

        # the callbacks and the struct must outlive every array allocated through them
        self._callbacks = (_MALLOC(_malloc), _CALLOC(_calloc), _REALLOC(_realloc), _FREE(_free))
        self._struct = _Handler(b'counting_handler', 1, _Allocator(None, *self._callbacks))
        new_capsule = ctypes.pythonapi.PyCapsule_New
        new_capsule.restype = ctypes.py_object
        new_capsule.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_void_p]
        self._name = ctypes.c_char_p(b'mem_handler')
        self.capsule = new_capsule(ctypes.addressof(self._struct), self._name, None)
        get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
        get_pointer.restype = ctypes.c_void_p
        get_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
        core = getattr(np, '_core', None) or np.core  # numpy 2 / numpy 1.x
        api = ctypes.cast(
            get_pointer(core._multiarray_umath._ARRAY_API, None),
            ctypes.POINTER(ctypes.c_void_p),
        )
        self.set_handler = ctypes.PYFUNCTYPE(ctypes.py_object, ctypes.py_object)(
            api[_SET_HANDLER]
        )


_HANDLER: _CountingHandler | None = None


def _numpy_callable(fn) -> bool:
    module = getattr(fn, '__module__', None) or ''
    owner = getattr(fn, '__self__', None)
    return (
        module.startswith(('numpy', 'scipy'))
        or isinstance(owner, np.ndarray)
        or type(owner).__module__.startswith(('numpy', 'scipy'))
    )


def count(fn) -> Counts:
    """Run ``fn()`` once and return its numpy calls and allocations (module docstring)."""
    global _HANDLER
    if _HANDLER is None:
        _HANDLER = _CountingHandler()
    calls = 0

    def profile(frame, event, arg):
        nonlocal calls
        if event == 'c_call' and _numpy_callable(arg):
            calls += 1

    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    tracemalloc.reset_peak()
    _HANDLER.allocations = 0
    previous = _HANDLER.set_handler(_HANDLER.capsule)
    sys.setprofile(profile)
    try:
        fn()
    finally:
        sys.setprofile(None)
        _HANDLER.set_handler(previous)
    allocations = _HANDLER.allocations
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return Counts(calls=calls, allocations=allocations, peak_bytes=peak - base)
