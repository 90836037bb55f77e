"""PNG figures of one diagnosis, as the seed paper draws them (Figs 5-7, 9-11).

Signals are SI inside (m/s, rad); the figures show mm/s and degrees of pinion angle. Written
with matplotlib's Agg canvas (no display, no pyplot state):

* ``fig05_te_speed.png``: TE speed over the revolutions behind the TSA (Fig. 5).
* ``fig06_tsa.png``: their TSA, raw and band-limited as analysed (Fig. 6).
* ``fig07_residual.png``: the residual, mesh harmonics removed (Fig. 7).
* ``fig09_moving_average.png``: moving average of |TSA| with baseline, threshold, the
  observed edges alpha1/alpha2 and the corrected zone (Fig. 9, eqs. 21-23); below, the
  TSA residual with the model's signature fitted at the decided tooth (model.md 6.1).
* ``fig10_contact_zones.png``: the pinion teeth's contact zones and the detected zone
  (Fig. 10), whole revolution and a close-up; beside them the matched score of every tooth,
  the runner-up and the margin (:mod:`gear_te_monitor.figures_tooth`).
* ``fig11_indicator_curves.png``: the five indicator-vs-depth curves with the measured values
  and their depth estimates (Fig. 11, Table 2).

:class:`StagedFigures` renders them into a private directory and puts them in place only
when asked to, removing the figures of an earlier run that this run does not draw (files
with these six names only; nothing else in the folder is touched).
"""
from __future__ import annotations

import math
import os
from pathlib import Path
import shutil
import tempfile
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from gear_rig.geometry import Geometry
    from gear_rig.rig import Rig
    from gear_te_monitor.diagnose import Replay
    from gear_te_monitor.estimator import DepthEstimate, IndicatorCurves
    from gear_te_monitor.localiser import CrackZone
    from gear_te_monitor.pipeline import Analysis, MonitorSettings

MM_PER_M = 1e3
DPI = 120
NAMES = {'crest_factor': 'crest factor CF (eq. 24)', 'impulse_factor': 'impulse factor IF (eq. 25)',
         'clearance_factor': 'clearance factor CLF (eq. 26)', 's_r': 'S_r (eq. 27)',
         's_alpha': 'S_\u03b1 (eq. 28)'}
ZONE_COLOUR = 'tab:red'
FIGURE_NAMES = ('fig05_te_speed.png', 'fig06_tsa.png', 'fig07_residual.png',
                'fig09_moving_average.png', 'fig10_contact_zones.png',
                'fig11_indicator_curves.png')
"""Every figure file this module writes; the only names :class:`StagedFigures` removes."""


def _figure(width: float, height: float, rows: int = 1, cols: int = 1,
            **kw: Any) -> tuple[Figure, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI, layout='constrained')
    axes = fig.subplots(rows, cols, squeeze=False, **kw)
    return fig, axes


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def _span(ax: Axes, a_deg: float, b_deg: float, **kw: Any) -> None:
    """Shade [a, b] degrees on a 0-360 axis, wrapping what lies past 360."""
    ax.axvspan(a_deg, min(b_deg, 360.0), **kw)
    kw.pop('label', None)
    if b_deg > 360.0:
        ax.axvspan(0.0, b_deg - 360.0, **kw)


def _angles_deg(m: int) -> np.ndarray:
    return (np.arange(m) + 0.5) * (360.0 / m)


def _zone_deg(analysis: Analysis) -> tuple[float, float] | None:
    loc = analysis.localiser
    if loc is None or not loc.detected:
        return None
    return math.degrees(float(loc.zone[0])), math.degrees(float(loc.zone[1]))


def _subtitle(analysis: Analysis) -> str:
    est = analysis.estimate
    return f'{analysis.message} ({est.pinion_speed_rpm:.0f} rpm)'


def te_speed_figure(path: Path, revolutions: list, max_order: int,
                    zone_deg: tuple[float, float] | None = None) -> Path:
    """Fig. 5: TE speed [mm/s] of the revolutions (TeRevolution objects) against angle.

    Each revolution is drawn raw (counter quantisation noise included) and band-limited to
    ``max_order`` shaft orders, as the monitor analyses it; the crack zone found in their TSA
    (``zone_deg``) is marked in every revolution.
    """
    from gear_te_monitor.tsa import band_limit

    fig, ax = _figure(11, 4)
    ax = ax[0, 0]
    r0 = revolutions[0].revolution
    lines = revolutions[0].te_speed.size
    base = _angles_deg(lines)
    xs, raw, smooth = [], [], []
    for i, rev in enumerate(revolutions):
        if i and rev.revolution != revolutions[i - 1].revolution + 1:  # dropped revolution
            for part in (xs, raw, smooth):
                part.append([np.nan])
        xs.append((rev.revolution - r0) * 360.0 + base)
        raw.append(rev.te_speed * MM_PER_M)
        smooth.append(band_limit(rev.te_speed, max_order) * MM_PER_M)
    x = np.concatenate(xs)
    ax.plot(x, np.concatenate(raw), lw=0.3, color='0.7', label='TE speed (raw)')
    ax.plot(x, np.concatenate(smooth), lw=0.6, color='tab:blue',
            label=f'band-limited to shaft order {max_order} (as analysed)')
    starts = np.array([(rev.revolution - r0) * 360.0 for rev in revolutions])
    for start in starts:
        ax.axvline(start, color='0.4', lw=0.6, ls=':')
    if zone_deg is not None:  # a marker: the zone is a few pixels wide at this scale
        centre = 0.5 * (zone_deg[0] + zone_deg[1])
        ax.plot(starts + centre, np.full(starts.size, 0.97), 'v', color=ZONE_COLOUR, ms=7,
                transform=ax.get_xaxis_transform(),
                label=f'crack zone of the TSA, {zone_deg[0]:.1f}\u2013{zone_deg[1]:.1f} deg')
    span = (revolutions[-1].revolution - r0 + 1) * 360.0
    ax.set_xlim(0.0, span)
    ax.set_xticks(np.arange(0.0, span + 1.0, 360.0))
    ax.set_xlabel(f'pinion rotation angle [deg] from the index mark of revolution {r0}')
    ax.set_ylabel('TE speed [mm/s]')
    ax.set_title(f'Transmission error speed over {len(revolutions)} pinion revolutions '
                 '(paper Fig. 5)')
    ax.legend(loc='lower center', fontsize=8, ncols=3, framealpha=0.9)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def tsa_figure(path: Path, analysis: Analysis, n_avg: int) -> Path:
    """Fig. 6: TSA [mm/s], raw and band-limited, with the corrected zone."""
    fig, ax = _figure(11, 4)
    ax = ax[0, 0]
    raw = analysis.tsa * MM_PER_M
    x = _angles_deg(raw.size)
    ax.plot(x, raw, lw=0.5, color='0.65', label='TSA (raw)')
    ax.plot(x, analysis.analysed * MM_PER_M, lw=0.9, color='tab:blue',
            label='TSA band-limited (as analysed)')
    zone = _zone_deg(analysis)
    if zone:
        _span(ax, *zone, color=ZONE_COLOUR, alpha=0.15,
              label=f'crack zone {zone[0]:.1f}\u2013{zone[1]:.1f} deg')
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(np.arange(0.0, 361.0, 30.0))
    ax.set_xlabel('pinion rotation angle [deg]')
    ax.set_ylabel('TE speed [mm/s]')
    ax.set_title(f'TSA of the TE speed over {n_avg} revolutions (paper Fig. 6)\n'
                 f'{_subtitle(analysis)}', fontsize=10)
    ax.legend(loc='upper right', fontsize=8)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def residual_figure(path: Path, analysis: Analysis, n_teeth: int) -> Path:
    """Fig. 7: residual of the TSA (mesh harmonics removed), raw and band-limited."""
    from gear_te_monitor.tsa import residual

    fig, ax = _figure(11, 4)
    ax = ax[0, 0]
    raw = residual(analysis.tsa, n_teeth) * MM_PER_M
    x = _angles_deg(raw.size)
    ax.plot(x, raw, lw=0.5, color='0.65', label='residual of the raw TSA')
    ax.plot(x, residual(analysis.analysed, n_teeth) * MM_PER_M, lw=0.9, color='tab:green',
            label='residual of the band-limited TSA')
    zone = _zone_deg(analysis)
    if zone:
        _span(ax, *zone, color=ZONE_COLOUR, alpha=0.15, label='crack zone (moving average)')
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(np.arange(0.0, 361.0, 30.0))
    ax.set_xlabel('pinion rotation angle [deg]')
    ax.set_ylabel('residual TE speed [mm/s]')
    ax.set_title(f'Residual signal: mesh frequency and its harmonics (orders {n_teeth}m) '
                 'removed (paper Fig. 7)')
    ax.legend(loc='upper right', fontsize=8)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def _moving_average_panel(ax: Axes, analysis: Analysis, cz: CrackZone,
                          n_teeth: int, legend: bool) -> None:
    """One panel of Fig. 9, drawn periodically over [-360, 720] deg (the caller zooms)."""
    loc = analysis.localiser
    m = loc.moving_average * MM_PER_M
    x = _angles_deg(m.size)
    ax.plot(np.concatenate([x - 360.0, x, x + 360.0]), np.tile(m, 3), lw=1.0,
            color='tab:blue',
            label=f'moving average of |TSA|, window 360/{n_teeth} = {360.0 / n_teeth:.2f} deg')
    ax.axhline(cz.baseline * MM_PER_M, color='0.4', lw=0.8, ls='-.',
               label=f'baseline \u03bc0 = {cz.baseline * MM_PER_M:.4f} mm/s')
    if loc.detected:
        ax.axhline(cz.threshold * MM_PER_M, color='tab:orange', lw=0.8, ls='--',
                   label=f'threshold \u03c4 = {cz.threshold * MM_PER_M:.4f} mm/s')
        z0, z1 = _zone_deg(analysis)
        for shift in (-360.0, 0.0, 360.0):
            for a, name, side, dy in ((loc.alpha1, '\u03b11', -1, -12),
                                      (loc.alpha2, '\u03b12', 1, -26)):
                a = math.degrees(a) + shift
                if not 25.0 < a % 360.0 < 335.0:  # near the 0/360 edge: label inwards
                    side = 1 if a % 360.0 < 180.0 else -1
                ax.axvline(a, color='k', lw=1.0, ls='--')
                ax.annotate(f'{name} = {a % 360.0:.2f}\u00b0', (a, 1.0),
                            xycoords=('data', 'axes fraction'), xytext=(4 * side, dy),
                            textcoords='offset points', fontsize=8, annotation_clip=True,
                            ha='left' if side > 0 else 'right')
            ax.axvspan(z0 + shift, z1 + shift, color=ZONE_COLOUR, alpha=0.25, label=None
                       if shift else f'corrected zone {z0:.2f}\u2013{z1:.2f} deg (eqs. 22-23)'
                       + (' (narrow)' if loc.narrow else ''))
    ax.set_xlabel('pinion rotation angle [deg]')
    ax.set_ylabel('moving average [mm/s]')
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend(loc='lower right', fontsize=8)


def moving_average_figure(path: Path, analysis: Analysis, n_teeth: int,
                          settings: MonitorSettings) -> Path:
    """Fig. 9: moving average of |TSA| [mm/s], baseline, threshold, alpha1/alpha2, zone.

    The whole revolution on top; when a zone was found, a close-up of it below.
    """
    from gear_te_monitor.localiser import find_crack_zone

    loc = analysis.localiser
    m = loc.moving_average
    step = 2.0 * math.pi / m.size
    cz = find_crack_zone(m, (np.arange(m.size) + 0.5) * step, n_teeth,
                         detect_sigma=settings.detect_sigma, detect_rel=settings.detect_rel,
                         thresh_sigma=settings.thresh_sigma, thresh_rel=settings.thresh_rel)
    from gear_te_monitor.figures_tooth import decided_teeth, signature_panel

    rows = (2 if loc.detected else 1) + (analysis.tooth_scores is not None)
    fig, axes = _figure(11, 3.6 * rows + 0.6, rows, 1)
    top = axes[0, 0]
    _moving_average_panel(top, analysis, cz, n_teeth, legend=True)
    top.set_xlim(0.0, 360.0)
    top.set_xticks(np.arange(0.0, 361.0, 30.0))
    if loc.detected:
        a1, a2 = math.degrees(loc.alpha1), math.degrees(loc.alpha2)
        z0, z1 = _zone_deg(analysis)
        title = (f'observed {a1 % 360.0:.2f}\u2013{a2 % 360.0:.2f} deg, corrected '
                 f'{z0:.2f}\u2013{z1:.2f} deg: tooth {decided_teeth(analysis)[0]}')
        close = axes[1, 0]
        _moving_average_panel(close, analysis, cz, n_teeth, legend=False)
        centre, half = 0.5 * (a1 + a2), 0.5 * (a2 - a1) + 2.0 * 360.0 / n_teeth
        close.set_xlim(centre - half, centre + half)
        close.set_title('close-up of the zone', fontsize=10)
    else:
        title = 'no localised fault: the moving average stays at its baseline'
    if analysis.tooth_scores is not None:
        signature_panel(axes[rows - 1, 0], analysis)
    top.set_title(f'Start and end of the crack zone by the moving average (paper Fig. 9)\n'
                  f'{title}', fontsize=10)
    return _save(fig, path)


def _colour(k: int, analysis: Analysis) -> str:
    from gear_te_monitor.figures_tooth import decided_teeth

    tooth, runner = decided_teeth(analysis)
    if k == tooth:
        return 'tab:red'
    if k == runner:
        return 'tab:orange'
    return 'tab:gray'


def _tooth_bars(ax: Axes, zones_deg: np.ndarray, analysis: Analysis) -> None:
    """Every tooth's contact zone on a 0-360 deg axis (zones past 360 wrap to 0)."""
    for k in range(1, zones_deg.shape[0] + 1):
        s, e = zones_deg[k - 1]
        for shift in (0.0, -360.0):
            if e + shift > 0.0 and s + shift < 360.0:
                ax.broken_barh([(s + shift, e - s)], (k - 0.35, 0.7),
                               color=_colour(k, analysis), alpha=0.8)


def contact_zones_figure(path: Path, analysis: Analysis, geom: Geometry) -> Path:
    """Fig. 10: contact zones of all pinion teeth with the detected zone; and a close-up."""
    from matplotlib.patches import Patch

    from gear_rig.geometry import contact_zones

    zones = np.degrees(contact_zones(geom))
    n = geom.N1
    from gear_te_monitor.figures_tooth import decided_teeth, scores_panel

    zone = _zone_deg(analysis)
    loc = analysis.localiser
    tooth, runner = decided_teeth(analysis)
    matched = analysis.tooth_scores is not None
    if zone and loc is not None and tooth:
        fig, axes = _figure(12 + 4 * matched, 7.5, 1, 2 + matched,
                            width_ratios=[3, 2, 2][: 2 + matched])
        full, close = axes[0][:2]
    else:
        fig, axes = _figure(8 + 4 * matched, 7.5, 1, 1 + matched)
        full, close = axes[0, 0], None
    if matched:
        scores_panel(axes[0][-1], analysis)
    _tooth_bars(full, zones, analysis)
    full.set_xlim(0.0, 360.0)
    full.set_ylim(0.3, n + 0.7)
    full.set_xticks(np.arange(0.0, 361.0, 30.0))
    full.set_yticks(sorted({*range(1, n + 1, 1 if n <= 30 else 3), n}))
    full.set_title(f'Contact zones of the {n} pinion teeth (paper Fig. 10)', fontsize=10)
    handles = [Patch(color='tab:gray', alpha=0.8, label='contact zone')]
    if zone and loc is not None and tooth:
        _span(full, *zone, color=ZONE_COLOUR, alpha=0.2)
        how = 'matched score' if matched else 'zone coverage'
        score = ({tooth: analysis.tooth_scores.scores[tooth - 1],
                  runner: analysis.tooth_scores.scores[runner - 1]} if matched
                 else {tooth: loc.score, runner: loc.runner_up_score})
        handles += [Patch(color='tab:red', alpha=0.8,
                          label=f'tooth {tooth} ({how} {score[tooth]:.2f})'),
                    Patch(color=ZONE_COLOUR, alpha=0.2,
                          label=f'crack zone {zone[0]:.2f}\u2013{zone[1]:.2f} deg (eqs. 22-23)')]
        if runner:
            handles.insert(2, Patch(color='tab:orange', alpha=0.8,
                                    label=f'runner-up tooth {runner} '
                                          f'({how} {score[runner]:.2f})'))
        centre = tooth
        t0, t1 = zones[centre - 1]
        # The neighbours around the detected tooth, circularly (tooth 44 is next to tooth 1),
        # each zone shifted by whole revolutions to lie next to the detected tooth's zone.
        rows = []
        for d in range(-4, 5):
            k = (centre - 1 + d) % n + 1
            s0, s1 = zones[k - 1]
            shift = 360.0 * round((t0 - s0 + d * 360.0 / n) / 360.0)
            rows.append((d, k, s0 + shift, s1 - s0))
        for d, k, start, width in rows:
            close.broken_barh([(start, width)], (d - 0.35, 0.7), color=_colour(k, analysis),
                              alpha=0.8)
        z0, z1 = zone
        z_shift = 360.0 * round((t0 - z0) / 360.0)
        close.axvspan(z0 + z_shift, z1 + z_shift, color=ZONE_COLOUR, alpha=0.2)
        for a in (t0, t1):
            close.axvline(a, color='tab:red', lw=0.8, ls=':')
            close.annotate(f'{a:.2f}\u00b0', (a, 4.45), fontsize=8, ha='center')
        pad = 1.5 * (t1 - t0)
        close.set_xlim(min(t0, z0 + z_shift) - pad, max(t1, z1 + z_shift) + pad)
        close.set_ylim(-4.6, 4.9)
        close.set_yticks([d for d, *_ in rows], [str(k) for _, k, *_ in rows])
        close.set_title(f'close-up: tooth {tooth} in contact '
                        f'{t0:.2f}\u2013{t1:.2f}\u00b0', fontsize=10)
    else:
        full.set_title(f'Contact zones of the {n} pinion teeth (paper Fig. 10)\n'
                       'no localised fault: no crack zone to match', fontsize=10)
    for ax in (full, close) if close is not None else (full,):
        ax.set_xlabel('pinion rotation angle [deg]')
        ax.set_ylabel('pinion tooth')
        ax.grid(True, axis='x', alpha=0.3)
    full.legend(handles=handles, loc='lower right', fontsize=8)
    return _save(fig, path)


def indicator_curves_figure(path: Path, curves: IndicatorCurves, measured: dict,
                            depth: DepthEstimate) -> Path:
    """Fig. 11: indicator-vs-depth curves with the measured values and depth estimates.

    Args:
        path: PNG to write.
        curves: :class:`gear_te_monitor.estimator.IndicatorCurves`.
        measured: Measured indicator values by key.
        depth: :class:`gear_te_monitor.estimator.DepthEstimate` of ``measured``.
    """
    from gear_te_monitor.estimator import fitted_curves
    from gear_te_monitor.indicators import INDICATOR_KEYS

    fig, axes = _figure(12, 7.5, 2, 3)
    panels = list(axes.flat)
    fits = fitted_curves(curves)
    fine = np.linspace(float(curves.depths[0]), float(curves.depths[-1]), 201)
    for i, (ax, key) in enumerate(zip(panels, INDICATOR_KEYS)):
        q, v = curves.depths, curves.values[key]
        ax.plot(q, v, 'o', ms=3, color='tab:blue', label='simulated (mean of seeds)')
        if curves.spread is not None:
            ax.fill_between(q, v - curves.spread[key], v + curves.spread[key],
                            color='tab:blue', alpha=0.15, lw=0, label='\u00b1 seed spread')
        fit = fits[key]
        if fit.direction != 0:
            ax.plot(fine, [fit.value(x) for x in fine], '-', lw=1.5, color='tab:blue',
                    label='monotone fit')
        value, qhat, flag = measured[key], depth.depth[key], depth.flags[key]
        if math.isfinite(value):
            ax.axhline(value, color='tab:red', lw=0.8, ls='--', label=f'measured {value:.4f}')
        if math.isfinite(qhat):
            ax.axvline(qhat, color='tab:red', lw=0.8, ls=':')
            ax.plot([qhat], [value], 'D', color='tab:red', ms=6,
                    label=f'q\u0302 = {qhat:.3f}' + ('' if flag == 'ok' else f' ({flag})'))
        ax.set_xlim(0.0, 1.0)
        ax.set_xlabel('crack depth ratio q [-]')
        ax.set_ylabel(f'{key} [-]')
        ax.set_title(f'({"abcde"[i]}) {NAMES[key]}', fontsize=10)
        ax.legend(loc='upper left', fontsize=8)
        ax.grid(True, alpha=0.3)
    summary = panels[5]
    summary.axis('off')
    rows = [f'{k:<17} {measured[k]:9.4f}   {depth.depth[k]:6.3f}  {depth.flags[k]}'
            for k in INDICATOR_KEYS]
    def fmt(x: float) -> str:
        return f'{x:.3f}' if math.isfinite(x) else 'none'

    text = '\n'.join([f'{"indicator":<17} {"value":>9}   {"q^":>6}', *rows, '',
                      f'depth ratio: {fmt(depth.depth_ratio)}  '
                      f'90 % interval {fmt(depth.depth_low)}-{fmt(depth.depth_high)}',
                      f'({depth.status}; CF/IF/CLF count as one measurement)',
                      f'mean of the five "ok" estimates: {fmt(depth.depth_ratio_all5)}'])
    summary.text(0.0, 0.95, text, family='monospace', fontsize=9, va='top')
    summary.set_title('estimates (paper Table 2)', fontsize=10)
    fig.suptitle('Indicators against crack depth ratio, simulated through the monitor\'s '
                 'chain (paper Fig. 11)', fontsize=11)
    return _save(fig, path)


def write_figures(directory: Path, run: Replay, rig: Rig, settings: MonitorSettings,
                  curves: IndicatorCurves | None) -> list[Path]:
    """Write every figure the diagnosis supports into ``directory`` (created if missing).

    Fig. 5 needs revolutions; Figs 6, 7, 9, 10 and 11 need an analysis (state healthy or
    crack), Fig. 11 the curves too.

    Args:
        directory: Output directory.
        run: :class:`gear_te_monitor.diagnose.Replay`.
        rig: Rig description.
        settings: The :class:`gear_te_monitor.pipeline.MonitorSettings` used.
        curves: Indicator curves (None: no Fig. 11).

    Returns:
        The files written.
    """
    import matplotlib

    matplotlib.use('Agg')
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    if run.last_revolutions:
        out.append(te_speed_figure(directory / 'fig05_te_speed.png', run.last_revolutions,
                                   settings.max_order(rig.geometry.N1),
                                   _zone_deg(run.analysis)))
    a = run.analysis
    if a.tsa is None:
        return out
    n_teeth = rig.geometry.N1
    out.append(tsa_figure(directory / 'fig06_tsa.png', a, a.estimate.revolutions))
    out.append(residual_figure(directory / 'fig07_residual.png', a, n_teeth))
    out.append(moving_average_figure(directory / 'fig09_moving_average.png', a, n_teeth,
                                     settings))
    out.append(contact_zones_figure(directory / 'fig10_contact_zones.png', a, rig.geometry))
    if curves is not None and a.depth is not None:
        out.append(indicator_curves_figure(directory / 'fig11_indicator_curves.png', curves,
                                           a.indicators, a.depth))
    return out


class StagedFigures:
    """This run's figures, rendered aside and put into ``directory`` only on :meth:`commit`.

    The figures are drawn into a private ``mkdtemp`` directory inside ``directory`` (or
    beside it, when it does not exist yet), on the same file system, so the commit is a
    few renames. After the commit ``directory`` holds exactly this run's figures among
    :data:`FIGURE_NAMES`: an earlier run's figure that this run does not draw (a fault
    run draws only Fig. 5) is removed; other files are never touched. :meth:`discard`
    leaves no trace, also of the parent directories it had to create.
    """

    def __init__(self, directory: str | os.PathLike[str], run: Replay, rig: Rig,
                 settings: MonitorSettings, curves: IndicatorCurves | None) -> None:
        """Render the figures (see :func:`write_figures`) into the staging directory.

        Raises:
            NotADirectoryError: ``directory`` exists and is not a directory.
            OSError: A directory cannot be created or a figure cannot be written.
        """
        self.directory = Path(directory)
        if os.path.lexists(self.directory) and not self.directory.is_dir():
            raise NotADirectoryError(20, 'not a directory', str(self.directory))
        self._created: list[Path] = []
        missing = [d for d in (self.directory.parent, *self.directory.parent.parents)
                   if not d.exists()]
        for d in reversed(missing):
            d.mkdir()
            self._created.append(d)
        where = self.directory if self.directory.is_dir() else self.directory.parent
        self._staging: Path | None = Path(tempfile.mkdtemp(prefix='.figures-', dir=where))
        try:
            self.names = [p.name for p in
                          write_figures(self._staging, run, rig, settings, curves)]
        except BaseException:
            self.discard()
            raise

    @property
    def paths(self) -> list[Path]:
        """Where the figures will be after :meth:`commit`, in drawing order."""
        return [self.directory / name for name in self.names]

    def commit(self) -> list[Path]:
        """Put the figures in place, removing an earlier run's that this run lacks.

        Returns:
            The figure paths, as :attr:`paths`.

        Raises:
            OSError: The directory cannot be created or a rename fails.
        """
        if self._staging is None:
            raise RuntimeError('StagedFigures committed twice or after discard')
        if not self.directory.is_dir():
            self.directory.mkdir()
        for name in FIGURE_NAMES:
            old = self.directory / name
            if name not in self.names and (old.is_symlink() or old.is_file()):
                old.unlink()
        for name in self.names:
            os.replace(self._staging / name, self.directory / name)
        shutil.rmtree(self._staging, ignore_errors=True)
        self._staging = None
        self._created = []
        return self.paths

    def discard(self) -> None:
        """Remove the staged figures and the parent directories created for them."""
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None
        for d in reversed(self._created):
            try:
                d.rmdir()
            except OSError:
                break
        self._created = []
