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


def test_changing_revolutions_ten_times_runs_two_builds_and_cancels_the_abandoned_one():
    """Issue 11 item 6: the monitor's path (CurvesFollower on a new pipeline per change).

    The first build (revolutions 1000) is superseded after its first simulation step and
    stops there; the eight requests that came and went while it ran never start; only the
    newest (revolutions 18) is built and delivered. Builds are counted, not timed.
    """
    import time

    from gear_rig.rig import load_rig
    from gear_te_monitor.operating_point import CurvesFollower
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

    rig = load_rig()
    loader = CurvesLoader()
    started, finished, stepped, threads = [], [], threading.Event(), []
    settings = {'revolutions': 1000}

    def load_for(op):  # like MonitorNode._load_curves: progress after each simulation
        n = settings['revolutions']
        started.append(n)
        threads.append(sum(t.name == 'curves' for t in threading.enumerate()))
        for _ in range(400):  # 400 simulations of 5 ms: 2 s unless cancelled
            time.sleep(0.005)
            stepped.set()
            loader.check_cancelled()
        finished.append(n)
        return curves(str(n))

    follower = CurvesFollower(loader, load_for)
    pipes = [MonitorPipeline(rig, MonitorSettings(revolutions=1000))]
    follower.follow(pipes[-1], force=True)
    assert stepped.wait(TIMEOUT)
    for n in (10, 11, 12, 13, 14, 15, 16, 17, 18):  # the attack's sequence
        settings['revolutions'] = n
        pipes.append(MonitorPipeline(rig, MonitorSettings(revolutions=n)))
        follower.follow(pipes[-1], force=True)
    assert loader.wait(TIMEOUT)
    assert started == [1000, 18] and finished == [18]
    assert loader.cancelled == 1
    assert [p.curves is not None for p in pipes] == [False] * 9 + [True]
    assert pipes[-1].curves.metadata['tag'] == '18'
    assert threads == [1, 1]  # one build thread at a time


def test_check_cancelled_is_a_no_op_outside_a_job_and_for_the_newest():
    loader = CurvesLoader()
    loader.check_cancelled()  # no job
    seen = []

    def load():
        loader.check_cancelled()  # the newest request: goes on
        seen.append('ran')
        return curves('a')

    loader.request(load)
    assert loader.wait(TIMEOUT) and seen == ['ran'] and loader.ready and loader.cancelled == 0
