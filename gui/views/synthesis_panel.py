"""The synthesis panel: two frames, the criterion, harmonics and events, and Synthesise.

The two frames are the session's synthesis range: typed here, taken from the current
frame (the "from here" / "to here" buttons), or dragged on the timeline, where the range
shows shaded. The result becomes the session's comparison motion (the Compare tab, the
3D view's overlay); the panel shows its criterion value, stability and iterations.
"""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QScrollArea,
    QSizePolicy,
    QSpinBox,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from ..session import Session
from ..synthesis_task import CRITERIA, EVENT_SOURCES, SynthesisOptions, available
from . import style
from .form_widgets import check_box


class SynthesisPanel(QWidget):
    """Choose and run a synthesis between two frames of the analysed motion.

    Signals
    -------
    synthesise_requested(object)
        The user asked for a synthesis with these :class:`~..synthesis_task.SynthesisOptions`.
    """

    synthesise_requested = Signal(object)

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.setObjectName("synthesis_panel")
        self.available, self.reason = available()
        outer = QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        scroll = QScrollArea()
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QScrollArea.Shape.NoFrame)
        scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        outer.addWidget(scroll, 1)
        body = QWidget()
        form = QFormLayout(body)
        form.setContentsMargins(style.MARGIN, style.MARGIN, style.MARGIN, style.MARGIN)
        form.setLabelAlignment(Qt.AlignmentFlag.AlignRight)
        self.from_box, from_row = self._time_row("from_box", self._from_here)
        form.addRow("From:", from_row)
        self.to_box, to_row = self._time_row("to_box", self._to_here)
        form.addRow("To:", to_row)
        self.criterion_box = QComboBox()
        self.criterion_box.setObjectName("synthesis_criterion")
        for key, text in CRITERIA.items():
            self.criterion_box.addItem(text, key)
        self.criterion_box.setSizeAdjustPolicy(
            QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
        self.criterion_box.setMinimumContentsLength(10)
        form.addRow("Criterion:", self.criterion_box)
        self.harmonics_box = self._int_box("harmonics_box", 0, 12, 3,
                                           "Harmonics M of every joint's trajectory")
        form.addRow("Harmonics:", self.harmonics_box)
        self.samples_box = self._int_box("samples_box", 5, 200, 21,
                                         "Time samples the criterion is computed at")
        form.addRow("Samples:", self.samples_box)
        self.iterations_box = self._int_box("iterations_box", 1, 1000, 60,
                                            "BFGS iterations of the criterion stage")
        form.addRow("Iterations:", self.iterations_box)
        self.stabilise_box = check_box("stabilise_box", "Stabilise",
                                       "Move the boundary postures' and then the motion's ZMP "
                                       "into the support area (the paper's sections 4.2, 4.3)",
                                       checked=True)
        form.addRow("", self.stabilise_box)
        self.floor_box = check_box("floor_box", "Floor limits",
                                   "Under the muscle criteria, the muscles choose how two feet "
                                   "down share the ground reaction, every sole point pushing "
                                   "and none pulling, a leaving foot unloading before its "
                                   "foot-off (unchecked: the paper's fractions plus an "
                                   "internal wrench between the feet; docs/synthesis.md)",
                                   checked=True)
        form.addRow("", self.floor_box)
        self.initial_box = QComboBox()
        self.initial_box.setObjectName("initial_box")
        self.initial_box.addItem("the better of the two", "auto")
        self.initial_box.addItem("quintic polynomials", "quintic")
        self.initial_box.addItem("the captured motion", "motion")
        form.addRow("Start from:", self.initial_box)
        self.rest_box = check_box("rest_box", "Postures at rest",
                                  "Zero accelerations at the two frames (default: the "
                                  "optimiser chooses them, starting from the capture's; "
                                  "positions and velocities are always met)")
        form.addRow("", self.rest_box)
        self.events_box = QComboBox()
        self.events_box.setObjectName("events_box")
        for key, text in EVENT_SOURCES.items():
            self.events_box.addItem(text, key)
        form.addRow("Contact events:", self.events_box)
        self.events_edit = QLineEdit()
        self.events_edit.setObjectName("events_edit")
        self.events_edit.setPlaceholderText("right:off@1.45, left:strike@1.6")
        self.events_edit.setToolTip("Foot, off or strike, and time in s, comma-separated")
        form.addRow("", self.events_edit)
        self.events_box.currentIndexChanged.connect(self._on_events_source)
        scroll.setWidget(body)
        footer = QVBoxLayout()
        footer.setContentsMargins(style.MARGIN, 4, style.MARGIN, style.MARGIN)
        self.result_label = QLabel()
        self.result_label.setObjectName("synthesis_result")
        self.result_label.setWordWrap(True)
        self.result_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        footer.addWidget(self.result_label)
        self.run_button = QPushButton("Synthesise")
        self.run_button.setObjectName("synthesise_button")
        self.run_button.setToolTip("The optimal motion between the two frames (Ctrl+Y)")
        self.run_button.clicked.connect(self.request)
        footer.addWidget(self.run_button)
        outer.addLayout(footer)
        for box in (self.from_box, self.to_box):
            box.valueChanged.connect(self._on_times_typed)
        session.analysis_changed.connect(self._update)
        session.range_changed.connect(self._on_range_changed)
        session.comparison_changed.connect(self._show_motion)
        self._on_events_source()
        self._update()

    # --- construction ------------------------------------------------------------------
    def _time_row(self, name: str, slot):
        box = QDoubleSpinBox()
        box.setObjectName(name)
        box.setDecimals(3)
        box.setSuffix(" s")
        box.setSingleStep(0.01)
        box.setKeyboardTracking(False)
        button = QToolButton()
        button.setObjectName(f"{name}_now")
        button.setText("now")
        button.setToolTip("Take the frame the timeline is on")
        button.clicked.connect(slot)
        row = QHBoxLayout()
        row.setSpacing(4)
        row.addWidget(box, 1)
        row.addWidget(button)
        return box, row

    @staticmethod
    def _int_box(name: str, low: int, high: int, value: int, tip: str) -> QSpinBox:
        box = QSpinBox()
        box.setObjectName(name)
        box.setRange(low, high)
        box.setValue(value)
        box.setToolTip(tip)
        return box

    # --- the range ---------------------------------------------------------------------
    def _range(self) -> tuple[float, float]:
        return self.from_box.value(), self.to_box.value()

    def _from_here(self) -> None:
        self.session.set_synthesis_range(self.session.time_s, max(self.to_box.value(),
                                                                  self.session.time_s))

    def _to_here(self) -> None:
        self.session.set_synthesis_range(min(self.from_box.value(), self.session.time_s),
                                         self.session.time_s)

    def _on_times_typed(self, *_args) -> None:
        start, end = self._range()
        if end > start:
            self.session.set_synthesis_range(start, end)

    def _on_range_changed(self, value) -> None:
        if value is None:
            return
        for box, t in zip((self.from_box, self.to_box), value, strict=True):
            box.blockSignals(True)
            box.setValue(t)
            box.blockSignals(False)
        self._update()

    def _on_events_source(self, *_args) -> None:
        self.events_edit.setEnabled(self.events_box.currentData() == "typed")

    # --- state -------------------------------------------------------------------------
    def _update(self, *_args) -> None:
        result = self.session.result
        if result is not None:
            duration = float(result.ik.times[-1])
            first = float(result.ik.times[0])
            for box in (self.from_box, self.to_box):
                box.setRange(first, duration)
            if self.session.synthesis_range is None:       # a first choice: a step long
                self.session.set_synthesis_range(first + 0.25 * (duration - first),
                                                 first + 0.40 * (duration - first))
        ready = self.available and result is not None and \
            self.session.synthesis_range is not None
        self.run_button.setEnabled(ready)
        if not self.available:
            self.result_label.setText(f"Synthesis unavailable: {self.reason}.")
        elif result is None:
            self.result_label.setText("Analyse the capture first: the synthesis starts from "
                                      "two frames of the analysed motion.")
        elif self.session.comparison is None:
            self.result_label.setText("Choose the two frames (drag the shaded range on the "
                                      "timeline) and press Synthesise.")

    def _show_motion(self, motion) -> None:
        if motion is None or not motion.source.startswith("synthesis"):
            self._update()
            return
        info = motion.info
        values = "; ".join(f"{k} = {v:.4g}" for k, v in motion.criteria.items())
        warnings = " ".join(f"{w[:1].upper()}{w[1:]}." for w in info.get("warnings", ())[:2])
        self.result_label.setText(
            f"<b>Synthesised</b> {motion.times[0]:.2f}-{motion.times[-1]:.2f} s: {values}; "
            f"ZMP inside the support area in {100 * info.get('zmp_inside_fraction', 0):.0f} % "
            f"of the frames; {info.get('iterations', 0)} iterations, "
            f"{info.get('seconds', 0):.1f} s." + (f" {warnings}" if warnings else ""))

    def options(self) -> SynthesisOptions:
        """The options as the panel shows them."""
        start, end = self.session.synthesis_range or self._range()
        typed = tuple(t.strip() for t in self.events_edit.text().split(",") if t.strip())
        return SynthesisOptions(
            start_s=start, end_s=end, criterion=self.criterion_box.currentData(),
            harmonics=self.harmonics_box.value(), samples=self.samples_box.value(),
            max_iterations=self.iterations_box.value(),
            stabilise=self.stabilise_box.isChecked(), initial=self.initial_box.currentData(),
            accelerations="zero" if self.rest_box.isChecked() else "free",
            events=self.events_box.currentData(), typed_events=typed,
            floor_limits=self.floor_box.isChecked())

    def request(self) -> None:
        self.synthesise_requested.emit(self.options())
