"""The calibrated path live (issue 9): sim of a perturbed rig into the calibrated monitor.

A rig that differs from the model file is calibrated on a healthy recording of it, then the
sim plays that rig cracked into the monitor running on the calibrated rig file. Real
processes (the installed executables), real DDS, this test's own ROS domain.

The rig has twice the bearing damping of Table 1; with the nominal file the monitor reads a
0.8-deep crack about 0.2 too shallow (bench/bench_calibrate.py), so a depth within 0.07
is only reached through the calibration. Calibration and test recordings never share a seed
(healthy recording seed 11, sim seed 47).
"""
import subprocess
import sys

import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

from gear_msgs_py.diagnosis import WARN  # noqa: E402

TRUE_DEPTH = 0.8


@pytest.fixture(scope='module')
def calibrated(tmp_path_factory, executable):
    """(perturbed rig file, calibrated rig file) made by make_bag and the calibrate CLI."""
    from gear_rig.rig import load_rig

    root = tmp_path_factory.mktemp('calibrated_live')
    rig_file = root / 'rig_bearing_damping_x2.yaml'
    rig = load_rig()
    rig_file.write_text(rig.with_values(
        {'model.bearing_damping_ratio': 2.0 * rig.model.bearing_damping_ratio}).to_yaml())
    healthy = root / 'healthy'
    subprocess.run([sys.executable, '-m', 'gear_sim.make_bag', str(healthy), '--crack-depth',
                    '0', '--revolutions', '20', '--seed', '11', '--rig', str(rig_file)],
                   check=True, capture_output=True, timeout=300)
    cal = root / 'cal.yaml'
    r = subprocess.run([str(executable('gear_te_monitor', 'calibrate')), str(healthy),
                        '--out', str(cal)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return rig_file, cal


def test_sim_of_a_perturbed_rig_into_the_calibrated_monitor(processes, ros_node, diagnosis_log,
                                                            start_monitor, calibrated):
    rig_file, cal = calibrated
    diag = diagnosis_log
    mon = start_monitor(f'rig:={cal}')
    processes.node('gear_sim', 'sim', '--ros-args', '-p', f'rig:={rig_file}',
                   '-p', 'crack_tooth:=15', '-p', f'crack_depth:={TRUE_DEPTH}',
                   '-p', 'seed:=47', '-p', 'rate:=2.0')

    def calibrated_crack():
        for d in diag:
            v = d['values']
            if d['level'] == WARN and v.get('curves_ready') == 1 \
                    and v['depth_ratio'] == v['depth_ratio']:
                return d
        return None

    assert ros_node.spin_until(calibrated_crack, timeout=120), \
        [d['message'] for d in diag[-3:]]
    d = calibrated_crack()
    v = d['values']
    assert v['tooth_id'] == 15, d['message']
    assert abs(v['depth_ratio'] - TRUE_DEPTH) <= 0.07, d['message']
    assert v['calibration'] == 1, d['message']          # CALIBRATION_OK
    assert v['depth_low'] <= v['depth_ratio'] <= v['depth_high'], d['message']
    assert mon.poll() is None
