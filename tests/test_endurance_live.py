"""Live monitor vs offline timeline on one growing-crack recording (issue 13, live acceptance).

The 20-minute acceptance case runs in ``bench/bench_endurance_live.py``; here the schedule
is compressed: healthy 10 s, then tooth 15 growing 0 -> 0.9 over 80 s at 1000 rpm (1,500
revolutions, 40.5 per hour). The recording goes once through ``diagnose --timeline 10``
(offline) and once through ``replay rate:=0`` into the installed ``monitor`` with
``update_every:=10`` and no rate limit (``max_update_hz:=0``: its default 20 Hz would drop
diagnoses of a replay faster than real time; live: no loss, the replay waits for the
monitor's consumer feedback).
The last ``/gear/crack`` must carry the offline onset and growth rate within the issue's
bounds (60 s, 15 % of the truth) and its growth interval, and the history the same rows.
"""
import json
import math
import subprocess
import sys

import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

REVS, ONSET_S, PERIOD_S = 1500, 10.0, 0.06
TRUTH = 0.9 / ((REVS * PERIOD_S - ONSET_S) / 3600.0)  # 40.5 per hour


def test_live_onset_and_growth_on_gear_crack_agree_with_the_offline_timeline(
        processes, ros_node, diagnosis_log, start_monitor, curves_cache_dir, tmp_path):
    from gear_msgs.msg import CrackEstimate

    from gear_msgs_py.estimate import crack_estimate_from_msg
    from gear_msgs_py.topics import CRACK_QOS, CRACK_TOPIC
    from gear_te_monitor.growth_rate import timeline_growth_rate
    from gear_te_monitor.history import iter_rows, open_read_only
    from gear_te_monitor.onset import find_onset

    bag = tmp_path / 'grown'
    subprocess.run([sys.executable, '-m', 'gear_sim.make_bag', str(bag), '--revolutions',
                    str(REVS), '--crack-growth', '0:0.9', '--crack-onset-s', str(ONSET_S),
                    '--crack-tooth', '15', '--seed', '23'], check=True, capture_output=True)
    subprocess.run([sys.executable, '-m', 'gear_te_monitor.diagnose', str(bag), '--timeline',
                    '10', '--timeline-out', str(tmp_path / 't.json'), '--json',
                    str(tmp_path / 'd.json'), '--curves-cache',
                    str(curves_cache_dir), '--no-progress'], check=True, capture_output=True)
    offline = json.loads((tmp_path / 't.json').read_text())
    off_on, off_g = offline['onset'], offline['growth_rate']
    assert off_on['tooth_id'] == 15 and off_g is not None

    got = []
    ros_node.create_subscription(CrackEstimate, CRACK_TOPIC,
                                 lambda m: got.append(crack_estimate_from_msg(m)), CRACK_QOS)
    db = tmp_path / 'history.sqlite'
    mon = start_monitor(f'history_db:={db}', 'update_every:=10', 'max_update_hz:=0.0')
    assert ros_node.spin_until(lambda: diagnosis_log, timeout=30)  # up and discovered
    rep = processes.node('gear_encoder_bridge', 'replay', '--ros-args', '-p', f'bag:={bag}',
                         '-p', 'rate:=0.0')
    assert ros_node.spin_until(lambda: rep.poll() is not None, timeout=120)
    assert rep.returncode == 0
    ros_node.spin_until(lambda: False, timeout=2.0)  # the last diagnoses arrive
    assert mon.poll() is None
    last = got[-1]
    assert last.tooth_id == 15 and math.isfinite(last.onset_time)
    # The live monitor averages a revolution once the next one has arrived, so its windows
    # lie one revolution off the offline ones: two samplings of the same record, which
    # confirm the onset within a few windows of 0.6 s (issue bound: 60 s).
    assert abs(last.onset_time - off_on['time_s']) < 5.0, (last.onset_time, off_on)
    assert abs(last.growth_rate_per_hour - off_g['per_hour']) < 0.15 * TRUTH
    assert abs(last.growth_rate_per_hour - TRUTH) < 0.15 * TRUTH
    assert last.growth_rate_low < last.growth_rate_per_hour < last.growth_rate_high
    # The history holds the rows the trend came from.
    con, _ = open_read_only(db)
    rows = list(iter_rows(con))
    assert con.execute('PRAGMA integrity_check').fetchone()[0] == 'ok'
    con.close()
    onset = find_onset(rows)
    assert onset.time_s == last.onset_time
    g = timeline_growth_rate(rows, onset.tooth_id)
    assert g.per_hour == pytest.approx(last.growth_rate_per_hour, rel=1e-9)
    assert abs(len(rows) - len(offline['rows'])) <= 2
    print(f"onset live {last.onset_time:.2f} s offline {off_on['time_s']:.2f} s; growth live "
          f"{last.growth_rate_per_hour:.2f}/h ({last.growth_rate_low:.2f}-"
          f"{last.growth_rate_high:.2f}) offline {off_g['per_hour']:.2f}/h truth {TRUTH:.2f}/h; "
          f"rows live {len(rows)} offline {len(offline['rows'])}")
