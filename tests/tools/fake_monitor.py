"""What a monitor publishes per update, from a test's or bench's own node (no signal chain).

:class:`FakeMonitor` publishes ``gear/crack``, ``gear/diagnosis`` (the full status),
``gear/tsa`` and ``gear/moving_average`` (3600 samples) in the node's namespace, with the
update's number in ``revolutions`` so a reader can tell which update it shows.
"""
import time

import numpy as np


class FakeMonitor:
    """Publishes a CRACK on tooth 15 (depth about 0.8) per :meth:`publish` call."""

    def __init__(self, node: object, seed: int = 0) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from gear_msgs.msg import AngleSignal
        from gear_msgs.msg import CrackEstimate as CrackEstimateMsg

        from gear_msgs_py import topics as t

        self.crack = node.create_publisher(CrackEstimateMsg, t.CRACK_TOPIC, t.CRACK_QOS)
        self.diag = node.create_publisher(DiagnosticArray, t.DIAGNOSIS_TOPIC, t.DIAGNOSIS_QOS)
        self.tsa = node.create_publisher(AngleSignal, t.TSA_TOPIC, t.TSA_QOS)
        self.ma = node.create_publisher(AngleSignal, t.MOVING_AVERAGE_TOPIC,
                                        t.MOVING_AVERAGE_QOS)
        self.rng = np.random.default_rng(seed)
        self.count = 0
        self.sent: dict[int, float] = {}

    def publish(self) -> int:
        """One update; returns its number (``revolutions``); ``sent`` maps it to time.time()."""
        from gear_msgs_py.codecs import angle_signal_msg
        from gear_msgs_py.diagnosis import diagnosis_array, diagnosis_status, summary_line
        from gear_msgs_py.estimate import CRACK, CrackEstimate, crack_estimate_msg

        self.count += 1
        est = CrackEstimate(state=CRACK, tooth_id=15, runner_up_tooth=16,
                            depth_ratio=0.8 + 0.01 * self.rng.standard_normal(),
                            depth_low=0.75, depth_high=0.85, revolutions=self.count,
                            pinion_speed_rpm=1000.0, zone_start_deg=118.0, zone_end_deg=127.0)
        now = time.time()
        tsa = self.rng.standard_normal(3600)
        self.tsa.publish(angle_signal_msg('tsa', 'mm/s', tsa, 0.05, 0.1, 10, now))
        self.ma.publish(angle_signal_msg('moving_average', 'mm/s', np.abs(tsa), 0.05, 0.1, 10,
                                         now))
        self.diag.publish(diagnosis_array([diagnosis_status(
            est, 'fake', 'fake', summary_line(est), extra={'lost_pulses': 0})], now))
        self.sent[self.count] = time.time()
        self.crack.publish(crack_estimate_msg(est))
        return self.count


WATCH_JS = """
window.__seen = {};
const doc = Bokeh.documents[0];
setInterval(() => {
  const f = doc.get_model_by_name('facts ' + arguments[0]);
  if (!f) return;
  const m = /revolutions<\\/b><\\/td><td class="revolutions">(\\d+)</.exec(f.text);
  if (m && !(m[1] in window.__seen)) window.__seen[m[1]] = Date.now() / 1000;
}, 5);
"""
"""Run in the page (``execute_script(WATCH_JS, namespace)``): records in ``window.__seen``
when each update number first shows in the rig's facts (epoch seconds, the machine's clock)."""
