"""Marker trajectories against time: x, y and z of the markers chosen by name.

Three linked plots side by side (one per lab axis, titled with the axis' role: forward,
up, lateral) share the time axis and a cursor that follows the session's frame; dragging the
cursor moves the session. Gaps (frames where a marker was not seen) are holes in the
curves; "Show gap filling" draws, dashed, what the cubic-spline gap filling of
:func:`musclemotion.core.preprocess.fill_gaps` puts in the gaps it would fill. Curve
items are reused: choosing markers calls ``setData``, a frame change only moves the
cursors.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt
from PySide6.QtWidgets import (
    QGraphicsItem,
    QHBoxLayout,
    QSpinBox,
    QSplitter,
    QVBoxLayout,
    QWidget,
)

from musclemotion.core.capture import Capture
from musclemotion.core.preprocess import DEFAULT_MAX_GAP, fill_gaps

from ..session import Session
from . import style
from .form_widgets import check_box
from .name_chooser import NameChooser


def axis_roles(capture: Capture) -> tuple[str, str, str]:
    """The role of the lab's X, Y and Z axes: ``"forward"``, ``"up"`` or ``"lateral"``."""
    up = capture.axes.up.strip().lstrip("+-").upper()
    forward = capture.axes.forward.strip().lstrip("+-").upper()
    return tuple("up" if a == up else "forward" if a == forward else "lateral"
                 for a in "XYZ")


def fill_only(original: np.ndarray, filled: np.ndarray) -> np.ndarray:
    """The filled samples of a trajectory, with the seen sample on each side of every
    filled run (so the dashed curve joins the solid one); NaN elsewhere. Shape (F,)."""
    added = np.isnan(original) & np.isfinite(filled)
    keep = added.copy()
    keep[1:] |= added[:-1]
    keep[:-1] |= added[1:]
    return np.where(keep, filled, np.nan)


def missing_fraction(capture: Capture) -> np.ndarray:
    """Share of frames in which each marker is missing, shape (M,), 0-1."""
    if capture.n_frames == 0:
        return np.zeros(capture.n_markers)
    return (~np.isfinite(capture.markers).all(axis=2)).mean(axis=0)


class MarkerChooser(NameChooser):
    """A filter field and a checkable list of marker names, showing each one's gaps; the
    choice is the session's :attr:`~..session.Session.selected_markers`."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(session, "marker", "markers", parent)
        session.capture_changed.connect(self._on_capture_changed)
        self._on_capture_changed(session.capture)
        self._tick(session.selected_markers)

    def _follow_session(self) -> None:
        self.session.selected_markers_changed.connect(self._tick)

    def _chosen(self) -> tuple:
        return self.session.selected_markers

    def _choose(self, names: list) -> None:
        self.session.set_selected_markers(names)

    def _on_capture_changed(self, capture: Capture | None) -> None:
        self.list.blockSignals(True)
        self.list.clear()
        if capture is not None:
            for label, missing in zip(capture.marker_labels, missing_fraction(capture),
                                      strict=True):
                text = label if missing == 0 else f"{label}   ({100 * missing:.0f}% missing)"
                item = self._add_item(label, text, False)
                item.setToolTip(f"{label}: not seen in {100 * missing:.1f}% of frames")
                if missing == 1:
                    item.setForeground(Qt.GlobalColor.gray)
        self.list.blockSignals(False)
        self._on_filter_changed(self.filter.text())


class MarkerPlots(QWidget):
    """The chooser beside three linked plots of the chosen markers' x, y, z."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.setObjectName("marker_plots")
        layout = QVBoxLayout(self)
        layout.setContentsMargins(style.MARGIN, style.MARGIN, style.MARGIN, style.MARGIN)
        splitter = QSplitter(Qt.Orientation.Horizontal)
        left = QWidget()
        column = QVBoxLayout(left)
        column.setContentsMargins(0, 0, 0, 0)
        column.setSpacing(4)
        self.chooser = MarkerChooser(session)
        column.addWidget(self.chooser, 1)
        fill_row = QHBoxLayout()
        fill_row.setSpacing(4)
        self.fill_box = check_box("fill_box", "Show gap filling up to",
                                  "Dashed: the cubic spline that fills gaps up to this many "
                                  "frames long (longer gaps and gaps at the ends stay empty)")
        self.fill_frames = QSpinBox()
        self.fill_frames.setObjectName("fill_frames")
        self.fill_frames.setRange(1, 500)
        self.fill_frames.setValue(DEFAULT_MAX_GAP)
        self.fill_frames.setSuffix(" fr")
        self.fill_frames.setKeyboardTracking(False)
        fill_row.addWidget(self.fill_box)
        fill_row.addWidget(self.fill_frames)
        fill_row.addStretch(1)
        column.addLayout(fill_row)
        self.fill_box.toggled.connect(self._on_fill_changed)
        self.fill_frames.valueChanged.connect(self._on_fill_changed)
        splitter.addWidget(left)
        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setObjectName("marker_graphics")
        self.graphics.ci.setContentsMargins(4, 4, 4, 4)
        splitter.addWidget(self.graphics)
        splitter.setStretchFactor(1, 1)
        splitter.setSizes([210, 800])
        layout.addWidget(splitter)
        self.plots: list[pg.PlotItem] = []
        self.cursors: list[pg.InfiniteLine] = []
        self.curves: list[list[pg.PlotDataItem]] = [[], [], []]
        self.fill_curves: list[list[pg.PlotDataItem]] = [[], [], []]
        self._filled: tuple[int, np.ndarray] | None = None     # (max gap, markers)
        for column in range(3):
            plot = self.graphics.addPlot(row=0, col=column)
            plot.showGrid(x=True, y=True, alpha=0.25)
            plot.setMenuEnabled(False)
            plot.getAxis("left").setWidth(style.AXIS_WIDTH - 8)
            plot.getAxis("left").enableAutoSIPrefix(False)      # metres on all three
            plot.setLabel("bottom", "time", units="s")
            plot.setDownsampling(auto=True, mode="peak")
            plot.setClipToView(True)
            for name in ("left", "bottom"):   # their grid lines span the plot: cache them
                plot.getAxis(name).setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)
            if column:
                plot.setXLink(self.plots[0])
            cursor = pg.InfiniteLine(angle=90, movable=True, pen=style.cursor_pen(),
                                     hoverPen=style.cursor_pen(hover=True))
            cursor.setZValue(10)
            cursor.sigPositionChanged.connect(self._on_cursor_dragged)
            plot.addItem(cursor, ignoreBounds=True)
            self.plots.append(plot)
            self.cursors.append(cursor)
        self.legend = self.plots[0].addLegend(offset=(8, 4), labelTextSize="9pt",
                                              brush=style.brush("#ffffff", 220))
        session.capture_changed.connect(self._on_capture_changed)
        session.selected_markers_changed.connect(self._on_selected_markers_changed)
        session.frame_changed.connect(self._on_frame_changed)
        self._on_capture_changed(session.capture)
        self._on_selected_markers_changed(session.selected_markers)
        self._on_frame_changed(session.frame)

    def _curve(self, axis: int, index: int, pool=None) -> pg.PlotDataItem:
        """The ``index``-th reusable curve of plot ``axis``, made on first use."""
        pool = (self.curves if pool is None else pool)[axis]
        while len(pool) <= index:
            curve = pg.PlotDataItem(connect="finite")
            # the cursor moves over the curves at playback rate: repaint them from a
            # cached pixmap instead of re-stroking every path in each frame
            curve.curve.setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)
            self.plots[axis].addItem(curve)
            pool.append(curve)
        return pool[index]

    def _on_capture_changed(self, capture: Capture | None) -> None:
        self._filled = None
        if capture is None:
            return
        roles = axis_roles(capture)
        for axis, plot in enumerate(self.plots):
            plot.setTitle(f"{'XYZ'[axis]} ({roles[axis]}), m", size="10pt")
        duration = max(capture.n_frames - 1, 0) / capture.rate_hz
        for cursor in self.cursors:
            cursor.setBounds((0, duration))
        self.plots[0].setXRange(0, max(duration, 1e-3), padding=0.01)

    def _on_selected_markers_changed(self, labels: tuple) -> None:
        capture = self.session.capture
        if capture is None:
            return
        self.legend.clear()
        times = capture.times
        for axis in range(3):
            for k, label in enumerate(labels):
                curve = self._curve(axis, k)
                values = capture.markers[:, capture.marker_index(label), axis]
                curve.setData(times, values, connect="finite",
                              pen=style.pen(style.palette_color(k)), name=label)
                curve.setVisible(True)
                if axis == 0:
                    self.legend.addItem(curve, label)
            for curve in self.curves[axis][len(labels):]:
                curve.setVisible(False)
                curve.setData([], [])
            self.plots[axis].enableAutoRange(axis="y")
        self._draw_fill(labels)

    def filled_markers(self) -> np.ndarray | None:
        """The capture's markers with the gaps the spline fill would fill, (F, M, 3), m;
        computed once per capture and gap length."""
        capture = self.session.capture
        if capture is None:
            return None
        if self._filled is None or self._filled[0] != self.fill_frames.value():
            filled, _ = fill_gaps(capture.markers, max_gap=self.fill_frames.value())
            self._filled = (self.fill_frames.value(), filled)
        return self._filled[1]

    def _draw_fill(self, labels: tuple) -> None:
        capture = self.session.capture
        show = self.fill_box.isChecked() and capture is not None
        filled = self.filled_markers() if show else None
        for axis in range(3):
            for k, label in enumerate(labels if show else ()):
                index = capture.marker_index(label)
                values = fill_only(capture.markers[:, index, axis], filled[:, index, axis])
                curve = self._curve(axis, k, self.fill_curves)
                curve.setData(capture.times, values, connect="finite",
                              pen=style.pen(style.palette_color(k), width=2,
                                            style=Qt.PenStyle.DashLine))
                curve.setVisible(True)
            for curve in self.fill_curves[axis][len(labels) if show else 0:]:
                curve.setVisible(False)
                curve.setData([], [])

    def _on_fill_changed(self, *_args) -> None:
        self._draw_fill(self.session.selected_markers)

    def _on_frame_changed(self, frame: int) -> None:
        time_s = frame / self.session.rate_hz
        for cursor in self.cursors:
            cursor.blockSignals(True)
            cursor.setValue(time_s)
            cursor.blockSignals(False)

    def _on_cursor_dragged(self, line: pg.InfiniteLine) -> None:
        self.session.set_time(line.value())
