"""The endurance trend figure of ``diagnose --timeline --figures DIR`` (``timeline.png``).

Depth ratio over rig time with its 90 % interval (below the curves' resolution the interval
[0, resolution] is drawn without a point), coloured bands for the diagnosis states
(healthy, crack, collecting, fault), the confirmed onset (:mod:`gear_te_monitor.onset`) as a
vertical line and the fitted growth line (:mod:`gear_te_monitor.growth_rate`) over its span.
Time in minutes (an edge).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gear_te_monitor.growth_rate import GrowthRate
    from gear_te_monitor.onset import Onset
    from gear_te_monitor.timeline import Timeline

STATE_COLOURS = {'healthy': '#d8f0d8', 'crack': '#f6d0d0', 'collecting': '#e8e8e8',
                 'fault': '#f0e0a0'}


def write_trend_figure(path: Path, tl: Timeline, onset: Onset | None,
                       growth: GrowthRate | None) -> Path:
    """Draw the trend figure into ``path`` (PNG); returns the path."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = np.array([r.time_s for r in tl.rows]) / 60.0
    d = np.array([r.depth_ratio for r in tl.rows])
    lo = np.array([r.depth_low for r in tl.rows])
    hi = np.array([r.depth_high for r in tl.rows])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    try:
        edges = np.r_[t[:1], 0.5 * (t[1:] + t[:-1]), t[-1:]] if t.size else t
        for i, r in enumerate(tl.rows):
            ax.axvspan(edges[i], edges[i + 1], color=STATE_COLOURS.get(r.state, 'white'),
                       lw=0, zorder=0)
        ok = np.isfinite(lo) & np.isfinite(hi)
        ax.vlines(t[ok], lo[ok], hi[ok], color='0.55', lw=0.8, label='90 % interval')
        ax.plot(t, d, '.', color='C0', ms=3, label='depth ratio')
        if onset is not None:
            ax.axvline(onset.time_s / 60.0, color='C3', ls='--',
                       label=f'onset {onset.time_s:.0f} s, tooth {onset.tooth_id}')
        if growth is not None:
            ts = np.array([growth.start_s, growth.end_s])
            sel = np.isfinite(d) & (t * 60.0 >= growth.start_s)
            d0 = float(np.mean(d[sel])) if np.any(sel) else 0.0
            tm = float(np.mean(t[sel] * 60.0)) if np.any(sel) else ts.mean()
            ax.plot(ts / 60.0, d0 + growth.per_hour / 3600.0 * (ts - tm), 'C1-',
                    label=f'growth {growth.per_hour:.3g}/h')
        for state, colour in STATE_COLOURS.items():
            if any(r.state == state for r in tl.rows):
                ax.fill_between([], [], color=colour, label=state)
        ax.set_xlabel('rig time [min]')
        ax.set_ylabel('crack depth ratio')
        ax.set_ylim(0.0, 1.0)
        ax.set_title(f'crack trend: a diagnosis every {tl.step}')
        ax.legend(loc='upper left', fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return path
