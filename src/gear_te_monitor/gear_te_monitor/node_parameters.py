"""The suite's node parameters: one table, and which node owns each (issue 14).

:func:`monitor_parameters` is today's ``monitor`` table (name -> default and descriptor,
declared in this order and printed by ``--help``). The ``te_tsa`` node declares its rows
(:data:`TE_TSA_PARAMETERS`), the ``diagnoser`` its rows (:data:`DIAGNOSER_PARAMETERS`);
``rig``, ``revolutions``, ``indicator_max_order`` and ``stale_timeout_s`` are in both (the
diagnoser builds its curves for the TSA's length and band and checks each TSA against
them; each watches its own input's silence). The composed ``monitor`` declares the whole
table and routes each diagnoser row to its diagnoser.
"""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor

from gear_runtime.node_main import Parameters, descriptor
from gear_te_monitor.analysis import MonitorSettings
from gear_te_monitor.operating_point import MAX_POWER_W

MM_PER_M = 1e3
DIAGNOSTICS_PERIOD_S = 1.0
"""``/diagnostics`` period [s] (diagnostic_updater's default, ``diagnostic_updater.period``)."""
TE_TSA_SETTINGS = ('revolutions', 'update_every', 'indicator_max_order', 'max_pulse_loss',
                   'speed_ratio_tolerance', 'detect_revolutions')
"""The chain settings the TSA stage owns."""
TE_TSA_POLICY = ('max_update_hz', 'stale_timeout_s')
"""When the te_tsa publishes (:class:`gear_te_monitor.update_policy.UpdatePolicy`)."""
SIGNALS = ('publish_unsubscribed',)
"""Both nodes: whether the big signals are built without a subscriber (each its own)."""
TE_TSA_PARAMETERS = ('rig', *TE_TSA_SETTINGS, *TE_TSA_POLICY, *SIGNALS)
DIAGNOSER_SETTINGS = ('revolutions', 'indicator_max_order', 'detect_sigma', 'detect_rel',
                      'thresh_sigma', 'thresh_rel', 'power_w', 'detect_false_alarm')
"""The chain settings the diagnoser uses (``revolutions`` and the band: its curves')."""
DIAGNOSER_PARAMETERS = ('rig', *DIAGNOSER_SETTINGS, 'stale_timeout_s', 'curves_cache',
                        'build_curves', 'history_db', *SIGNALS)


def _float(desc: str, lo: float, hi: float, read_only: bool = False) -> ParameterDescriptor:
    """Descriptor of a float parameter in [lo, hi]."""
    return descriptor(desc, read_only=read_only, float_range=(lo, hi))


def _int(desc: str, lo: int, hi: int, read_only: bool = False) -> ParameterDescriptor:
    """Descriptor of an integer parameter in [lo, hi]."""
    return descriptor(desc, read_only=read_only, int_range=(lo, hi))


def monitor_parameters() -> Parameters:
    """The monitor's parameters: name -> (default, descriptor), declared in this order."""
    d = MonitorSettings()
    return {
        'rig': ('', ParameterDescriptor(
            description="rig YAML file; '' = the paper's Table 1 rig", read_only=True)),
        'revolutions': (d.revolutions, _int(
            'revolutions averaged in the TSA (the paper: 10); a change restarts averaging',
            1, 1000)),
        'update_every': (d.update_every, _int(
            'revolutions between diagnoses', 1, 1000)),
        'indicator_max_order': (-1, _int(
            'shaft orders kept for indicators and moving average; -1 = 4 N1, 0 = raw TSA',
            -1, 100000)),
        'detect_sigma': (d.detect_sigma, _float(
            'crack detection threshold in MAD spreads of the moving average', 0.5, 100)),
        'detect_rel': (d.detect_rel, _float(
            'crack detection threshold relative to the moving-average baseline', 0.0, 10)),
        'thresh_sigma': (d.thresh_sigma, _float(
            'zone threshold in MAD spreads', 0.0, 100)),
        'thresh_rel': (d.thresh_rel, _float(
            'zone threshold relative to the peak height', 0.0, 1.0)),
        'max_pulse_loss': (d.max_pulse_loss, _float(
            'pulse-loss fraction above which the input is a FAULT', 0.0, 1.0)),
        'speed_ratio_tolerance': (d.speed_ratio_tolerance, _float(
            'allowed relative deviation of the speed ratio from N2/N1', 1e-4, 1.0)),
        'power_w': (d.power_w, _float(
            "transmitted power the depth curves are simulated at [W]; <= 0 = the rig's "
            'operation.power; a change requests curves for the new load', -1.0, MAX_POWER_W)),
        'detect_revolutions': (d.detect_revolutions, _int(
            'revolutions of the long detection average (restarted on a speed change; two '
            'hunting periods at least behind a calibration baseline); 0 = the '
            'moving-average peak rule decides', 0, 1000)),
        'detect_false_alarm': (d.detect_false_alarm, _float(
            'false-alarm probability of one detection window', 1e-12, 0.1)),
        'max_update_hz': (20.0, _float(
            'at most this many diagnoses a second (a replay faster than real time would '
            'otherwise ask for one per revolution); 0 = no limit', 0.0, 1000.0)),
        'stale_timeout_s': (1.0, _float(
            'input silent this long -> STALE (te_tsa, monitor: the encoders; diagnoser: '
            "gear/tsa, beyond the te_tsa's 1 s heartbeat)", 0.05, 3600)),
        'curves_cache': ('', ParameterDescriptor(
            description="directory of cached depth curves; '' = ~/.cache/gear_te_monitor",
            read_only=True)),
        'build_curves': (True, ParameterDescriptor(
            description='simulate the depth curves in the background when not cached',
            read_only=True)),
        'history_db': ('default', ParameterDescriptor(
            description="SQLite diagnosis history (onset and trend survive a restart); "
                        "'default' = $XDG_STATE_HOME (~/.local/state)/gear_te_monitor/"
                        "history.sqlite, '' = off", read_only=True)),
        'publish_unsubscribed': (False, ParameterDescriptor(
            description='build and publish /gear/te_speed, /gear/moving_average and (monitor) '
                        '/gear/tsa also while nobody subscribes; false = only for a '
                        'subscriber, every revolution / update (a late joiner of the latched '
                        'topics may first get the last one published for a subscriber)')),
    }


def te_tsa_parameters() -> Parameters:
    """The te_tsa node's parameters: its rows of :func:`monitor_parameters`."""
    table = monitor_parameters()
    return {name: table[name] for name in TE_TSA_PARAMETERS}


def diagnoser_parameters() -> Parameters:
    """The diagnoser's parameters: its rows of :func:`monitor_parameters`."""
    table = monitor_parameters()
    return {name: table[name] for name in DIAGNOSER_PARAMETERS}


def settings_from(values: dict) -> MonitorSettings:
    """Chain settings from parameter values (``indicator_max_order`` -1 = 4 N1)."""
    v = dict(values)
    order = v.pop('indicator_max_order', -1)
    return MonitorSettings(indicator_max_order=None if order < 0 else order, **v)


def owner(name: str) -> str:
    """Which node of the two-node layout owns parameter ``name`` ('both' for shared)."""
    te, dg = name in TE_TSA_PARAMETERS, name in DIAGNOSER_PARAMETERS
    return 'both' if te and dg else 'te_tsa' if te else 'diagnoser' if dg else ''
