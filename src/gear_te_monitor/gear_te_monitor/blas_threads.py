"""One BLAS thread while a simulation runs (curve builds, calibration fits).

The steady-state solve (``gear_sim.dynamics.steady_state``, and the fit's fast model) makes
one matrix product of (RK4 steps x words) by (words x states^2) per solve, large enough for
OpenBLAS to start its worker threads. Those threads then spin-wait between products, which
doubles the CPU time on this two-core machine and, with other jobs running, stretches the
wall time: a curve build at 1000 rpm took 0.8 s with one thread, 0.9-2.3 s with two at a
load average of 2 (bench/bench_curves.py); a calibration fit 8-9 s CPU with one thread,
16-24 s with two. The products are far too small to gain from a second thread, and one
thread gives the same bits (the curves are bit-identical either way).

:func:`one_blas_thread` sets every OpenBLAS loaded in the process to one thread for the
duration of a ``with`` block and restores the former count when the last such block ends
(it is process-wide: OpenBLAS has one setting). Without a loaded OpenBLAS, or on a system
that does not list its shared objects in ``/proc/self/maps``, it does nothing. Imports no
ROS code.
"""
from __future__ import annotations

from collections.abc import Iterator
import contextlib
import ctypes
import threading

_SETTERS = ('scipy_openblas_set_num_threads64_', 'scipy_openblas_set_num_threads',
            'openblas_set_num_threads64_', 'openblas_set_num_threads')
_GETTERS = ('scipy_openblas_get_num_threads64_', 'scipy_openblas_get_num_threads',
            'openblas_get_num_threads64_', 'openblas_get_num_threads')

_lock = threading.Lock()
_depth = 0
_saved: list[tuple[ctypes._CFuncPtr, int]] = []


def _openblas_controls() -> list[tuple[ctypes._CFuncPtr, ctypes._CFuncPtr]]:
    """(set, get) thread-count functions of each OpenBLAS loaded in this process."""
    try:
        with open('/proc/self/maps', encoding='utf-8') as fh:
            paths = sorted({line.split(maxsplit=5)[5].strip() for line in fh
                            if line.count(' ') >= 5 and 'openblas' in line.lower()
                            and '.so' in line})
    except OSError:
        return []
    controls = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)  # already loaded: the same handle, nothing is run
        except OSError:
            continue
        setter = next((getattr(lib, n) for n in _SETTERS if hasattr(lib, n)), None)
        getter = next((getattr(lib, n) for n in _GETTERS if hasattr(lib, n)), None)
        if setter is not None and getter is not None:
            setter.argtypes, setter.restype = [ctypes.c_int], None
            getter.argtypes, getter.restype = [], ctypes.c_int
            controls.append((setter, getter))
    return controls


def blas_threads() -> list[int]:
    """The thread count of each OpenBLAS loaded in this process (empty without one)."""
    return [int(get()) for _, get in _openblas_controls()]


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with every loaded OpenBLAS on one thread (see the module docstring)."""
    global _depth
    with _lock:
        if _depth == 0:
            _saved.clear()
            for setter, getter in _openblas_controls():
                _saved.append((setter, int(getter())))
                setter(1)
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                for setter, count in _saved:
                    setter(count)
                _saved.clear()
