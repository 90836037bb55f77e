"""The monitor's history with real processes: kill -9 and restart keep the onset (issue 13)."""
import math
import os
import signal
import sqlite3

from gear_te_monitor.history import open_read_only


def test_onset_and_trend_survive_kill_9_and_the_file_stays_sound(processes, ros_node,
                                                                start_monitor, tmp_path):
    from gear_msgs.msg import CrackEstimate

    from gear_msgs_py.estimate import CRACK, crack_estimate_from_msg
    from gear_msgs_py.topics import CRACK_QOS, CRACK_TOPIC

    db = tmp_path / 'history.sqlite'
    got = []
    ros_node.create_subscription(CrackEstimate, CRACK_TOPIC,
                                 lambda m: got.append(crack_estimate_from_msg(m)), CRACK_QOS)
    # A crack already past the detection limit, growing 0.02 per minute of rig time.
    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'crack_tooth:=15',
                   '-p', 'crack_depth:=0.5', '-p', 'crack_growth_per_hour:=1.2',
                   '-p', 'rate:=2.0')
    params = (f'history_db:={db}', 'update_every:=10')
    mon = start_monitor(*params)

    def onset_seen():
        return any(math.isfinite(e.onset_time) for e in got)

    assert ros_node.spin_until(onset_seen, timeout=90), [e.state for e in got[-5:]]
    first = next(e for e in got if math.isfinite(e.onset_time))
    assert first.state == CRACK and first.tooth_id == 15
    ros_node.spin_until(lambda: False, timeout=1.0)  # a few more rows after the onset
    os.killpg(mon.pid, signal.SIGKILL)  # kill -9 mid-run: no shutdown, no checkpoint
    mon.wait(10)
    con = sqlite3.connect(db)
    assert con.execute('PRAGMA integrity_check').fetchone()[0] == 'ok'
    rows_before = con.execute('SELECT COUNT(*) FROM diagnosis').fetchone()[0]
    con.close()
    assert rows_before >= 4  # at least the k = 3 of n = 4 that confirmed the onset

    got.clear()
    mon2 = start_monitor(*params)  # the killed writer's lock went with it
    assert ros_node.spin_until(lambda: len(got) >= 1, timeout=60)
    assert mon2.poll() is None
    # From its first estimate on (even while collecting) the onset is the stored one.
    assert got[0].onset_time == first.onset_time
    assert ros_node.spin_until(lambda: any(e.state == CRACK for e in got), timeout=60)
    cracks = [e for e in got if e.state == CRACK]
    assert all(e.onset_time == first.onset_time for e in cracks)
    # A second monitor on the same file: one line, history off, and it keeps running.
    other = processes.node('gear_te_monitor', 'monitor', '--ros-args', '-r', '__ns:=/other',
                           '-p', f'history_db:={db}')
    ros_node.spin_until(lambda: other.poll() is not None, timeout=4.0)
    assert other.poll() is None, processes.stop(other)[2]
    _, _, err_other = processes.stop(other)
    assert err_other.count('history off') == 1 and 'in use by another monitor' in err_other
    rc, _, err = processes.stop(mon2)
    assert 'rows reloaded, onset' in err and 'history off' not in err, err
    con, meta = open_read_only(db)
    assert con.execute('PRAGMA integrity_check').fetchone()[0] == 'ok'
    assert con.execute('SELECT COUNT(*) FROM diagnosis').fetchone()[0] > rows_before
    con.close()
