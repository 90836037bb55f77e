"""The tooth decision in the figures (model.md 6.1): per-tooth scores and the signature match.

Two panels drawn into the paper's figures by :mod:`gear_te_monitor.figures`: in Fig. 10 the
matched score of every tooth with the decision threshold, the 80 % margin line and the
confidence; in Fig. 9 the TSA residual (DC and mesh harmonics removed, band-limited) with
the model's signature fitted at the winning tooth. mm/s and degrees of pinion angle.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from gear_te_monitor.tooth_scores import MAX_RATIO, MIN_Z

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from gear_te_monitor.pipeline import Analysis

MM_PER_M = 1e3


def decided_teeth(analysis: Analysis) -> tuple[int, int]:
    """(tooth, runner-up) the diagnosis names: the matched decision's, else the zone's."""
    d = analysis.tooth
    if d is not None:
        return d.tooth, d.runner_up
    loc = analysis.localiser
    if loc is not None and loc.detected:
        return loc.tooth_id, loc.runner_up
    return 0, 0


def decision_text(analysis: Analysis, sep: str = ', ') -> str:
    """The decision, the two scores, the confidence and the winner's z, joined by ``sep``."""
    s, d = analysis.tooth_scores, analysis.tooth
    if s is None:
        return 'no model signature: tooth from the zone coverage'
    head = {'decided': f'tooth {d.tooth}', 'ambiguous': f'{d.teeth_text} (margin too small)',
            'undecided': 'no tooth (no signature above the noise)'}[d.status] \
        if d is not None else f'best tooth {s.best}'
    conf = f'{s.confidence:.2f}' if math.isfinite(s.confidence) else 'n/a'
    return sep.join([f'{head}: score {s.best_score:.2f} (tooth {s.best})',
                     f'runner-up {s.runner_up_score:.2f} (tooth {s.runner_up})',
                     f'confidence {conf}', f'{s.z:.1f} noise sigmas, fit {s.fit:.2f}'])


def scores_panel(ax: Axes, analysis: Analysis) -> None:
    """Bars of the matched score per tooth; the z threshold and the margin line."""
    s = analysis.tooth_scores
    n = s.scores.size
    tooth, runner = decided_teeth(analysis)
    colours = ['tab:red' if k == tooth else 'tab:orange' if k == runner else 'tab:gray'
               for k in range(1, n + 1)]
    ax.barh(np.arange(1, n + 1), s.scores, height=0.7, color=colours, alpha=0.85)
    if math.isfinite(s.noise):
        ax.axvline(MIN_Z * s.noise, color='k', lw=0.8, ls=':',
                   label=f'decision threshold {MIN_Z:g} \u03c3 = {MIN_Z * s.noise:.3f}')
    if s.best_score > 0:
        ax.axvline(MAX_RATIO * s.best_score, color='tab:red', lw=0.8, ls='--',
                   label=f'{MAX_RATIO:.0%} of the winner (usable margin)')
    ax.axvline(0.0, color='k', lw=0.5)
    ax.set_ylim(0.3, n + 0.7)
    ax.set_xlim(min(-0.2, float(np.min(s.scores)) - 0.05), 1.05)
    ax.set_xlabel('matched score (normalised correlation) [-]')
    ax.set_ylabel('pinion tooth')
    ax.set_title('model signature matched per tooth\n' + decision_text(analysis, '\n'),
                 fontsize=9)
    ax.legend(loc='lower right', fontsize=7)
    ax.grid(True, axis='x', alpha=0.3)


def signature_panel(ax: Axes, analysis: Analysis) -> None:
    """The TSA residual and the signature fitted at the winning tooth, in mm/s."""
    s = analysis.tooth_scores
    measured, fitted = s.fitted(s.best)
    deg = (np.arange(measured.size) + 0.5) * 360.0 / measured.size
    ax.plot(deg, MM_PER_M * measured, lw=0.7, color='tab:blue',
            label='TSA residual (DC and mesh harmonics removed)')
    ax.plot(deg, MM_PER_M * fitted, lw=1.0, color='tab:red',
            label=f'model signature at tooth {s.best} (score {s.best_score:.2f})')
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(np.arange(0.0, 361.0, 30.0))
    ax.set_xlabel('pinion rotation angle [deg]')
    ax.set_ylabel('TE speed residual [mm/s]')
    ax.set_title('signature match (model.md 6.1): ' + decision_text(analysis), fontsize=9)
    ax.legend(loc='lower right', fontsize=8)
    ax.grid(True, alpha=0.3)
