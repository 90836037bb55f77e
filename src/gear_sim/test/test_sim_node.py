"""The `sim` node, captured by a second process over real DDS."""
import time

import numpy as np
import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')


def capture(ros_node, seconds):
    from gear_msgs.msg import EncoderIntervals

    from gear_msgs_py.codecs import encoder_batch_from_msg
    from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS

    got = {'pinion': [], 'gear': []}
    for enc, topic in ENCODER_TOPICS.items():
        ros_node.create_subscription(
            EncoderIntervals, topic,
            lambda m, e=enc: got[e].append(encoder_batch_from_msg(m)), ENCODER_QOS)
    assert ros_node.spin_until(lambda: got['pinion'] and got['gear'], timeout=30), 'no data'
    t_end = time.monotonic() + seconds
    ros_node.spin_until(lambda: time.monotonic() > t_end, timeout=seconds + 5)
    return got


def test_stream_is_continuous_and_at_the_set_speed(processes, ros_node):
    sim = processes.node('gear_sim', 'sim', '--ros-args', '-p', 'speed_rpm:=900.0',
                         '-p', 'crack_depth:=0.5')
    got = capture(ros_node, 2.0)
    assert sim.poll() is None, processes.stop(sim)[2]
    for enc, batches in got.items():
        firsts = np.array([b.first_pulse_index for b in batches])
        ends = np.array([b.end_pulse_index for b in batches])
        assert np.array_equal(firsts[1:], ends[:-1]), f'{enc}: pulse-index gap'
        assert all(b.pulses_per_rev == 3600 for b in batches)
        # Stamps agree with the interval sums (the contract's header semantics).
        for a, b in zip(batches[:-1], batches[1:]):
            assert b.stamp_s == pytest.approx(a.stamp_s + a.intervals.sum(), abs=2e-9)
    pinion = np.concatenate([b.intervals for b in got['pinion']])
    assert pinion.size >= 2 * 3600  # 2 s at 900 rpm is 30 revolutions; allow start-up
    # Mean pinion speed over whole revolutions: 3600 intervals per revolution.
    whole = pinion[:pinion.size // 3600 * 3600]
    rpm = 60.0 * (whole.size / 3600) / whole.sum()
    assert rpm == pytest.approx(900.0, rel=1e-3)
    gear = np.concatenate([b.intervals for b in got['gear']])
    rpm_gear = 60.0 * (gear.size / 3600) / gear.sum()
    assert rpm_gear == pytest.approx(900.0 * 44 / 59, rel=2e-3)


def test_bad_parameter_is_rejected_and_the_node_keeps_streaming(processes, ros_node):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    sim = processes.node('gear_sim', 'sim')
    client = ros_node.create_client(SetParameters, '/sim/set_parameters')
    assert ros_node.spin_until(lambda: client.service_is_ready(), timeout=30)

    def set_param(name, value):
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        fut = client.call_async(SetParameters.Request(parameters=[Parameter(name=name,
                                                                            value=v)]))
        assert ros_node.spin_until(fut.done, timeout=10)
        return fut.result().results[0]

    bad = set_param('crack_depth', 1.5)
    assert not bad.successful and 'crack_depth' in bad.reason
    bad = set_param('speed_rpm', -5.0)
    assert not bad.successful
    good = set_param('crack_depth', 0.6)
    assert good.successful, good.reason
    got = capture(ros_node, 0.5)
    assert sim.poll() is None
    assert got['pinion'] and got['gear']


def revolution_speeds_rpm(batches):
    """Mean speed [rpm] of every whole revolution in a continuous pinion capture."""
    iv = np.concatenate([b.intervals for b in batches])
    k0 = batches[0].first_pulse_index
    skip = (-k0) % 3600
    iv = iv[skip:]
    n = iv.size // 3600
    return 60.0 / iv[:n * 3600].reshape(n, 3600).sum(axis=1)


def test_speed_change_at_runtime_takes_effect_at_a_revolution(processes, ros_node):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'rate:=2.0')
    client = ros_node.create_client(SetParameters, '/sim/set_parameters')
    assert ros_node.spin_until(lambda: client.service_is_ready(), timeout=30)
    got = capture(ros_node, 0.3)
    v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1200.0)
    fut = client.call_async(SetParameters.Request(parameters=[Parameter(name='speed_rpm',
                                                                        value=v)]))
    assert ros_node.spin_until(fut.done, timeout=10) and fut.result().results[0].successful
    t_end = time.monotonic() + 1.5
    ros_node.spin_until(lambda: time.monotonic() > t_end, timeout=5)
    rpm = revolution_speeds_rpm(got['pinion'])
    assert rpm[0] == pytest.approx(1000.0, rel=1e-3)
    assert rpm[-1] == pytest.approx(1200.0, rel=1e-3)
    # Every revolution is at one speed or the other: the switch sits on a revolution boundary.
    assert np.all((np.abs(rpm / 1000 - 1) < 1e-3) | (np.abs(rpm / 1200 - 1) < 1e-3)), rpm
    firsts = np.array([b.first_pulse_index for b in got['pinion']])
    ends = np.array([b.end_pulse_index for b in got['pinion']])
    assert np.array_equal(firsts[1:], ends[:-1])


def test_speed_fluctuation(processes, ros_node):
    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'rate:=4.0',
                   '-p', 'speed_fluctuation:=0.05', '-p', 'fluctuation_period_s:=2.0')
    got = capture(ros_node, 1.0)
    rpm = revolution_speeds_rpm(got['pinion'])
    assert rpm.max() - rpm.min() > 0.05 * 1000  # most of the +-5 % swing in 4 s of rig time
    assert rpm.max() < 1050.5 and rpm.min() > 949.5


def test_crack_growth_per_hour_streams_the_growing_crack(processes, ros_node):
    """The node streams the growing crack, and refuses a negative rate.

    Its intervals are those of a local stream with the same seed and schedule (not those of
    the fixed crack); a negative rate is refused with its reason and the node keeps streaming.
    """
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from gear_rig.rig import load_rig
    from gear_sim.crack_growth import growth_per_hour
    from gear_sim.encoder import CounterSettings, EncoderStream
    from gear_sim.stiffness import CrackSpec

    rate = 360.0  # per hour: 0.1 per second of rig time
    sim = processes.node('gear_sim', 'sim', '--ros-args', '-p', f'crack_growth_per_hour:={rate}',
                         '-p', 'crack_depth:=0.05', '-p', 'clock_hz:=0.0')  # ideal timing
    got = capture(ros_node, 1.2)
    assert sim.poll() is None, processes.stop(sim)[2]
    pinion = np.concatenate([b.intervals for b in got['pinion']])
    k0 = got['pinion'][0].first_pulse_index  # what the node sent before we subscribed is lost
    rig = load_rig()
    n = min(pinion.size, 10 * 3600)
    assert n >= 5 * 3600
    revs = (k0 + n) // 3600 + 1
    ideal = CounterSettings.ideal()
    grown = EncoderStream(rig, revolutions=revs, seed=0, batch_size=1800, counter=ideal,
                          growth=growth_per_hour(15, 0.05, rate)).collect()['pinion']
    fixed = EncoderStream(rig, revolutions=revs, seed=0, batch_size=1800, counter=ideal,
                          crack=CrackSpec(15, 0.05)).collect()['pinion']
    np.testing.assert_allclose(pinion[:n], grown[k0:k0 + n], rtol=0, atol=2e-12)
    assert np.max(np.abs(pinion[:n] - fixed[k0:k0 + n])) > 2e-11

    client = ros_node.create_client(SetParameters, '/sim/set_parameters')
    assert ros_node.spin_until(lambda: client.service_is_ready(), timeout=30)
    v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0)
    fut = client.call_async(SetParameters.Request(parameters=[
        Parameter(name='crack_growth_per_hour', value=v)]))
    assert ros_node.spin_until(fut.done, timeout=10)
    res = fut.result().results[0]
    assert not res.successful and 'crack_growth_per_hour' in res.reason
    assert sim.poll() is None
