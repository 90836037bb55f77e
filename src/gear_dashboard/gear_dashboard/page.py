"""The dashboard page: one Bokeh document per browser session, one column per rig.

Each session polls the shared :class:`gear_dashboard.rig_view.Rigs` every ``poll_s`` on the
server's event loop and redraws a rig only when its snapshot changed (its version or its
banner). A session therefore always draws the latest state and never queues old ones: a
slow browser gets fewer, newer updates, and while its connection is still writing the
previous update its poll is skipped (:func:`client_busy`), so one slow client costs neither
the other clients nor the ROS side anything. Everything the page loads (BokehJS) is served
by the Bokeh server from the installed wheel: no CDN.

Units on the page: pinion angle in degrees, TSA and moving average in mm/s (as published),
depth as the depth ratio q (model.md section 2), time in seconds since the dashboard started.
"""
from __future__ import annotations

from collections.abc import Callable
import html
import math
import time
from typing import Any

from bokeh.document import Document
from bokeh.layouts import column, row
from bokeh.models import BoxAnnotation, ColumnDataSource, Div, Range1d, Span
from bokeh.plotting import figure
import numpy as np

from gear_dashboard.pinion import MARK_CRACKED, MARK_RUNNER_UP, PinionOutline, tooth_marks
from gear_dashboard.rig_view import TREND_POINTS, Rigs, Snapshot
from gear_msgs_py.diagnosis import MA_LEVEL_KEYS

BANNER_COLOURS = {'HEALTHY': '#2e7d32', 'CRACK': '#e65100', 'FAULT': '#c62828',
                  'STALE': '#616161', 'COLLECTING': '#1565c0'}
MARK_COLOURS = {MARK_CRACKED: '#d32f2f', MARK_RUNNER_UP: '#ffa000', '': '#b0bec5'}
PANEL_WIDTH = 460
SIGNALS_PERIOD_S = 0.5
"""The TSA and moving average (2 x 3600 samples) are redrawn at most this often [s]; the
banner, the facts, the pinion and the depth trend at every change (the latency target)."""


def _fmt(value: float, spec: str = '.2f', none: str = 'n/a') -> str:
    return format(value, spec) if isinstance(value, (int, float)) and math.isfinite(value) else none


def depth_line(snap: Snapshot) -> str:
    """The depth as text: ``depth 0.80 (0.74-0.86)``, ``depth below 0.25``, or ``no depth``."""
    est = snap.estimate
    if est is None or est.state != 2:
        return 'depth: none (no crack)'
    if math.isfinite(est.depth_ratio):
        text = f'depth {est.depth_ratio:.2f}'
        if math.isfinite(est.depth_low) and math.isfinite(est.depth_high):
            text += f' ({est.depth_low:.2f}-{est.depth_high:.2f}, 90 %)'
        return text
    if math.isfinite(est.depth_high):
        return f'depth below {est.depth_high:.2f}'
    return 'depth: no estimate'


def facts_html(snap: Snapshot) -> str:
    """Speed, revolutions, depth, pulse loss and the encoder link, as the panel's HTML."""
    est, v = snap.estimate, snap.values
    speed = est.pinion_speed_rpm if est is not None else v.get('pinion_speed_rpm', math.nan)
    revs = est.revolutions if est is not None else 0
    loss = v.get('pulse_loss_fraction', math.nan)
    tooth = ''
    cracked, runner = snap.marked_teeth
    if cracked:
        tooth = f'tooth {cracked}' + (f' (runner-up {runner})' if runner else '')
    depth = depth_line(snap)
    if snap.banner == 'STALE' and est is not None and est.state == 2:
        depth = f'last known: {depth}'
    rows = [('tooth', tooth or 'none'), ('depth', depth),
            ('pinion speed', f'{_fmt(speed, ".0f")} rpm'), ('revolutions', str(revs)),
            ('pulse loss', f'{_fmt(100 * loss if math.isfinite(loss) else loss, ".3f")} %'),
            ('encoder link', snap.link_text())]
    cells = ''.join(f'<tr><td><b>{html.escape(k)}</b></td><td class="{k.replace(" ", "-")}">'
                    f'{html.escape(val)}</td></tr>' for k, val in rows)
    return f'<table style="font-size:14px">{cells}</table>'


def banner_html(snap: Snapshot) -> str:
    """The state banner: the state in large letters on its colour, the reason under it."""
    colour = BANNER_COLOURS.get(snap.banner, '#616161')
    title = html.escape(f'{snap.gearbox or "rig"} ({snap.namespace})')
    return (f'<div style="background:{colour};color:white;padding:8px;width:{PANEL_WIDTH - 20}px">'
            f'<div style="font-size:13px">{title}</div>'
            f'<div class="state" style="font-size:30px;font-weight:bold">{snap.banner}</div>'
            f'<div class="reason" style="font-size:13px">{html.escape(snap.reason)}</div></div>')


class RigPanel:
    """The Bokeh models of one rig's column, and how a snapshot redraws them.

    Model names (for programs reading the page): ``banner <ns>``, ``facts <ns>``,
    ``teeth <ns>`` (a ColumnDataSource with a ``mark`` per tooth), ``depth <ns>``,
    ``signals <ns>``, and the moving average's levels ``<MA_LEVEL_KEYS entry> <ns>``.
    """

    def __init__(self, namespace: str, outline: PinionOutline,
                 signals_period_s: float = SIGNALS_PERIOD_S) -> None:
        ns = namespace
        self.signals_period_s = signals_period_s
        self._signals_drawn_s = -float('inf')
        self._signals_version = -1
        self._trend_total = 0
        self.outline = outline
        self.banner = Div(name=f'banner {ns}', text='', width=PANEL_WIDTH)
        self.facts = Div(name=f'facts {ns}', text='', width=PANEL_WIDTH)
        n = outline.teeth
        self.teeth = ColumnDataSource(name=f'teeth {ns}', data=dict(
            xs=outline.xs, ys=outline.ys, tooth=list(range(1, n + 1)), mark=[''] * n,
            colour=[MARK_COLOURS['']] * n, lx=outline.label_x.tolist(),
            ly=outline.label_y.tolist(), label=[str(k) for k in range(1, n + 1)]))
        pin = figure(width=PANEL_WIDTH, height=PANEL_WIDTH - 60, match_aspect=True,
                     x_range=Range1d(-1.3, 1.3), y_range=Range1d(-1.3, 1.3),
                     title='pinion: cracked tooth red, runner-up amber', toolbar_location=None)
        pin.axis.visible = False
        pin.grid.visible = False
        pin.patches('xs', 'ys', source=self.teeth, fill_color='colour', line_color='#37474f')
        pin.circle(x=[0.0], y=[0.0], radius=0.82, fill_color='#eceff1', line_color='#37474f')
        pin.text('lx', 'ly', text='label', source=self.teeth, text_font_size='8pt',
                 text_align='center', text_baseline='middle')
        self.trend = ColumnDataSource(name=f'depth {ns}', data=dict(t=[], q=[], lo=[], hi=[]))
        self.trend_range = Range1d(0.0, 1.0)
        dep = figure(width=PANEL_WIDTH, height=200, title='depth ratio and its 90 % interval',
                     x_axis_label='time since the dashboard started [s]',
                     x_range=self.trend_range, y_range=Range1d(0.0, 1.05),
                     toolbar_location=None)
        dep.varea('t', 'lo', 'hi', source=self.trend, fill_color='#ffcc80', fill_alpha=0.6)
        dep.line('t', 'q', source=self.trend, line_color='#e65100', line_width=2)
        self.signals = ColumnDataSource(name=f'signals {ns}',
                                        data=dict(a=[], tsa=[], ma_a=[], ma=[]))
        sig = figure(width=PANEL_WIDTH, height=240, x_range=Range1d(0.0, 360.0),
                     title='TSA and moving average', x_axis_label='pinion angle [deg]',
                     y_axis_label='mm/s', toolbar_location=None)
        sig.line('a', 'tsa', source=self.signals, line_color='#90a4ae', legend_label='TSA')
        sig.line('ma_a', 'ma', source=self.signals, line_color='#1565c0', line_width=2,
                 legend_label='moving average')
        sig.legend.location = 'top_left'
        sig.legend.label_text_font_size = '8pt'
        sig.legend.background_fill_alpha = 0.5
        self.zone = BoxAnnotation(left=0.0, right=0.0, fill_color='#ef5350', fill_alpha=0.2,
                                  visible=False)
        self.zone_wrap = BoxAnnotation(left=0.0, right=0.0, fill_color='#ef5350',
                                       fill_alpha=0.2, visible=False)
        # baseline mu0, detection level, zone threshold tau (model.md 6), as the monitor says
        self.levels = {key: Span(name=f'{key} {ns}', dimension='width', line_color=colour,
                                 line_dash=dash)
                       for key, colour, dash in zip(MA_LEVEL_KEYS,
                                                    ('#455a64', '#c62828', '#ef6c00'),
                                                    ('dotted', 'dashed', 'dashed'))}
        for span in self.levels.values():
            span.visible = False
            sig.add_layout(span)
        sig.add_layout(self.zone)
        sig.add_layout(self.zone_wrap)
        self.layout = column(self.banner, self.facts, pin, dep, sig, name=f'rig {ns}')
        self.drawn: tuple[int, str] | None = None

    def draw(self, snap: Snapshot, t0_s: float) -> None:
        """Redraw from ``snap`` (``t0_s``: the dashboard's start on the snapshot's clock).

        Only what changed is sent; the signals at most every ``signals_period_s`` (a pending
        one is drawn at a later poll even when nothing newer comes).
        """
        key = (snap.version, snap.banner)
        if key != self.drawn:
            self.banner.text = banner_html(snap)
            self.facts.text = facts_html(snap)
            marks = tooth_marks(self.outline.teeth, *snap.marked_teeth)
            if marks != list(self.teeth.data['mark']):
                self.teeth.data.update(mark=marks, colour=[MARK_COLOURS[m] for m in marks])
            if self.drawn is None or self.drawn[0] != snap.version:
                self._draw_trend(snap, t0_s)
            self._draw_zone(snap)
            self.drawn = key
        now = time.monotonic()
        if self._signals_version != snap.version and (
                now - self._signals_drawn_s >= self.signals_period_s):
            self._signals_drawn_s, self._signals_version = now, snap.version
            self._draw_signals(snap)

    def _draw_trend(self, snap: Snapshot, t0_s: float) -> None:
        """Stream the trend's new points (all of them after a gap longer than its length)."""
        tr = snap.trend
        new = snap.trend_total - self._trend_total
        if new <= 0 or tr.shape[0] == 0:
            return
        rows = tr[-min(new, tr.shape[0]):]
        cols = dict(t=rows[:, 0] - t0_s, q=rows[:, 1], lo=rows[:, 2], hi=rows[:, 3])
        if new >= tr.shape[0]:
            self.trend.data = cols
        else:
            self.trend.stream(cols, rollover=TREND_POINTS)
        self._trend_total = snap.trend_total
        start = float(tr[0, 0] - t0_s)
        self.trend_range.update(start=start, end=max(float(tr[-1, 0] - t0_s), start + 1.0))

    def _draw_signals(self, snap: Snapshot) -> None:
        """The TSA and the moving average (numpy columns: sent binary, not as JSON lists)."""
        empty = np.zeros(0)
        data: dict[str, Any] = dict(a=empty, tsa=empty, ma_a=empty, ma=empty)
        if snap.tsa is not None:
            data.update(a=snap.tsa.angles_deg, tsa=snap.tsa.values)
        if snap.moving_average is not None:
            data.update(ma_a=snap.moving_average.angles_deg, ma=snap.moving_average.values)
        if len(data['a']) != len(data['tsa']) or len(data['ma_a']) != len(data['ma']):
            return
        self.signals.data = data

    def _draw_zone(self, snap: Snapshot) -> None:
        """The crack zone (eqs. 22-23, CRACK only) and the moving average's levels."""
        est = snap.estimate
        zone_ok = (est is not None and est.state == 2 and math.isfinite(est.zone_start_deg)
                   and math.isfinite(est.zone_end_deg) and snap.banner != 'STALE')
        wrap = False
        if zone_ok:
            start, end = est.zone_start_deg % 360.0, est.zone_end_deg - est.zone_start_deg
            self.zone.update(left=start, right=min(start + end, 360.0))
            wrap = start + end > 360.0
            if wrap:
                self.zone_wrap.update(left=0.0, right=start + end - 360.0)
        self.zone.visible, self.zone_wrap.visible = zone_ok, wrap
        for key, span in self.levels.items():
            value = snap.values.get(key, math.nan)
            span.visible = bool(np.isfinite(value))
            if span.visible:
                span.location = float(value)


def client_busy(doc: Document) -> bool:
    """True while a connection of this document's session is still writing an update.

    Bokeh serialises the writes of one session; a browser that reads slowly (or a network
    that is slow) keeps its stream writing, and its next poll is then skipped.
    """
    try:
        session = doc.session_context._session  # noqa: SLF001 - the server's own session
        for conn in session._subscribed_connections:  # noqa: SLF001
            stream = conn._socket.ws_connection.stream  # noqa: SLF001
            if stream is not None and stream.writing():
                return True
    except AttributeError:
        return False
    return False


def make_document(rigs: Rigs, outline: PinionOutline, clock: Callable[[], float], t0_s: float,
                  poll_s: float = 0.1) -> Callable[[Document], None]:
    """The Bokeh application function: builds one session's document and its poll."""

    def build(doc: Document) -> None:
        panels: dict[str, RigPanel] = {}
        waiting = Div(text='<h3>gear rig monitor: waiting for a monitor on /diagnostics</h3>',
                      name='waiting')
        columns = row(waiting, name='rigs')
        doc.add_root(columns)
        doc.title = 'gear rig monitor'

        def poll() -> None:
            if client_busy(doc):
                return
            for snap in rigs.snapshots(clock()):
                panel = panels.get(snap.namespace)
                if panel is None:
                    panel = panels[snap.namespace] = RigPanel(snap.namespace, outline)
                    columns.children = [p.layout for _, p in sorted(panels.items())]
                panel.draw(snap, t0_s)

        poll()
        doc.add_periodic_callback(poll, int(poll_s * 1000))

    return build
