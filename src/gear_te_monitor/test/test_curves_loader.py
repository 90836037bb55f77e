"""CurvesLoader: background load/build of the depth curves, one job at a time (ROS-free)."""
import threading

import numpy as np
import pytest

from gear_te_monitor.curves import CurvesLoader
from gear_te_monitor.estimator import IndicatorCurves
from gear_te_monitor.indicators import INDICATOR_KEYS

Q = np.linspace(0.0, 1.0, 5)
TIMEOUT = 10.0


def curves(tag: str) -> IndicatorCurves:
    return IndicatorCurves(Q, {k: 1.0 + Q for k in INDICATOR_KEYS}, {'tag': tag})


class Job:
    """A load that blocks until released, recording how many run at once."""

    running = 0
    most_at_once = 0
    lock = threading.Lock()

    def __init__(self, tag: str, ran: list, error: Exception | None = None):
        self.tag, self.ran, self.error = tag, ran, error
        self.started, self.release = threading.Event(), threading.Event()

    def __call__(self) -> IndicatorCurves:
        with Job.lock:
            Job.running += 1
            Job.most_at_once = max(Job.most_at_once, Job.running)
        self.ran.append(self.tag)
        self.started.set()
        try:
            assert self.release.wait(TIMEOUT), 'job never released'
            if self.error is not None:
                raise self.error
            return curves(self.tag)
        finally:
            with Job.lock:
                Job.running -= 1


@pytest.fixture(autouse=True)
def _reset_job_counters():
    Job.running = Job.most_at_once = 0


def fake_clock(*times: float):
    it = iter(times)
    return lambda: next(it)


def test_nothing_requested():
    loader = CurvesLoader()
    assert loader.state == 'none' and not loader.ready and loader.error is None
    assert loader.wait(0.0)


def test_building_then_ready_with_the_duration():
    loader = CurvesLoader(clock=fake_clock(100.0, 102.5))
    ran, got = [], []
    job = Job('a', ran)
    loader.request(job, lambda c, s: got.append((c.metadata['tag'], s, loader.state)))
    assert loader.state == 'building' and not loader.ready  # at once, not when the thread runs
    assert job.started.wait(TIMEOUT)
    assert loader.state == 'building' and not got
    job.release.set()
    assert loader.wait(TIMEOUT)
    # Delivered before the state turned ready: whoever sees "ready" has the curves.
    assert got == [('a', 2.5, 'building')]
    assert loader.state == 'ready' and loader.ready and loader.error is None


def test_failure_is_reported_and_never_ready():
    loader = CurvesLoader()
    boom = RuntimeError('no cache directory')
    ran, ready, failed = [], [], []
    job = Job('a', ran, error=boom)
    loader.request(job, lambda c, s: ready.append(c),
                   lambda e: failed.append((e, loader.state)))
    job.release.set()
    assert loader.wait(TIMEOUT)
    assert failed == [(boom, 'failed')] and not ready
    assert loader.state == 'failed' and not loader.ready and loader.error is boom


def test_a_new_request_after_ready_is_building_again_and_can_fail():
    loader = CurvesLoader()
    first = Job('a', [])
    first.release.set()
    loader.request(first)
    assert loader.wait(TIMEOUT) and loader.ready
    second = Job('b', [], error=ValueError('damaged'))
    loader.request(second)
    assert loader.state == 'building' and not loader.ready
    second.release.set()
    assert loader.wait(TIMEOUT)
    assert loader.state == 'failed' and not loader.ready


def test_one_job_at_a_time_and_the_newest_request_wins():
    loader = CurvesLoader()
    ran, ready = [], []
    a, b, c = Job('a', ran), Job('b', ran), Job('c', ran)
    for job in (a, b, c):
        job_ready = (lambda tag: lambda cv, s: ready.append((tag, cv.metadata['tag'])))(job.tag)
        loader.request(job, job_ready)
        if job is a:
            assert a.started.wait(TIMEOUT)
    # b and c wait while a runs; c supersedes b before it ever starts.
    assert ran == ['a'] and loader.state == 'building'
    b.release.set()
    c.release.set()
    a.release.set()
    assert loader.wait(TIMEOUT)
    assert ran == ['a', 'c']
    assert Job.most_at_once == 1
    assert ready == [('c', 'c')]  # a's result was superseded: not delivered
    assert loader.state == 'ready'


def test_superseded_failure_does_not_mark_the_newest_request_failed():
    loader = CurvesLoader()
    ran, failed = [], []
    a, b = Job('a', ran, error=RuntimeError('old')), Job('b', ran)
    loader.request(a, on_failed=failed.append)
    assert a.started.wait(TIMEOUT)
    loader.request(b)
    a.release.set()
    assert b.started.wait(TIMEOUT)
    assert loader.state == 'building' and not failed
    b.release.set()
    assert loader.wait(TIMEOUT)
    assert loader.state == 'ready' and loader.error is None and not failed
