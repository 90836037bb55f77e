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


# --------------------------------------------------------------------------- process path
# Jobs of the process path are module-level (picklable); the child runs them.

PROCESS_TIMEOUT = 60.0  # a spawned child imports numpy and the package: seconds on a loaded machine


def where_it_ran(tag: str) -> IndicatorCurves:
    import os
    return IndicatorCurves(Q, {k: 1.0 + Q for k in INDICATOR_KEYS},
                           {'tag': tag, 'pid': os.getpid()})


def sleeps(seconds: float) -> IndicatorCurves:
    import time
    time.sleep(seconds)
    return where_it_ran('slept')


def raises(text: str) -> IndicatorCurves:
    raise ValueError(text)


def dies() -> IndicatorCurves:
    import os
    os._exit(3)


def gone(pid: int) -> bool:
    """True when no process ``pid`` exists (the loader reaps its children)."""
    import os
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def child_started(loader: CurvesLoader) -> int:
    import time
    t_end = time.monotonic() + PROCESS_TIMEOUT
    while loader.child_pid is None:
        assert time.monotonic() < t_end, 'no child process started'
        time.sleep(0.01)
    return loader.child_pid


def test_a_picklable_job_runs_in_a_child_process_and_its_curves_arrive_validated():
    import functools
    import os

    loader = CurvesLoader(processes=True)
    got = []
    loader.request(functools.partial(where_it_ran, 'a'), lambda c, s: got.append(c))
    assert loader.wait(PROCESS_TIMEOUT) and loader.ready
    (c,) = got
    assert c.metadata['tag'] == 'a' and c.metadata['pid'] != os.getpid()
    assert loader.in_process == 1 and loader.child_pid is None and gone(c.metadata['pid'])
    np.testing.assert_array_equal(c.depths, Q)
    assert not c.depths.flags.writeable  # rebuilt through IndicatorCurves, frozen again


def test_an_unpicklable_job_runs_in_the_thread():
    import os

    loader = CurvesLoader(processes=True)
    got = []
    loader.request(lambda: where_it_ran('closure'), lambda c, s: got.append(c))
    assert loader.wait(TIMEOUT) and loader.ready
    assert got[0].metadata['pid'] == os.getpid() and loader.in_process == 0


def test_a_superseded_build_s_child_is_terminated_and_the_newest_wins():
    import functools

    loader = CurvesLoader(processes=True)
    ready = []
    loader.request(functools.partial(sleeps, 600.0), lambda c, s: ready.append('old'))
    first = child_started(loader)
    loader.request(functools.partial(where_it_ran, 'new'),
                   lambda c, s: ready.append(c.metadata['tag']))
    assert loader.wait(PROCESS_TIMEOUT)
    assert gone(first) and loader.cancelled == 1
    assert ready == ['new'] and loader.ready and loader.in_process == 2


def test_a_failing_build_reports_its_error_line():
    import functools

    from gear_te_monitor.curves import CurvesProcessError

    loader = CurvesLoader(processes=True)
    failed = []
    loader.request(functools.partial(raises, 'rig  refuses\n  speed 9000 rpm'),
                   on_failed=failed.append)
    assert loader.wait(PROCESS_TIMEOUT)
    (exc,) = failed
    assert isinstance(exc, CurvesProcessError) and exc.kind == 'ValueError'
    assert str(exc) == 'rig refuses speed 9000 rpm'
    assert loader.state == 'failed' and loader.error is exc


def test_a_child_that_dies_is_a_failure_with_its_exit_code():
    loader = CurvesLoader(processes=True)
    loader.request(dies)
    assert loader.wait(PROCESS_TIMEOUT)
    assert loader.state == 'failed' and 'exit code 3' in str(loader.error)


def test_close_terminates_the_running_child_and_refuses_new_requests():
    import functools

    loader = CurvesLoader(processes=True)
    loader.request(functools.partial(sleeps, 600.0))
    pid = child_started(loader)
    assert loader.close(PROCESS_TIMEOUT)
    assert gone(pid) and loader.child_pid is None and not loader.ready
    loader.request(functools.partial(where_it_ran, 'late'))
    assert loader.wait(0.0) and loader.in_process == 1
