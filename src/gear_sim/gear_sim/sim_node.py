"""``sim`` node: streams synthetic encoder intervals from the 6-DOF gear model.

Publishes ``/gear/encoder/pinion`` and ``/gear/encoder/gear`` (gear_msgs/EncoderIntervals)
at real time, or ``rate`` times real time, for as long as it runs. Each operating point's
revolution is solved once (steady state, edge tables) and replayed with fresh counter noise;
changing ``crack_depth``, ``crack_tooth`` or ``speed_rpm`` at runtime takes effect at the
next pinion revolution, so a growing crack can be shown live; ``crack_growth_per_hour`` > 0
grows it from ``crack_depth`` at that rate [depth ratio per hour of rig time] up to 1
(:mod:`gear_sim.crack_growth`, stepped at revolution boundaries by 0.005). Invalid values are
rejected through the parameter callback with a reason, and the node keeps running.
"""
from __future__ import annotations

from collections.abc import Sequence
import time

from gear_msgs.msg import EncoderIntervals
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from gear_msgs_py.codecs import encoder_intervals_msg
from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS
from gear_rig.rig import Rig, RigError, load_rig
from gear_runtime.node_main import Parameters, declare_all, descriptor, run_node
from gear_sim.crack_growth import growth_per_hour
from gear_sim.encoder import CounterSettings, EncoderStream, SpeedDrift
from gear_sim.scenario import MAX_SPEED_RPM, MIN_SPEED_RPM, Scenario, scenario_problem, scenario_rig

TICK_S = 0.01
RUNTIME_PARAMETERS = ('crack_tooth', 'crack_depth', 'speed_rpm')
GROWTH_PARAMETER = 'crack_growth_per_hour'
MAX_GROWTH_PER_HOUR = 3600.0
"""Upper bound of crack_growth_per_hour: depth 0 -> 1 in one second of rig time."""


def _float(desc: str, lo: float, hi: float, read_only: bool = False) -> ParameterDescriptor:
    return descriptor(desc, read_only=read_only, float_range=(lo, hi))


def _int(desc: str, lo: int, hi: int, read_only: bool = False) -> ParameterDescriptor:
    return descriptor(desc, read_only=read_only, int_range=(lo, hi))


RIG_PARAMETER = {'rig': ('', ParameterDescriptor(
    description="rig YAML file; '' = the paper's Table 1 rig", read_only=True))}


def sim_parameters(rig: Rig) -> Parameters:
    """The sim's parameters after ``rig`` (their defaults and ranges come from the rig)."""
    enc = rig.encoder
    return {
        'crack_tooth': (15, _int('cracked pinion tooth (1-based)', 1, rig.pinion.teeth)),
        'crack_depth': (0.0, _float(
            'crack depth ratio rho (model.md 2); 0 = healthy; changes at the next revolution',
            0.0, 1.0)),
        GROWTH_PARAMETER: (0.0, _float(
            'crack growth rate [depth ratio per hour of rig time] from crack_depth up to 1, '
            'stepped at revolution boundaries; 0 = a fixed crack', 0.0, MAX_GROWTH_PER_HOUR)),
        'speed_rpm': (float(rig.operation.pinion_speed_rpm), _float(
            'pinion speed [rpm]; changes at the next revolution', MIN_SPEED_RPM,
            MAX_SPEED_RPM)),
        'power': (float(rig.operation.power), _float(
            'transmitted power (load) [W]', 1.0, 1e7, read_only=True)),
        'rate': (1.0, _float('playback rate: 1.0 = real time', 0.01, 1000.0)),
        'seed': (0, _int('noise seed', 0, 2**31 - 1, read_only=True)),
        'batch_size': (1800, _int('intervals per message', 1, 1_000_000, read_only=True)),
        'clock_hz': (float(enc.clock_hz), _float(
            'counter clock [Hz]; 0 = ideal timing (no quantisation or jitter)', 0.0, 10e9,
            read_only=True)),
        'clock_ppm': (float(enc.clock_ppm), _float(
            'counter clock offset [ppm], unknown to the receiver', -1e4, 1e4, read_only=True)),
        'jitter_s': (float(enc.jitter_s), _float(
            'rms edge jitter [s]', 0.0, 1e-3, read_only=True)),
        'speed_fluctuation': (0.0, _float(
            'slow speed fluctuation amplitude, e.g. 0.02 for +-2 % (0 = none)', 0.0, 0.49,
            read_only=True)),
        'fluctuation_period_s': (10.0, _float(
            'period of the speed fluctuation [s]', 0.1, 3600.0, read_only=True)),
    }


def _help_parameters() -> Parameters:
    """The parameter table for ``--help`` (defaults of the default rig)."""
    return {**RIG_PARAMETER, **sim_parameters(load_rig())}


class SimNode(Node):
    """Thin node over :class:`gear_sim.encoder.EncoderStream`."""

    def __init__(self) -> None:
        super().__init__('sim')
        declare_all(self, RIG_PARAMETER)
        rig_path = self.get_parameter('rig').value or None
        self.rig = load_rig(rig_path)
        enc = self.rig.encoder
        declare_all(self, sim_parameters(self.rig))
        p = {name: self.get_parameter(name).value for name in (
            'crack_tooth', 'crack_depth', 'speed_rpm', 'power', 'rate', 'seed', 'batch_size',
            'clock_hz', 'clock_ppm', 'jitter_s', 'speed_fluctuation', 'fluctuation_period_s')}
        self.scenario = Scenario(p['crack_tooth'], p['crack_depth'], p['speed_rpm'], p['power'])
        problem = scenario_problem(self.rig, self.scenario)
        if problem:
            raise ValueError(problem)
        counter = (CounterSettings(p['clock_hz'], p['clock_ppm'], p['jitter_s'],
                                   enc.graduation_error)
                   if p['clock_hz'] > 0 else CounterSettings.ideal())
        self.stream = EncoderStream(
            scenario_rig(self.rig, Scenario(power=self.scenario.power)), self.scenario.crack(),
            batch_size=p['batch_size'], seed=p['seed'], counter=counter,
            speed_rpm=self.scenario.speed_rpm,
            drift=SpeedDrift(p['speed_fluctuation'], p['fluctuation_period_s'])
            if p['speed_fluctuation'] > 0 else None)
        self.rate = float(p['rate'])
        self.growth_per_hour = float(self.get_parameter(GROWTH_PARAMETER).value)
        if self.growth_per_hour > 0:
            self._start_growth()
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.pubs = {enc_id: self.create_publisher(EncoderIntervals, topic, ENCODER_QOS)
                     for enc_id, topic in ENCODER_TOPICS.items()}
        self._pending = None
        self._t0_wall = time.monotonic()
        self._t0_rig = 0.0
        self._published = 0
        self._last_report = self._t0_wall
        self.create_timer(TICK_S, self._tick)
        self.get_logger().info(
            f'sim: {self.rig.gearbox_name}, crack tooth {self.scenario.crack_tooth} depth '
            f'{self.scenario.crack_depth:g}, {self.stream_speed():g} rpm, rate {self.rate:g}x')

    def _start_growth(self) -> int:
        """(Re)start the growth from the scenario's depth at the next revolution."""
        sc, rate = self.scenario, self.growth_per_hour
        return self.stream.set_growth(lambda t0: growth_per_hour(
            int(sc.crack_tooth), float(sc.crack_depth), rate, onset_s=t0))

    def stream_speed(self) -> float:
        """The pinion speed being simulated [rpm]."""
        return float(self.scenario.speed_rpm)

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        sc = self.scenario
        for prm in params:
            if prm.name in RUNTIME_PARAMETERS:
                sc = Scenario(**{**sc.__dict__, prm.name: prm.value})
            elif prm.name == GROWTH_PARAMETER and not (
                    0.0 <= prm.value <= MAX_GROWTH_PER_HOUR):
                return SetParametersResult(
                    successful=False,
                    reason=f'{GROWTH_PARAMETER} must be in 0..{MAX_GROWTH_PER_HOUR:g} per hour')
            elif prm.name == 'rate' and not 0.01 <= prm.value <= 1000.0:
                return SetParametersResult(successful=False, reason='rate must be in 0.01..1000')
        problem = scenario_problem(self.rig, sc)
        if problem:
            return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        changed = grow = False
        for prm in params:
            if prm.name in RUNTIME_PARAMETERS:
                self.scenario = Scenario(**{**self.scenario.__dict__, prm.name: prm.value})
                changed = True
            elif prm.name == GROWTH_PARAMETER:
                self.growth_per_hour = float(prm.value)
                grow = True
            elif prm.name == 'rate':
                # Re-anchor so the new rate applies from now on, without a jump.
                self._t0_rig = self._rig_time_now()
                self._t0_wall = time.monotonic()
                self.rate = float(prm.value)
        if changed:
            rev = self.stream.set_operating_point(crack=self.scenario.crack(),
                                                  speed_rpm=self.scenario.speed_rpm)
            self.get_logger().info(
                f'operating point: crack tooth {self.scenario.crack_tooth} depth '
                f'{self.scenario.crack_depth:g}, {self.scenario.speed_rpm:g} rpm '
                f'from revolution {rev}')
        if changed or grow:  # a growth restarts from the (new) crack_depth, or stops
            rev = self._start_growth()
            if self.growth_per_hour > 0 or grow:
                self.get_logger().info(
                    f'crack growth {self.growth_per_hour:g} per hour from depth '
                    f'{self.scenario.crack_depth:g} from revolution {rev}')

    def _rig_time_now(self) -> float:
        return self._t0_rig + (time.monotonic() - self._t0_wall) * self.rate

    def _tick(self) -> None:
        horizon = self._rig_time_now()
        deadline = time.monotonic() + 0.5 * TICK_S * 4
        while True:
            if self._pending is None:
                b = next(self.stream)
                self._pending = (b, b.stamp_s + float(np.sum(b.intervals)))
            batch, t_end = self._pending
            if t_end > horizon:
                break
            # header.stamp: this node's clock (wall or sim time); rig_stamp: model time.
            self.pubs[batch.encoder_id].publish(encoder_intervals_msg(
                batch, self.get_clock().now().nanoseconds * 1e-9))
            self._published += len(batch.intervals)
            self._pending = None
            if time.monotonic() > deadline:
                break
        now = time.monotonic()
        if now - self._last_report > 5.0:
            lag = horizon - (self._pending[1] if self._pending else horizon)
            if lag > 0.5 * self.rate:
                self.get_logger().warning(
                    f'falling behind: {lag:.2f} s of rig time not yet published')
            self._last_report = now


def main(args: Sequence[str] | None = None) -> int:
    """Run the node until Ctrl-C (Jazzy idiom, :mod:`gear_runtime.node_main`)."""
    return run_node(SimNode, 'sim', (RigError, ValueError, OSError), args,
                    parameters=_help_parameters,
                    summary=__doc__.split('\n\n')[0] + ' (defaults of the Table 1 rig)')
