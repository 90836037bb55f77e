"""One BLAS thread while a simulation runs (gear_te_monitor.blas_threads)."""
import threading

import numpy as np

from gear_te_monitor.blas_threads import blas_threads, one_blas_thread


def test_numpys_openblas_is_found_and_set_to_one_thread_then_restored():
    """The pinned numpy wheel carries OpenBLAS: it is found, set to 1 and given back.

    Nested blocks keep one thread until the outermost ends; the count restored is the one
    before the first block (set to 2 here, so that restoring is seen on any machine).
    """
    np.ones((2, 2)) @ np.ones((2, 2))
    before = blas_threads()
    assert before, 'no OpenBLAS found in this process'
    from gear_te_monitor.blas_threads import _openblas_controls
    for setter, _ in _openblas_controls():
        setter(2)
    try:
        with one_blas_thread():
            assert set(blas_threads()) == {1}
            with one_blas_thread():
                assert set(blas_threads()) == {1}
            assert set(blas_threads()) == {1}
        assert set(blas_threads()) == {2}
    finally:
        for (setter, _), count in zip(_openblas_controls(), before, strict=True):
            setter(count)


def test_blocks_in_two_threads_restore_once_both_ended():
    """A block ending in one thread leaves one BLAS thread while another's block runs."""
    inside, release, seen = threading.Event(), threading.Event(), []

    def worker():
        with one_blas_thread():
            inside.set()
            release.wait(5)

    before = blas_threads()
    t = threading.Thread(target=worker)
    t.start()
    inside.wait(5)
    with one_blas_thread():
        pass
    seen.append(blas_threads())
    release.set()
    t.join(5)
    assert set(seen[0]) == {1}
    assert blas_threads() == before
