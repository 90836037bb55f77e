"""``diagnose`` of a recording of gear/tsa alone (issue 14 item 4)."""
import json

import pytest

from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.stiffness import CrackSpec
from gear_te_monitor.diagnose import main
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings


def write_bag(path, messages, topic='/gear/tsa'):
    """A rosbag2 (mcap) of AngleSignal messages, serialized as rclpy (Fast CDR) does."""
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer

    from gear_msgs_py.typestore import ANGLE_SIGNAL, gear_typestore

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection(topic, ANGLE_SIGNAL, typestore=gear_typestore())
        for i, m in enumerate(messages):
            w.write(conn, 1_000_000 * (i + 1), serialize_message(m))


@pytest.fixture(scope='module')
def recorded(default_curves, tmp_path_factory):
    """A TSA recording of 40 revolutions (tooth 15, 0.8) and the pipeline's own answer.

    Also its messages and the pipeline (in its state after the last revolution).
    """
    from gear_msgs_py.tsa_snapshot import tsa_signal_msg

    rig = load_rig()
    pipe = MonitorPipeline(rig, MonitorSettings(), default_curves)
    msgs = []
    for b in EncoderStream(rig, CrackSpec(15, 0.8), batch_size=1800, revolutions=40, seed=8):
        if pipe.feed(b):
            pipe.evaluate(1.0 + len(msgs), final=False)
            msgs.append(tsa_signal_msg(pipe.last_snapshot))
    a = pipe.evaluate(1.0 + len(msgs))
    msgs.append(tsa_signal_msg(pipe.last_snapshot))
    bag = tmp_path_factory.mktemp('tsa') / 'bag'
    write_bag(bag, msgs)
    return bag, a, msgs, pipe


def test_a_tsa_bag_diagnoses_to_the_pipelines_answer(recorded, curves_cache_dir, tmp_path,
                                                     capsys):
    bag, a, *_ = recorded
    out = tmp_path / 'd.json'
    assert main([str(bag), '--json', str(out), '--curves-cache', str(curves_cache_dir),
                 '--no-progress']) == 0
    got = json.loads(out.read_text())
    assert got['recording']['kind'] == 'tsa' and got['state'] == 'crack'
    assert got['tooth_id'] == a.estimate.tooth_id == 15
    assert got['depth_ratio'] == a.estimate.depth_ratio
    assert got['message'] == a.message
    assert capsys.readouterr().out.startswith(a.message)


def test_a_tsa_bag_timeline_has_a_row_per_step_and_an_onset(recorded, curves_cache_dir,
                                                            tmp_path):
    bag, a, *_ = recorded
    out, rows = tmp_path / 't.json', tmp_path / 'rows.csv'
    assert main([str(bag), '--json', str(out), '--curves-cache', str(curves_cache_dir),
                 '--no-progress', '--timeline', '10', '--timeline-out', str(rows)]) == 0
    got = json.loads(out.read_text())
    lines = rows.read_text().splitlines()
    assert got['timeline']['rows'] == len(lines) - 1 >= 3  # revolutions 10 ... 39, every 10
    revs = [int(ln.split(',')[1]) for ln in lines[1:]]
    assert all(b - a_ >= 10 for a_, b in zip(revs, revs[1:]))
    assert got['onset'] is not None and got['onset']['tooth_id'] == 15
    assert got['tooth_id'] == 15


def test_tsas_without_context_are_one_line_and_exit_2(tmp_path, capsys):
    import numpy as np

    from gear_msgs_py.codecs import angle_signal_msg

    bag = tmp_path / 'old'
    write_bag(bag, [angle_signal_msg('tsa', 'mm/s', np.zeros(3600), 0.05, 0.1, 10, 1.0)])
    assert main([str(bag), '--json', str(tmp_path / 'x.json'), '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'without the TSA context' in err[0], err
    assert not (tmp_path / 'x.json').exists()


def test_tsas_without_values_diagnose_as_their_state(recorded, curves_cache_dir, tmp_path,
                                                      capsys):
    # Issue 14: while COLLECTING or FAULT gear/tsa has no values (its context says why); a
    # recording that holds or ends with such TSAs is its state, one line, exit 2, no depth.
    from gear_msgs_py.codecs import angle_signal_values
    from gear_msgs_py.tsa_snapshot import tsa_signal_msg

    _, _, msgs, pipe = recorded
    collecting = [m for m in msgs if angle_signal_values(m).size == 0]
    assert 5 <= len(collecting) < len(msgs)  # the recording starts with them
    fault = tsa_signal_msg(pipe.fault_snapshot('gear encoder silent', 99.0))
    assert angle_signal_values(fault).size == 0
    cases = {'collecting': (collecting, 'collecting'),
             'fault': ([*msgs, fault], 'input fault: gear encoder silent')}
    for name, (messages, message) in cases.items():
        bag, out = tmp_path / name, tmp_path / f'{name}.json'
        write_bag(bag, messages)
        capsys.readouterr()
        assert main([str(bag), '--json', str(out), '--curves-cache', str(curves_cache_dir),
                     '--no-progress']) == 2
        got = json.loads(out.read_text())
        assert got['state'] == name and got['message'].startswith(message), got['message']
        assert got['depth_ratio'] is None or got['depth_ratio'] != got['depth_ratio']
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f'state {name}' in err[0], err
