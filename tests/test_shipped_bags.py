"""The sample recordings in bags/ say what bags/README.md says they hold."""
from pathlib import Path

import pytest

from gear_io.sources import open_recording
from gear_msgs_py.estimate import CRACK, HEALTHY
from gear_rig.rig import load_rig
from gear_te_monitor.curves import load_or_build_curves
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

BAGS = Path(__file__).resolve().parents[1] / 'bags'


@pytest.mark.parametrize('name,state,tooth,depth', [('tooth15_d08', CRACK, 15, 0.8),
                                                    ('healthy', HEALTHY, 0, None)])
def test_sample_recording(curves_cache_dir, name, state, tooth, depth):
    rig = load_rig()
    settings = MonitorSettings()
    curves = load_or_build_curves(rig, settings.max_order(44), curves_cache_dir)
    path = BAGS / name
    assert sum(f.stat().st_size for f in path.iterdir()) < 5e6
    pipe = MonitorPipeline(rig, settings, curves)
    rec = open_recording(path)
    for _, batch in rec.batches():
        pipe.feed(batch)
    assert pipe.te.counters.revolutions_emitted >= 20
    a = pipe.evaluate()
    assert a.estimate.state == state and a.estimate.tooth_id == tooth, a.message
    if depth is not None:
        assert abs(a.estimate.depth_ratio - depth) <= 0.05, a.message
