"""UpdatePolicy: when the monitor diagnoses and publishes, driven by a fake clock (ROS-free)."""
import math

from gear_te_monitor.update_policy import HEARTBEAT_S, MISMATCH_REPORT_S, TimerAction, UpdatePolicy

IDLE, UPDATE = TimerAction('idle'), TimerAction('update')


def test_defaults_are_the_node_parameters_defaults():
    p = UpdatePolicy()
    assert (p.max_update_hz, p.stale_timeout_s) == (20.0, 1.0)
    assert HEARTBEAT_S == 1.0 and MISMATCH_REPORT_S == 0.2
    assert p.last_data_s is None and math.isinf(p.silent_s(0.0))


def test_stale_before_any_data_once_a_second():
    p = UpdatePolicy()
    assert p.on_timer(0.0, False) == TimerAction('stale', 'no encoder data yet')
    p.published(0.0)
    assert p.on_timer(0.05, False) == IDLE
    assert p.on_timer(0.999, False) == IDLE
    assert p.on_timer(1.0, False) == TimerAction('stale', 'no encoder data yet')


def test_stale_only_after_the_timeout_then_says_how_long():
    p = UpdatePolicy(stale_timeout_s=0.5)
    p.data_received(10.0)
    p.published(10.0)
    assert p.on_timer(10.5, False) == IDLE  # silent exactly the timeout: not yet stale
    assert p.on_timer(10.75, False) == IDLE  # stale, but published less than 1 s ago
    assert p.on_timer(11.0, False) == TimerAction('stale', 'no encoder data for 1.0 s')
    p.published(11.0)
    assert p.on_timer(11.5, False) == IDLE
    assert p.on_timer(12.25, False) == TimerAction('stale', 'no encoder data for 2.2 s')
    # Data again: no longer stale.
    p.data_received(12.3)
    p.published(12.3)
    assert p.on_timer(12.4, False) == IDLE


def test_heartbeat_update_while_data_flows_without_updates_due():
    p = UpdatePolicy(stale_timeout_s=5.0)
    p.published(0.0)
    for t in (0.25, 0.5, 0.75, 1.0):
        p.data_received(t)
    assert p.on_timer(0.75, False) == IDLE
    assert p.on_timer(1.0, False) == UPDATE  # every revolution dropped: report at >= 1 Hz


def test_rate_limit_after_a_batch_and_held_back_updates_on_the_timer():
    p = UpdatePolicy(max_update_hz=4.0)  # at most one update per 0.25 s
    p.data_received(8.0)
    assert p.update_after_batch(8.0, 1, True, False)
    p.updated(8.0)
    p.published(8.0)
    p.data_received(8.125)
    assert not p.update_after_batch(8.125, 1, True, False)  # too soon: held back
    assert p.on_timer(8.125, True) == IDLE
    assert p.on_timer(8.25, True) == UPDATE  # the held-back revolutions
    assert p.update_after_batch(8.25, 2, True, False)
    assert not p.update_after_batch(8.25, 1, False, False)  # no update due
    assert not p.update_after_batch(8.25, 0, True, False)  # no revolution completed


def test_no_rate_limit_when_zero():
    p = UpdatePolicy(max_update_hz=0.0)
    p.updated(3.0)
    assert p.rate_allows(3.0)
    assert p.update_after_batch(3.0, 1, True, False)
    assert p.on_timer(3.0, True) == UPDATE


def test_lines_mismatch_is_reported_after_a_batch_at_most_every_0_2_s():
    p = UpdatePolicy()
    p.data_received(1.0)
    assert p.update_after_batch(1.0, 0, False, True)  # nothing published yet
    p.updated(1.0)
    p.published(1.0)
    assert not p.update_after_batch(1.2, 0, False, True)  # not more than 0.2 s
    assert p.update_after_batch(1.25, 0, False, True)
    assert not p.update_after_batch(1.25, 0, False, False)  # without a mismatch: wait


def feed_both(p, t0, t1, step=0.02, encoders=('pinion', 'gear')):
    """Messages of ``encoders`` every ``step`` from ``t0`` to exactly ``t1``."""
    n = round((t1 - t0) / step)
    for i in range(n + 1):
        for e in encoders:
            p.data_received(t1 if i == n else t0 + i * step, e)


def test_one_encoder_silent_while_the_other_runs_is_a_fault_at_once_then_each_second():
    # Issue 11 item 3: the gear encoder stops, the pinion runs on: not the old diagnosis.
    p = UpdatePolicy(stale_timeout_s=0.5)
    feed_both(p, 0.0, 5.0)
    p.published(5.0)
    feed_both(p, 5.02, 5.5, encoders=('pinion',))
    assert p.silent_encoder(5.5) == ''  # gear silent exactly the timeout: not yet
    assert p.on_timer(5.5, False) == IDLE
    p.data_received(5.52, 'pinion')
    action = p.on_timer(5.52, False)
    assert action.kind == 'fault' and action.message.startswith('gear encoder silent'), action
    assert action.message == 'gear encoder silent: no data for 0.5 s'
    p.published(5.52)
    p.data_received(5.6, 'pinion')
    assert p.on_timer(5.6, True) == IDLE  # reported, heartbeat not due: no update either
    p.data_received(6.52, 'pinion')
    assert p.on_timer(6.52, False).kind == 'fault'  # again each heartbeat
    p.published(6.52)
    # The gear comes back: fault cleared, normal updates.
    p.data_received(6.6, 'gear')
    assert p.silent_encoder(6.6) == ''
    assert p.on_timer(6.6, True) == UPDATE


def test_an_encoder_never_heard_of_is_silent_since_the_first_message_of_the_other():
    p = UpdatePolicy(stale_timeout_s=1.0)
    feed_both(p, 10.0, 11.0, encoders=('gear',))
    assert p.silent_encoder(11.0) == ''
    p.data_received(11.1, 'gear')
    assert p.on_timer(11.1, False) == TimerAction(
        'fault', 'pinion encoder silent: no data for 1.1 s')


def test_both_silent_stays_stale_not_fault():
    p = UpdatePolicy(stale_timeout_s=0.5)
    feed_both(p, 0.0, 2.0)
    p.published(2.0)
    assert p.silent_encoder(3.0) == ''
    assert p.on_timer(3.0, False) == TimerAction('stale', 'no encoder data for 1.0 s')
    # A message that names no encoder (id contradicts its topic) keeps data "flowing" but
    # feeds neither encoder's timer: neither encoder is singled out as the silent one.
    p.data_received(3.1)
    assert p.silent_encoder(3.1) == ''


def test_a_backlog_of_one_encoders_batches_is_not_the_others_silence():
    # The data end together in rig time (10.0 s), but the node handles the gear's last
    # batches 0.8 s after the pinion's (a loaded machine works through its queue): no
    # "pinion encoder silent", the next word is STALE once both are quiet.
    p = UpdatePolicy(stale_timeout_s=0.5)
    p.data_received(0.0, 'pinion')
    p.rig_time('pinion', 10.0)
    for k in range(9):  # the gear's queued batches, rig time up to the pinion's end
        p.data_received(0.1 * k, 'gear')
        p.rig_time('gear', 9.2 + 0.1 * k)
    assert p.silent_encoder(0.8) == ''
    assert p.on_timer(0.8, False).kind != 'fault'
    # A real silence: the gear's rig time runs on past the pinion's last edge.
    p.data_received(0.9, 'gear')
    p.rig_time('gear', 10.6)
    assert p.silent_encoder(0.9) == 'pinion encoder silent: no data for 0.9 s'


def test_a_new_time_base_forgets_the_other_encoders_rig_time():
    # A source restarts (rig time back to 0): the gear's old rig time says nothing about
    # the new stream, so the arrival times decide again.
    p = UpdatePolicy(stale_timeout_s=0.5)
    p.data_received(0.0, 'gear')
    p.rig_time('gear', 1000.0)
    p.data_received(0.0, 'pinion')
    p.rig_time('pinion', 1000.0)
    p.data_received(1.0, 'pinion')
    p.rig_time('pinion', 0.5)  # restarted
    assert p.silent_encoder(1.0) == 'gear encoder silent: no data for 1.0 s'
