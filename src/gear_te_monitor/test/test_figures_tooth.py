"""Figs. 9 and 10 show the tooth decision: per-tooth scores, margin, signature match."""
import math

import numpy as np
import pytest

from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.stiffness import CrackSpec
from gear_te_monitor.figures_tooth import scores_panel, signature_panel
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings
from gear_te_monitor.tooth_scores import MAX_RATIO, MIN_Z


@pytest.fixture(scope='module')
def analysis():
    """Tooth 15, depth 0.8, physical preset (a ringing response), 20 revolutions."""
    rig = load_rig().with_values({'model.preset': 'physical'})
    pipe = MonitorPipeline(rig, MonitorSettings())
    for b in EncoderStream(rig, CrackSpec(15, 0.8), batch_size=1800, revolutions=20, seed=3):
        pipe.feed(b)
    return pipe.evaluate()


def axes():
    from matplotlib.figure import Figure

    return Figure().subplots()


def test_scores_panel_draws_every_tooth_score_and_the_margin(analysis):
    ax = axes()
    scores_panel(ax, analysis)
    s = analysis.tooth_scores
    bars = ax.patches
    assert len(bars) == 44
    np.testing.assert_allclose([b.get_width() for b in bars], s.scores)
    assert bars[14].get_facecolor()[:3] != bars[0].get_facecolor()[:3]  # winner stands out
    lines = {ln.get_label(): ln.get_xdata()[0] for ln in ax.get_lines()}
    margin = next(v for k, v in lines.items() if 'usable margin' in k)
    assert margin == pytest.approx(MAX_RATIO * s.best_score)
    threshold = next(v for k, v in lines.items() if 'decision threshold' in k)
    assert threshold == pytest.approx(MIN_Z * s.noise)
    title = ax.get_title()
    assert 'tooth 15' in title and f'confidence {s.confidence:.2f}' in title
    assert f'(tooth {s.runner_up})' in title


def test_signature_panel_overlays_the_fit_at_the_winner(analysis):
    ax = axes()
    signature_panel(ax, analysis)
    measured, fitted = (ln.get_ydata() for ln in ax.get_lines()[:2])
    assert measured.size == fitted.size == 3600
    # The fit explains the residual as the score says: cos = score.
    cos = float(np.dot(measured, fitted) / (np.linalg.norm(measured) * np.linalg.norm(fitted)))
    assert cos == pytest.approx(analysis.tooth_scores.best_score, abs=0.01)
    assert math.isfinite(cos) and 'tooth 15' in ax.get_title()
