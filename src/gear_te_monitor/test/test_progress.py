"""Progress lines for a stderr that is not a terminal (gear_te_monitor.progress)."""
import io

import pytest

from gear_te_monitor.progress import PERIOD_S, LineProgress, period_s


class Clock:
    """A clock the test moves by hand [s]."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_a_line_every_period_and_one_at_the_end():
    clock, out = Clock(), io.StringIO()
    with LineProgress(400, 'diagnose', 'batch', out, period=5.0, clock=clock) as bar:
        for _ in range(25):  # 25 updates of 16 batches, 1 s apart
            clock.t += 1.0
            bar.update(16)
    lines = out.getvalue().splitlines()
    assert lines == ['diagnose: 80/400 batches (20 %), 5.0 s',
                     'diagnose: 160/400 batches (40 %), 10.0 s',
                     'diagnose: 240/400 batches (60 %), 15.0 s',
                     'diagnose: 320/400 batches (80 %), 20.0 s',
                     'diagnose: 400/400 batches (100 %), 25.0 s',
                     'diagnose: done, 400/400 batches (100 %), 25.0 s']


def test_a_short_step_stays_silent_so_a_failure_is_one_line():
    clock, out = Clock(), io.StringIO()
    with LineProgress(10, 'diagnose', 'batch', out, period=5.0, clock=clock) as bar:
        clock.t += 4.9
        bar.update(10)
    assert out.getvalue() == ''


def test_one_long_item_gets_its_end_line_and_a_failure_says_stopped():
    clock, out = Clock(), io.StringIO()
    with LineProgress(None, 'diagnose: figures', 'figure', out, period=5.0, clock=clock) as b:
        clock.t += 7.0
        b.update(6)
    assert out.getvalue().splitlines() == ['diagnose: figures: 6 figures, 7.0 s',
                                           'diagnose: figures: done, 6 figures, 7.0 s']
    out = io.StringIO()
    with pytest.raises(OSError), LineProgress(3, 'x', 'run', out, period=0.0, clock=clock) as b:
        b.update(1)
        raise OSError('disk full')
    assert out.getvalue().splitlines()[-1] == 'x: stopped, 1/3 runs (33 %), 0.0 s'


@pytest.mark.parametrize('text,expected', [('', PERIOD_S), ('2.5', 2.5), ('0', 0.0),
                                           ('-1', PERIOD_S), ('nan', PERIOD_S),
                                           ('soon', PERIOD_S)])
def test_period_from_the_environment(monkeypatch, text, expected):
    monkeypatch.setenv('GEAR_PROGRESS_PERIOD_S', text)
    assert period_s() == expected
