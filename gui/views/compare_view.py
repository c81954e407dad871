"""Two motions of the session's model side by side: the real one and another.

The other motion is the synthesised one when there is one, or any motion of the same
model opened for comparison (an OpenSim IK result, for instance). Shown:

- the pelvis' forward, lateral and vertical position against time (real solid, other
  dashed) and both paths seen from above;
- any coordinate, generalised force or muscle the user picks by name, both motions in
  one colour per name;
- the criterion values of both motions, where the synthesis provides them: for a
  synthesised motion, both motions priced alike on the analysed frames between the two
  chosen ones (:func:`..synthesis_task.motion_values`) -- the criterion optimised, the
  other three, S and the fraction of frames with the ZMP in the support area, and the
  ratio synthesised / real.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QComboBox,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QPushButton,
    QScrollArea,
    QSplitter,
    QStackedWidget,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from ..motion import Motion, motion_from_result, pelvis_path
from ..result_series import (
    GROUPS,
    coordinate_curves,
    default_coordinates,
    default_muscles,
    muscle_curves,
    torque_curves,
)
from ..session import Session
from . import style
from .name_chooser import NameChooser
from .plot_tools import TimeCursors, cached_curve, styled_plot

REAL_PEN_STYLE = Qt.PenStyle.SolidLine
OTHER_PEN_STYLE = Qt.PenStyle.DashLine
QUANTITIES = {
    "coordinates": ("Joint angles and translations", ("angle", "translation")),
    "torques": ("Joint moments and forces", ("moment", "force")),
    "muscle_force": ("Muscle forces", ("muscle_force",)),
    "activation": ("Activations", ("activation",)),
}
PELVIS_AXES = ("forward", "lateral (left +)", "up")
#: Columns of the comparison table: key in ``info["comparison"]``, label, unit.
VALUE_COLUMNS = {
    "muscle-action": ("muscle action", "s (activations squared, integrated)"),
    "torque": ("joint torques", "N\u00b2 m\u00b2 s (squared torques, integrated)"),
    "torque-change": ("torque change", "N\u00b2 m\u00b2 / s (squared rates, integrated)"),
    "muscle-work": ("muscle work", "J (|force x speed|, integrated)"),
    "S": ("stability S", "N m s (the paper's eq. 32: 0 when the ZMP never leaves "
                         "the support area)"),
    "zmp_inside_fraction": ("ZMP inside", "% of the frames with the ZMP in the support area"),
}


def curves_of(quantity: str, model, motion: Motion) -> dict:
    """The curves of one quantity of ``motion`` by name (see :mod:`..result_series`)."""
    if quantity == "coordinates":
        return coordinate_curves(model, motion)
    if quantity == "torques":
        return torque_curves(model, motion)
    groups = QUANTITIES[quantity][1]
    return {name: [c for c in curves if c.group in groups]
            for name, curves in muscle_curves(motion).items()}


def quantity_defaults(quantity: str, model, motion: Motion) -> tuple[str, ...]:
    """What to plot before the user picks: the sagittal joints, or the strongest muscles."""
    if quantity in ("coordinates", "torques"):
        return default_coordinates(model)
    return default_muscles(motion)


class CompareView(QWidget):
    """The comparison workspace tab.

    Signals
    -------
    open_motion_requested()
        The user asked to open a motion file to compare with.
    """

    open_motion_requested = Signal()

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.setObjectName("compare_view")
        self.real: Motion | None = None
        self.other: Motion | None = None
        layout = QVBoxLayout(self)
        layout.setContentsMargins(style.MARGIN, style.MARGIN, style.MARGIN, style.MARGIN)
        header = QHBoxLayout()
        self.title = QLabel()
        self.title.setObjectName("compare_title")
        self.title.setWordWrap(True)
        header.addWidget(self.title, 1)
        self.open_button = QPushButton("Open a motion to compare...")
        self.open_button.setObjectName("compare_open")
        self.open_button.setToolTip("A coordinates file (.mot/.sto) of the session's model, "
                                    "such as OpenSim's IK result")
        self.open_button.clicked.connect(self.open_motion_requested)
        header.addWidget(self.open_button)
        layout.addLayout(header)
        self.stack = QStackedWidget()
        layout.addWidget(self.stack, 1)
        self.placeholder = QLabel()
        self.placeholder.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.placeholder.setWordWrap(True)
        self.stack.addWidget(self.placeholder)
        page = QWidget()
        page_layout = QVBoxLayout(page)
        page_layout.setContentsMargins(0, 0, 0, 0)
        self._build_value_table(page_layout)
        body = QSplitter(Qt.Orientation.Horizontal)
        page_layout.addWidget(body, 1)
        scroll = QScrollArea()            # a small window scrolls rather than grows
        scroll.setWidget(page)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QScrollArea.Shape.NoFrame)
        self.stack.addWidget(scroll)
        left = QWidget()
        column = QVBoxLayout(left)
        column.setContentsMargins(0, 0, 0, 0)
        self.quantity_box = QComboBox()
        self.quantity_box.setObjectName("compare_quantity")
        for key, (text, _) in QUANTITIES.items():
            self.quantity_box.addItem(text, key)
        self.quantity_box.currentIndexChanged.connect(self._on_quantity_changed)
        column.addWidget(self.quantity_box)
        self.chooser = NameChooser(session, "compare", "names")
        column.addWidget(self.chooser, 1)
        body.addWidget(left)
        self.cursors = TimeCursors(session)
        # one plot canvas: the pelvis' three positions along the top; below, the path
        # seen from above beside the plots of the names picked
        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setObjectName("compare_graphics")
        self.graphics.setMinimumSize(240, 160)
        body.addWidget(self.graphics)
        pelvis_row = self.graphics.addLayout(row=0, col=0)
        self.pelvis_plots, self.pelvis_curves = [], []
        for column_index, axis in enumerate(PELVIS_AXES):
            plot = styled_plot(f"Pelvis {axis}, m")
            if column_index:
                plot.setXLink(self.pelvis_plots[0])
            pelvis_row.addItem(plot, row=0, col=column_index)
            self.cursors.add(plot)
            self.pelvis_plots.append(plot)
            self.pelvis_curves.append(self._pair(plot, style.palette_color(column_index)))
        lower = self.graphics.addLayout(row=1, col=0)
        self.top = styled_plot("Pelvis seen from above, m", x_label="forward, m")
        self.top.setLabel("left", "left, m")
        self.top.setAspectLocked(True)
        lower.addItem(self.top, row=0, col=0)
        self.top_curves = self._pair(self.top, style.palette_color(0))
        self.picked_layout = lower.addLayout(row=0, col=1)
        lower.layout.setColumnStretchFactor(0, 1)
        lower.layout.setColumnStretchFactor(1, 2)
        self.chooser.list.setMinimumSize(120, 50)
        body.setStretchFactor(1, 1)
        body.setSizes([210, 900])
        self.picked_plots: dict[str, pg.PlotItem] = {}
        self.picked_items: list[pg.PlotDataItem] = []
        session.analysis_changed.connect(self._refresh)
        session.comparison_changed.connect(self._refresh)
        session.selection_changed.connect(self._on_selection_changed)
        self._refresh()

    def _build_value_table(self, layout: QVBoxLayout) -> None:
        """The criteria of both motions: one column per value, rows real, other, ratio."""
        self.criteria_note = QLabel()
        self.criteria_note.setObjectName("compare_criteria_note")
        self.criteria_note.setWordWrap(True)
        self.criteria_note.setVisible(False)
        layout.addWidget(self.criteria_note)
        self.criteria = QTableWidget(3, 0)
        self.criteria.setObjectName("compare_criteria")
        self.criteria.setVerticalHeaderLabels(["real", "other", "ratio"])
        self.criteria.setEditTriggers(QTableWidget.EditTrigger.NoEditTriggers)
        self.criteria.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAsNeeded)
        self.criteria.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.criteria.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.Stretch)
        self.criteria.setVisible(False)
        layout.addWidget(self.criteria)

    @staticmethod
    def _pair(plot: pg.PlotItem, color: str) -> tuple[pg.PlotDataItem, pg.PlotDataItem]:
        real = cached_curve(pen=style.pen(color, 2, style=REAL_PEN_STYLE))
        other = cached_curve(pen=style.pen(color, 2, style=OTHER_PEN_STYLE))
        plot.addItem(real)
        plot.addItem(other)
        return real, other

    # --- filling -----------------------------------------------------------------------
    def _refresh(self, *_args) -> None:
        result = self.session.result
        self.real = motion_from_result(result) if result is not None else None
        self.other = self.session.comparison
        if result is None:
            self.title.setText("")
            self.placeholder.setText("Analyse the capture first (Ctrl+R); then synthesise a "
                                     "motion or open one to compare with the real one.")
            self.stack.setCurrentIndex(0)
            self.open_button.setEnabled(False)
            return
        self.open_button.setEnabled(True)
        self.stack.setCurrentIndex(1)
        other = self.other
        self.title.setText(f"<b>real</b> (solid): the analysed motion, {self.real.n_frames} "
                           "frames" + (f" &nbsp; <b>{other.name}</b> (dashed): "
                                       f"{other.n_frames} frames ({other.source})"
                                       if other is not None else
                                       " &nbsp; no other motion yet: synthesise one or "
                                       "open a motion file"))
        self._draw_pelvis()
        self._draw_criteria()
        self._on_quantity_changed()

    def _draw_pelvis(self) -> None:
        model = self.session.result.model
        for motion, slot in ((self.real, 0), (self.other, 1)):
            path = pelvis_path(model, motion) if motion is not None else np.zeros((0, 3))
            times = motion.times if motion is not None else np.zeros(0)
            for axis in range(3):
                self.pelvis_curves[axis][slot].setData(times, path[:, axis])
            self.top_curves[slot].setData(path[:, 0], path[:, 1])
        for plot in (*self.pelvis_plots, self.top):
            plot.enableAutoRange()
        self._frame_the_other()

    def _frame_the_other(self) -> None:
        """Time axes on the other motion (with a margin) when it is shorter than the real
        one, the vertical axes fitted to what is in view."""
        other = self.other
        plots = [*self.pelvis_plots, *self.picked_plots.values()]
        for plot in plots:
            plot.getViewBox().setAutoVisible(y=True)
        if other is None or other.n_frames < 2:
            return
        start, end = float(other.times[0]), float(other.times[-1])
        margin = 0.15 * (end - start)
        for plot in plots:
            plot.setXRange(start - margin, end + margin, padding=0)

    def _draw_criteria(self) -> None:
        other = self.other
        compared = other.info.get("comparison") if other is not None else None
        if isinstance(compared, dict) and isinstance(compared.get("real"), dict):
            entries, note = value_columns(compared), value_note(compared)
        else:
            real = self.real.criteria if self.real is not None else {}
            theirs = other.criteria if other is not None else {}
            entries = [ValueColumn(name, "", real.get(name), theirs.get(name))
                       for name in dict.fromkeys([*real, *theirs])]
            note = ""
        self.criteria_note.setText(note)
        self.criteria_note.setVisible(bool(note))
        table = self.criteria
        table.setColumnCount(len(entries))
        table.setVisible(bool(entries))
        other_name = other.name if other is not None else "other"
        table.setVerticalHeaderLabels(["real", other_name, "ratio"])
        table.verticalHeaderItem(2).setToolTip(f"{other_name} / real")
        for col, e in enumerate(entries):
            head = QTableWidgetItem(e.label.replace(" (", "\n("))
            head.setToolTip(e.tooltip)
            table.setHorizontalHeaderItem(col, head)
            texts = (_number(e.real, e.percent), _number(e.other, e.percent),
                     _ratio(e.other, e.real))
            for row, text in enumerate(texts):
                item = QTableWidgetItem(text)
                item.setToolTip(e.tooltip)
                item.setTextAlignment(Qt.AlignmentFlag.AlignCenter)
                if e.optimised:
                    font = item.font()
                    font.setBold(True)
                    item.setFont(font)
                table.setItem(row, col, item)
            if e.optimised:
                font = head.font()
                font.setBold(True)
                head.setFont(font)
        table.resizeRowsToContents()
        header = table.horizontalHeader()
        height = (header.sizeHint().height() + 2 * table.frameWidth()
                  + sum(table.rowHeight(r) for r in range(table.rowCount())))
        table.setFixedHeight(height if entries else 0)

    def quantity(self) -> str:
        return self.quantity_box.currentData()

    def _on_quantity_changed(self, *_args) -> None:
        if self.real is None:
            return
        model = self.session.result.model
        names = list(curves_of(self.quantity(), model, self.real))
        if self.other is not None:
            names += [n for n in curves_of(self.quantity(), model, self.other) if n not in names]
        if self.session.selection("compare") is None and quantity_defaults(self.quantity(),
                                                                           model, self.real):
            self.session.set_selection("compare", quantity_defaults(self.quantity(), model,
                                                                    self.real))
        self.chooser.set_names(names)
        self._draw_picked()

    def _on_selection_changed(self, kind: str, _names) -> None:
        if kind == "compare":
            self._draw_picked()

    def _draw_picked(self) -> None:
        if self.real is None:
            return
        model = self.session.result.model
        quantity = self.quantity()
        groups = QUANTITIES[quantity][1]
        chosen = self.session.selection("compare") or ()
        layers = [(self.real, REAL_PEN_STYLE), (self.other, OTHER_PEN_STYLE)]
        curves = [(curves_of(quantity, model, m) if m is not None else {}, pen)
                  for m, pen in layers]
        used = [g for g in groups if any(c.group == g for found, _ in curves
                                         for n in chosen for c in found.get(n, ()))]
        self.picked_layout.clear()
        for plot, item in self.picked_items:
            plot.removeItem(item)
        self.picked_items = []
        for row, group in enumerate(used or groups[:1]):
            plot = self.picked_plots.get(group)
            if plot is None:
                plot = styled_plot(GROUPS[group])
                self.cursors.add(plot)
                self.picked_plots[group] = plot
            self.picked_layout.addItem(plot, row=row, col=0)
            for k, name in enumerate(chosen):
                for found, pen_style in curves:
                    for curve in found.get(name, ()):
                        if curve.group != group:
                            continue
                        item = cached_curve(pen=style.pen(style.palette_color(k), 2,
                                                          style=pen_style))
                        item.setData(curve.times, curve.values)
                        plot.addItem(item)
                        self.picked_items.append((plot, item))
            plot.enableAutoRange()
        self._frame_the_other()
        self.chooser.set_colors({name: style.palette_color(k)
                                 for k, name in enumerate(chosen)})

    def export_item(self):
        return self.graphics.ci


class ValueColumn(NamedTuple):
    """One column of the comparison table: a value of both motions."""

    label: str
    tooltip: str
    real: float | None
    other: float | None
    optimised: bool = False
    percent: bool = False


def value_columns(compared: dict) -> list[ValueColumn]:
    """The comparison table's columns from a synthesised motion's ``info["comparison"]``,
    the criterion optimised first."""
    real, synthesised = compared.get("real", {}), compared.get("synthesised", {})
    chosen = compared.get("criterion")
    keys = [k for k in VALUE_COLUMNS if k in real or k in synthesised]
    keys.sort(key=lambda k: k != chosen)
    columns = []
    for key in keys:
        label, unit = VALUE_COLUMNS[key]
        tip = unit
        if key == chosen:
            label = f"{label} (optimised)"
            if compared.get("optimiser_value") is not None:
                tip += (f"; on the optimiser's {compared.get('optimiser_samples', 0)} "
                        f"samples: {_number(compared['optimiser_value'])}")
        columns.append(ValueColumn(label, tip, real.get(key), synthesised.get(key),
                                   key == chosen, key == "zmp_inside_fraction"))
    return columns


def value_note(compared: dict) -> str:
    """What the table's values are of."""
    if compared.get("floor_limits"):
        split = ("under the muscle criteria the muscles choosing how the feet down share "
                 "the ground reaction, each sole point pushing, none pulling")
    else:
        split = ("the ground reaction shared between the feet down by the paper's rule, the "
                 "muscles choosing the feet's internal wrench")
    return (f"Both motions priced alike on the {compared.get('frames', 0)} analysed frames "
            f"{compared.get('start_s', 0):.2f}-{compared.get('end_s', 0):.2f} s ({split}); "
            "bold: the criterion optimised.")


def _number(value, percent: bool = False) -> str:
    if value is None or not np.isfinite(value):
        return "\u2013"
    return f"{100 * value:.0f} %" if percent else f"{value:.4g}"


def _ratio(value, reference) -> str:
    if value is None or reference is None or not np.isfinite(value) \
            or not np.isfinite(reference) or abs(reference) < 1e-12:
        return "\u2013"
    return f"{value / reference:.2f}"
